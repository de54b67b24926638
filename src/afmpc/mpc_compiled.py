"""The MPC's horizon discretization and condensing compiled with numba: [S_x | S_u] of
:func:`afmpc.mpc.condense` applied to :func:`afmpc.dynamics.discrete_horizon_matrices`, in one call,
and the QP's H and g from them (:func:`qp_terms`).

Why: the NumPy reference spends ~110 us of an MPC update in Python and numpy call overhead (about
60 calls on 3x3 to 15x115 arrays), and ~70 us more gathering S_z and forming H and g. Here each
step's A_i is applied by its blocks (A_i = I plus the dt and dt^2/2 blocks of the ZOH, see
discrete_horizon_matrices), which skips its zeros, and B_i is written in place; H and g are one
BLAS product each. The results agree with the reference to rounding
(``tests/test_mpc_compiled.py``), not bit for bit: the products are summed in another order.

The MPC imports this module on its first compiled build, so ``import afmpc`` and ``afmpc plan`` do
not load numba; the kernel is compiled once per machine (``cache=True``).
"""

from __future__ import annotations

import numba
import numpy as np

NX_AUG, NU = 15, 10


@numba.njit(cache=True, inline="always")
def _mul3(A, B, out, transpose_a, transpose_b, scale):
    """out = scale * op(A) op(B) for 3x3 arrays, op the transpose where asked."""
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for j in range(3):
                x = A[j, a] if transpose_a else A[a, j]
                y = B[b, j] if transpose_b else B[j, b]
                acc += x * y
            out[a, b] = acc * scale


@numba.njit(cache=True)
def condensed_horizon(yaw, p_c, p_feet, dt, I_inv_body, mass, m_skew_offset, L_select):
    """S_x (k*15, 15) and S_u (k*15, k*10) of the horizon (the arguments of
    discrete_horizon_matrices; ``m_skew_offset`` = mass * skew(com_offset), zeros for none)."""
    k = yaw.shape[0]
    ncol = NX_AUG + k * NU
    M = np.zeros((k * NX_AUG, ncol))  # [S_x | S_u]
    Rz = np.zeros((3, 3))
    I_inv = np.zeros((3, 3))
    tmp = np.zeros((3, 3))
    Gw = np.zeros((3, 3))
    ThG = np.zeros((3, 3))
    B_om = np.zeros((3, NU))
    inv_mass = 1.0 / mass
    for i in range(k):
        c, s, h, h2 = np.cos(yaw[i]), np.sin(yaw[i]), dt[i], 0.5 * dt[i] * dt[i]
        Rz[0, 0], Rz[0, 1], Rz[1, 0], Rz[1, 1], Rz[2, 2] = c, -s, s, c, 1.0
        _mul3(Rz, I_inv_body, tmp, False, False, 1.0)  # I_inv = Rz I_inv_body Rz^T
        _mul3(tmp, Rz, I_inv, False, True, 1.0)
        # gravity's moment: Gw = I_inv m skew(offset), ThG = Rz^T Gw h2
        _mul3(I_inv, m_skew_offset, Gw, False, False, 1.0)
        _mul3(Rz, Gw, ThG, True, False, h2)
        for n in range(2):  # B_omega: I_inv skew(r_n) for the forces, I_inv Rz L for the moments
            rx = p_feet[i, n, 0] - p_c[i, 0]
            ry = p_feet[i, n, 1] - p_c[i, 1]
            rz = p_feet[i, n, 2] - p_c[i, 2]
            for a in range(3):
                B_om[a, 3 * n + 0] = I_inv[a, 1] * rz - I_inv[a, 2] * ry
                B_om[a, 3 * n + 1] = -I_inv[a, 0] * rz + I_inv[a, 2] * rx
                B_om[a, 3 * n + 2] = I_inv[a, 0] * ry - I_inv[a, 1] * rx
        for a in range(3):
            for col in range(2):
                acc = 0.0
                for j in range(3):
                    lw = 0.0
                    for m in range(3):
                        lw += Rz[j, m] * L_select[m, col]
                    acc += I_inv[a, j] * lw
                B_om[a, 6 + col] = acc
                B_om[a, 8 + col] = acc
        r0 = i * NX_AUG
        if i == 0:  # block row 0 of S_x: A_0 (its blocks on the identity)
            for a in range(NX_AUG):
                M[a, a] = 1.0
            for a in range(3):
                for b in range(3):
                    M[a, 6 + b] = Rz[b, a] * h
                    M[a, 12 + b] = ThG[a, b]
                    M[6 + a, 12 + b] = Gw[a, b] * h
                M[3 + a, 9 + a] = h
                M[3 + a, 12 + a] = h2
                M[9 + a, 12 + a] = h
        else:  # block row i = A_i (block row i-1) on its nonzero columns
            p0 = r0 - NX_AUG
            width = NX_AUG + i * NU
            for col in range(width):
                for a in range(3):
                    th = M[p0 + a, col]
                    for j in range(3):
                        th += Rz[j, a] * h * M[p0 + 6 + j, col] + ThG[a, j] * M[p0 + 12 + j, col]
                    om = M[p0 + 6 + a, col]
                    for j in range(3):
                        om += Gw[a, j] * h * M[p0 + 12 + j, col]
                    M[r0 + a, col] = th
                    pos = M[p0 + 3 + a, col] + h * M[p0 + 9 + a, col] + h2 * M[p0 + 12 + a, col]
                    M[r0 + 3 + a, col] = pos
                    M[r0 + 6 + a, col] = om
                    M[r0 + 9 + a, col] = M[p0 + 9 + a, col] + h * M[p0 + 12 + a, col]
                    M[r0 + 12 + a, col] = M[p0 + 12 + a, col]
        c0 = NX_AUG + i * NU  # B_i in its own column block
        for col in range(NU):
            for a in range(3):
                acc = 0.0
                for j in range(3):
                    acc += Rz[j, a] * B_om[j, col]
                M[r0 + a, c0 + col] = acc * h2
                M[r0 + 6 + a, c0 + col] = B_om[a, col] * h
        for n in range(2):
            for a in range(3):
                M[r0 + 3 + a, c0 + 3 * n + a] = inv_mass * h2
                M[r0 + 9 + a, c0 + 3 * n + a] = inv_mass * h
    return np.ascontiguousarray(M[:, :NX_AUG]), np.ascontiguousarray(M[:, NX_AUG:])


@numba.njit(cache=True)
def qp_terms(Sx, Su, x0_aug, ref, q_bar, active, r_weight):
    """H and g of the condensed QP (:meth:`afmpc.mpc.Mpc.build`): with S_z the columns ``active``
    of S_u, H = 2 S_z^T Q S_z + 2 r I and g = 2 (Q S_z)^T (S_x x_0 - ref); the products by BLAS."""
    nrow, nz = Su.shape[0], active.shape[0]
    Sz = np.empty((nrow, nz))
    QSz = np.empty((nrow, nz))
    for r in range(nrow):
        q = q_bar[r]
        for a in range(nz):
            v = Su[r, active[a]]
            Sz[r, a] = v
            QSz[r, a] = q * v
    H = 2.0 * np.dot(Sz.T, QSz)
    for a in range(nz):
        H[a, a] += 2.0 * r_weight
    g = 2.0 * np.dot(QSz.T, np.dot(Sx, x0_aug) - ref)
    return H, g


def warm_up() -> None:
    """Load the compiled kernel (from numba's cache, or compile it) for the argument types the MPC
    passes, so that the first MPC update does not wait for it."""
    k = 2
    condensed_horizon(np.zeros(k), np.zeros((k, 3)), np.zeros((k, 2, 3)), np.full(k, 0.03), np.eye(3), 1.0,
                      np.zeros((3, 3)), np.zeros((3, 2)))
    rows = k * NX_AUG
    qp_terms(np.zeros((rows, NX_AUG)), np.zeros((rows, k * NU)), np.zeros(NX_AUG), np.zeros(rows),
             np.ones(rows), np.arange(3, dtype=np.int64), 1e-6)
