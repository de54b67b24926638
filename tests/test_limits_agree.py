"""Planner and controller impose the same contact limits on the same contact.

The planner's per-interval constraint function (:func:`afmpc.trajopt.interval_function`) is
evaluated on random inputs and compared, row by row and bound by bound, with
``ContactLimits.rows`` and with the rows of a QP the MPC builds for the same stance foot and the
same centre-of-pressure range; the stone's range is the one the plan tracker hands the MPC and WBC.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from afmpc.contact import INF, KNOTS_PER_STEP, N_INPUT, N_ROWS, ContactLimits
from afmpc.dynamics import NU, NX, SrbParams, foot_input_index
from afmpc.mpc import Horizon, Mpc, MpcConfig
from afmpc.terrain import generate_course
from afmpc.tracking import PlanReference
from afmpc.trajopt import LegKinematics, TrajOptOptions, interval_function, plan_trajectory
from afmpc.trajopt.functions import G_CONTACT

K = KNOTS_PER_STEP
OPTIONS = TrajOptOptions()


def _finite(bound: np.ndarray) -> np.ndarray:
    """The QP solvers' "no bound" (``contact.INF``) as infinity, the planner's (IPOPT's) form."""
    return np.where(bound >= INF, np.inf, np.where(bound <= -INF, -np.inf, bound))


def _mpc_foot_rows(stance: int, cop: tuple[float, float]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The MPC QP's rows and bounds of the first step's stance foot, with ``cop`` on every step."""
    horizon_k = MpcConfig().horizon
    contact = np.zeros((horizon_k, 2), bool)
    contact[:, stance] = True
    p_feet = np.zeros((horizon_k, 2, 3))
    p_feet[:, :, 1] = [0.1, -0.1]
    x_ref = np.zeros((horizon_k, NX))
    x_ref[:, 5] = 0.55
    hz = Horizon(
        dt=np.full(horizon_k, 0.03), contact=contact, p_feet=p_feet, x_ref=x_ref,
        cop=np.broadcast_to(np.array(cop), (horizon_k, 2, 2)).copy(),
    )
    prob = Mpc().build(x_ref[0], hz)
    # the first stance foot's block: its 9 rows on its 5 inputs (nothing on the other columns)
    assert np.all(prob.C[:N_ROWS, N_INPUT:] == 0.0)
    return prob.C[:N_ROWS, :N_INPUT], prob.l[:N_ROWS], prob.u[:N_ROWS]


def test_planner_and_mpc_default_to_the_same_limits():
    assert OPTIONS.limits == MpcConfig().limits == ContactLimits()


@pytest.mark.parametrize("on_stone", [False, True], ids=["platform", "stone"])
@pytest.mark.parametrize("stance", [0, 1], ids=["left", "right"])
def test_planner_rows_are_the_contact_limits_and_the_mpc_rows(robot, stance, on_stone):
    lim = OPTIONS.limits
    fn, lo, hi = interval_function(
        LegKinematics(robot, stance), robot.tau_max[5 * stance : 5 * stance + 5],
        SrbParams(mass_kg=robot.mass_kg), OPTIONS, on_stone,
    )
    cop = OPTIONS.stone_cop() if on_stone else lim.cop_interval()
    if on_stone:  # the stone's range is a narrow band about the stone's centre, not the foot's
        whole = lim.stone_cop_margin * OPTIONS.nominal_stone_size_x_m
        assert cop[1] - cop[0] == pytest.approx(OPTIONS.stone_cop_share * whole)
        assert 0.5 * (cop[0] + cop[1]) == pytest.approx(lim.foot.middle_m)
    rows = lim.rows(cop)
    row_lo, row_hi = lim.bounds()
    cols = foot_input_index(stance)

    rng = np.random.default_rng(20 + 2 * stance + on_stone)
    for _ in range(20):
        args = [
            rng.normal(size=NX), rng.normal(size=NX), rng.normal(size=6),
            rng.uniform(robot.q_min, robot.q_max), rng.normal(scale=100.0, size=NU),
            rng.uniform(0.02, 0.05), rng.normal(scale=0.05, size=3),
        ]
        g = np.asarray(fn(*args)[0]).ravel()
        np.testing.assert_allclose(g[G_CONTACT], rows @ args[4][cols], rtol=0, atol=1e-10)

    # linear in the stance foot's input, nothing else: the Jacobian is the rows themselves
    syms = fn.sx_in()
    g_sym = fn(*syms)[0][G_CONTACT]
    J_u = ca.evalf(ca.jacobian(g_sym, syms[4]))
    expected = np.zeros((N_ROWS, NU))
    expected[:, cols] = rows
    np.testing.assert_array_equal(np.asarray(J_u), expected)
    for i in (0, 1, 2, 3, 5, 6):  # x, x_next, p_feet, q, dt, com_offset: no contact row depends on them
        assert ca.depends_on(g_sym, syms[i]) is False

    np.testing.assert_array_equal(lo[G_CONTACT], _finite(row_lo))
    np.testing.assert_array_equal(hi[G_CONTACT], _finite(row_hi))

    C, l, u = _mpc_foot_rows(stance, cop)
    np.testing.assert_array_equal(C, rows)
    np.testing.assert_array_equal(_finite(l), lo[G_CONTACT])
    np.testing.assert_array_equal(_finite(u), hi[G_CONTACT])


def test_tracker_hands_the_controller_the_stone_range_the_plan_keeps_a_share_of():
    """On a stone the tracker's centre-of-pressure range for the MPC and WBC is the contact limits'
    whole stone range, and the planner's is ``stone_cop_share`` of it about the same centre (the
    rest is the controller's to correct with); on a platform it hands none, and the controller
    falls back to ``limits.cop_interval()``, as planned."""
    plan = plan_trajectory(generate_course(3, 4))
    ref = PlanReference(plan)
    n_all = len(plan.terrain().stones)
    lim = OPTIONS.limits
    whole = lim.stone_cop_interval(OPTIONS.stone_offset_m, OPTIONS.nominal_stone_size_x_m, 0.0)
    planned = OPTIONS.stone_cop()
    assert np.mean(planned) == pytest.approx(np.mean(whole), abs=1e-12)
    share = OPTIONS.stone_cop_share
    assert share < 1.0  # the default leaves the controller a part of the range
    assert planned[1] - planned[0] == pytest.approx(share * (whole[1] - whole[0]), abs=1e-12)
    on_stone = 0
    for step in plan.step_schedule():
        cop = ref.stance_cop(step.index, step.stance)
        if 0 < step.stone < n_all - 1:
            np.testing.assert_allclose(cop, whole, rtol=0, atol=1e-9)
            on_stone += 1
        else:
            assert cop is None
    assert on_stone == 4
    # and the plan's own centre of pressure on the stones keeps to its share
    for step, k0 in zip(plan.step_schedule(), plan.step_start_knots, strict=False):
        if 0 < step.stone < n_all - 1:
            f = step.stance
            for k in range(k0, k0 + step.n_knots):
                fz, my = plan.u[k, 3 * f + 2], plan.u[k, 6 + 2 * f]
                assert planned[0] - 1e-4 <= -my / fz <= planned[1] + 1e-4


def test_the_friction_pyramid_lies_inside_the_simulated_contacts_cone() -> None:
    """Independent reference: MuJoCo's compiled scene. MuJoCo's contact takes the larger sliding
    friction of the two geoms; the pyramid |F_x|, |F_y| <= mu F_z reaches sqrt(2) mu at its
    corners, which must stay inside that cone (and it should not be needlessly small)."""
    from afmpc.sim import Simulator

    sim = Simulator(generate_course(3, 4))
    model = sim.model
    feet = [model.geom(name).id for name in ("L_foot", "R_foot")]
    stones = [i for i in range(model.ngeom) if model.geom(i).name.startswith("stone_")]
    assert stones
    mu_contact = min(max(model.geom_friction[f, 0], model.geom_friction[s, 0]) for f in feet for s in stones)
    for limits in (ContactLimits(), OPTIONS.limits, MpcConfig().limits):
        assert np.sqrt(2.0) * limits.mu <= mu_contact
        assert limits.mu >= 0.9 * mu_contact / np.sqrt(2.0)
