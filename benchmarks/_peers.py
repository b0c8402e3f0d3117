"""Tuned SciPy peers for the paper's case, written independently of granwave's solver.

The model is Eq. (1) as ``granwave.simulate()`` integrates it by default: a striker and 20 beads
(440C steel, R = 4.76 mm) on a 440C steel wall; Hertz contacts ``A delta^1.5`` with linear
dashpots (``gamma_c`` = 4.582 kg/s between spheres, Table 2's ``gamma_w`` at the wall) that act
only while a contact is closed and whose sum only pushes (``clip``); gravity; the beads start at
rest in static equilibrium under gravity, the striker touching bead 1 at its drop speed.

Only the material data (density, E, nu, gamma_w), the chain's radii and ``gamma_c`` and the
striker's drop height are read from granwave's objects; stiffnesses, masses, the static overlaps
and the initial state are computed here and compared with granwave's assembly
(:func:`check_against_granwave`).

State ``y = [u (n), v (n)]``, bodies 0 (striker) .. n-1 (bead 20), displacements positive towards
the wall. Link ``i`` (0 <= i < n-1) joins bodies ``i`` and ``i+1`` (granwave's link ``i+1``), link
``n-1`` is the last bead on the wall (granwave's link ``n``); the overlap of link ``i`` is
``u[i] - u[i+1]`` (``u[n-1]`` for the wall). Sensor bead ``s`` (1-based) reads the mean of links
``s-1`` and ``s`` (granwave's ``sensor_force``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.integrate import odeint, solve_ivp

STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True)
class Model:
    """The paper's case as flat arrays (SI units)."""

    mass: np.ndarray  # (n,)
    k: np.ndarray  # (n,) Hertz prefactor of link i
    gam: np.ndarray  # (n,) linear dashpot of link i
    g: float
    u0: np.ndarray
    v0: np.ndarray
    t_out: np.ndarray
    sensor: int

    @property
    def n(self) -> int:
        return self.mass.shape[0]


def _e_star(m_a, m_b) -> float:
    return 1.0 / ((1 - m_a.poisson_ratio**2) / m_a.youngs_modulus
                  + (1 - m_b.poisson_ratio**2) / m_b.youngs_modulus)


def paper_model(n_beads: int = 20, t_end: float = 1.5e-3, sensor: int = 7,
                output_interval: float = 0.5e-6) -> Model:
    """Build the arrays of the paper's case from the material data alone."""
    import granwave

    chain = granwave.Chain.uniform(n_beads)
    wall = granwave.Wall("steel_440c")
    bead = chain.materials[0]
    r = chain.radii[0]
    wmat = wall.contact_material
    assert all(m is bead for m in chain.materials) and all(x == r for x in chain.radii)
    n = n_beads + 1
    m_b = 4.0 / 3.0 * math.pi * r**3 * bead.density
    mass = np.full(n, m_b)
    k_c = 4.0 / 3.0 * _e_star(bead, bead) * math.sqrt(r / 2.0)  # R* = R R / (R + R)
    k_w = 4.0 / 3.0 * _e_star(bead, wmat) * math.sqrt(r)  # sphere on a flat
    k = np.full(n, k_c)
    k[-1] = k_w
    gam = np.full(n, float(chain.damping.coefficient))
    gam[-1] = float(wmat.wall_damping)
    g = STANDARD_GRAVITY
    # static start: link i below body i carries the weight of bodies 1..i (the striker excluded)
    load = g * m_b * np.arange(n)  # link i carries i beads
    delta = (load / k) ** (2.0 / 3.0)  # (link 0: the striker just touches bead 1)
    u0 = np.cumsum(delta[::-1])[::-1]  # u[i] = sum of overlaps of links i..n-1
    u0[0] = u0[1]
    v0 = np.zeros(n)
    v0[0] = math.sqrt(2.0 * STANDARD_GRAVITY * 0.01)
    n_out = int(math.floor(t_end / output_interval + 1e-9)) + 1
    t_out = np.minimum(np.arange(n_out) * output_interval, t_end)
    return Model(mass, k, gam, g, u0, v0, t_out, sensor)


def check_against_granwave(model: Model) -> float:
    """Largest relative difference of the arrays from granwave's assembly (should be ~1e-16)."""
    from granwave.solver.simulate import prepare_run

    prep = prepare_run(t_end=float(model.t_out[-1]))
    a = prep.asm
    assert a.clip, "granwave's default is the clipped dashpot; this model assumes it"
    k = np.append(a.lk[1:a.n_bodies], a.tk)
    gam = np.append(a.lgam[1:a.n_bodies], a.tgam)
    pairs = [(model.mass, a.mass), (model.k, k), (model.gam, gam), (model.u0, a.u0),
             (model.v0, a.v0), (model.mass * model.g, a.fext), (model.t_out, prep.t_out)]
    assert np.all(a.lalp == 0.0) and a.talp == 0.0
    return max(float(np.max(np.abs(x - y)) / np.max(np.abs(y))) for x, y in pairs)


class RHS:
    """The right-hand side and its Jacobian, vectorised over the links (no loops over bodies).

    ``[delta, d delta/dt] = D2 @ y`` and ``a = B @ F + g``: ``D2`` takes the differences of
    neighbouring bodies (the wall link: the last body itself), ``B`` is the fixed bidiagonal
    matrix (-1/m on the diagonal, +1/m below it: the force of link i pushes body i+1 away from
    body i) that also divides by the mass. A link is closed while ``delta >= 0``; at
    ``delta == 0`` only a closing dashpot pushes, which the clip ``max(f, 0)`` gives exactly (the
    striker starts so). Of the variants tried (slices and ``np.append``, a padded buffer,
    ``dp**1.5``, ``out=``/``where=``) two small matrix-vector products and ``np.where`` were the
    fastest: about 7.5 us per call here, against 9.5 us for two slice differences and 40 us for
    granwave's general ``solver/reference.py``.
    """

    def __init__(self, model: Model):
        n = self.n = model.n
        self.k = model.k.copy()
        self.gam = model.gam.copy()
        self.g = model.g
        inv_m = 1.0 / model.mass
        B = np.diag(-inv_m)
        B[np.arange(1, n), np.arange(n - 1)] = inv_m[1:]
        self.B = B
        D = np.eye(n)  # delta = D @ u
        D[np.arange(n - 1), np.arange(1, n)] = -1.0
        self.D = D
        self.D2 = np.kron(np.eye(2), D)
        self._jac = np.zeros((2 * n, 2 * n))
        self._jac[np.arange(n), np.arange(n, 2 * n)] = 1.0
        self.fun = self._make_fun()

    def sparsity(self):
        """The Jacobian's pattern: du/dt = v; dv_i/dt depends on u, v of bodies i-1, i, i+1."""
        n = self.n
        tri = (np.abs(np.subtract.outer(np.arange(n), np.arange(n))) <= 1).astype(float)
        pat = np.zeros((2 * n, 2 * n))
        pat[:n, n:] = np.eye(n)
        pat[n:, :n] = tri
        pat[n:, n:] = tri
        return sp.csc_matrix(pat)

    def _make_fun(self):
        n, k, gam, B, D2 = self.n, self.k, self.gam, self.B, self.D2
        gv = np.full(n, self.g)
        where, maximum, sqrt, concatenate = np.where, np.maximum, np.sqrt, np.concatenate

        def fun(t, y):
            w = D2 @ y
            d = w[:n]
            dp = maximum(d, 0.0)
            f = k * dp * sqrt(dp) + gam * w[n:]
            F = where(d >= 0.0, maximum(f, 0.0), 0.0)
            return concatenate((y[n:], B @ F + gv))

        return fun

    def forces(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Link forces (..., n) for displacements and velocities (..., n) (the same law)."""
        d = u.copy()  # (slices: a (3001, 21) @ (21, 21) product took 15 ms in OpenBLAS here)
        d[..., :-1] -= u[..., 1:]
        dd = v.copy()
        dd[..., :-1] -= v[..., 1:]
        dp = np.maximum(d, 0.0)
        f = self.k * dp * np.sqrt(dp) + self.gam * dd
        return np.where(d >= 0.0, np.maximum(f, 0.0), 0.0)

    def jac(self, t: float, y: np.ndarray) -> np.ndarray:
        """Dense analytic Jacobian (the kink of the Hertz law and the clip taken one-sided)."""
        n = self.n
        w = self.D2 @ y
        d = w[:n]
        dp = np.maximum(d, 0.0)
        sq = np.sqrt(dp)
        pushing = (d >= 0.0) & (self.k * dp * sq + self.gam * w[n:] > 0.0)
        J = self._jac.copy()
        J[n:, :n] = (self.B * np.where(pushing, 1.5 * self.k * sq, 0.0)) @ self.D
        J[n:, n:] = (self.B * np.where(pushing, self.gam, 0.0)) @ self.D
        return J

    def jac_sparse(self, t: float, y: np.ndarray):
        return sp.csc_matrix(self.jac(t, y))


#: the peers: solve_ivp method (or "odeint": the same LSODA through scipy.integrate.odeint, which
#: steps and interpolates in Fortran) and the Jacobian given (None: none; "dense": the analytic
#: one; "sparse": the analytic one as a CSC matrix; "sparsity": finite differences on the
#: tridiagonal pattern). LSODA never switched to its stiff (BDF) mode here, so a Jacobian changes
#: nothing for it.
PEERS = {
    "LSODA": ("LSODA", None),
    "LSODA (odeint)": ("odeint", None),
    "DOP853": ("DOP853", None),
    "Radau": ("Radau", "dense"),
}


def atol_for(model: Model, rtol: float) -> np.ndarray:
    """1e-6 rtol m for positions, 0.1 rtol m/s for velocities."""
    n = model.n
    return np.concatenate((np.full(n, 1e-6 * rtol), np.full(n, 0.1 * rtol)))


def solve(model: Model, method: str, rtol: float, jac: str | None = None) -> dict:
    """One peer run: the state sampled at model.t_out, then the link forces of every sample.

    Returns the sensor force, all link forces, the time in the integrator (``t_int``: solve_ivp
    or odeint, sampling included) and of the whole call (``t_call``: building the RHS, the
    integration and the forces), and the work counts.
    """
    t0 = time.perf_counter()
    f = RHS(model)
    kw = {}
    if jac == "dense":
        kw["jac"] = f.jac
    elif jac == "sparse":
        kw["jac"] = f.jac_sparse
    elif jac == "sparsity":
        kw["jac_sparsity"] = f.sparsity()
    y0 = np.concatenate((model.u0, model.v0))
    atol = atol_for(model, rtol)
    n = model.n
    t1 = time.perf_counter()
    if method == "odeint":
        Y, info = odeint(f.fun, y0, model.t_out, rtol=rtol, atol=atol, tfirst=True,
                         full_output=True, mxstep=10**6)
        t2 = time.perf_counter()
        if info["message"] != "Integration successful.":
            raise RuntimeError(f"odeint rtol {rtol:g}: {info['message']}")
        u, v = Y[:, :n], Y[:, n:]
        work = {"nfev": int(info["nfe"][-1]), "njev": int(info["nje"][-1]), "nlu": 0,
                "steps": int(info["nst"][-1])}
    else:
        sol = solve_ivp(f.fun, (0.0, float(model.t_out[-1])), y0, method=method,
                        t_eval=model.t_out, rtol=rtol, atol=atol, **kw)
        t2 = time.perf_counter()
        if sol.status != 0:
            raise RuntimeError(f"solve_ivp {method} rtol {rtol:g}: {sol.message}")
        u, v = sol.y[:n].T, sol.y[n:].T
        work = {"nfev": int(sol.nfev), "njev": int(sol.njev), "nlu": int(sol.nlu), "steps": None}
    F = f.forces(u, v)
    s = model.sensor
    sensor = 0.5 * (F[:, s - 1] + F[:, s])
    t3 = time.perf_counter()
    return {"sensor": sensor, "F": F, "u": u, "v": v, "t_int": t2 - t1, "t_call": t3 - t0,
            **work}
