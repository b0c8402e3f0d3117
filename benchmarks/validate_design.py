"""The design's expected sd against actual fits (issue 21, section 3): three set-ups, simulated strikes.

Run ``python benchmarks/validate_design.py`` (a few minutes on two cores), ``--datasets N`` data
sets per set-up (default 12), ``--json`` for one JSON object.

For each of three set-ups of the shipped ``design_polymer.toml`` (a nylon-like wall, E in
[1, 10] GPa log-uniform) at the truth E = 3 GPa:

  predicted_sd : :func:`granwave.study.design.sd_at` at the truth: the Fisher information of the
                 fit's features with the fit's per-strike noise (0.45 % speed scatter; the
                 detection error from synthetic strikes of the same DAQ: 0.4 % noise, 2 MHz, 12
                 bits) over the strikes, widened as the fit's Student-t widens it, plus the prior's.
  fitted_sd    : the mean over ``--datasets`` data sets of the posterior sd of the fast fit
                 (:func:`granwave.study.inverse.emulator.fast_fit`, checked by exact runs), each
                 data set ``strikes`` synthetic strikes (:func:`synthetic_strikes`: speed scatter,
                 noise, trigger delays, the 12-bit ADC) analysed by :func:`analyze_traces`; with
                 its standard error over the data sets.
  medians_sd   : the scatter of the posterior medians over the data sets (the frequentist check:
                 about the Fisher sd of known noise, ``fisher_sd``).
  ratio        : fitted_sd / predicted_sd (target within 0.8-1.2).

Everything is measured in this run, with an emulator cache of its own (a temporary folder).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time

import numpy as np

from granwave.analysis.features import analyze_traces
from granwave.core.examples import example_path
from granwave.study.design import DesignSpec, sd_at
from granwave.study.inverse import FitSpec
from granwave.study.inverse.emulator import fast_fit
from granwave.study.inverse.synthetic import synthetic_strikes

TRUTH = {"medium.youngs_modulus": 3.0e9}
SETUPS = ({"bead_radius": "2.38mm", "strikes": 8}, {"bead_radius": "4.76mm", "strikes": 8},
          {"bead_radius": "6.35mm", "strikes": 16})


def _design(raw: dict, setup: dict) -> DesignSpec:
    d = {k: v for k, v in raw.items() if k != "candidates"}
    d["candidates"] = {k: [v] for k, v in setup.items()}
    d["design"] = {k: v for k, v in raw.get("design", {}).items() if k != "resolve"}
    return DesignSpec.from_dict(d)


def one_setup(raw: dict, setup: dict, datasets: int, cache: str) -> dict:
    spec = _design(raw, setup)
    pred = sd_at(spec, TRUTH)[0]
    fisher = sd_at(spec, TRUTH, prior=False, small_sample=False)[0]
    cand = spec.candidates[0]
    base = {**raw["base"], **{k: v for k, v in setup.items() if k != "strikes"}}
    sds, medians, used = [], [], []
    t0 = time.perf_counter()
    for k in range(datasets):
        ds = synthetic_strikes(cand.run, cand.strikes, values=TRUTH, materials=spec.materials,
                               noise=spec.noise.noise, rate=spec.noise.rate, bits=spec.noise.bits,
                               speed_scatter=spec.noise.speed_scatter, seed=1000 + k)
        rows = analyze_traces(ds, sensor_kind=cand.run.options.sensor_kind)["strikes"]
        fit_spec = FitSpec.from_dict({"materials": raw.get("materials", {}), "base": base,
                                      "unknowns": raw["unknowns"],
                                      "data": {"strikes": rows, "features": pred["features_used"]},
                                      "sampler": {"seed": k}})
        result = fast_fit(fit_spec, cache=cache, fallback=False, predictive=16)
        x = result.samples[..., 0].ravel()
        sds.append(float(np.std(x)))
        medians.append(float(np.median(x)))
        used.append(result.summary.get("method"))
    fitted = float(np.mean(sds))
    p = pred["expected_sd"]["medium.youngs_modulus"]
    return {"setup": setup, "features": pred["features_used"], "predicted_sd": p,
            "fisher_sd_no_prior": fisher["expected_sd"]["medium.youngs_modulus"],
            "fitted_sd": fitted, "fitted_sd_sem": float(np.std(sds, ddof=1) / np.sqrt(len(sds))),
            "medians_sd": float(np.std(medians, ddof=1)), "ratio": fitted / p, "datasets": datasets,
            "methods": sorted(set(used)), "wall_time_s": time.perf_counter() - t0}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--datasets", type=int, default=12)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    import tomllib

    raw = tomllib.loads(example_path("design_polymer.toml").read_text("utf-8"))
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        for setup in SETUPS:
            rows.append(one_setup(raw, setup, args.datasets, cache))
            if not args.json:
                r = rows[-1]
                print(f"{r['setup']}: features {', '.join(r['features'])}\n"
                      f"    predicted sd {r['predicted_sd'] / 1e6:.2f} MPa, fitted sd {r['fitted_sd'] / 1e6:.2f} "
                      f"+- {r['fitted_sd_sem'] / 1e6:.2f} MPa (mean of {r['datasets']} fits, {r['methods']}), "
                      f"ratio {r['ratio']:.3f}; medians scatter {r['medians_sd'] / 1e6:.2f} MPa, "
                      f"known-noise Fisher sd {r['fisher_sd_no_prior'] / 1e6:.2f} MPa ({r['wall_time_s']:.0f} s)",
                      flush=True)
    ok = all(0.8 <= r["ratio"] <= 1.2 for r in rows)
    if args.json:
        print(json.dumps({"rows": rows, "within_20_percent": ok}))
    else:
        print("all within 20 %" if ok else "NOT all within 20 %")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
