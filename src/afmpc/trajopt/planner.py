"""The planner's entry point: a course in, a :class:`afmpc.plan.Plan` out."""

from __future__ import annotations

from afmpc.plan import Plan
from afmpc.terrain import Terrain
from afmpc.trajopt.cache import DEFAULT_CACHE, ProblemCache
from afmpc.trajopt.footsteps import select_footsteps
from afmpc.trajopt.nlp import TrajOptProblem
from afmpc.trajopt.options import GaitLayout, TrajOptOptions


def build_problem(
    layout: GaitLayout, options: TrajOptOptions, cache: ProblemCache | None = None
) -> TrajOptProblem:
    """The NLP for a layout from ``cache`` (default: the shared one), built on first use."""
    return (cache if cache is not None else DEFAULT_CACHE).problem(layout, options)


def gait_layout(
    terrain: Terrain, options: TrajOptOptions, cache: ProblemCache | None = None
) -> GaitLayout:
    """The footstep selection's layout for a (nominal) course (:func:`.footsteps.select_footsteps`)
    with the nominal CoM height of ``cache``'s robot (default: the shared cache)."""
    model = (cache if cache is not None else DEFAULT_CACHE).model
    return select_footsteps(terrain, options, model.nominal_com_height_m()).layout


def plan_trajectory(
    terrain: Terrain, options: TrajOptOptions | None = None, cache: ProblemCache | None = None
) -> Plan:
    """Plan a course: its nominal map, the footstep selection, the (cached) NLP, IPOPT.

    Args:
        terrain: the course as loaded from its file (perturbed stones); the planner only sees
            ``terrain.nominal(options.nominal_stone_size_x_m)``, and the plan stores ``terrain``.
        options: the optimization's parameters (None: the defaults).
        cache: where built NLPs are kept (None: the shared :data:`DEFAULT_CACHE`).

    Raises:
        InfeasiblePlanError: no feasible sequence of steps crosses the course (names the stone).
        SolverError: IPOPT did not converge (its status).
    """
    options = options if options is not None else TrajOptOptions()
    nominal = terrain.nominal(options.nominal_stone_size_x_m)
    cache = cache if cache is not None else DEFAULT_CACHE
    selection = select_footsteps(nominal, options, cache.model.nominal_com_height_m())
    problem = build_problem(selection.layout, options, cache)
    return problem.solve(nominal, course=terrain, selection=selection)
