"""The stance-force quadratic program of the A1, shared by the trot expert and the latent tracker.

A single-rigid-body model: the ground forces ``f`` (world frame) of the ``n`` stance feet should
produce the desired base wrench ``w`` (force, then torque about the centre of mass),

    minimise  ‖A f − w‖²_W + λ ‖f − f_prior‖²   subject to   friction pyramid, f_min ≤ f_z ≤ f_z,max,

where ``A`` stacks identities (force rows) and the skew matrices of the feet's arms from the
centre of mass (torque rows), ``W`` weighs the six wrench components and ``λ`` regularises
towards a prior (zero for the expert, the decoded contact forces for the tracker). The desired
wrench comes from PD laws on the base motion whose gains live here too, so both controllers read
one :class:`StanceConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import quadprog

from ..errors import ConfigError
from .a1_model import ROBOT_MASS

#: Composite inertia of the A1 at the nominal stance about its centre of mass, base axes (kg m^2),
#: computed from the URDF link inertias.
COMPOSITE_INERTIA = (0.1546, 0.0, -0.0104, 0.0, 0.3968, 0.0, -0.0104, 0.0, 0.4176)
#: Whole-robot centre of mass in the base frame at the nominal stance (m).
COMPOSITE_COM = (-0.0183, -0.0014, -0.0223)
GRAVITY = 9.81
#: Rows of the friction pyramid and normal-force bounds per foot: f_z ≥ lo, −f_z ≥ −hi, μ f_z ± f_x,y ≥ 0.
_FRICTION_ROWS = ((0, 0, 1), (0, 0, -1), (-1, 0, 1), (1, 0, 1), (0, -1, 1), (0, 1, 1))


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


def stance_matrices(n: int, friction: float) -> tuple[np.ndarray, np.ndarray]:
    """For ``n`` stance feet: the wrench-map template (identity force rows, ``(6, 3n)``) and the
    constraint matrix ``C`` (``(3n, 6n)``) of ``C.T f >= b`` (friction pyramid, normal-force bounds)."""
    cmat = np.zeros((3 * n, 6 * n))
    for i in range(n):
        for r, (cx, cy, cz) in enumerate(_FRICTION_ROWS):
            cmat[3 * i : 3 * i + 3, 6 * i + r] = (cx, cy, cz * (friction if r >= 2 else 1.0))
    template = np.zeros((6, 3 * n))
    for i in range(n):
        template[0:3, 3 * i : 3 * i + 3] = np.eye(3)
    return template, cmat


class StanceQP:
    """Solves the stance-force QP (see the module docstring); matrices are cached per stance count."""

    def __init__(self, config: StanceConfig) -> None:
        self.config = config
        self._weights = np.array(config.wrench_weights)
        self._cached: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _matrices(self, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cached = self._cached.get(n)
        if cached is None:
            template, cmat = stance_matrices(n, self.config.friction)
            cached = (template, cmat, self.config.regularisation * np.eye(3 * n))
            self._cached[n] = cached
        return cached

    def forces(self, arms: np.ndarray, wrench: np.ndarray, fz_max: np.ndarray,
               prior: np.ndarray | None = None) -> np.ndarray:
        """Ground forces ``(n, 3)`` (world) of the stance feet at ``arms`` ``(n, 3)`` (from the centre of
        mass, world axes) that best produce ``wrench``, with per-foot normal-force bounds ``fz_max``."""
        n = len(arms)
        template, cmat, reg = self._matrices(n)
        a = template.copy()
        rx, ry, rz = arms[:, 0], arms[:, 1], arms[:, 2]
        zero = np.zeros(n)
        a[3] = np.stack([zero, -rz, ry], axis=1).ravel()
        a[4] = np.stack([rz, zero, -rx], axis=1).ravel()
        a[5] = np.stack([-ry, rx, zero], axis=1).ravel()
        aw = a.T * self._weights
        g = aw @ a
        g += reg
        rhs = aw @ wrench
        if prior is not None:
            rhs += self.config.regularisation * prior.ravel()
        bounds = np.zeros(6 * n)
        bounds[0::6] = np.minimum(self.config.fz_min, fz_max)
        bounds[1::6] = -fz_max
        return quadprog.solve_qp(g, rhs, cmat, bounds)[0].reshape(n, 3)
