#!/usr/bin/env python3
"""Write data/rigs/sensor-set-b: a second sensor set for the simulated rig
(issue 24, "another offset table"), whose Table 4.1 differs from the
shipped pears1989 set by a few millimetres in every cell.

Every measured cell of mean_range_cm.csv gets +1 to +3 mm (seeded, uniform,
rounded to the table's 1 mm), the same sign everywhere: a transducer pair
whose electronics trigger a little later, as a second set of the same make
would. Table 4.2 (the spread) is the shipped one. Deterministic: the same
files every run (data/generate.sh calls it).

    python3 scripts/make-sensor-set.py [OUT_DIR]
"""
import random
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ROOT / "calibration" / "pears1989"


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "data" / "rigs" / "sensor-set-b"
    out.mkdir(parents=True, exist_ok=True)
    rng = random.Random(24)
    lines = (SHIPPED / "mean_range_cm.csv").read_text().splitlines()
    rows = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        shifted = [cells[0]]
        for c in cells[1:]:
            if c.strip() == "-":
                shifted.append(c)
            else:
                mm = rng.randint(1, 3)
                shifted.append(f"{float(c) + mm / 10:.1f}")
        rows.append(",".join(shifted))
    (out / "mean_range_cm.csv").write_text("\n".join(rows) + "\n")
    (out / "std_range_cm.csv").write_text((SHIPPED / "std_range_cm.csv").read_text())
    (out / "README.md").write_text(
        "# sensor-set-b\n\n"
        "A second sonar set for the simulated rig (issue 24): Table 4.1 of\n"
        "`calibration/pears1989` with every measured cell 1–3 mm longer\n"
        "(seeded), Table 4.2 unchanged. Written by `scripts/make-sensor-set.py`;\n"
        "do not edit by hand. A scenario's rig follows it with\n"
        "`[rig] characterisation = \"../rigs/sensor-set-b\"` while the core\n"
        "keeps compensating with the shipped set: the offset table is then\n"
        "mis-believed by a few millimetres.\n"
    )


if __name__ == "__main__":
    main()
