"""Parallel, resumable sweeps: many courses × walking modes, one JSON record per run.

A sweep is a list of :class:`CourseTask` (one course walked in one mode). :func:`run_sweep` runs
them on an engine (:mod:`afmpc.engines`: local worker processes or a Ray cluster) and appends each
finished record as one line to a JSONL file at once, so an interrupted sweep keeps what it did;
started again on the same file it skips the tasks already there. A task's key names every field,
the package version, a fingerprint of the code and a digest of the resolved configuration, so after
a code or configuration change the tasks run again instead of reusing stale records. The
simulations are deterministic, so the same tasks give the same records (up to the timing fields:
solve times, real-time factor, wall time).

A record (:func:`run_course`) holds the task, the walk's summary without the touchdown list (see
:func:`afmpc.episode.summarize_walk`), the plan's solver report in the optimized mode and, for it,
the error of every planned foothold (:func:`foothold_errors`). A run that cannot start (an
infeasible plan, a bad course file, a controller error) is a record with ``success`` False and the
reason, never an exception: one bad course does not stop a sweep.

:func:`summarize` reduces records to per-mode numbers, :func:`markdown_table` prints them and
:func:`plot_comparison` draws them.
"""

from __future__ import annotations

import json
import math
import time
import traceback
from collections.abc import Iterable, Mapping, Sequence
from contextlib import closing
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from afmpc import provenance, settings
from afmpc.engines import WORKER_ENV, Engine, LocalPool, SweepError  # noqa: F401  (re-exported)
from afmpc.episode import run_walk
from afmpc.errors import AfmpcError, ConfigError, InfeasiblePlanError, SolverError
from afmpc.factory import MODES, WalkOptions, controller_config
from afmpc.metrics import (  # noqa: F401  (Landing and the foothold helpers are part of this API)
    Landing,
    foothold_errors,
    planned_landings,
)
from afmpc.report import (  # noqa: F401  (the sweep's tables and figures, part of this API)
    CRASHED,
    ERROR,
    PLAN_FAILED,
    WALKED,
    markdown_table,
    plot_comparison,
    stepping_errors,
    summarize,
    summarize_mode,
)
from afmpc.terrain import MIN_START_LENGTH_M, CourseParams, Terrain, generate_course

#: Summary fields a record copies from :func:`afmpc.episode.summarize_walk`.
SUMMARY_FIELDS = (
    "success",
    "reason",
    "distance_m",
    "duration_s",
    "avg_speed_mps",
    "steps",
    "missed_footholds",
    "stones_reached",
    "stepping_stones",
    "mpc_solve_ms",
    "wbc_solve_ms",
    "mpc_rate_hz",
    "mpc_failures",
    "wbc_failures",
    "real_time_factor",
    "plan_tracking",
)


# ---------------------------------------------------------------------------- tasks
@dataclass(frozen=True)
class CourseTask:
    """One course walked in one mode.

    Attributes:
        mode: "fixed", "manual" or "optimized".
        seed, n_stones: the course ``generate_course(seed, n_stones)``; or
        terrain_file: a course file instead (then ``seed`` is None and ``n_stones`` ignored).
        course: the course's number in the sweep (tables and plots group runs by it).
        speed_mps: commanded speed [m/s].
        duration_s: simulated time limit [s]; None: until the goal or a fall (30 s at most).
        fixed_dt_s: MPC sampling time of the fixed mode and the manual mode's run-up [s].
        controller: "mpc+wbc" or "mpc".
        mpc_inertia: diagonal body inertia of the MPC's rigid body [kg m^2]; None: the default.
        step_qp: the step QP (default) instead of the step-timing and foothold rules (optimized
            mode).
        step_to: the planner may put both feet on a stone (``TrajOptOptions.step_to``; optimized
            mode).
        platform_m: start platform length of a generated course [m] (the run-up is about
            platform_m - 0.2); None: the generator's default (``CourseParams.start_length_m``).
        settings: (name, value) pairs set on the run's options by :mod:`afmpc.settings`
            (``("swing.kd_foot", "0,1,1")``, ``("plan.w_speed", "20")``), in order.
    """

    mode: str
    seed: int | None = None
    n_stones: int = 6
    terrain_file: str | None = None
    course: int = 0
    speed_mps: float = 1.5
    duration_s: float | None = None
    fixed_dt_s: float = 0.03
    controller: str = "mpc+wbc"
    mpc_inertia: tuple[float, float, float] | None = None
    platform_m: float | None = None
    step_qp: bool = True
    step_to: bool = True
    settings: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"task mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if (self.seed is None) == (self.terrain_file is None):
            raise ConfigError("a task needs exactly one of a seed and a terrain file")
        if self.platform_m is not None and not self.platform_m >= MIN_START_LENGTH_M:
            raise ConfigError(f"a task's platform_m must be >= {MIN_START_LENGTH_M} m, got {self.platform_m}")
        if self.seed is not None and self.n_stones < 0:
            raise ConfigError(f"a task needs n_stones >= 0, got {self.n_stones}")
        if self.mpc_inertia is not None:  # a list from JSON must hash and compare like the tuple
            object.__setattr__(self, "mpc_inertia", tuple(float(v) for v in self.mpc_inertia))
        pairs = []
        for item in self.settings:
            if isinstance(item, str) or len(item) != 2:
                raise ConfigError(f"a task's settings are (name, value) pairs, got {item!r}")
            pairs.append(settings.parse_setting(f"{item[0]}={item[1]}"))
        object.__setattr__(self, "settings", tuple(pairs))
        settings.split_settings(self.settings)  # refuses a field that has its own option now

    @property
    def key(self) -> str:
        """Identifies the task's record in a results file: every field, the package version, the
        code's fingerprint and the digest of the resolved options (:func:`task_config_digest`), so
        changed options, code or defaults rerun."""
        return _task_key(self)

    @property
    def label(self) -> str:
        where = f"seed {self.seed}, {self.n_stones} stones" if self.seed is not None else self.terrain_file
        return f"course {self.course} ({where}) {self.mode}"


def course_tasks(
    n_courses: int,
    seed: int,
    stones_min: int,
    stones_max: int,
    modes: Sequence[str] = MODES,
    speeds: Sequence[float] | None = None,
    platform_range_m: tuple[float, float] | None = None,
    **options: Any,
) -> list[CourseTask]:
    """The tasks of a comparison: every mode (at every speed) on the same ``n_courses`` courses.

    Course i is ``generate_course(seed + i, n_i)``, with the stone counts n_i drawn uniformly from
    [stones_min, stones_max] by ``numpy.random.default_rng(seed)``: the same seed, the same courses.
    ``speeds``: run each course at each of these speeds [m/s] (else ``options['speed_mps']``).
    ``platform_range_m``: each course's start platform length drawn uniformly from this range [m]
    by ``numpy.random.default_rng([seed, 1])`` (the stone counts stay those of the seed).
    ``options`` are further :class:`CourseTask` fields (duration_s, ...).
    """
    if not 0 <= stones_min <= stones_max:
        raise ConfigError(f"stone counts need 0 <= min <= max, got min {stones_min}, max {stones_max}")
    counts = np.random.default_rng(seed).integers(stones_min, stones_max + 1, size=n_courses)
    platforms: list[float | None] = [options.pop("platform_m", None)] * n_courses
    if platform_range_m is not None:
        lo, hi = platform_range_m
        if not 0.0 < lo <= hi:
            raise ConfigError(f"platform lengths need 0 < min <= max, got {lo}, {hi}")
        platforms = [float(v) for v in np.random.default_rng([seed, 1]).uniform(lo, hi, size=n_courses)]
    if speeds is None:
        speeds = [options.pop("speed_mps", CourseTask.__dataclass_fields__["speed_mps"].default)]
    else:
        options.pop("speed_mps", None)
    return [
        CourseTask(mode=mode, seed=seed + i, n_stones=int(n), course=i, speed_mps=float(v),
                   platform_m=platforms[i], **options)
        for v in speeds
        for i, n in enumerate(counts)
        for mode in modes
    ]


# ---------------------------------------------------------------------------- one run
def load_course(task: CourseTask) -> Terrain:
    """The task's course."""
    if task.terrain_file is not None:
        return Terrain.load(task.terrain_file)
    if task.platform_m is not None:
        return generate_course(task.seed, task.n_stones, CourseParams(start_length_m=task.platform_m))
    return generate_course(task.seed, task.n_stones)


def _task_key(task: CourseTask) -> str:
    from afmpc import __version__

    return json.dumps(
        {
            **asdict(task),
            "afmpc": __version__,
            "code": provenance.code_fingerprint(),
            "config": task_config_digest(task),
        },
        sort_keys=True,
    )


def task_config_digest(task: CourseTask) -> str:
    """Digest of everything a task's run is configured by: its :class:`WalkOptions` (with the whole
    controller configuration), in the optimized mode the planner's options, and the contents of
    its course file if it has one (an edited file is another course)."""
    configs: list[object] = [walk_options(task)]
    if task.mode == "optimized":
        configs.append(plan_options(task))
    if task.terrain_file is not None:
        try:
            configs.append(Path(task.terrain_file).read_bytes())
        except OSError:
            configs.append("course file unreadable")  # the run records why
    return provenance.config_digest(*configs)


def plan_options(task: CourseTask):
    """The planner's options of an optimized-mode task (:class:`afmpc.trajopt.TrajOptOptions`)."""
    from afmpc.trajopt import TrajOptOptions  # CasADi: only when planning

    options = TrajOptOptions(speed_mps=task.speed_mps, step_to=task.step_to)
    return settings.apply_settings(options, settings.split_settings(task.settings)["plan"], "plan.")


def walk_options(task: CourseTask) -> WalkOptions:
    """The walking options of a task."""
    return settings.apply_walk_settings(
        WalkOptions(
            mode=task.mode,
            speed_mps=task.speed_mps,
            duration_s=task.duration_s,
            fixed_dt_s=task.fixed_dt_s,
            controller=controller_config(task.controller, task.mpc_inertia, task.step_qp),
        ),
        task.settings,
    )


def _base_record(task: CourseTask) -> dict[str, Any]:
    return {
        "key": task.key,
        "course": task.course,
        "seed": task.seed,
        "n_stones": task.n_stones,
        "terrain_file": task.terrain_file,
        "mode": task.mode,
        "speed_cmd_mps": task.speed_mps,
        "platform_m": task.platform_m,
        "controller": task.controller,
        "step_qp": task.step_qp,
        "step_to": task.step_to,
        "settings": [list(kv) for kv in task.settings],
        "git_revision": provenance.git_revision(),
    }


def _failed(
    record: dict[str, Any], outcome: str, reason: str, stepping_stones: int | None
) -> dict[str, Any]:
    """A run that never walked (``outcome`` says why): the summary fields it cannot have are None."""
    record.update({name: None for name in SUMMARY_FIELDS})
    record.update(
        outcome=outcome,
        success=False,
        reason=reason,
        steps=0,
        missed_footholds=0,
        stones_reached=0,
        stepping_stones=stepping_stones,
    )
    record.setdefault("plan", None)
    record["footholds"] = None
    return record


def _plan_report(plan) -> dict[str, Any]:
    r = plan.report
    return {
        "status": r.status,
        "iterations": r.iterations,
        "solve_time_s": r.solve_time_s,
        "build_time_s": r.build_time_s,
        "step_periods_s": plan.step_periods.tolist(),
        "step_knots": plan.step_knots.tolist(),
        "first_stone_speed_mps": r.first_stone_speed_mps,
        "full_speed_stone": r.full_speed_stone,
    }


def walk_course(task: CourseTask, progress: bool = False):
    """Run one task in this process: (record, :class:`afmpc.episode.Episode` or None if it never ran).

    Every error is caught and becomes the record's reason and ``outcome``: PLAN_FAILED ("plan
    failed: ...") when the optimized mode cannot plan the course, ERROR ("error: ...") for any other
    afmpc error, CRASHED ("crashed: ...") for a bug; a run that walked has the outcome WALKED.
    """
    t0 = time.perf_counter()
    record, episode = _walk(task, _base_record(task), progress)
    record["wall_s"] = time.perf_counter() - t0
    return record, episode


def _walk(task: CourseTask, record: dict[str, Any], progress: bool):
    stepping = None
    try:
        terrain = load_course(task)
        stepping = len(terrain.stepping_stones)
        record["n_stones"] = stepping
        options = walk_options(task)
        plan = None
        record["plan"] = None
        if task.mode == "optimized":
            from afmpc.trajopt import plan_trajectory  # CasADi: only when planning

            try:
                plan = plan_trajectory(terrain, plan_options(task))
            except (InfeasiblePlanError, SolverError) as exc:
                return _failed(record, PLAN_FAILED, f"plan failed: {exc}", stepping), None
            record["plan"] = _plan_report(plan)
        result, episode = run_walk(terrain, options, progress=progress, plan=plan)
        summary = result.to_dict()
    except AfmpcError as exc:
        return _failed(record, ERROR, f"error: {exc}", stepping), None
    except Exception as exc:  # a bug on one course must not end a long sweep; the record keeps it
        where = traceback.extract_tb(exc.__traceback__)[-1]
        reason = f"crashed: {type(exc).__name__}: {exc} ({Path(where.filename).name}:{where.lineno})"
        return _failed(record, CRASHED, reason, stepping), None
    record["outcome"] = WALKED
    record.update({name: summary[name] for name in SUMMARY_FIELDS})
    record["footholds"] = summary.get("footholds")  # the optimized mode's planned vs actual footholds
    return record, episode


def run_course(task: CourseTask) -> dict[str, Any]:
    """Run one task in this process and return its JSON-able record (never raises an afmpc error)."""
    record, _ = walk_course(task)
    return jsonable(record)




# ---------------------------------------------------------------------------- the sweep
def jsonable(value: Any) -> Any:
    """JSON-safe copy: NaN/inf become None, numpy scalars and arrays Python values."""
    if isinstance(value, Mapping):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def read_results(path: Path) -> dict[str, dict[str, Any]]:
    """The records of a results file by task key; a line cut short by an interruption is skipped."""
    records: dict[str, dict[str, Any]] = {}
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        return records
    except OSError as exc:
        raise SweepError(f"cannot read results {str(path)!r} ({exc.strerror})") from exc
    for line in lines:
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(record, dict) and "key" in record:
            records[record["key"]] = record
    return records


class _ResultsFile:
    """Appends records as JSON lines, each flushed at once."""

    def __init__(self, path: Path) -> None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._file = path.open("a+", encoding="utf-8")
        except OSError as exc:
            raise SweepError(f"cannot write results {str(path)!r} ({exc.strerror})") from exc
        # a line cut short by an interruption must not swallow the next record
        if self._file.tell() > 0:
            self._file.seek(self._file.tell() - 1)
            if self._file.read(1) != "\n":
                self._file.write("\n")

    def append(self, record: Mapping[str, Any]) -> None:
        self._file.write(json.dumps(jsonable(record), allow_nan=False) + "\n")
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def run_sweep(
    tasks: Iterable[CourseTask],
    workers: int,
    results_path: Path,
    progress: bool = True,
    engine: Engine | None = None,
) -> list[dict[str, Any]]:
    """Run the tasks on ``engine`` (default: ``workers`` local processes); returns their records in
    task order.

    Tasks whose records ``results_path`` already holds are not run again (resume). Each new record
    is appended to it as soon as its run finishes, whichever engine ran it.
    """
    tasks = list(dict.fromkeys(tasks))  # a task listed twice runs once
    if workers < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}")
    results_path = Path(results_path)
    done = read_results(results_path)
    keys = {t: t.key for t in tasks}  # a key digests the whole configuration: computed once
    todo = [t for t in tasks if keys[t] not in done]
    records = {keys[t]: done[keys[t]] for t in tasks if keys[t] in done}
    if todo:
        engine = engine if engine is not None else LocalPool(workers)
        records.update(_run_engine(engine, todo, keys, results_path, progress, len(records)))
    return [records[keys[t]] for t in tasks]


def _run_engine(
    engine: Engine,
    todo: list[CourseTask],
    keys: Mapping[CourseTask, str],
    results_path: Path,
    progress: bool,
    n_done: int,
) -> dict[str, dict[str, Any]]:
    from tqdm import tqdm

    out: dict[str, dict[str, Any]] = {}
    results = _ResultsFile(results_path)
    bar = tqdm(total=n_done + len(todo), initial=n_done, desc=f"sweep ({engine.name})", unit="run",
               disable=not progress)
    try:
        with closing(engine.map_unordered(run_course, todo)) as finished:
            for task, record in finished:
                if record.get("key") != keys[task]:
                    raise SweepError(
                        f"{task.label} ran on other afmpc code or settings than this process "
                        f"(its key differs); install the same afmpc on the workers"
                    )
                results.append(record)
                out[keys[task]] = record
                failed = sum(not r["success"] for r in out.values())
                bar.set_postfix_str(f"{len(out) - failed} ok, {failed} failed", refresh=False)
                bar.update(1)
    except SweepError as exc:
        raise SweepError(f"{exc}; the finished runs are in {results_path}, run again to resume") from exc
    finally:
        bar.close()
        results.close()
    return out

