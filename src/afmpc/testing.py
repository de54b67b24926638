"""Checks shared by the test suite (and usable on any new task): a finite-difference Jacobian check.

A task's Jacobian J maps the Pinocchio velocity v (16,) to the rate of its error e(q). On the
configuration manifold the check moves along q(h) = integrate(q, h dv) (so the free-flyer's
quaternion stays a rotation) and compares the central difference

    (e(q(h)) - e(q(-h))) / (2 h)

with J dv for random unit directions dv. Its truncation error is O(h^2 |e'''|) and its rounding
error O(eps |e| / h): with the default h = 1e-6 both are far below the default tolerances.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

#: Default finite-difference step along a unit velocity direction [rad or m per unit of v].
FD_STEP = 1e-6
#: Default tolerances: |fd - J dv| <= atol + rtol |J dv| (max norms), in the error's units (the WBC
#: tasks measure <= 4e-10 along unit directions).
FD_ATOL = 1e-8
FD_RTOL = 1e-7


@dataclass(frozen=True)
class JacobianCheck:
    """The outcome of :func:`check_jacobian`.

    Attributes:
        max_error: the largest |fd - J dv| (max norm) over the directions.
        max_allowed: the tolerance atol + rtol |J dv| of that direction.
        directions: how many directions were tried.
    """

    max_error: float
    max_allowed: float
    directions: int


def check_jacobian(
    model: pin.Model,
    error: Callable[[np.ndarray], np.ndarray],
    jacobian: np.ndarray,
    q: np.ndarray,
    rng: np.random.Generator,
    *,
    directions: int = 8,
    step: float = FD_STEP,
    atol: float = FD_ATOL,
    rtol: float = FD_RTOL,
) -> JacobianCheck:
    """Compare ``jacobian`` (m, nv) at ``q`` with finite differences of ``error`` (q -> (m,)).

    Raises AssertionError naming the worst direction's row when a direction's difference exceeds
    ``atol + rtol |J dv|``; returns the worst ratio's numbers otherwise.
    """
    J = np.asarray(jacobian, float)
    if J.shape[1] != model.nv:
        raise ValueError(f"jacobian has {J.shape[1]} columns, the model {model.nv} velocities")
    worst = (0.0, atol, -1.0)  # (error, allowed, ratio)
    for _ in range(directions):
        dv = rng.normal(size=model.nv)
        dv /= np.linalg.norm(dv)
        fd = (error(pin.integrate(model, q, step * dv)) - error(pin.integrate(model, q, -step * dv))) / (
            2.0 * step
        )
        lin = J @ dv
        if fd.shape != lin.shape:
            raise ValueError(f"error has shape {fd.shape}, jacobian rows {lin.shape}")
        diff = np.abs(fd - lin)
        err = float(diff.max())
        allowed = atol + rtol * float(np.abs(lin).max())
        if err > allowed:
            row = int(diff.argmax())
            raise AssertionError(
                f"Jacobian row {row}: J dv = {lin[row]:.9g}, finite difference {fd[row]:.9g} "
                f"(|diff| {err:.3g} > {allowed:.3g})"
            )
        if err / allowed > worst[2]:
            worst = (err, allowed, err / allowed)
    return JacobianCheck(max_error=worst[0], max_allowed=worst[1], directions=directions)
