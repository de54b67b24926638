"""Offline kino-dynamic adaptive-frequency trajectory optimization (paper section III-B, Table I).

The NLP of eq. 4-6, transcribed by multiple shooting with CasADi (SX, exact derivatives) and solved
by IPOPT + MUMPS:

* Footstep selection first (:mod:`.footsteps`): which stones the footholds land on (a stone may be
  skipped), how many run-up steps the start platform takes, and the knots K_l of every step
  (5 in the paper; more for a step longer than 5 DT_MAX_S), from a speed profile that rises at the
  pendulum's largest acceleration.
* Knots k = 0..N, N = sum K_l over S steps of alternating single support (no double support, eq.
  6d). Step l covers K_l intervals; its stance foot s_l stands at the foothold P_l, the other foot
  swings with zero input from P_{l-1} to P_{l+1} and touches down at the step's last knot.
* Decision variables per knot (eq. 4): the state x (12), both foot positions (2 x 3), the joint
  angles q (10), the input u (10, per interval) and dt. The K_l dt of a step are one variable
  ``dt_l`` (the paper requires them equal; one variable states it exactly), within
  :data:`afmpc.contact.DT_MIN_S` and :data:`~afmpc.contact.DT_MAX_S` (eq. 6h).
* Dynamics between knots: the linear force-and-moment model (eq. 2-3) with the yaw, the lever arms
  p_foot - p_c and the CoM offset frozen at the interval's start knot, discretized exactly for that
  model (zero-order hold) with the interval's own dt: the symbolic twin of
  :func:`afmpc.dynamics.discrete_step_matrices` (:func:`discrete_step`). It is not exact for the
  continuous eq. 1-3, whose lever arm moves with p_c during the interval
  (``tests/test_trajopt_continuous.py`` measures the difference).
* Kinematics (eq. 6e): the knot's q must put each sole at its foot position for the knot's trunk
  pose (forward kinematics written in CasADi from ``RobotModel.leg_chains``), with the foot level and
  heading along world x (2 more equations, so q is determined by x and the feet), within
  ``q_min``/``q_max``.
* Torques (eq. 6f): |J_n(q)^T u_n| <= tau_max for the stance leg, J from the same FK.
* Footholds (eq. 6g): a touchdown on a stepping stone satisfies p_foot = p_hip + (K_l dt_l / 2) pdot_c
  in x and y, with the foothold at the (nominal) stone centre in x and on its top in z. On the start
  and goal platforms the foothold is free within the platform: the run-up reaches speed from rest.
* Contact (eq. 9b-9d): ``ContactLimits.rows`` / ``bounds`` of :mod:`afmpc.contact`, the same rows
  as the MPC's and the WBC's, on the stance foot; zero input on the swing foot.

Everything that depends on the course (start state, foothold bounds, platform heights) enters as
variable bounds, so one built NLP (:class:`TrajOptProblem`) serves every course with the same gait
layout; :func:`plan_trajectory` keeps it in a :class:`ProblemCache`. Planning always uses the
nominal map (``terrain.nominal()``), never the true perturbed stones.

Modules: :mod:`.options` (options, gait layout), :mod:`.symbolic` (the CasADi robot model),
:mod:`.nlp` (the problem), :mod:`.guess` (initial guess), :mod:`.feasibility` (the step rules),
:mod:`.footsteps` (speed profile, footstep selection),
:mod:`.plan_building` (solution to :class:`afmpc.plan.Plan`), :mod:`.cache`, :mod:`.planner`.
"""

from afmpc.contact import KNOTS_PER_STEP
from afmpc.trajopt.cache import DEFAULT_CACHE, ProblemCache
from afmpc.trajopt.feasibility import check_platforms, step_violation
from afmpc.trajopt.footsteps import FootstepSelection, SpeedProfile, select_footsteps, speed_profile
from afmpc.trajopt.functions import interval_function, knot_function, support_function
from afmpc.trajopt.nlp import TrajOptProblem
from afmpc.trajopt.options import GaitLayout, TrajOptOptions
from afmpc.trajopt.planner import build_problem, gait_layout, plan_trajectory
from afmpc.trajopt.symbolic import (
    LegKinematics,
    contact_rows,
    discrete_step,
    discrete_step_function,
    euler_zyx_sx,
)

__all__ = [
    "DEFAULT_CACHE",
    "KNOTS_PER_STEP",
    "FootstepSelection",
    "GaitLayout",
    "LegKinematics",
    "ProblemCache",
    "SpeedProfile",
    "TrajOptOptions",
    "TrajOptProblem",
    "build_problem",
    "check_platforms",
    "contact_rows",
    "discrete_step",
    "discrete_step_function",
    "euler_zyx_sx",
    "gait_layout",
    "interval_function",
    "knot_function",
    "plan_trajectory",
    "select_footsteps",
    "speed_profile",
    "step_violation",
    "support_function",
]
