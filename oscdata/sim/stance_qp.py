"""The stance-force quadratic program of the A1, shared by the trot expert and the latent tracker.

A single-rigid-body model: the ground forces ``f`` (world frame) of the ``n`` stance feet should
produce the desired base wrench ``w`` (force, then torque about the centre of mass),

    minimise  ‖A f − w‖²_W + λ ‖f − f_prior‖²   subject to   friction pyramid, f_min ≤ f_z ≤ f_z,max,

where ``A`` stacks identities (force rows) and the skew matrices of the feet's arms from the
centre of mass (torque rows), ``W`` weighs the six wrench components and ``λ`` regularises
towards a prior (zero for the expert, the decoded contact forces for the tracker). The desired
wrench comes from PD laws on the base motion whose gains live here too, so both controllers read
one :class:`StanceConfig`.

The QP is solved by Goldfarb and Idnani's dual active-set method, compiled: starting from the
unconstrained minimum it adds the most violated constraint, stepping the primal and the
multipliers along the direction of the equality-constrained problem of the active set (solved
afresh each step; with at most 12 unknowns and 24 constraints that is cheaper than updating a
factorisation), dropping a constraint whose multiplier would turn negative, until every
constraint holds. It runs inside the trot expert's compiled control tick at every 400 Hz tick.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from ..errors import ConfigError
from .a1_model import ROBOT_MASS

#: Composite inertia of the A1 at the nominal stance about its centre of mass, base axes (kg m^2),
#: computed from the URDF link inertias.
COMPOSITE_INERTIA = (0.1546, 0.0, -0.0104, 0.0, 0.3968, 0.0, -0.0104, 0.0, 0.4176)
#: Whole-robot centre of mass in the base frame at the nominal stance (m).
COMPOSITE_COM = (-0.0183, -0.0014, -0.0223)
GRAVITY = 9.81
#: Constraint rows per foot (coefficients of f_x, f_y, f_z; the z ones of the four friction rows are μ):
#: f_z ≥ lo, −f_z ≥ −hi, μ f_z ∓ f_x ≥ 0, μ f_z ∓ f_y ≥ 0.
_FRICTION_ROWS = ((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), (-1.0, 0.0, 1.0), (1.0, 0.0, 1.0), (0.0, -1.0, 1.0),
                  (0.0, 1.0, 1.0))
#: Active-set iterations before the solver gives up (a handful are needed).
_MAX_ITER = 100
_TOL = 1e-10


@dataclass(frozen=True)
class StanceConfig:
    """Base PD gains (per unit error; the QP applies mass and inertia) and the QP's settings."""

    kv_xy: float = 12.0
    kp_z: float = 120.0
    kd_z: float = 15.0
    kp_roll_pitch: float = 150.0
    kd_roll_pitch: float = 15.0
    kd_yaw: float = 10.0
    friction: float = 0.6
    fz_min: float = 5.0
    fz_max: float = 180.0
    #: Weights of the wrench residual: force x, y, z, torque x, y, z.
    wrench_weights: tuple[float, float, float, float, float, float] = (1.0, 1.0, 1.0, 100.0, 100.0, 10.0)
    #: λ: the weight of the forces' distance from their prior (keeps the QP strictly convex)
    regularisation: float = 1e-4
    mass: float = ROBOT_MASS
    inertia: tuple[float, ...] = COMPOSITE_INERTIA
    com_offset: tuple[float, float, float] = COMPOSITE_COM

    def __post_init__(self) -> None:
        for name in ("kv_xy", "kp_z", "kd_z", "kp_roll_pitch", "kd_roll_pitch", "kd_yaw", "friction", "fz_min"):
            if getattr(self, name) < 0:
                raise ConfigError(f"stance setting {name}", getattr(self, name), ">= 0")
        if not self.fz_max > self.fz_min:
            raise ConfigError("stance setting fz_max", self.fz_max, f"above fz_min ({self.fz_min})")
        if not self.regularisation > 0:
            raise ConfigError("stance setting regularisation", self.regularisation, "> 0")
        if len(self.wrench_weights) != 6 or min(self.wrench_weights) < 0:
            raise ConfigError("stance setting wrench_weights", self.wrench_weights, "6 weights >= 0")
        if len(self.inertia) != 9:
            raise ConfigError("stance setting inertia", self.inertia, "9 values (row-major 3x3)")


@numba.njit(cache=True, nogil=True, inline="always")
def _dot(a: np.ndarray, b: np.ndarray) -> float:
    """``a · b`` as a loop: for vectors this short, BLAS's call costs more than the product."""
    acc = 0.0
    for i in range(len(a)):
        acc += a[i] * b[i]
    return acc


@numba.njit(cache=True, nogil=True)
def _solve_square(a: np.ndarray, b: np.ndarray, dim: int) -> np.ndarray:
    """``x`` with ``a[:dim, :dim] x = b[:dim]`` by Gaussian elimination with partial pivoting (``a``, ``b``
    overwritten): the systems here have at most 36 unknowns, where LAPACK's call costs more than the work."""
    for k in range(dim):
        p = k
        for i in range(k + 1, dim):
            if abs(a[i, k]) > abs(a[p, k]):
                p = i
        if p != k:
            for j in range(k, dim):
                a[k, j], a[p, j] = a[p, j], a[k, j]
            b[k], b[p] = b[p], b[k]
        piv = a[k, k]
        for i in range(k + 1, dim):
            f = a[i, k] / piv
            if f != 0.0:
                for j in range(k + 1, dim):
                    a[i, j] -= f * a[k, j]
                b[i] -= f * b[k]
    x = np.empty(dim)
    for k in range(dim - 1, -1, -1):
        acc = b[k]
        for j in range(k + 1, dim):
            acc -= a[k, j] * x[j]
        x[k] = acc / a[k, k]
    return x


@numba.njit(cache=True, nogil=True)
def solve_qp(g: np.ndarray, a: np.ndarray, ct: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, bool]:
    """``argmin ½xᵀGx − aᵀx`` subject to ``C x ≥ b`` for positive-definite ``g`` ``(n, n)``, constraint rows
    ``ct`` ``(m, n)`` (the dual active-set method of the module docstring); returns ``(x, converged)``."""
    n, m = g.shape[0], ct.shape[0]
    kkt = np.empty((n + m, n + m))
    rhs = np.empty(n + m)
    kkt[:n, :n] = g
    rhs[:n] = a
    x = _solve_square(kkt, rhs, n)
    lam = np.zeros(m)
    active = np.zeros(m, dtype=np.bool_)
    order = np.empty(m, dtype=np.int64)
    na = 0
    for _ in range(_MAX_ITER):
        p, worst = -1, -_TOL
        for j in range(m):
            if not active[j]:
                s = _dot(ct[j], x) - b[j]
                if s < worst:
                    p, worst = j, s
        if p < 0:
            return x, True
        while True:
            # the step direction: G z − C_A w = c_p, C_Aᵀ z = 0 (w: the active multipliers' rates)
            dim = n + na
            kkt[:dim, :dim] = 0.0
            kkt[:n, :n] = g
            rhs[:dim] = 0.0
            rhs[:n] = ct[p]
            for q in range(na):
                kkt[:n, n + q] = -ct[order[q]]
                kkt[n + q, :n] = ct[order[q]]
            sol = _solve_square(kkt, rhs, dim)
            z = sol[:n]
            # partial step: the first active multiplier to reach zero; full step: constraint p met
            t1, drop = np.inf, -1
            for q in range(na):
                if sol[n + q] < -1e-14:
                    t = lam[order[q]] / -sol[n + q]
                    if t < t1:
                        t1, drop = t, q
            cz = _dot(ct[p], z)
            t2 = (b[p] - _dot(ct[p], x)) / cz if cz > 1e-14 else np.inf
            if t1 == np.inf and t2 == np.inf:
                return x, False
            t = min(t1, t2)
            x += t * z
            for q in range(na):
                lam[order[q]] += t * sol[n + q]
            lam[p] += t
            if t2 <= t1:
                active[p] = True
                order[na] = p
                na += 1
                break
            j = order[drop]
            active[j] = False
            lam[j] = 0.0
            order[drop:na - 1] = order[drop + 1:na].copy()
            na -= 1
    return x, False


@numba.njit(cache=True, nogil=True)
def stance_forces(arms: np.ndarray, wrench: np.ndarray, fz_max: np.ndarray, prior: np.ndarray, weights: np.ndarray,
                  regularisation: float, friction: float, fz_min: float) -> tuple[np.ndarray, bool]:
    """Ground forces ``(n, 3)`` (world) of the stance feet at ``arms`` ``(n, 3)`` (from the centre of mass,
    world axes) that best produce ``wrench``, closest to ``prior`` ``(n, 3)``, with per-foot normal-force
    bounds ``fz_max``; and whether the solver converged."""
    n = arms.shape[0]
    amat = np.zeros((6, 3 * n))
    ct = np.zeros((6 * n, 3 * n))
    b = np.zeros(6 * n)
    for i in range(n):
        rx, ry, rz = arms[i, 0], arms[i, 1], arms[i, 2]
        c = 3 * i
        amat[0, c] = amat[1, c + 1] = amat[2, c + 2] = 1.0
        amat[3, c + 1], amat[3, c + 2] = -rz, ry
        amat[4, c], amat[4, c + 2] = rz, -rx
        amat[5, c], amat[5, c + 1] = -ry, rx
        for r in range(6):
            ct[6 * i + r, c] = _FRICTION_ROWS[r][0]
            ct[6 * i + r, c + 1] = _FRICTION_ROWS[r][1]
            ct[6 * i + r, c + 2] = _FRICTION_ROWS[r][2] * (friction if r >= 2 else 1.0)
        b[6 * i] = min(fz_min, fz_max[i])
        b[6 * i + 1] = -fz_max[i]
    # G = AᵀWA + λI, rhs = AᵀWw + λ f_prior, as loops (12×12 at most: BLAS's call costs more)
    g = np.zeros((3 * n, 3 * n))
    rhs = np.zeros(3 * n)
    for k in range(3 * n):
        for r in range(6):
            awk = amat[r, k] * weights[r]
            if awk != 0.0:
                rhs[k] += awk * wrench[r]
                for j in range(3 * n):
                    g[k, j] += awk * amat[r, j]
        g[k, k] += regularisation
        rhs[k] += regularisation * prior.ravel()[k]
    x, ok = solve_qp(g, rhs, ct, b)
    return x.reshape(n, 3), ok


class StanceQP:
    """The stance-force QP of one :class:`StanceConfig` (see the module docstring)."""

    def __init__(self, config: StanceConfig) -> None:
        self.config = config
        self._weights = np.array(config.wrench_weights, dtype=np.float64)

    def forces(self, arms: np.ndarray, wrench: np.ndarray, fz_max: np.ndarray,
               prior: np.ndarray | None = None) -> np.ndarray:
        """Ground forces ``(n, 3)`` (world) of the stance feet at ``arms`` ``(n, 3)`` (from the centre of
        mass, world axes) that best produce ``wrench``, with per-foot normal-force bounds ``fz_max``."""
        c = self.config
        arms = np.ascontiguousarray(arms, dtype=np.float64)
        prior = np.zeros_like(arms) if prior is None else np.ascontiguousarray(prior, dtype=np.float64)
        forces, _ = stance_forces(arms, np.asarray(wrench, dtype=np.float64), np.asarray(fz_max, dtype=np.float64),
                                  prior, self._weights, c.regularisation, c.friction, c.fz_min)
        return forces
