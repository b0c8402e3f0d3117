import numpy as np
import pytest


@pytest.fixture(autouse=True)
def _raise_on_float_errors():
    """Numerics fail loudly: any floating-point error in NumPy code raises in the tests."""
    with np.errstate(all="raise", under="ignore"):
        yield


@pytest.fixture(autouse=True, scope="session")
def _scratch_emulator_cache(tmp_path_factory):
    """The fast fit's emulators go to a scratch folder of the session, not the user's cache."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("GRANWAVE_CACHE_DIR", str(tmp_path_factory.mktemp("granwave-cache")))
        yield
