import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _raise_on_float_errors():
    """Numerics fail loudly: any floating-point error in NumPy code raises in the tests."""
    with np.errstate(all="raise", under="ignore"):
        yield
