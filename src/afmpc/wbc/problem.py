"""The WBC's prioritized task projection (MIT WBC, paper ref. [16]) and its QP (eq. 12-13).

:func:`prioritized_acceleration` turns an ordered list of task levels into qdd_cmd; :func:`build_qp`
stacks the relaxation cost, the floating-base equality and the limits' rows into a
:class:`WbcProblem`, which also maps a QP solution back to torques (eq. 14).
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dposv as _posv

from afmpc.wbc.limits import Limit, StanceTerms, floating_base_equality
from afmpc.wbc.tasks import N_BASE, NV, Task, TickState

_EYE = np.eye(NV)  # the first level's null space starts from it: built once, shared read-only
_EYE.flags.writeable = False


def dc_pinv(J: np.ndarray, M_inv: np.ndarray, damping: float) -> np.ndarray:
    """Dynamically consistent pseudo-inverse M^-1 J^T (J M^-1 J^T)^-1 (damped)."""
    JMi = J @ M_inv
    Lambda_inv = JMi @ J.T
    Lambda_inv.flat[:: Lambda_inv.shape[0] + 1] += damping
    # J M^-1 J^T + damping I is symmetric positive definite: a Cholesky solve straight through
    # LAPACK costs half of numpy's general solve (mostly its Python-side checks) on these 5-16 rows
    _, X, info = _posv(Lambda_inv, JMi)
    return X.T if info == 0 else np.linalg.solve(Lambda_inv, JMi).T


def _stack(level: Sequence[Task], s: TickState) -> tuple[np.ndarray, np.ndarray]:
    """Jacobian and command of one level's tasks, stacked."""
    if len(level) == 1:
        return level[0].jacobian(s), level[0].acceleration(s)
    return np.concatenate([t.jacobian(s) for t in level]), np.concatenate([t.acceleration(s) for t in level])


def prioritized_acceleration(levels: Sequence[Sequence[Task]], s: TickState, damping: float) -> np.ndarray:
    """qdd_cmd (16,) realizing the task levels in order (the tasks of one level stacked).

    Each level k is projected into the null space N_{k-1} of the levels before it with dynamically
    consistent pseudo-inverses and corrects what they already command:

        qdd_k = qdd_{k-1} + Jbar_k (a_k - J_k qdd_{k-1}),   N_k = N_{k-1} - Jbar_k J_k N_{k-1},
        Jbar_k = pinv(J_k N_{k-1}) (:func:`dc_pinv`),

    so a lower level never disturbs a higher one. An empty level is skipped.
    """
    qdd = np.zeros(NV)  # no task at all: no command
    N: np.ndarray | None = None  # None: the identity (no level yet), spares the products with it
    stacked = [lvl for lvl in levels if lvl]
    for k, level in enumerate(stacked):
        J, a = _stack(level, s)
        JN = J if N is None else J @ N
        J_bar = dc_pinv(JN, s.M_inv, damping)
        qdd = J_bar @ a if k == 0 else qdd + J_bar @ (a - J @ qdd)  # the same for qdd = 0
        if k + 1 < len(stacked):  # the last level's null space is not needed
            N = (_EYE if N is None else N) - J_bar @ JN
    return qdd


@dataclass(slots=True)  # not frozen: a frozen dataclass costs ~4 us to create, at 1 kHz
class WbcProblem:
    """One tick's QP over z = [dqdd (16), du (5 per stance foot)] (eq. 12-13):

        minimize 1/2 z^T H z + g^T z  s.t.  A z = b (eq. 13a),  l <= C z <= u (eq. 13b-13c),

    and the map of its solution back to torques (eq. 14).

    Attributes:
        key: the QP's pattern (stance feet and dimensions): the solver warm-starts per key.
        qdd_cmd: the task-space command (16,).
        terms: the stance feet and eq. 14 at zero relaxation.
        M: the mass matrix (16, 16) of the tick (a copy: the model's is overwritten by its next
            update, and a problem may be inspected later).
        stacked: the rows [A; C] with their upper [b; u] and lower [b; l] bounds as one set of
            arrays, when the build formed them so (A, b, C, l, u are then views of them): the QP
            solver takes them as they are instead of stacking them again.
    """

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray
    u: np.ndarray
    key: Hashable
    qdd_cmd: np.ndarray
    terms: StanceTerms
    M: np.ndarray
    stacked: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(dqdd (16,), du (5 per stance foot)) of z."""
        return z[:NV], z[NV:]

    def generalized_forces(self, z: np.ndarray) -> np.ndarray:
        """Eq. 14, M qdd + h - J_c^T u for the relaxations z (16,): ~0 on the floating base."""
        dqdd, du = self.split(z)
        return self.terms.rhs + self.M @ dqdd - self.terms.Jc.T @ du

    def torques(self, z: np.ndarray) -> np.ndarray:
        """The joint torques (10,) of eq. 14 (the stance legs'; the swing rows are the swing legs'
        inverse dynamics under qdd_cmd + dqdd)."""
        return self.generalized_forces(z)[N_BASE:]

    def inputs(self, z: np.ndarray) -> np.ndarray:
        """The relaxed input u_mpc + du (10,) (swing feet unchanged)."""
        out = self.terms.u_mpc.copy()
        out[self.terms.u_idx] += self.split(z)[1]
        return out


def build_qp(
    s: TickState, terms: StanceTerms, H: np.ndarray, limits: Sequence[Limit], qdd_cmd: np.ndarray
) -> WbcProblem:
    """Stack the relaxation cost H (g = 0: the smallest relaxation), eq. 13a and the limits' rows."""
    A, b = floating_base_equality(s, terms)
    rows = [limit.inequalities(s, terms) for limit in limits]
    C = np.concatenate([r[0] for r in rows])
    lo = np.concatenate([r[1] for r in rows])
    hi = np.concatenate([r[2] for r in rows])
    key = (terms.stance, (terms.n, N_BASE, C.shape[0]))
    g = np.zeros(terms.n)
    return WbcProblem(H, g, A, b, C, lo, hi, key=key, qdd_cmd=qdd_cmd, terms=terms, M=s.M.copy())
