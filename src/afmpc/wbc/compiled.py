"""The WBC's per-tick QP build compiled with numba: the same mathematics as the NumPy reference
(:mod:`afmpc.wbc.tasks`, :mod:`afmpc.wbc.limits`, :func:`afmpc.wbc.problem.prioritized_acceleration`
and :func:`afmpc.wbc.problem.build_qp`), for the WBC's own task stack (contact task, then CoM and
orientation; no swing feedforward), in one call.

Why: the reference spends most of its ~130 us per tick in Python and numpy call overhead on 5x16
to 16x16 matrices (two damped pseudo-inverses, the null-space projector, the tasks' commands, the
limits' rows). Small explicit loops compiled once do the same arithmetic in a few microseconds.
The results agree with the reference to rounding (``tests/test_wbc_compiled.py``), not bit for bit:
the products are summed in another order.

The WBC imports this module on its first compiled build, so ``import afmpc`` and ``afmpc plan``
do not load numba; the kernel is compiled once per machine (``cache=True`` keeps it next to this
file, in ``__pycache__``).
"""

from __future__ import annotations

import numba
import numpy as np

#: Rows of one foot's contact-limit block and columns of its input (see afmpc.contact).
N_ROWS, N_INPUT = 9, 5
ROW_COP_TOE, ROW_COP_HEEL, COL_FZ, ROW_PITCH = 5, 6, 2, 3
NV, N_BASE = 16, 6


@numba.njit(cache=True)
def matmul(a, b):
    n, k = a.shape
    m = b.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for t in range(k):
                acc += a[i, t] * b[t, j]
            out[i, j] = acc
    return out

@numba.njit(cache=True)
def matvec(a, x):
    n, k = a.shape
    out = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for t in range(k):
            acc += a[i, t] * x[t]
        out[i] = acc
    return out

@numba.njit(cache=True)
def dc_pinv(J, M_inv, damping):
    """M^-1 J^T (J M^-1 J^T + damping I)^-1 (16, m) by a Cholesky solve; ok False: not PD."""
    m = J.shape[0]
    JMi = matmul(J, M_inv)
    L = matmul(JMi, J.T.copy())
    for i in range(m):
        L[i, i] += damping
    for j in range(m):  # Cholesky, lower triangle in place
        d = L[j, j]
        for t in range(j):
            d -= L[j, t] * L[j, t]
        if not d > 0.0:
            return np.zeros((J.shape[1], m)), False
        L[j, j] = np.sqrt(d)
        for i in range(j + 1, m):
            s = L[i, j]
            for t in range(j):
                s -= L[i, t] * L[j, t]
            L[i, j] = s / L[j, j]
    X = JMi.copy()  # solve L L^T X = JMi column by column
    for c in range(X.shape[1]):
        for i in range(m):
            s = X[i, c]
            for t in range(i):
                s -= L[i, t] * X[t, c]
            X[i, c] = s / L[i, i]
        for i in range(m - 1, -1, -1):
            s = X[i, c]
            for t in range(i + 1, m):
                s -= L[t, i] * X[t, c]
            X[i, c] = s / L[i, i]
    return X.T.copy(), True

@numba.njit(cache=True)
def build(M, M_inv, h, R, p, v, J, cos_yaw, sin_yaw, feet, u, p_ref, v_ref, a_ref, e_ori, omega_ref,
          gains, kd_pitch, kp_pitch, pitch_excess, damping, rows, lo_u, hi_u, cop, has_cop, tau_max):
    """The tick's QP in one flat array (see :func:`layout`): the contact rows of the stance feet from
    their frame Jacobians ``J`` (2, 6, 16) as :meth:`afmpc.model.RobotModel.contact_jacobians` forms
    them, then the task stack and the QP. ``gains`` (4, 3): kp_pos, kd_pos, kp_ori, kd_ori.

    One array out, not eleven: numba boxes each returned array (~0.7 us apiece)."""
    ns = feet.shape[0]
    n_u = N_INPUT * ns
    n = NV + n_u
    m1 = N_ROWS * ns
    m = N_BASE + m1 + n_u
    out = np.empty(m * n + 2 * m + NV + n_u * NV + n_u + NV)
    Jst = np.zeros((n_u, NV))
    u_st = np.zeros(n_u)
    joints = np.zeros(N_INPUT * ns, np.int64)
    for k in range(ns):
        f = feet[k]
        for t in range(NV):  # the contact Jacobian's rows: linear (world), then about the yaw frame's y, z
            Jst[N_INPUT * k, t] = J[f, 0, t]
            Jst[N_INPUT * k + 1, t] = J[f, 1, t]
            Jst[N_INPUT * k + 2, t] = J[f, 2, t]
            Jst[N_INPUT * k + 3, t] = -sin_yaw * J[f, 3, t] + cos_yaw * J[f, 4, t]
            Jst[N_INPUT * k + 4, t] = J[f, 5, t]
        for r in range(N_INPUT):
            u_st[N_INPUT * k + r] = u[3 * f + r] if r < 3 else u[6 + 2 * f + r - 3]
            joints[N_INPUT * k + r] = N_BASE + N_INPUT * f + r
    kp_pos, kd_pos, kp_ori, kd_ori = gains[0], gains[1], gains[2], gains[3]
    # level 2's task: trunk CoM (eq. 11, bias R (omega x v)) and orientation, world frame
    vb, wb = v[0:3], v[3:6]
    cross = np.array([wb[1] * vb[2] - wb[2] * vb[1], wb[2] * vb[0] - wb[0] * vb[2],
                      wb[0] * vb[1] - wb[1] * vb[0]])
    v_lin = matvec(R, vb)
    bias = matvec(R, cross)
    omega = matvec(R, wb)
    a2 = np.zeros(6)
    J2 = np.zeros((6, NV))
    for i in range(3):
        a2[i] = -(kp_pos[i] * (p[i] - p_ref[i]) + kd_pos[i] * (v_lin[i] - v_ref[i])) + a_ref[i] - bias[i]
        a2[3 + i] = -(kp_ori[i] * e_ori[i] + kd_ori[i] * (omega[i] - omega_ref[i]))
        for j in range(3):
            J2[i, j] = R[i, j]
            J2[3 + i, 3 + j] = R[i, j]
    if ns > 0:  # level 1: the stance feet keep still, their pitch rate damped
        a1 = np.zeros(n_u)
        if kd_pitch > 0.0:
            for k in range(ns):
                r = N_INPUT * k + ROW_PITCH
                acc = 0.0
                for t in range(NV):
                    acc += Jst[r, t] * v[t]
                a1[r] = -kd_pitch * acc
        if kp_pitch > 0.0:  # a pitch beyond the free range brought back (ContactTask's)
            for k in range(ns):
                a1[N_INPUT * k + ROW_PITCH] -= kp_pitch * pitch_excess[feet[k]]
        J_bar, ok = dc_pinv(Jst, M_inv, damping)
        qdd = matvec(J_bar, a1)
        N = -matmul(J_bar, Jst)
        for i in range(NV):
            N[i, i] += 1.0
        JN = matmul(J2, N)
        J_bar2, ok2 = dc_pinv(JN, M_inv, damping)
        qdd = qdd + matvec(J_bar2, a2 - matvec(J2, qdd))
        ok = ok and ok2
    else:
        J_bar2, ok = dc_pinv(J2, M_inv, damping)
        qdd = matvec(J_bar2, a2)
    rhs = matvec(M, qdd) + h - matvec(Jst.T.copy(), u_st)
    # the rows [A; C] (m, n) and their bounds [b; hi], [b; lo], as DAQP takes them
    C = out[: m * n].reshape(m, n)
    C[:] = 0.0
    hi = out[m * n : m * n + m]
    lo = out[m * n + m : m * n + 2 * m]
    # eq. 13a: floating-base rows of eq. 14
    for i in range(N_BASE):
        C[i, :NV] = M[i]
        for j in range(n_u):
            C[i, NV + j] = -Jst[j, i]
        hi[i] = -rhs[i]
        lo[i] = -rhs[i]
    # eq. 13b: each stance foot's relaxed input inside its contact limits (CoP range patched)
    for k in range(ns):
        for r in range(N_ROWS):
            i = N_BASE + N_ROWS * k + r
            for c in range(N_INPUT):
                coef = rows[r, c]
                if has_cop and c == COL_FZ and r == ROW_COP_TOE:
                    coef = -cop[feet[k], 1]
                elif has_cop and c == COL_FZ and r == ROW_COP_HEEL:
                    coef = cop[feet[k], 0]
                C[i, NV + N_INPUT * k + c] = coef
            acc = 0.0
            for c in range(N_INPUT):
                acc += C[i, NV + N_INPUT * k + c] * u_st[N_INPUT * k + c]
            lo[i] = lo_u[r] - acc
            hi[i] = hi_u[r] - acc
    # eq. 13c: the stance legs' torques rhs_j + M_j dqdd - J_c,j^T du within their limits
    for jj in range(n_u):
        i = N_BASE + m1 + jj
        q = joints[jj]
        C[i, :NV] = M[q]
        for j in range(n_u):
            C[i, NV + j] = -Jst[j, q]
        lo[i] = -tau_max[q - N_BASE] - rhs[q]
        hi[i] = tau_max[q - N_BASE] - rhs[q]
    o = m * n + 2 * m
    out[o : o + NV] = qdd
    out[o + NV : o + NV + n_u * NV] = Jst.ravel()
    out[o + NV + n_u * NV : o + NV + n_u * NV + n_u] = u_st
    out[o + NV + n_u * NV + n_u :] = rhs
    return ok, out


def layout(out: np.ndarray, n_stance: int) -> tuple[np.ndarray, ...]:
    """Views of :func:`build`'s array: rows [A; C] (m, n), upper [b; hi], lower [b; lo] (m,), qdd
    (16,), J_st (5 per foot, 16), u_st (5 per foot), rhs (16,)."""
    n_u = N_INPUT * n_stance
    n = NV + n_u
    m = N_BASE + N_ROWS * n_stance + n_u
    o = m * n + 2 * m
    return (
        out[: m * n].reshape(m, n), out[m * n : m * n + m], out[m * n + m : o], out[o : o + NV],
        out[o + NV : o + NV + n_u * NV].reshape(n_u, NV), out[o + NV + n_u * NV : o + NV + n_u * NV + n_u],
        out[o + NV + n_u * NV + n_u :],
    )


def warm_up() -> None:
    """Load the compiled kernel (from numba's cache, or compile it) for the argument types the WBC
    passes, so that the first control tick does not wait for it (~0.2 s from the cache, ~10 s to
    compile)."""
    z3, z16 = np.zeros(3), np.zeros(16)
    build(
        np.eye(NV), np.eye(NV), z16, np.eye(3), z3, z16, np.zeros((2, 6, NV)), 1.0, 0.0,
        np.zeros(1, np.int64),
        np.zeros(10), z3, z3, z3, z3, z3, np.zeros((4, 3)), 0.0, 0.0, np.zeros(2), 1e-8,
        np.zeros((N_ROWS, N_INPUT)),
        np.zeros(N_ROWS), np.zeros(N_ROWS), np.zeros((2, 2)), False, np.ones(10),
    )

