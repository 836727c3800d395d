#!/usr/bin/env python3
"""Power and false-alarm rate of the shipped validation gate (issue 24).

For each rig — matched (the rig is the belief) or mis-believed in one way —
simulate K independent sets of N logs on seeds reserved for this
measurement, run `agvtool validate SET --gate data/validation/gate.toml` on
each set, and count the sets whose gate fails (exit 5): that rate is the
power on a mis-believed rig and the false-alarm rate on a matched one.
Every scenario gets its own verdict (the gate judges each scenario alone).

Seeds: 1 000 000 and up are reserved for the figures in docs/ and README;
each measurement of a gate takes a fresh million (1 000 000.. measured the
gate with `intervals.nominal_inside`, 2 000 000.. today's). Tests and
development use seeds below 100 000 (the CLI tests: 1..120; --dev:
50 000..). Rig r, set k draws seeds BASE + 10 000·r + N·k + (0..N−1).

Writes the table between the markers of docs/validation.md (the rest of
that file is prose) and WORKDIR/power.json.

    python3 scripts/validation-power.py [--sets K] [--logs N] [--agvtool BIN]
                                        [--work DIR] [--only NAME,...]
"""
import argparse
import json
import math
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GATE = ROOT / "data" / "validation" / "gate.toml"
SEED_BASE = 2_000_000

S1 = "section-8.10.1-corrected"
S3 = "section-8.10.3-complex"

# name, scenario, what is mis-believed, text edits [(from, to)], TOML appended
RIGS = [
    ("matched §8.10.1", S1, "nothing (the rig is the belief)", [], ""),
    ("matched §8.10.3", S3, "nothing (the rig is the belief)", [], ""),
    ("noise x4/3", S1, "sonar noise scale × 4/3", [], "\n[sonar]\nraw_to_filtered_sigma = 4.0\n"),
    ("noise x1.5", S1, "sonar noise scale × 1.5", [], "\n[sonar]\nraw_to_filtered_sigma = 4.5\n"),
    (
        "offset table",
        S1,
        "another offset table (data/rigs/sensor-set-b: +1..3 mm per cell)",
        [],
        f'\n[rig]\ncharacterisation = "{ROOT}/data/rigs/sensor-set-b"\n',
    ),
    ("temperature 2C", S1, "air temperature 2 °C off", [], "\n[sonar]\ntemperature_error_c = 2.0\n"),
    (
        "mount 5mm",
        S1,
        "one sensor mounted 5 mm off (front left, towards the board)",
        [],
        "\n[rig]\nmounts.front_left = { lateral_m = -0.005 }\n",
    ),
    (
        "board 1cm",
        S1,
        "one board surveyed 1 cm off",
        [],
        '\n[rig]\nboards = [{ name = "x-axis", dy_m = 0.01 }]\n',
    ),
    (
        "wheel 1.5% slip",
        S1,
        "left wheel 1.5 % small (0.985 for 0.997), with slip (none on a straight)",
        [("left_diameter_scale = 0.997", "left_diameter_scale = 0.985\nslip_per_curvature_m = 0.02")],
        "",
    ),
    ("heavy tails", S1, "Student-t raw noise, ν = 3, same σ", [], "\n[sonar]\nstudent_t_nu = 3\n"),
    ("AR noise 0.5", S1, "raw noise AR(1), ρ = 0.5, same σ", [], "\n[sonar]\nraw_ar_coefficient = 0.5\n"),
]


def scenario_text(scenario: str, edits, extra: str) -> str:
    text = (ROOT / "data" / "scenarios" / f"{scenario}.toml").read_text()
    text = text.replace('"../boards/', f'"{ROOT}/data/boards/')
    for a, b in edits:
        assert a in text, (scenario, a)
        text = text.replace(a, b)
    return text + extra


def binomial_tail_ge(k: int, n: int, p: float) -> float:
    return sum(math.comb(n, i) * p**i * (1 - p) ** (n - i) for i in range(k, n + 1))


def clopper_pearson(k: int, n: int, alpha: float = 0.05):
    def solve(f, target):
        lo, hi = 0.0, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if f(mid) < target:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    low = 0.0 if k == 0 else solve(lambda p: binomial_tail_ge(k, n, p), alpha / 2)
    high = 1.0 if k == n else solve(lambda p: -(1 - binomial_tail_ge(k + 1, n, p)), -alpha / 2)
    return low, high


def run(cmd):
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sets", type=int, default=20)
    ap.add_argument("--logs", type=int, default=10)
    ap.add_argument("--agvtool", default=str(ROOT / "target" / "debug" / "agvtool"))
    ap.add_argument("--work", default="/tmp/validation-power")
    ap.add_argument("--only", default="")
    ap.add_argument("--doc", default=str(ROOT / "docs" / "validation.md"))
    ap.add_argument(
        "--dev",
        action="store_true",
        help="development seeds (50 000 and up) instead of the reserved ones; writes no doc",
    )
    ap.add_argument(
        "--render", action="store_true", help="only rewrite the doc from WORKDIR/power.json"
    )
    args = ap.parse_args()
    work = Path(args.work)
    if args.render:
        write_doc(Path(args.doc), json.loads((work / "power.json").read_text()), args)
        return
    work.mkdir(parents=True, exist_ok=True)
    only = [s for s in args.only.split(",") if s]
    results = []
    for r, (name, scenario, what, edits, extra) in enumerate(RIGS):
        if only and name not in only:
            continue
        slug = name.replace(" ", "-").replace("%", "pc").replace(".", "_").replace("/", "-")
        path = work / f"{slug}.toml"
        path.write_text(scenario_text(scenario, edits, extra))
        logs = work / slug
        base = 50_000 if args.dev else SEED_BASE
        seeds = [base + 10_000 * r + i for i in range(args.sets * args.logs)]
        o = run([args.agvtool, "simulate", str(path), "--seeds", ",".join(map(str, seeds)), "-o", str(logs)])
        if o.returncode != 0:
            sys.exit(f"{name}: simulate failed: {o.stderr}")
        verdicts = {}
        for mode, flags in (("with_truth", []), ("without_truth", ["--without-truth"])):
            failed_sets = 0
            gates = Counter()
            for k in range(args.sets):
                chunk = seeds[k * args.logs : (k + 1) * args.logs]
                files = [str(logs / f"{slug}-seed{s}.mcap") for s in chunk]
                report = work / f"{slug}-set{k}-{mode}.json"
                o = run(
                    [args.agvtool, "validate", *files, *flags, "--gate", str(GATE), "--json", str(report)]
                )
                if o.returncode not in (0, 5):
                    sys.exit(f"{name} set {k}: validate exit {o.returncode}: {o.stderr}")
                doc = json.loads(report.read_text())
                failing = sorted({g["gate"]["metric"] for g in doc["gates"] if not g["passed"]})
                if o.returncode == 5:
                    failed_sets += 1
                    gates.update(failing)
            lo, hi = clopper_pearson(failed_sets, args.sets)
            verdicts[mode] = {
                "failed_sets": failed_sets,
                "rate": failed_sets / args.sets,
                "ci95": [lo, hi],
                "failing_gates": dict(gates.most_common()),
            }
            print(
                f"{name} ({mode}): gate failed on {failed_sets}/{args.sets} sets; "
                f"{dict(gates.most_common(3))}",
                flush=True,
            )
        results.append(
            {
                "rig": name,
                "scenario": scenario,
                "mis_belief": what,
                "sets": args.sets,
                "logs_per_set": args.logs,
                "seeds": [seeds[0], seeds[-1]],
                **verdicts,
            }
        )
    (work / "power.json").write_text(json.dumps(results, indent=1) + "\n")
    if not only and not args.dev:
        write_doc(Path(args.doc), results, args)


BEGIN = "<!-- validation-power: begin (written by scripts/validation-power.py) -->"
END = "<!-- validation-power: end -->"


def write_doc(path: Path, results, args) -> None:
    """Replace the part of `path` between BEGIN and END with the table."""
    lines = [
        BEGIN,
        "",
        f"{args.sets} independent sets of {args.logs} logs per rig; seeds "
        f"{SEED_BASE:,}".replace(",", " ") + " and up. Command (the test build's binary, as",
        "`scripts/adaptation-experiment.sh` uses; runs are deterministic, so the",
        "build changes the time taken, not the figures):",
        "",
        "```",
        "cargo test --workspace --no-run",
        f"python3 scripts/validation-power.py --sets {args.sets} --logs {args.logs} --agvtool target/debug/agvtool",
        "```",
        "",
        "On a matched rig the rate is the false-alarm rate (target ≤ 0.05), on a",
        "mis-believed one the power (target ≥ 0.8). *Without truth*: the same logs",
        "judged with `validate --without-truth`, as a rig's own logs would be.",
        "",
        "| rig | scenario | mis-belief | with truth: sets failing | rate [95 % CI] | gates that failed (sets) "
        "| without truth: sets failing | rate [95 % CI] | gates that failed (sets) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def cells(v, sets):
        lo, hi = v["ci95"]
        gates = ", ".join(f"`{g}` ({n})" for g, n in v["failing_gates"].items()) or "—"
        return f"{v['failed_sets']}/{sets} | {v['rate']:.2f} [{lo:.2f}, {hi:.2f}] | {gates}"

    for r in results:
        lines.append(
            f"| {r['rig']} | {r['scenario']} | {r['mis_belief']} | {cells(r['with_truth'], r['sets'])} "
            f"| {cells(r['without_truth'], r['sets'])} |"
        )
    lines += ["", END]
    text = path.read_text() if path.exists() else f"{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    path.write_text(head + "\n".join(lines) + tail)


if __name__ == "__main__":
    main()
