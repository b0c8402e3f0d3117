"""The slots of the kernels' ``stats`` array and their status codes, named once for every kernel.

The compiled kernels (:mod:`granwave.solver.kernels`, :mod:`granwave.solver.rk4`) fill a float
array of ``N_STATS`` slots; Python reads it through :class:`granwave.solver.methods.RunStats`.
(Numba treats these module constants as compile-time constants: naming them costs nothing.)
"""

from __future__ import annotations

#: number of time steps taken
STEPS = 0
#: contact openings and closings located inside steps
EVENTS = 1
#: wave-jump breakpoints of the delay media that split a step (Verlet)
BREAKPOINTS = 2
#: 1 if the breakpoint table overflowed (some jumps not tracked)
BREAKPOINTS_DROPPED = 3
#: how the kernel ended: STATUS_OK, STATUS_NON_FINITE, STATUS_CHATTER
STATUS = 4
#: time reached [s]
T_STOP = 5
#: 1 if the wave-history buffer of a delay medium overflowed (Verlet; rerun with a larger one)
HISTORY_OVERFLOW = 6
#: 1 if a step held more than MAX_EVENTS_PER_STEP events (a chattering contact)
EVENT_OVERFLOW = 7
#: largest omega * h of the RK4 step control (0 for fixed steps)
MAX_OMEGA_H = 8
#: largest step taken [s] (RK4)
MAX_STEP = 9
N_STATS = 10

STATUS_OK = 0
STATUS_NON_FINITE = 1
STATUS_CHATTER = 2

#: columns of the energy outputs
ENERGY_COLUMNS = ("kinetic", "contact", "gravity", "medium", "dissipated_chain", "dissipated_wall")
N_ENERGY = len(ENERGY_COLUMNS)
