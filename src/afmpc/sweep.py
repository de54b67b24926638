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
import statistics
import time
import traceback
from collections.abc import Iterable, Mapping, Sequence
from contextlib import closing
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from afmpc import provenance
from afmpc.controller import controller_config
from afmpc.engines import WORKER_ENV, Engine, LocalPool, SweepError  # noqa: F401  (re-exported)
from afmpc.episode import (  # noqa: F401  (Landing and the foothold helpers are part of this API)
    MODES,
    Landing,
    WalkOptions,
    foothold_errors,
    planned_landings,
    run_walk,
)
from afmpc.errors import AfmpcError, ConfigError, InfeasiblePlanError, SolverError
from afmpc.terrain import Terrain, generate_course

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

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"task mode must be one of {', '.join(MODES)}, got {self.mode!r}")
        if (self.seed is None) == (self.terrain_file is None):
            raise ConfigError("a task needs exactly one of a seed and a terrain file")
        if self.seed is not None and self.n_stones < 0:
            raise ConfigError(f"a task needs n_stones >= 0, got {self.n_stones}")
        if self.mpc_inertia is not None:  # a list from JSON must hash and compare like the tuple
            object.__setattr__(self, "mpc_inertia", tuple(float(v) for v in self.mpc_inertia))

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
    **options: Any,
) -> list[CourseTask]:
    """The tasks of a comparison: every mode on the same ``n_courses`` random courses.

    Course i is ``generate_course(seed + i, n_i)``, with the stone counts n_i drawn uniformly from
    [stones_min, stones_max] by ``numpy.random.default_rng(seed)``: the same seed, the same courses.
    ``options`` are further :class:`CourseTask` fields (speed_mps, duration_s, ...).
    """
    if not 0 <= stones_min <= stones_max:
        raise ConfigError(f"stone counts need 0 <= min <= max, got min {stones_min}, max {stones_max}")
    counts = np.random.default_rng(seed).integers(stones_min, stones_max + 1, size=n_courses)
    return [
        CourseTask(mode=mode, seed=seed + i, n_stones=int(n), course=i, **options)
        for i, n in enumerate(counts)
        for mode in modes
    ]


# ---------------------------------------------------------------------------- one run
def load_course(task: CourseTask) -> Terrain:
    """The task's course."""
    if task.terrain_file is not None:
        return Terrain.load(task.terrain_file)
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
        from afmpc.trajopt import TrajOptOptions  # the options ``_walk`` plans with

        configs.append(TrajOptOptions(speed_mps=task.speed_mps))
    if task.terrain_file is not None:
        try:
            configs.append(Path(task.terrain_file).read_bytes())
        except OSError:
            configs.append("course file unreadable")  # the run records why
    return provenance.config_digest(*configs)


def walk_options(task: CourseTask) -> WalkOptions:
    """The walking options of a task."""
    return WalkOptions(
        mode=task.mode,
        speed_mps=task.speed_mps,
        duration_s=task.duration_s,
        fixed_dt_s=task.fixed_dt_s,
        controller=controller_config(task.controller, task.mpc_inertia),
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
        "controller": task.controller,
        "git_revision": provenance.git_revision(),
    }


def _failed(record: dict[str, Any], reason: str, stepping_stones: int | None) -> dict[str, Any]:
    """A run that never walked: the summary fields it cannot have are None."""
    record.update({name: None for name in SUMMARY_FIELDS})
    record.update(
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
        "step_periods_s": (plan.knots_per_step * plan.step_dt).tolist(),
    }


def walk_course(task: CourseTask, progress: bool = False):
    """Run one task in this process: (record, :class:`afmpc.episode.Episode` or None if it never ran).

    Every error is caught and becomes the record's reason: "plan failed: ..." when the optimized
    mode cannot plan the course, "error: ..." for any other afmpc error, "crashed: ..." for a bug.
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
            from afmpc.trajopt import TrajOptOptions, plan_trajectory  # CasADi: only when planning

            try:
                plan = plan_trajectory(terrain, TrajOptOptions(speed_mps=task.speed_mps))
            except (InfeasiblePlanError, SolverError) as exc:
                return _failed(record, f"plan failed: {exc}", stepping), None
            record["plan"] = _plan_report(plan)
        summary, episode, _ = run_walk(terrain, options, progress=progress, plan=plan)
    except AfmpcError as exc:
        return _failed(record, f"error: {exc}", stepping), None
    except Exception as exc:  # a bug on one course must not end a long sweep; the record keeps it
        where = traceback.extract_tb(exc.__traceback__)[-1]
        reason = f"crashed: {type(exc).__name__}: {exc} ({Path(where.filename).name}:{where.lineno})"
        return _failed(record, reason, stepping), None
    record.update({name: summary[name] for name in SUMMARY_FIELDS})
    record["footholds"] = summary.get("footholds")  # the optimized mode's planned vs actual footholds
    return record, episode


def run_course(task: CourseTask) -> dict[str, Any]:
    """Run one task in this process and return its JSON-able record (never raises an afmpc error)."""
    record, _ = walk_course(task)
    return jsonable(record)


def stepping_errors(record: Mapping[str, Any]) -> list[float]:
    """A record's foothold errors [m] on stepping stones (platform footholds are free to slide)."""
    n = record.get("stepping_stones") or 0
    return [
        f["error_m"]
        for f in record.get("footholds") or []
        if f["error_m"] is not None and 1 <= f["stone"] <= n
    ]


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


# ---------------------------------------------------------------------------- summary
def _median(values: Iterable[float | None]) -> float | None:
    values = [v for v in values if v is not None]
    return float(statistics.median(values)) if values else None


def _mean(values: Iterable[float | None]) -> float | None:
    values = [v for v in values if v is not None]
    return float(statistics.fmean(values)) if values else None


def _stat(record: Mapping[str, Any], name: str, key: str) -> float | None:
    value = record.get(name)
    return value.get(key) if isinstance(value, Mapping) else None


def _fraction(record: Mapping[str, Any]) -> float:
    """Fraction of a course's stepping stones the robot reached (a course with stones)."""
    return record["stones_reached"] / record["stepping_stones"]


def summarize_mode(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per-mode numbers of :func:`summarize` for the records of one mode."""
    ok = [r for r in records if r["success"]]
    with_stones = [r for r in records if r.get("stepping_stones")]
    errors = [abs(e) for r in records for e in stepping_errors(r)]
    rates_min = [_stat(r, "mpc_rate_hz", "min") for r in records]
    rates_max = [_stat(r, "mpc_rate_hz", "max") for r in records]
    rates_min = [v for v in rates_min if v is not None]
    rates_max = [v for v in rates_max if v is not None]
    return {
        "courses": len(records),
        "successes": len(ok),
        "success_rate": len(ok) / len(records) if records else None,
        "plan_failures": sum(str(r["reason"]).startswith("plan failed") for r in records),
        "errors": sum(str(r["reason"]).startswith(("error", "crashed")) for r in records),
        "stones_reached_fraction_mean": _mean(_fraction(r) for r in with_stones),
        "stones_reached_total": sum(r["stones_reached"] or 0 for r in records),
        "stepping_stones_total": sum(r.get("stepping_stones") or 0 for r in records),
        "foothold_error_median_m": _median(errors),
        "footholds_measured": len(errors),
        "avg_speed_mps_mean": _mean(r["avg_speed_mps"] for r in ok),
        "mpc_rate_hz": {"min": min(rates_min, default=None), "max": max(rates_max, default=None)},
        "mpc_solve_ms_median": _median(_stat(r, "mpc_solve_ms", "median") for r in records),
        "wbc_solve_ms_median": _median(_stat(r, "wbc_solve_ms", "median") for r in records),
        "real_time_factor_median": _median(r.get("real_time_factor") for r in records),
    }


def summarize(records: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per mode (in MODES order): runs, successes and rate, plan failures, errors (runs that never
    walked), mean fraction of stepping stones reached (over courses with stones) and the totals,
    median |foothold error| on stepping stones [m] (optimized mode) and how many, mean average speed
    of the successful runs [m/s], MPC rate range [Hz], medians of the per-run median MPC and WBC
    solve times [ms] and of the real-time factors. None where there is nothing to average."""
    records = list(records)
    return {
        mode: summarize_mode([r for r in records if r["mode"] == mode])
        for mode in MODES
        if any(r["mode"] == mode for r in records)
    }


def _fmt(value: float | None, spec: str, unit: str = "", scale: float = 1.0) -> str:
    return "–" if value is None else f"{scale * value:{spec}}{unit}"


def markdown_table(summary: Mapping[str, Mapping[str, Any]]) -> str:
    """The summary as a Markdown table, one row per mode."""
    header = (
        "mode",
        "success",
        "stones reached",
        "foothold error (median)",
        "avg speed (successes)",
        "MPC rate",
        "MPC solve (median)",
        "WBC solve (median)",
        "real-time factor",
    )
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for mode, s in summary.items():
        success = f"{s['successes']}/{s['courses']} ({_fmt(s['success_rate'], '.0f', ' %', 100)})"
        stones = (
            f"{_fmt(s['stones_reached_fraction_mean'], '.0f', ' %', 100)} "
            f"({s['stones_reached_total']}/{s['stepping_stones_total']})"
        )
        rate = s["mpc_rate_hz"]
        rate_txt = "–" if rate["min"] is None else f"{rate['min']:.0f}–{rate['max']:.0f} Hz"
        row = (
            mode,
            success,
            stones,
            _fmt(s["foothold_error_median_m"], ".1f", " mm", 1000),
            _fmt(s["avg_speed_mps_mean"], ".2f", " m/s"),
            rate_txt,
            _fmt(s["mpc_solve_ms_median"], ".2f", " ms"),
            _fmt(s["wbc_solve_ms_median"], ".3f", " ms"),
            _fmt(s["real_time_factor_median"], ".2f"),
        )
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- figure
#: Bin width of the foothold error histogram [mm]: the scale of a stone (40-100 mm) in a few bins.
ERROR_BIN_MM = 10.0


def _error_bins(errors_mm: Sequence[float]) -> np.ndarray:
    """Bin edges ERROR_BIN_MM apart covering the errors, widened when there would be over 60."""
    lo, hi = min(errors_mm), max(errors_mm)
    width = max(ERROR_BIN_MM, (hi - lo) / 60.0)
    return np.arange(np.floor(lo / width) * width, hi + width, width)


def plot_comparison(records: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Success rate per mode (bars), fraction of stones reached per course (box and points) and the
    optimized mode's foothold errors on stepping stones (histogram); writes a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    from afmpc.viz import STYLE, save_figure

    summary = summarize(records)
    modes = list(summary)
    fig, axes = plt.subplots(1, 3, figsize=(13.0, 3.8), layout="constrained")
    colors = {"fixed": "tab:gray", "manual": "tab:orange", "optimized": "tab:blue"}
    xs = np.arange(len(modes))

    ax = axes[0]
    rates = [100.0 * (summary[m]["success_rate"] or 0.0) for m in modes]
    ax.bar(xs, rates, color=[colors[m] for m in modes])
    for x, m, r in zip(xs, modes, rates, strict=True):
        ax.text(x, r + 2.0, f"{summary[m]['successes']}/{summary[m]['courses']}", ha="center", fontsize=9)
    ax.set_ylim(0.0, 112.0)
    ax.set_ylabel("success rate [%]")
    ax.set_title("Courses crossed without a miss", loc="left", fontsize=STYLE.title_font_pt)

    ax = axes[1]
    fractions = [
        [100.0 * _fraction(r) for r in records if r["mode"] == m and r.get("stepping_stones")] for m in modes
    ]
    if any(fractions):
        ax.boxplot([f if f else [np.nan] for f in fractions], positions=xs, widths=0.5)
        jitter = np.random.default_rng(0)  # fixed: the same records draw the same figure
        for x, m, f in zip(xs, modes, fractions, strict=True):
            ax.plot(x + jitter.uniform(-0.12, 0.12, len(f)), f, "o", color=colors[m], ms=4, alpha=0.7)
    ax.set_ylim(-5.0, 105.0)
    ax.set_ylabel("stepping stones reached [%]")
    ax.set_title("Progress along each course", loc="left", fontsize=STYLE.title_font_pt)

    for ax in axes[:2]:
        ax.set_xticks(xs, modes)
        ax.grid(True, axis="y", alpha=0.35)

    ax = axes[2]
    errors = [1000.0 * e for r in records if r["mode"] == "optimized" for e in stepping_errors(r)]
    if errors:
        ax.hist(errors, bins=_error_bins(errors), color=colors["optimized"], alpha=0.85)
        ax.axvline(0.0, color="k", lw=0.8)
        median = 1000.0 * summary["optimized"]["foothold_error_median_m"]
        ax.text(
            0.02,
            0.97,
            f"{len(errors)} touchdowns\nmedian |error| {median:.1f} mm",
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=STYLE.legend_font_pt + 1,
        )
    else:
        ax.text(
            0.5,
            0.5,
            "no optimized footholds on stones",
            transform=ax.transAxes,
            ha="center",
            va="center",
            color="0.4",
        )
    ax.set_title("Optimized: foothold error on stepping stones", loc="left", fontsize=STYLE.title_font_pt)
    ax.set_xlabel("actual - planned foothold x [mm]")
    ax.set_ylabel("touchdowns")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(True, alpha=0.35)

    return save_figure(fig, path)
