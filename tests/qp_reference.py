"""A reference QP solution for the tests: OSQP, then a certified solve of the KKT system on the
active set it finds. Shared by the MPC's and the WBC's solver comparisons.

The settings: tolerances 1e-9 (both), tiny regularization (sigma, delta) and no scaling, without
which the KKT step below fails on the MPC's badly conditioned problems (Hessian eigenvalues down
to 2e-6).
"""

from __future__ import annotations

import numpy as np
import osqp
from scipy import sparse

OSQP_SETTINGS = dict(
    eps_abs=1e-9,
    eps_rel=1e-9,
    polishing=False,
    sigma=1e-9,
    delta=1e-10,
    scaling=0,
    max_iter=100_000,
    verbose=False,
)


def osqp_optimum(P: np.ndarray, q: np.ndarray, A: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """The exact optimum of 1/2 x^T P x + q^T x, lo <= A x <= hi: OSQP, then a certified KKT solve.

    OSQP's own polish fails on a few of these degenerate problems (several limits of one foot
    active at once), so the active set is taken from OSQP's duals and the KKT system solved here
    (least squares: dependent active rows are fine); the result must be primal feasible, stationary
    and have multipliers of the right sign, which makes it the optimum of this strictly convex QP.
    """
    lo = np.where(lo < -1e19, -np.inf, lo)
    hi = np.where(hi > 1e19, np.inf, hi)
    prob = osqp.OSQP()
    prob.setup(
        P=sparse.triu(sparse.csc_matrix(P), format="csc"),
        q=q,
        A=sparse.csc_matrix(A),
        l=lo,
        u=hi,
        **OSQP_SETTINGS,
    )
    res = prob.solve(raise_error=False)
    assert res.info.status == "solved", res.info.status
    y = np.asarray(res.y)
    scale = np.abs(y).max()
    eq = lo == hi
    upper = eq | (y > 1e-9 * scale)
    lower = ~eq & (y < -1e-9 * scale)
    n = P.shape[0]
    for _ in range(5):  # add any limit the solve on a too small active set violates
        act = upper | lower
        Aa = A[act]
        b = np.where(upper[act], hi[act], lo[act])
        kkt = np.block([[P, Aa.T], [Aa, np.zeros((Aa.shape[0], Aa.shape[0]))]])
        sol = np.linalg.lstsq(kkt, np.r_[-q, b], rcond=None)[0]
        x, lam = sol[:n], sol[n:]
        r = A @ x
        over, under = (r > hi + 1e-9) & ~act, (r < lo - 1e-9) & ~act
        if not (over.any() or under.any()):
            break
        upper |= over
        lower |= under
    assert np.all(r <= hi + 1e-8) and np.all(r >= lo - 1e-8), "KKT point infeasible"
    # stationarity relative to the gradient's terms (the WBC's has g = 0 and |P x| up to 1e4)
    Px = P @ x
    assert np.abs(Px + q + Aa.T @ lam).max() <= 1e-8 * max(1.0, np.abs(q).max(), np.abs(Px).max())
    mult = np.zeros(A.shape[0])
    mult[act] = lam
    assert np.all(mult[upper & ~eq] >= -1e-6 * scale) and np.all(mult[lower] <= 1e-6 * scale)
    return x
