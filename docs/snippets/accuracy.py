"""The accuracy contract on the paper's case: sensor-force error against a converged run."""
import warnings

import numpy as np

import granwave as gw
from granwave.core.errors import PlasticityWarning

warnings.simplefilter("ignore", PlasticityWarning)  # the 1 cm drop is past the yield onset

chain, wall = gw.Chain.uniform(20), gw.Wall("steel_440c")
opts = gw.RunOptions(t_end=1.5e-3, record="sensors")
reference = gw.simulate(chain, wall, options=opts, method="verlet", dt=2e-9)
f_ref = reference.sensor_force.sel(sensor=7).values

print(f"{'accuracy':>9} {'method':>7} {'steps':>6} {'error / peak':>13}")
for accuracy in (1e-2, 1e-3, 1e-4):
    for method in ("verlet", "rk4"):
        ds = gw.simulate(chain, wall, options=opts, method=method, accuracy=accuracy)
        f = ds.sensor_force.sel(sensor=7).values
        error = np.max(np.abs(f - f_ref)) / f_ref.max()
        print(f"{accuracy:9.0e} {method:>7} {ds.attrs['steps']:6d} {error:13.2e}")
        assert error < accuracy, (method, accuracy, error)  # the contract
