"""Verlet against rk4 on the media (the figures behind ``method="auto"``, ``methods._auto``).

The paper's chain (20 beads of 440C, 1 cm drop, 1.5 ms, default record) on rods, the paper's
composites, thin-layer stacks and lumped stacks, at accuracy targets 1e-3, 1e-4 and 1e-5: the
kernel time (``wall_time_s``, integration only) of each method, median of ``--repeats`` runs
interleaved, and the speed-up of rk4 over Verlet; the column "auto" is what the default picks.
Each method meets its accuracy target (tests/test_rk4_media.py); rk4 is ~10x closer.

Run: ``python benchmarks/bench_media_methods.py [--repeats 5] [--accuracy 1e-4 ...] [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import warnings

INCH = 25.4e-3
R = 9.525e-3


def media() -> dict:
    import granwave as gw
    from granwave.model.media import Layer as L

    paper = (L("steel_440c", 6.35e-3, R), L("ptfe", 25.4e-3, R))
    return {
        "rod 6.35 mm": gw.Rod("steel_440c", 0.25 * INCH, R),
        "rod 101.6 mm": gw.Rod("steel_440c", 4 * INCH, R),
        "rod 610 mm": gw.Rod("steel_440c", 24 * INCH, R),
        "PTFE rod 50.8 mm": gw.Rod("ptfe", 2 * INCH, R),
        "6.35 mm steel / 25.4 mm PTFE": gw.LayeredStack(paper),
        "101.6 mm steel / 25.4 mm PTFE": gw.LayeredStack((L("steel_440c", 4 * INCH, R),
                                                          L("ptfe", 25.4e-3, R))),
        "6.35 mm steel / 152.4 mm PTFE": gw.LayeredStack((L("steel_440c", 6.35e-3, R),
                                                          L("ptfe", 6 * INCH, R))),
        "2 mm steel / 25.4 mm PTFE": gw.LayeredStack((L("steel_440c", 2e-3, R),
                                                      L("ptfe", 25.4e-3, R))),
        "3 x 4 mm steel/PTFE/brass": gw.LayeredStack((L("steel_440c", 4e-3, R),
                                                      L("ptfe", 4e-3, R), L("brass", 4e-3, R))),
        "3 x 2 mm steel/PTFE/brass": gw.LayeredStack((L("steel_440c", 2e-3, R),
                                                      L("ptfe", 2e-3, R), L("brass", 2e-3, R))),
        "lumped paper composite, 8 el.": gw.LumpedStack(paper, 8),
        "lumped 100 mm rod, 16 el.": gw.LumpedStack((L("steel_440c", 0.1, R),), 16),
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--accuracy", type=float, nargs="+", default=[1e-3, 1e-4, 1e-5])
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    import granwave as gw
    from granwave.solver.simulate import prepare_run

    rows = []
    for acc in args.accuracy:
        for name, med in media().items():
            times: dict[str, list[float]] = {"verlet": [], "rk4": []}
            for _ in range(args.repeats):
                for m in times:  # interleaved: a drift of the machine hits both alike
                    ds = gw.simulate(medium=med, method=m, accuracy=acc)
                    times[m].append(float(ds.attrs["wall_time_s"]))
            tv, tr = statistics.median(times["verlet"]), statistics.median(times["rk4"])
            auto = prepare_run(medium=med, accuracy=acc).method.name
            rows.append({"accuracy": acc, "medium": name, "verlet_s": tv, "rk4_s": tr,
                         "rk4_speedup": tv / tr, "auto": auto})
    load = os.getloadavg()
    if args.json:
        print(json.dumps({"rows": rows, "load_average": load}))
        return
    print(f"kernel time, median of {args.repeats} (load average {load[0]:.2f})")
    print(f"  {'accuracy':>8}  {'medium':32s} {'verlet':>10} {'rk4':>10} {'rk4 x':>6}  auto")
    for r in rows:
        print(f"  {r['accuracy']:8.0e}  {r['medium']:32s} {1e3 * r['verlet_s']:8.2f} ms "
              f"{1e3 * r['rk4_s']:8.2f} ms {r['rk4_speedup']:6.2f}  {r['auto']}")


if __name__ == "__main__":
    main()
