"""The WBC's compiled QP build (afmpc.wbc.compiled, numba) against its NumPy reference (the task,
limit and problem classes): the same QP to rounding, the same torques after the solve, and the
reference whenever the kernel does not apply (swing feedforward)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from wbc_reference import random_cases, with_swing_and_cop

from afmpc.types import BodyTarget
from afmpc.wbc import Wbc, WbcConfig

SEED = 11
REL_TOL = 1e-12  # of each array's largest entry; measured <= 1.1e-14 on a recorded walk
FIELDS = ("H", "g", "A", "b", "C", "l", "u", "qdd_cmd")


def _pair(robot, **config) -> tuple[Wbc, Wbc]:
    cfg = WbcConfig(**config)
    return Wbc(robot, replace(cfg, compiled=False)), Wbc(robot, replace(cfg, compiled=True))


def _assert_same_problem(ref, comp) -> None:
    assert comp.key == ref.key
    for name in FIELDS:
        a, b = getattr(ref, name), getattr(comp, name)
        assert a.shape == b.shape, name
        finite = np.isfinite(a)
        np.testing.assert_array_equal(np.isfinite(b), finite, err_msg=name)  # the same unbounded rows
        np.testing.assert_array_equal(b[~finite], a[~finite], err_msg=name)
        scale = max(1.0, float(np.max(np.abs(a[finite]), initial=0.0)))
        np.testing.assert_allclose(b[finite], a[finite], rtol=0, atol=REL_TOL * scale, err_msg=name)
    for name in ("rhs", "Jc", "u_st"):
        a, b = getattr(ref.terms, name), getattr(comp.terms, name)
        scale = max(1.0, float(np.max(np.abs(a), initial=0.0)))
        np.testing.assert_allclose(b, a, rtol=0, atol=REL_TOL * scale, err_msg=name)
    assert comp.terms.stance == ref.terms.stance and comp.terms.n == ref.terms.n
    # the kernel's rows come stacked for DAQP: [A; C] and the bounds [b; u], [b; l]
    rows, upper, lower = comp.stacked
    np.testing.assert_array_equal(rows, np.concatenate([comp.A, comp.C]))
    np.testing.assert_array_equal(upper, np.concatenate([comp.b, comp.u]))
    np.testing.assert_array_equal(lower, np.concatenate([comp.b, comp.l]))


@pytest.mark.parametrize("heavy", [False, True])
@pytest.mark.parametrize("kp_pitch", [0.0, 2500.0])
def test_compiled_build_is_the_reference_qp(robot, heavy: bool, kp_pitch: float) -> None:
    """With the stance feet's pitch brought back (kp_foot_pitch) or not: the random states pitch
    many feet beyond foot_pitch_free_rad."""
    ref, comp = _pair(robot, w_du=1e4 if heavy else 0.01, kp_foot_pitch=kp_pitch)
    for q, v, stance, u, target, _ in random_cases(robot, heavy):
        call = (q, v, np.array(stance), u, target)
        robot.update(q, v)
        _assert_same_problem(ref.build(*call), comp.build(*call))
        a, b = ref.solve(*call), comp.solve(*call)
        assert a.ok and b.ok
        np.testing.assert_allclose(b.tau, a.tau, rtol=0, atol=1e-8)  # [N m], through the QP
        np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-8)


def test_compiled_build_with_cop_and_without_stance(robot) -> None:
    """Centre-of-pressure ranges patched into the contact rows, and a tick with no stance foot
    (only the body task, no contact rows)."""
    ref, comp = _pair(robot)
    cases = list(with_swing_and_cop(robot, np.random.default_rng(SEED)))
    for (q, v, stance, u, target, _, cop), _ in cases:
        call = (q, v, stance, u, target, None, cop)
        robot.update(q, v)
        _assert_same_problem(ref.build(*call), comp.build(*call))
    (q, v, _, u, _, _, _), _ = cases[0]
    target = BodyTarget(
        p=np.array([0.1, 0.0, 0.5]), v=np.ones(3), a=np.ones(3), rpy=np.array([0.1, -0.1, 0.3]),
        omega=np.array([0.2, 0.0, -0.1]),
    )
    robot.update(q, v)
    none = np.zeros(2, bool)
    _assert_same_problem(ref.build(q, v, none, u, target), comp.build(q, v, none, u, target))


def test_swing_feedforward_uses_the_reference(robot) -> None:
    """The kernel knows the WBC's default task stack only: with swing accelerations the compiled
    WBC builds the reference's QP, bit for bit."""
    ref, comp = _pair(robot)
    for call, _ in with_swing_and_cop(robot, np.random.default_rng(SEED)):
        if call[5] is None:  # no swinging foot
            continue
        robot.update(call[0], call[1])
        a, b = ref.build(*call), comp.build(*call)
        for name in FIELDS:
            assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
