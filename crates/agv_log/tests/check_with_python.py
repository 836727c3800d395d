#!/usr/bin/env python3
"""Decode an agvtool MCAP log with the peer Python `mcap` library only.

Not run by cargo. Usage:

    pip install mcap zstandard jsonschema   # jsonschema optional
    python3 crates/agv_log/tests/check_with_python.py run.mcap

Checks: header profile, every message decodes as JSON, every message
validates against its channel's stored jsonschema (when `jsonschema` is
installed), the format metadata record is present, and log times are in
nanoseconds and non-decreasing per channel. Prints message counts per topic;
exits non-zero on any failure.
"""
import json
import sys
from collections import Counter

from mcap.reader import make_reader

try:
    import jsonschema
except ImportError:  # validation is optional
    jsonschema = None


def main(path: str) -> int:
    failures = []
    counts = Counter()
    last_time = {}
    validators = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        header = reader.get_header()
        if header.profile != "agvtool":
            failures.append(f"profile is {header.profile!r}")
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        fmt = metadata.get("agvtool.format", {})
        print(f"profile={header.profile} library={header.library} format_version={fmt.get('format_version')}")
        if "format_version" not in fmt:
            failures.append("no agvtool.format metadata")
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] += 1
            if channel.message_encoding != "json" or schema is None or schema.encoding != "jsonschema":
                failures.append(f"{channel.topic}: encoding {channel.message_encoding}/{schema and schema.encoding}")
                continue
            try:
                value = json.loads(message.data)
            except ValueError as e:
                failures.append(f"{channel.topic} @ {message.log_time}: bad JSON: {e}")
                continue
            if jsonschema is not None:
                if schema.id not in validators:
                    validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
                errors = list(validators[schema.id].iter_errors(value))
                if errors:
                    failures.append(f"{channel.topic} @ {message.log_time}: {errors[0].message}")
            if message.log_time < last_time.get(channel.topic, 0):
                failures.append(f"{channel.topic}: time goes backwards at {message.log_time}")
            last_time[channel.topic] = message.log_time
    for topic, n in sorted(counts.items()):
        print(f"{topic}: {n} messages")
    print(f"schema validation: {'on' if jsonschema else 'off (pip install jsonschema)'}")
    for failure in failures[:20]:
        print("FAIL", failure)
    print("OK" if not failures else f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
