"""Example files shipped with granwave (a sweep file, force records, fit files, a scan, a series),
usable from any directory.

``granwave examples`` lists them with their paths; ``granwave examples --path NAME`` prints one path
(for the shell: ``granwave sweep "$(granwave examples --path sweep_modulus.toml)" --out m.zarr``);
``granwave examples --copy DIR`` copies them to edit.
"""

from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path

from granwave.core.errors import InputError

#: name -> what it is
EXAMPLES = {
    "sweep_modulus.toml": "Fig. 4 as a sweep: reflected waves vs wall modulus and striker velocity",
    "forces.csv": "force histories of the Appendix set-up (simulated, gamma_c = 4.582 kg/s, 0.5 N "
                  "noise) for `granwave calibrate chain-damping`",
    "strikes_ptfe.csv": "eight strikes on a polymer wall as a 12-bit 2 MHz DAQ records a piezo's volts "
                        "(simulated, E = 1.8 GPa) for `granwave analyze` and `granwave fit`",
    "fit_wall.toml": "a fit of the wall's E and gamma_w to strikes_ptfe.csv: `granwave fit`",
    "fit_paper_ptfe.toml": "the paper's measured means (Sec. V.A): the PTFE block's modulus with the steel "
                           "block as the reference that calibrates the model",
    "design_polymer.toml": "which bead radius and how many strikes resolve a polymer wall's modulus best: "
                           "`granwave design`",
    "scan_plate.toml": "a 10 x 10 scan of a plate with a softer inclusion: `granwave fit --each` "
                       "scan_plate/index.csv makes the map of E and gamma_w",
    "scan_plate": "folder: the scan's index.csv (file, x, y) and one features table per point (simulated)",
    "curing.toml": "an epoxy block curing for 24 h: `granwave fit --each` curing/index.csv makes the "
                   "series of E and gamma_w",
    "curing": "folder: the series' index.csv (file, time as ISO date-times) and one features table per set",
}


def example_path(name: str) -> Path:
    """Path of the shipped example file ``name`` (see :data:`EXAMPLES`)."""
    if name not in EXAMPLES:
        raise InputError(f"unknown example {name!r}; shipped: {', '.join(EXAMPLES)}")
    return Path(str(resources.files("granwave").joinpath("data/examples", name)))


def copy_examples(folder: str | Path) -> list[Path]:
    """Copy every example file (and folder) into ``folder`` (created if needed); returns the new paths."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return [Path(shutil.copytree(example_path(n), folder / n, dirs_exist_ok=True) if example_path(n).is_dir()
                 else shutil.copy(example_path(n), folder / n)) for n in EXAMPLES]


__all__ = ["EXAMPLES", "copy_examples", "example_path"]
