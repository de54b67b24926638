"""afmpc: adaptive-frequency MPC for a bipedal robot walking fast over uneven stepping stones.

Data flows one way: terrain -> trajopt (plan) -> gait/mpc -> wbc/swing -> sim. The public API, by
task (each name has its own docstring; ``help(afmpc.run_walk)``):

- courses: :class:`Terrain` (a course: stones, file format), :class:`Stone`,
  :func:`generate_course` (a random course), :func:`default_course`, :func:`flat_terrain`;
- planning: :func:`plan_trajectory` (CasADi + IPOPT) with :class:`TrajOptOptions`, giving a
  :class:`Plan`;
- walking: :func:`run_walk` with :class:`WalkOptions` (mode, speed, duration, controller);
- sweeps: :func:`course_tasks`, :class:`CourseTask`, :func:`run_sweep` (resumable, on
  :class:`LocalPool` or :class:`RayEngine`), :func:`read_results`, :func:`summarize`,
  :func:`markdown_table`;
- the MPC alone: :class:`Mpc`, :class:`MpcConfig`, :class:`Horizon`, :class:`MpcSolution`;
- looking at runs: :func:`write_recording` (Rerun), :func:`replay` and :func:`live_simulation`
  (MuJoCo's viewer), :func:`write_video`, :func:`plot_walk`;
- errors: :class:`AfmpcError` and its subclasses.

Names are imported on first use, so ``import afmpc`` stays fast (the planner loads CasADi, the
simulator MuJoCo and Pinocchio).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from afmpc import reproducible

reproducible.install_qp_build_hook()  # proxsuite's portable build when it is imported

from afmpc.errors import (  # noqa: E402
    AfmpcError,
    ConfigError,
    IKError,
    InfeasiblePlanError,
    SolverError,
    TerrainError,
)

__version__ = "0.1.0"

#: Public name -> the module that defines it (imported when the name is first used).
_LAZY = {
    "Terrain": "afmpc.terrain",
    "Stone": "afmpc.terrain",
    "generate_course": "afmpc.terrain",
    "default_course": "afmpc.terrain",
    "flat_terrain": "afmpc.factory",
    "plan_trajectory": "afmpc.trajopt",
    "TrajOptOptions": "afmpc.trajopt",
    "Plan": "afmpc.plan",
    "run_walk": "afmpc.episode",
    "WalkOptions": "afmpc.factory",
    "CourseTask": "afmpc.sweep",
    "course_tasks": "afmpc.sweep",
    "run_sweep": "afmpc.sweep",
    "read_results": "afmpc.sweep",
    "summarize": "afmpc.sweep",
    "markdown_table": "afmpc.sweep",
    "SweepError": "afmpc.engines",
    "LocalPool": "afmpc.engines",
    "RayEngine": "afmpc.engines",
    "Mpc": "afmpc.mpc",
    "MpcConfig": "afmpc.mpc",
    "Horizon": "afmpc.mpc",
    "MpcSolution": "afmpc.mpc",
    "write_recording": "afmpc.recording",
    "replay": "afmpc.viewer",
    "live_simulation": "afmpc.viewer",
    "write_video": "afmpc.viz",
    "plot_walk": "afmpc.viz",
}

__all__ = [  # the errors, the version, and every name of _LAZY
    "AfmpcError",
    "ConfigError",
    "CourseTask",
    "Horizon",
    "IKError",
    "InfeasiblePlanError",
    "LocalPool",
    "Mpc",
    "MpcConfig",
    "MpcSolution",
    "Plan",
    "RayEngine",
    "SolverError",
    "Stone",
    "SweepError",
    "Terrain",
    "TerrainError",
    "TrajOptOptions",
    "WalkOptions",
    "__version__",
    "course_tasks",
    "default_course",
    "flat_terrain",
    "generate_course",
    "live_simulation",
    "markdown_table",
    "plan_trajectory",
    "plot_walk",
    "read_results",
    "replay",
    "run_sweep",
    "run_walk",
    "summarize",
    "write_recording",
    "write_video",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'afmpc' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next lookup is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


if TYPE_CHECKING:  # for type checkers and IDEs: the same names, imported eagerly
    from afmpc.engines import LocalPool, RayEngine, SweepError
    from afmpc.episode import run_walk
    from afmpc.factory import WalkOptions, flat_terrain
    from afmpc.mpc import Horizon, Mpc, MpcConfig, MpcSolution
    from afmpc.plan import Plan
    from afmpc.recording import write_recording
    from afmpc.sweep import CourseTask, course_tasks, markdown_table, read_results, run_sweep, summarize
    from afmpc.terrain import Stone, Terrain, default_course, generate_course
    from afmpc.trajopt import TrajOptOptions, plan_trajectory
    from afmpc.viewer import live_simulation, replay
    from afmpc.viz import plot_walk, write_video
