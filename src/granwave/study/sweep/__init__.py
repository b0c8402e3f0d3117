"""Parameter sweeps at scale: any parameter, thousands of runs, resumable, local or on Dask.

>>> from granwave.study.sweep import SweepSpec, run_sweep
>>> spec = SweepSpec.from_dict({
...     "base": {"wall": "ptfe", "t_end": 1.5e-3},
...     "axes": {"medium.youngs_modulus": {"logspace": [9.0, 11.5, 12]},
...              "striker.velocity": [0.3, 0.443, 0.6]},
...     "outputs": ["psw_tof_s", "psw_ratio", "ssw_tof_s", "ssw_ratio"]})
>>> ds = run_sweep(spec, "result.zarr")          # doctest: +SKIP

See docs/sweeps.md for the file format, the parameter paths and running on a cluster.
"""

from granwave.config.paths import LAYER_FIELDS, PATHS
from granwave.study.sweep.run import compute_points, run_sweep
from granwave.study.sweep.spec import Axis, SweepSpec, apply_point, load_spec
from granwave.study.sweep.store import open_sweep, to_netcdf

__all__ = ["LAYER_FIELDS", "PATHS", "Axis", "SweepSpec", "apply_point", "compute_points",
           "load_spec", "open_sweep", "run_sweep", "to_netcdf"]
