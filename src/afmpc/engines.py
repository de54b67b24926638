"""Where a sweep's runs execute: local worker processes (the default) or a Ray cluster.

An engine maps a picklable function over tasks and yields ``(task, result)`` pairs as the runs
finish, in any order. :func:`afmpc.sweep.run_sweep` consumes them (it appends each record to the
results file at once and draws the progress bar), so both engines give the same records, the same
resume behaviour and the same bar. Closing the iterator early (an interruption, an error) cancels
the runs that have not finished; those that had are already written.

* :class:`LocalPool`: a ``ProcessPoolExecutor`` of spawned processes on this machine.
* :class:`RayEngine`: one Ray task per run, on the cluster at ``address`` or on a local Ray
  instance started for the sweep (and stopped after it). With an address, the afmpc package
  this process imports is shipped to the workers (Ray's ``py_modules``), so they run the code
  the resume keys describe; its dependencies (mujoco, pin, casadi, ...) must be installed there.
"""

from __future__ import annotations

import multiprocessing
import os
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from pathlib import Path
from typing import Any, TypeVar

from afmpc.errors import AfmpcError, ConfigError
from afmpc.types import ENGINES

#: Thread counts of the numerical libraries in the workers: the sweep uses the cores with processes,
#: and the controllers' small matrices gain nothing from BLAS threads, only contention.
WORKER_ENV = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

T = TypeVar("T")


class SweepError(AfmpcError):
    """A sweep that cannot go on (a results file that cannot be written, a worker that died)."""


class Engine(ABC):
    """Runs ``fn(task)`` for every task somewhere and yields ``(task, fn(task))`` as each finishes."""

    name: str

    @abstractmethod
    def map_unordered(self, fn: Callable[[T], Any], tasks: Sequence[T]) -> Iterator[tuple[T, Any]]:
        """Yields each task with its result as soon as it finishes; closing the iterator cancels the
        rest. A worker lost mid-run raises :class:`SweepError`."""


@contextmanager
def _worker_env() -> Iterator[None]:
    """Set WORKER_ENV while the pool starts its workers (they inherit it), then restore ours."""
    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _label(task: Any) -> str:
    return getattr(task, "label", repr(task))


class LocalPool(Engine):
    """``workers`` spawned processes on this machine (not forked: a fork would copy the parent's
    MuJoCo / OpenGL / CasADi state, which is not fork-safe)."""

    name = "local"

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ConfigError(f"workers must be >= 1, got {workers}")
        self.workers = workers

    def map_unordered(self, fn: Callable[[T], Any], tasks: Sequence[T]) -> Iterator[tuple[T, Any]]:
        if not tasks:
            return
        pool = None
        try:
            with _worker_env():
                pool = ProcessPoolExecutor(
                    max_workers=min(self.workers, len(tasks)), mp_context=multiprocessing.get_context("spawn")
                )
                futures: dict[Future, T] = {pool.submit(fn, t): t for t in tasks}
            for future in as_completed(futures):
                task = futures[future]
                try:
                    result = future.result()
                except BrokenProcessPool as exc:
                    raise SweepError(f"a worker process died during {_label(task)}") from exc
                yield task, result
        finally:
            if pool is not None:
                # on an interruption: drop what has not started, do not wait for what runs
                pool.shutdown(wait=False, cancel_futures=True)


class RayEngine(Engine):
    """One Ray task (1 CPU) per run.

    Args:
        address: a running cluster (``"ray://head:10001"``, ``"head:6379"`` or ``"auto"``); None
            starts a local Ray instance for the sweep with ``num_cpus`` CPUs and stops it after.
        num_cpus: CPUs of the local instance (ignored with an address: the cluster has its own).
        ship_code: send this process's afmpc package to the workers (default: with an address).
    """

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None,
                 ship_code: bool | None = None) -> None:
        if num_cpus is not None and num_cpus < 1:
            raise ConfigError(f"num_cpus must be >= 1, got {num_cpus}")
        self.address = address
        self.num_cpus = num_cpus
        self.ship_code = address is not None if ship_code is None else ship_code

    def _init(self):
        try:
            import ray
        except ImportError as exc:  # pragma: no cover - ray is a dependency
            raise SweepError("the ray engine needs the 'ray' package (pip install ray)") from exc
        if ray.is_initialized():
            return ray, False  # a caller's own session: use it, leave it running
        runtime_env: dict[str, Any] = {"env_vars": dict(WORKER_ENV)}
        if self.ship_code:
            runtime_env["py_modules"] = [str(Path(__file__).resolve().parent)]
        kwargs: dict[str, Any] = {"runtime_env": runtime_env, "log_to_driver": False,
                                  "logging_level": "ERROR", "configure_logging": True}
        if self.address is None:
            kwargs.update(num_cpus=self.num_cpus, include_dashboard=False)
        try:
            ray.init(address=self.address, **kwargs)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            where = self.address or "a local instance"
            raise SweepError(f"cannot start Ray on {where}: {str(exc).splitlines()[0]}") from exc
        return ray, True

    def map_unordered(self, fn: Callable[[T], Any], tasks: Sequence[T]) -> Iterator[tuple[T, Any]]:
        if not tasks:
            return
        ray, started = self._init()
        from ray.exceptions import RayError

        pending: list = []
        try:
            remote = ray.remote(num_cpus=1, max_retries=0)(fn)
            refs = {remote.remote(t): t for t in tasks}
            pending = list(refs)
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                for ref in ready:
                    try:
                        result = ray.get(ref)
                    except RayError as exc:
                        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
                        raise SweepError(f"a Ray worker failed during {_label(refs[ref])}: {first}") from exc
                    yield refs[ref], result
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)
            if started:
                ray.shutdown()


def make_engine(name: str, workers: int, address: str | None = None) -> Engine:
    """The engine ``afmpc compare --engine NAME`` runs on: ``workers`` processes (local) or a local
    Ray instance of ``workers`` CPUs, or the Ray cluster at ``address``."""
    if name == "local":
        if address is not None:
            raise ConfigError("--address needs --engine ray")
        return LocalPool(workers)
    if name == "ray":
        return RayEngine(address=address, num_cpus=None if address else workers)
    raise ConfigError(f"engine must be one of {', '.join(ENGINES)}, got {name!r}")
