"""The old home of the kernels' slots and codes: they live in :mod:`granwave.core.layout`."""

from granwave.core.layout import *  # noqa: F403
from granwave.core.layout import ENERGY_COLUMNS, N_ENERGY, N_STATS  # noqa: F401
