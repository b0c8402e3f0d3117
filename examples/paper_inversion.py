"""The paper's own measurements inverted for the wall modulus (docs/inverse.md, section 5).

Sec. V.A states the mean TOF and PSW ratio of five strikes on the 440C steel block (0.483 ms,
0.770) and on the PTFE block (0.616 ms, 0.421), not their scatter: a per-strike scatter of 1 % in
the TOF and 0.02 in the ratio is ASSUMED. Each block's modulus is inferred from the TOF alone, the
ratio alone and both; then PTFE's with the steel block as a reference (the shipped
fit_paper_ptfe.toml). Prints a markdown table. Run: ``python examples/paper_inversion.py``
(about 3 minutes on 2 cores).
"""

from __future__ import annotations

import math

from granwave.core.examples import example_path
from granwave.study.inverse import FitSpec, fit

PAPER = {"steel_440c": (0.483e-3, 0.770, 200e9), "ptfe": (0.616e-3, 0.421, 1.53e9)}
SCATTER = {"psw_tof_s": 0.01, "psw_ratio": 0.02}  # assumed per strike: relative TOF, absolute ratio
STRIKES = 5


def published(tof: float, ratio: float) -> dict:
    """A [data] table of published means with the assumed standard errors."""
    return {"mean": {"psw_tof_s": tof, "psw_ratio": ratio},
            "sem": {"psw_tof_s": SCATTER["psw_tof_s"] * tof / math.sqrt(STRIKES),
                    "psw_ratio": SCATTER["psw_ratio"] / math.sqrt(STRIKES)},
            "strikes_count": STRIKES}


def row(label: str, summary: dict, table_e: float) -> str:
    e = summary["unknowns"]["medium.youngs_modulus"]
    warned = [w for w in summary["warnings"] if "autocorrelation" not in w]
    note = "; ".join(w.split(":")[0] for w in warned) or ""
    return (f"| {label} | {e['median'] / 1e9:.3g} GPa ({e['low'] / 1e9:.3g}-{e['high'] / 1e9:.3g}) | "
            f"{table_e / 1e9:.3g} GPa | {note} |")


def main() -> None:
    print("| data | inferred E (median, 95 %) | Table 1 | warnings |")
    print("|---|---|---|---|")
    for wall, (tof, ratio, table_e) in PAPER.items():
        for features in (["psw_tof_s"], ["psw_ratio"], ["psw_tof_s", "psw_ratio"]):
            d = {"base": {"wall": wall, "t_end": "1.5ms"},
                 "unknowns": {"medium.youngs_modulus": {"range": ["0.1GPa", "1000GPa"], "prior": "log-uniform"}},
                 "data": {**published(tof, ratio), "features": features},
                 "sampler": {"seed": 1}}
            print(row(f"{wall}, {' + '.join(features)}", fit(FitSpec.from_dict(d)).summary, table_e))
    summary = fit(FitSpec.from_toml(example_path("fit_paper_ptfe.toml"))).summary
    scales = ", ".join(f"{k.split('.')[1]} x {v['median']:.3f}" for k, v in summary["unknowns"].items()
                       if v["role"] == "discrepancy")
    print(row(f"ptfe, steel block as reference ({scales})", summary, PAPER["ptfe"][2]))


if __name__ == "__main__":
    main()
