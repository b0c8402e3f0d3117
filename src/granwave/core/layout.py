"""The layout of the compiled kernels' inputs and outputs: every slot, code and column, named once.

The kernels (:mod:`granwave.solver.kernels`, :mod:`granwave.solver.rk4`,
:mod:`granwave.solver.longchain`), their callers (:mod:`granwave.solver.methods`,
:mod:`granwave.solver.batch`, :mod:`granwave.solver.simulate`) and the compiled metrics
(:mod:`granwave.metrics.measure`) all read these names from here. The module sits in ``core``
because ``metrics`` lies below ``solver`` (an import may only point down), so the one table both
read has to lie below both; it imports nothing. Numba treats these module constants as
compile-time constants: naming them costs nothing. (A compiled function reads them when it is
compiled, so every cached kernel ties its disk cache to this file:
:func:`granwave.core.jit.tie_caches`.)
"""

from __future__ import annotations

# ---------------------------------------------------------------------------------------------
# the assembly: link kinds and terminal contacts (granwave.solver.assembly.Assembly)

#: interior link kinds (``lkind``): a Hertz contact, a linear spring (lumped medium elements)
HERTZ = 0
SPRING = 1
#: terminal link kinds (``term``): none, a rigid wall, a d'Alembert (rod, layered) medium, a
#: spring to the ground (lumped on a fixed base), a dashpot (lumped on an absorbing base)
TERM_NONE = 0
TERM_WALL = 1
TERM_DALEMBERT = 2
TERM_SPRING = 3
TERM_DASHPOT = 4

# ---------------------------------------------------------------------------------------------
# the events of every kernel

#: [m] a sign change of an overlap smaller than this is not an event
GAP_EPS = 1e-15
#: more events than this in one step is a chattering contact (STATUS_CHATTER)
MAX_EVENTS_PER_STEP = 200

# ---------------------------------------------------------------------------------------------
# the kernels' ``stats`` array (read through granwave.solver.methods.RunStats)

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

#: termination codes (stats[STATUS])
STATUS_OK = 0
STATUS_NON_FINITE = 1
STATUS_CHATTER = 2

# ---------------------------------------------------------------------------------------------
# the energy outputs (columns of e_out / e_steps) and the medium outputs (columns of top_out)

ENERGY_COLUMNS = ("kinetic", "contact", "gravity", "medium", "dissipated_chain", "dissipated_wall")
E_KINETIC, E_CONTACT, E_GRAVITY, E_MEDIUM, E_DISSIPATED_CHAIN, E_DISSIPATED_WALL = range(6)
N_ENERGY = len(ENERGY_COLUMNS)
#: columns of ``top_out``: the medium's top displacement [m], the force on the medium [N]
TOP_DISP, TOP_FORCE = 0, 1

# ---------------------------------------------------------------------------------------------
# the scalars of granwave.metrics.measure.measure (its ``out`` array)

INC_TIME, INC_PEAK, PSW_TIME, PSW_PEAK, SSW_TIME, SSW_PEAK = range(6)
CONTACT_START, CONTACT_END, MAX_BEAD_DISP, MAX_MEDIUM_DISP = range(6, 10)
ENERGY_BALANCE, OMEGA_DT, OVERLAP_RATIO, MEASURE_STATUS, FINITE = range(10, 15)
MAX_LAST_BEAD_DISP, MAX_BEAD_REBOUND, SENSOR_PRELOAD = range(15, 18)
N_MEASURES = 18
