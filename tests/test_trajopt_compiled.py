"""The planner's derivative blocks compiled to C (afmpc.trajopt.compiled) against the same blocks
in CasADi's virtual machine: equal values, the same plan bit for bit, a cache that is reused, and a
planner that still plans without a compiler or with a damaged library."""

from __future__ import annotations

import numpy as np
import pytest
from test_trajopt_blocks import two_stone_course as _course

from afmpc.trajopt import TrajOptOptions, plan_trajectory
from afmpc.trajopt.cache import ProblemCache
from afmpc.trajopt.compiled import compiler
from afmpc.trajopt.footsteps import select_footsteps

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler on this machine")


def _problem(compiled: bool):
    options = TrajOptOptions(compiled_derivatives=compiled)
    cache = ProblemCache()
    layout = select_footsteps(_course(), options, cache.model.nominal_com_height_m()).layout
    return cache.problem(layout, options)


@pytest.fixture(scope="module")
def cache_folder(tmp_path_factory):
    """A cache folder of this module's own (the module's first build compiles every block)."""
    mp = pytest.MonkeyPatch()
    folder = tmp_path_factory.mktemp("afmpc-cache")
    mp.setenv("AFMPC_CACHE_DIR", str(folder))
    yield folder
    mp.undo()


def _outputs(result) -> list[np.ndarray]:
    return [o.full() for o in (result if isinstance(result, tuple | list) else [result])]


@needs_cc
def test_compiled_derivatives_equal_the_virtual_machines(cache_folder) -> None:
    vm, cc = _problem(False), _problem(True)
    assert cc.compile_report.compiled > 0 and cc.compile_report.interpreted == 0, cc.compile_report
    assert vm.compile_report.summary.startswith("derivatives in CasADi's virtual machine")
    rng = np.random.default_rng(7)
    n_w, n_p, n_g = vm.nlp["x"].shape[0], vm.nlp["p"].shape[0], vm.n_constraints
    for _ in range(3):
        w = rng.normal(scale=0.3, size=n_w)
        p = rng.uniform(0.4, 0.6, size=n_p)
        lam_f, lam_g = rng.uniform(0.5, 2.0), rng.normal(size=n_g)
        for name, args in (("grad_f", (w, p)), ("jac_g", (w, p)), ("hess_lag", (w, p, lam_f, lam_g))):
            want, got = (_outputs(d[name](*args)) for d in (vm.derivatives, cc.derivatives))
            for a, b in zip(got, want, strict=True):
                np.testing.assert_array_equal(a, b, err_msg=name)


@needs_cc
def test_the_same_plan_bit_for_bit_and_the_cache_reused(cache_folder) -> None:
    course = _course()
    options = [TrajOptOptions(compiled_derivatives=c) for c in (False, True)]
    plans = [plan_trajectory(course, o, ProblemCache()) for o in options]
    for key in ("x", "u", "dt", "q", "p_foot"):
        np.testing.assert_array_equal(getattr(plans[1], key), getattr(plans[0], key), err_msg=key)
    assert plans[1].report.iterations == plans[0].report.iterations
    again = _problem(True)  # a new process's build: every block from the folder, none compiled
    assert again.compile_report.compiled == 0 and again.compile_report.loaded > 0
    assert "cached" in plans[1].report.derivatives or "compiled" in plans[1].report.derivatives


@needs_cc
def test_a_damaged_library_is_compiled_again(cache_folder) -> None:
    _problem(True)
    libs = sorted((cache_folder / "trajopt").glob("*.so"))
    assert libs
    libs[0].write_bytes(b"not a shared library")
    report = _problem(True).compile_report
    # that block's derivatives (one to three functions) are compiled again, the others loaded
    assert 1 <= report.compiled <= 3 and report.loaded > 0 and report.interpreted == 0, report
    assert libs[0].stat().st_size > 100


def test_no_compiler_plans_in_the_virtual_machine(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("AFMPC_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler-afmpc")
    problem = _problem(True)
    report = problem.compile_report
    assert report.compiled == report.loaded == 0 and report.interpreted > 0
    assert "no C compiler" in report.summary
    plan = problem.solve(_course())
    assert plan.report.success and "virtual machine" in plan.report.derivatives


def test_a_failing_compiler_leaves_the_blocks_interpreted(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("AFMPC_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "false")  # found on the PATH, exits 1
    report = _problem(True).compile_report
    assert report.interpreted > 0 and report.compiled == 0
    assert "false exited 1" in report.summary
    assert not list((tmp_path / "trajopt").glob("*.so"))
