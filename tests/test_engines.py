"""Sweep engines (afmpc.engines) and the resume key: a Ray sweep gives the pool's records, a changed
configuration or code is not taken for a finished run, an interruption keeps what finished."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from afmpc import engines, provenance, sweep
from afmpc.cli import main
from afmpc.sweep import CourseTask, SweepError
from afmpc.terrain import generate_course

#: Record fields that measure the machine, not the run: they differ between any two runs.
TIMING_FIELDS = ("wall_s", "mpc_solve_ms", "wbc_solve_ms", "real_time_factor")


class FakeEngine(engines.Engine):
    """Runs nothing: returns a made-up record per task (with the task's key), remembers the tasks."""

    name = "fake"

    def __init__(self, stop_after: int | None = None) -> None:
        self.ran: list[CourseTask] = []
        self.stop_after = stop_after

    def map_unordered(self, fn, tasks):
        for task in tasks:
            if self.stop_after is not None and len(self.ran) == self.stop_after:
                raise KeyboardInterrupt
            self.ran.append(task)
            yield task, {"key": task.key, "success": True, "mode": task.mode, "course": task.course}


def _tasks(n: int = 2) -> list[CourseTask]:
    return [CourseTask(mode="fixed", seed=10 + i, n_stones=2, duration_s=0.3, course=i) for i in range(n)]


def _comparable(record: dict) -> dict:
    out = {k: v for k, v in record.items() if k not in TIMING_FIELDS}
    if out.get("plan"):
        out["plan"] = {k: v for k, v in out["plan"].items() if not k.endswith("time_s")}
    return out


def _close(a, b, rel: float = 1e-9) -> bool:
    """Equal, floats to ``rel``: two runs of one task differ in the last digits today (issue 12,
    item 8: the same seed is not yet bit-identical), so records are compared to 1e-9."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k], rel) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y, rel) for x, y in zip(a, b, strict=True))
    if isinstance(a, float) and isinstance(b, float):
        return a == pytest.approx(b, rel=rel, abs=1e-12)
    return a == b


# ---------------------------------------------------------------------------- resume key
def test_key_names_version_code_and_config() -> None:
    key = json.loads(_tasks(1)[0].key)
    assert key["code"] == provenance.code_fingerprint() and len(key["code"]) == 16
    assert key["config"] == sweep.task_config_digest(_tasks(1)[0])
    from afmpc import __version__

    assert key["afmpc"] == __version__ and key["seed"] == 10


def test_changed_config_or_code_is_run_again(tmp_path, monkeypatch) -> None:
    results = tmp_path / "results.jsonl"
    tasks = _tasks(2)
    first = FakeEngine()
    sweep.run_sweep(tasks, 1, results, progress=False, engine=first)
    assert first.ran == tasks
    unchanged = FakeEngine()
    sweep.run_sweep(tasks, 1, results, progress=False, engine=unchanged)
    assert unchanged.ran == []  # resumed: everything was there

    # A changed default deep in the controller configuration: same task fields, other runs.
    walk_options = sweep.walk_options

    def stiffer(task):
        options = walk_options(task)
        mpc = replace(options.controller.mpc, r_weight=2e-6)
        return replace(options, controller=replace(options.controller, mpc=mpc))

    monkeypatch.setattr(sweep, "walk_options", stiffer)
    changed = FakeEngine()
    sweep.run_sweep(tasks, 1, results, progress=False, engine=changed)
    assert changed.ran == tasks
    monkeypatch.undo()

    # Other code (an edit anywhere in the package) also reruns.
    monkeypatch.setattr(provenance, "code_fingerprint", lambda: "0" * 16)
    edited = FakeEngine()
    sweep.run_sweep(tasks, 1, results, progress=False, engine=edited)
    assert edited.ran == tasks


def test_edited_course_file_is_another_task(tmp_path) -> None:
    path = tmp_path / "course.json"
    generate_course(1, 2).save(path)
    task = CourseTask(mode="fixed", terrain_file=str(path))
    before = task.key
    generate_course(2, 2).save(path)
    assert task.key != before


def test_interrupted_sweep_keeps_finished_records(tmp_path) -> None:
    results = tmp_path / "results.jsonl"
    tasks = _tasks(3)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(tasks, 1, results, progress=False, engine=FakeEngine(stop_after=2))
    assert [json.loads(line)["key"] for line in results.read_text().splitlines()] == [
        t.key for t in tasks[:2]
    ]
    rest = FakeEngine()
    sweep.run_sweep(tasks, 1, results, progress=False, engine=rest)
    assert rest.ran == tasks[2:]


def test_record_from_other_code_is_refused(tmp_path) -> None:
    class Stale(FakeEngine):
        def map_unordered(self, fn, tasks):
            for task, record in super().map_unordered(fn, tasks):
                yield task, {**record, "key": record["key"].replace('"code": "', '"code": "x')}

    with pytest.raises(SweepError, match="other afmpc code or settings"):
        sweep.run_sweep(_tasks(1), 1, tmp_path / "r.jsonl", progress=False, engine=Stale())
    assert (tmp_path / "r.jsonl").read_text() == ""


def test_make_engine_rejects_address_without_ray(tmp_path, capsys) -> None:
    assert isinstance(engines.make_engine("local", 2), engines.LocalPool)
    assert engines.make_engine("ray", 2).num_cpus == 2
    assert main(["compare", "--address", "head:6379", "-o", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "afmpc compare: error: --address needs --engine ray"
    assert not (tmp_path / "x").exists()


# ---------------------------------------------------------------------------- Ray
@pytest.mark.slow
def test_ray_sweep_gives_the_pool_records(tmp_path) -> None:
    ray = pytest.importorskip("ray")
    tasks = [*_tasks(2), CourseTask(mode="manual", seed=12, n_stones=2, duration_s=0.3, course=2)]
    pool = sweep.run_sweep(tasks, 2, tmp_path / "pool.jsonl", progress=False)
    on_ray = sweep.run_sweep(tasks, 2, tmp_path / "ray.jsonl", progress=False,
                             engine=engines.RayEngine(num_cpus=2))
    assert not ray.is_initialized()  # the instance started for the sweep is stopped after it
    assert [r["key"] for r in on_ray] == [t.key for t in tasks]
    assert _close([_comparable(r) for r in on_ray], [_comparable(r) for r in pool])
    # they walked (a foot standing from the first tick has no touchdown, so 0.3 s may hold none)
    assert all(r["outcome"] == "walked" and r["duration_s"] == pytest.approx(0.3) for r in on_ray)
    # the Ray results file resumes like the pool's
    again = FakeEngine()
    assert sweep.run_sweep(tasks, 2, tmp_path / "ray.jsonl", progress=False, engine=again) == on_ray
    assert again.ran == []
