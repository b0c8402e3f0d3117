"""The small typed records the compiled kernels take and return, built in one place.

Every kernel entry point (:func:`granwave.solver.kernels.integrate`,
:func:`granwave.solver.rk4.integrate_rk4`, :func:`granwave.solver.rk4.integrate_rk4_media`,
:func:`granwave.solver.longchain.integrate_fused`) is called as ``kernel(model, ground, u0, v0,
controls)`` and returns an :class:`Outputs`. The records are named tuples: numba types each field
and unpacks them at compile time, so passing a record costs nothing inside a kernel (and ~4 us
more than separate arguments per call from Python). :func:`kernel_inputs` turns an assembly and a
run's controls into them; :func:`granwave.solver.methods.KernelResult.of` reads an
:class:`Outputs` back (the one place where a kernel's result is taken apart).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class Model(NamedTuple):
    """The bodies and the links between them (:class:`granwave.solver.assembly.Assembly`)."""

    mass: np.ndarray  # (nb,) [kg]: striker, beads, lumped medium nodes
    fext: np.ndarray  # (nb,) external (gravity, precompression) forces [N]
    lkind: np.ndarray  # (nb + 1,) interior link kinds (layout.HERTZ, layout.SPRING)
    lk: np.ndarray  # (nb + 1,) Hertz constants A [N/m^1.5] or spring constants [N/m]
    lgam: np.ndarray  # (nb + 1,) dashpot coefficients
    lalp: np.ndarray  # (nb + 1,) dashpot exponents (0: linear)
    lep: np.ndarray  # (nb + 1, 2) (p_y, R*) of the elastic-plastic links, p_y = 0 elsewhere
    n_chain_links: int  # links 1..n_chain_links are the chain's contacts
    n_body_chain: int  # bodies 0..n_body_chain-1 are the striker and the beads
    clip: bool  # a dashpot never pulls


class Ground(NamedTuple):
    """What the last body rests on: the terminal contact and a d'Alembert medium's layers."""

    term: int  # terminal link kind (layout.TERM_*)
    tk: float  # its Hertz or spring constant
    tgam: float  # its dashpot coefficient
    talp: float  # its dashpot exponent
    toff: float  # the constant force of an absorbing base's dashpot [N]
    imed: int  # the link that carries the force on the medium
    zl: np.ndarray  # (layers,) impedances [kg/s] of a d'Alembert medium (empty: none)
    tau: np.ndarray  # (layers,) transit times [s]
    a_st: np.ndarray  # (layers,) static down-going waves [m/s]
    b_st: np.ndarray  # (layers,) static up-going waves [m/s]
    utop0: float  # the medium top's initial displacement [m]
    fixed_base: bool  # the last layer rests on a rigid base (else an absorbing one)


class Controls(NamedTuple):
    """How a run is stepped and what it records."""

    dt: float  # the (largest) step [s]
    t_end: float  # [s]
    t_out: np.ndarray  # sample times [s]
    rec_bodies: np.ndarray  # recorded bodies
    rec_links: np.ndarray  # recorded links
    outputs: int  # rk4: 0 no velocities nor sample energies, 1 velocities, 2 both
    energy_every: int  # rk4: an energy row every this many steps (and at the last)
    step_control: float  # rk4: omega * h of the step control (0: fixed steps of dt)
    hist_cap: int  # Verlet: the wave history's capacity (records)
    jump_tol: float  # [m/s] smaller wave jumps are not tracked
    jump_tol_rate: float  # [m/s^2] rk4: smaller jumps of a wave's rate are not tracked
    top_tol: float  # [m/s] rk4: a jump that reaches the top above this ends a step
    top_tol_rate: float  # [m/s^2] rk4: the same for a jump of the rate


class Outputs(NamedTuple):
    """What every kernel returns (Verlet: ``e_steps`` is ``e``, its energies at the samples)."""

    u: np.ndarray  # (time, recorded body) displacements [m]
    v: np.ndarray  # (time, recorded body) velocities [m/s]
    f: np.ndarray  # (time, recorded link) forces [N]
    top: np.ndarray  # (time, 2) medium top displacement and force (layout.TOP_DISP, TOP_FORCE)
    e: np.ndarray  # (time, N_ENERGY) energies at the samples [J] (layout.ENERGY_COLUMNS)
    e_steps: np.ndarray  # (k, N_ENERGY) energies at step ends, for the energy balance [J]
    stats: np.ndarray  # (N_STATS,) run statistics (layout.STEPS, ...)
    max_overlap: np.ndarray  # (nb + 1,) largest overlap of every link [m]


#: wave jumps below JUMP_TOL x the impact velocity are not tracked (the history interpolates
#: across them), and jumps that reach rk4's closed top below TOP_TOL x it do not end a step. On
#: the paper's steel-on-PTFE stack (tests/test_rk4_media.py) 3x coarser records left the medium
#: force 1e-4 off, and 10x finer ones changed nothing at any accuracy; tied to the accuracy (1e-6:
#: 100x finer) the jumps' cascade through three 4 mm layers of steel, PTFE and brass grew to
#: 465,000 breakpoints (11 s; 0.2 s and 4e-8 from that result with these). Verlet's jump_tol is
#: JUMP_TOL too (measured when every tracked jump still ended a Verlet step: at 1e-6 the cascade
#: through those three layers grew to 2.2 million breakpoints by 1 ms, 126,000 at 1e-5; the
#: paper's composite is as accurate at 1e-5 as at 1e-6); only its jumps that reach the top above
#: kernels.TOP_JUMP_FACTOR x it (the same 1e-4) end a step
JUMP_TOL = 1e-5
TOP_TOL = 1e-4


def model(asm) -> Model:
    """The :class:`Model` of an assembly."""
    return Model(asm.mass, asm.fext, asm.lkind, asm.lk, asm.lgam, asm.lalp, asm.plastic_table(),
                 int(asm.n_chain_links), int(asm.n_beads + 1), bool(asm.clip))


def ground(asm) -> Ground:
    """The :class:`Ground` of an assembly."""
    return Ground(int(asm.term), float(asm.tk), float(asm.tgam), float(asm.talp), float(asm.toff),
                  int(asm.medium_link), asm.zl, asm.tau, asm.a_st, asm.b_st, float(asm.utop0),
                  bool(asm.fixed_base))


def controls(asm, dt: float, t_end: float, t_out, rec_bodies, rec_links, *, outputs: int = 2,
             energy_every: int = 10, step_control: float = 0.0, hist_cap: int = 1) -> Controls:
    """The :class:`Controls` of a run (the tracking tolerances from the impact velocity)."""
    v = max(asm.impact_velocity, 1e-3)
    jump_tol = JUMP_TOL * v
    top_tol = max(TOP_TOL * v, jump_tol)
    return Controls(float(dt), float(t_end), t_out, rec_bodies, rec_links, int(outputs),
                    int(energy_every), float(step_control), int(hist_cap), float(jump_tol),
                    float(jump_tol / dt), float(top_tol), float(top_tol / dt))


def kernel_inputs(asm, dt: float, t_end: float, t_out, rec_bodies, rec_links,
                  **options) -> tuple[Model, Ground, np.ndarray, np.ndarray, Controls]:
    """The arguments ``(model, ground, u0, v0, controls)`` of every kernel for an assembly
    (``options``: those of :func:`controls`)."""
    return (model(asm), ground(asm), asm.u0, asm.v0,
            controls(asm, dt, t_end, t_out, rec_bodies, rec_links, **options))


__all__ = ["Controls", "Ground", "Model", "Outputs", "controls", "ground", "kernel_inputs",
           "model"]
