"""The paper's two reference cases: a 20-bead 440C chain on a steel wall and on a PTFE wall.

Prints a summary table beside the values the paper states (Sec. V.A, Fig. 3 and Fig. 5) and writes
the standard figure of each run under ``--out``. Run: ``python examples/paper_walls.py --out out/demo``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import granwave as gw
from granwave.metrics.waves import summary
from granwave.plotting import plot_run

# values stated in the paper's text (numerical model, Fig. 5; experiments, Sec. V.A)
PAPER = {
    "steel_440c": {"psw_tof_s": 0.483e-3, "psw_ratio": 0.770, "wall_contact_time_s": 85e-6,
                   "max_last_bead_displacement_m": 4.39e-6},
    "ptfe": {"psw_tof_s": 0.616e-3, "psw_ratio": 0.421, "wall_contact_time_s": 241e-6,
             "max_last_bead_displacement_m": 16.66e-6},
}
ROWS = [
    ("incident_peak_N", "incident peak [N]", 1.0),
    ("psw_tof_s", "PSW time of flight [ms]", 1e3),
    ("psw_ratio", "PSW amplitude ratio", 1.0),
    ("ssw_tof_s", "SSW time of flight [ms]", 1e3),
    ("ssw_ratio", "SSW amplitude ratio", 1.0),
    ("wall_contact_time_s", "wall contact time [µs]", 1e6),
    ("max_last_bead_displacement_m", "last bead displacement [µm]", 1e6),
    ("max_wall_penetration_m", "wall overlap incl. static [µm]", 1e6),
    ("energy_balance_error", "energy balance error", 1.0),
    ("wall_time_s", "integration time [s]", 1.0),
]


def fmt(x, scale: float) -> str:
    return "absent" if x is None else f"{x * scale:.4g}"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/demo"))
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    results = {}
    for wall in ("steel_440c", "ptfe"):
        ds = gw.simulate(gw.Chain.uniform(20), gw.Wall(wall), t_end=1.5e-3, sensors=(7,))
        results[wall] = summary(ds)
        plot_run(ds, args.out / f"{wall}.png")
        gw.save(ds, args.out / f"{wall}.nc")
    head = f"{'quantity':28s}" + "".join(f"{w + ' (granwave)':>22s}{w + ' (paper)':>20s}"
                                          for w in results)
    print(head)
    print("-" * len(head))
    for key, label, scale in ROWS:
        line = f"{label:28s}"
        for wall, metrics in results.items():
            paper = PAPER[wall].get(key)
            line += f"{fmt(metrics[key], scale):>22s}{fmt(paper, scale) if paper else '':>20s}"
        print(line)
    print("paper: TOF and ratio are the experimental values of Sec. V.A; contact time and the "
          "last bead's displacement from rest the numerical values of Fig. 5 (granwave's contact "
          "time: the first dynamic pulse of the wall force, see README).")
    print(f"figures and netCDF results written under {args.out}/")
    return results


if __name__ == "__main__":
    main()
