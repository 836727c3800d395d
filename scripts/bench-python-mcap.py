#!/usr/bin/env python3
"""The Python reference of `agvtool bench replay` (ARCHITECTURE.md,
"Benchmarks"): the `mcap` package (PyPI) iterating every message of a log
and `json.loads`-ing it, timed, with the peak resident memory.

    python3 -m pip install "mcap==1.6.0" zstandard
    python3 scripts/bench-python-mcap.py LOG.mcap
"""
import json
import resource
import sys
import time

from mcap.reader import make_reader


def main(path: str) -> None:
    start = time.perf_counter()
    messages = 0
    payload = 0
    with open(path, "rb") as f:
        for _schema, _channel, message in make_reader(f).iter_messages(log_time_order=True):
            json.loads(message.data)
            messages += 1
            payload += len(message.data)
    seconds = time.perf_counter() - start
    peak_mib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(
        json.dumps(
            {
                "log": path,
                "messages": messages,
                "payload_bytes": payload,
                "seconds": round(seconds, 3),
                "messages_per_s": round(messages / seconds),
                "peak_rss_mib": round(peak_mib, 1),
            }
        )
    )


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    main(sys.argv[1])
