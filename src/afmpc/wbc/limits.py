"""WBC limits (paper eq. 13a-13c): each gives its rows over the QP variables z = [dqdd (16), du].

du has 5 entries per stance foot (in stance order). With qdd = qdd_cmd + dqdd and u = u_mpc + du,
eq. 14 gives the generalized forces

    M qdd + h - J_c^T u = rhs + M dqdd - J_c^T du,   rhs = M qdd_cmd + h - J_c^T u_mpc,

whose floating-base rows must vanish (eq. 13a, an equality) and whose stance-leg rows are the
torques (eq. 13c); the relaxed input must stay inside the contact limits (eq. 13b).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from afmpc.contact import ContactLimits, patch_cop_rows
from afmpc.wbc.tasks import N_BASE, NV, TickState


@dataclass(slots=True)
class StanceTerms:
    """One tick's stance feet and eq. 14 at zero relaxation, which every limit is written about.

    Attributes:
        stance: the stance feet (0 left, 1 right), in the order of du's blocks.
        u_idx: indices into u (10,) of the stance feet's inputs (du's order).
        joints: velocity indices (into the 16) of the stance legs' joints.
        Jc: the stance feet's stacked contact Jacobian (5 per foot, 16).
        u_mpc: the MPC input (10,); u_st = u_mpc[u_idx], the stance feet's.
        rhs: eq. 14 with zero relaxation, M qdd_cmd + h - J_c^T u_st (16,).
        cop: optional (2, 2) centre-of-pressure range (d_min, d_max) of each foot [m].
    """

    stance: tuple[int, ...]
    u_idx: np.ndarray
    joints: np.ndarray
    Jc: np.ndarray
    u_mpc: np.ndarray
    u_st: np.ndarray
    rhs: np.ndarray
    cop: np.ndarray | None
    n: int  # number of QP variables

    @classmethod
    def of(
        cls,
        s: TickState,
        stance: tuple[int, ...],
        u_idx: np.ndarray,
        joints: np.ndarray,
        u_mpc: np.ndarray,
        qdd_cmd: np.ndarray,
        cop: np.ndarray | None,
    ) -> StanceTerms:
        """The terms of a tick for the task-space command qdd_cmd."""
        Jc = s.feet_jacobian(stance)
        u_st = u_mpc[u_idx]
        rhs = s.M @ qdd_cmd + s.h - Jc.T @ u_st
        return cls(stance, u_idx, joints, Jc, u_mpc, u_st, rhs, cop, NV + u_idx.size)


class Limit(ABC):
    """Inequality rows lo <= C z <= hi of the WBC's QP."""

    @abstractmethod
    def inequalities(self, s: TickState, t: StanceTerms) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(C (m, n), lo (m,), hi (m,))."""


class ContactForceLimit(Limit):
    """Eq. 13b: each stance foot's relaxed input u_st + du inside :meth:`ContactLimits.rows`
    (friction pyramid, normal force, centre of pressure in the foot's range, yaw moment)."""

    def __init__(self, limits: ContactLimits) -> None:
        self.limits = limits
        self._rows = limits.rows()
        self._lo, self._hi = limits.bounds()
        self._stacked: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    @property
    def foot_block(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One foot's rows (9, 5) and bounds (9,), (9,) (:meth:`ContactLimits.rows`, ``bounds``)."""
        return self._rows, self._lo, self._hi

    def _stack(self, n_feet: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Block-diagonal rows and bounds of ``n_feet`` feet (cached: one per stance count)."""
        out = self._stacked.get(n_feet)
        if out is None:
            out = (np.kron(np.eye(n_feet), self._rows), np.tile(self._lo, n_feet), np.tile(self._hi, n_feet))
            self._stacked[n_feet] = out
        return out

    def inequalities(self, s: TickState, t: StanceTerms) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        C_u, lo, hi = self._stack(len(t.stance))
        if t.cop is not None and t.stance:
            C_u = patch_cop_rows(C_u, [(k, t.cop[f]) for k, f in enumerate(t.stance)])
        C = np.zeros((C_u.shape[0], t.n))
        C[:, NV:] = C_u
        Cu_u = C_u @ t.u_st
        return C, lo - Cu_u, hi - Cu_u


class TorqueLimit(Limit):
    """Eq. 13c: |tau_j| <= tau_max on the stance legs' joints, tau = rhs_j + M_j dqdd - J_c,j^T du.

    (The swing legs' torques are the swing controller's; they do not depend on z.)
    """

    def __init__(self, tau_max: np.ndarray) -> None:
        self.tau_max = np.asarray(tau_max, float)  # (10,) [N m]
        self._stance_tau_max: dict[tuple[int, ...], np.ndarray] = {}  # per stance pattern

    def inequalities(self, s: TickState, t: StanceTerms) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        C = np.empty((t.joints.size, t.n))
        C[:, :NV] = s.M[t.joints]
        C[:, NV:] = -t.Jc[:, t.joints].T
        rhs_j = t.rhs[t.joints]
        tau_max = self._stance_tau_max.get(t.stance)
        if tau_max is None:
            tau_max = self._stance_tau_max[t.stance] = self.tau_max[t.joints - N_BASE]
        return C, -tau_max - rhs_j, tau_max - rhs_j


def floating_base_equality(s: TickState, t: StanceTerms) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 13a: the floating-base rows of eq. 14 vanish, M_b dqdd - J_c,b^T du = -rhs_b (A, b)."""
    return np.concatenate([s.M[:N_BASE], -t.Jc[:, :N_BASE].T], axis=1), -t.rhs[:N_BASE]
