"""Make the shipped scan and series examples: strikes simulated at a known modulus field.

    python examples/make_scan_examples.py [OUT_DIR]

(default: src/granwave/data/examples). For every point it simulates eight drops of the paper's
chain as a lab records them (:func:`granwave.study.inverse.synthetic.synthetic_strikes`: 0.45 %
speed scatter, 0.4 % noise, a 12-bit DAQ at 2 MHz), detects their features
(:func:`granwave.analysis.features.analyze_traces`) and writes one features table per point (a
few hundred bytes, where the traces would take ~100 kB) and the index:

* ``scan_plate/``: a 10 x 10 scan (10 mm pitch) of a PTFE-like plate, E = 1.8 GPa, with a softer
  circular inclusion (E = 1.2 GPa, radius 22 mm, centred at x = 55 mm, y = 40 mm); fitted by
  ``scan_plate.toml`` (the set-up and priors of ``fit_wall.toml``, so it shares its emulator);
* ``curing/``: an epoxy block followed for 24 h, E(t) = 0.8 + 2.7 (1 - exp(-t / 6 h)) GPa,
  one strike set every 2 h (ISO date-times); fitted by ``curing.toml``.
"""

from __future__ import annotations

import csv
import math
import sys
import warnings
from datetime import datetime, timedelta
from pathlib import Path

from granwave.analysis.features import analyze_traces
from granwave.study.inverse.spec import FIT_FEATURES
from granwave.study.inverse.synthetic import synthetic_strikes

PTFE = {"density": 2151, "youngs_modulus": "3GPa", "poisson_ratio": 0.46, "wall_damping": 20}
EPOXY = {"density": 1150, "youngs_modulus": "2GPa", "poisson_ratio": 0.38, "wall_damping": 20}
COLUMNS = [c for f in FIT_FEATURES for c in (f, f"{f}_err")]


def plate_modulus(x: float, y: float) -> float:
    """The plate's modulus [Pa] at (x, y) [m]: 1.8 GPa with a 1.2 GPa inclusion."""
    return 1.2e9 if math.hypot(x - 0.055, y - 0.040) <= 0.022 else 1.8e9


def curing_modulus(hours: float) -> float:
    """The epoxy's modulus [Pa] after ``hours`` of curing."""
    return 0.8e9 + 2.7e9 * (1.0 - math.exp(-hours / 6.0))


def features_table(path: Path, material: dict, modulus: float, seed: int) -> None:
    ds = synthetic_strikes({"wall": "specimen", "t_end": "1.0ms"}, 8, materials={"specimen": material},
                           values={"medium.youngs_modulus": modulus}, seed=seed)
    strikes = analyze_traces(ds)["strikes"]
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(COLUMNS)
        for s in strikes:
            w.writerow(["" if s.get(c) is None else f"{s[c]:.6g}" for c in COLUMNS])


def main(out: Path) -> None:
    plate = out / "scan_plate"
    (plate / "points").mkdir(parents=True, exist_ok=True)
    rows = []
    for j in range(10):
        for i in range(10):
            x, y = 0.010 * i, 0.010 * j
            name = f"points/p{j}{i}.csv"
            features_table(plate / name, PTFE, plate_modulus(x, y), seed=100 * j + i)
            rows.append((name, f"{1000 * x:g}mm", f"{1000 * y:g}mm"))
    with (plate / "index.csv").open("w", newline="") as fh:
        fh.write("# a 10 x 10 scan of a PTFE-like plate (simulated: E = 1.8 GPa, a 1.2 GPa inclusion of radius\n"
                 "# 22 mm at x = 55 mm, y = 40 mm); one features table per point\n")
        w = csv.writer(fh)
        w.writerow(["file", "x", "y"])
        w.writerows(rows)
    cure = out / "curing"
    (cure / "sets").mkdir(parents=True, exist_ok=True)
    start = datetime(2026, 3, 2, 8, 0)
    rows = []
    for k in range(13):
        hours = 2.0 * k
        name = f"sets/t{k:02d}.csv"
        features_table(cure / name, EPOXY, curing_modulus(hours), seed=5000 + k)
        rows.append((name, (start + timedelta(hours=hours)).isoformat(timespec="minutes")))
    with (cure / "index.csv").open("w", newline="") as fh:
        fh.write("# an epoxy block cured for 24 h (simulated: E = 0.8 + 2.7 (1 - exp(-t / 6 h)) GPa);\n"
                 "# eight strikes every 2 h\n")
        w = csv.writer(fh)
        w.writerow(["file", "time"])
        w.writerows(rows)


if __name__ == "__main__":
    warnings.simplefilter("ignore")  # (the paper's default drop is just past the yield onset: said by every run)
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1] / "src/granwave/data/examples")
