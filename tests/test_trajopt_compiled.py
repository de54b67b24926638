"""The planner's derivative blocks compiled to C (afmpc.trajopt.compiled) against the same blocks
in CasADi's virtual machine: equal values, the same plan bit for bit, a cache that is reused, and a
planner that still plans without a compiler or with a damaged library."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from test_trajopt_blocks import random_points
from test_trajopt_blocks import two_stone_course as _course

from afmpc.cli import main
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
    for w, p, lam_f, lam_g in random_points(vm, seed=7):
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
    assert "CC='no-such-compiler-afmpc' not found" in report.summary
    plan = problem.solve(_course())
    assert plan.report.success and "virtual machine" in plan.report.derivatives


def test_a_failing_compiler_leaves_the_blocks_interpreted(monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("AFMPC_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "false")  # found on the PATH, exits 1
    report = _problem(True).compile_report
    assert report.interpreted > 0 and report.compiled == 0
    assert "false exited 1" in report.summary
    assert not list((tmp_path / "trajopt").glob("*.so"))
    # remembered: the next build does not call the compiler again, and says how to retry
    monkeypatch.setenv("CC", str(tmp_path / "cc-that-must-not-run"))
    (tmp_path / "cc-that-must-not-run").write_text("#!/bin/sh\ntouch \"$0.ran\"\nexit 1\n")
    (tmp_path / "cc-that-must-not-run").chmod(0o755)
    assert _problem(True).compile_report.compiled == 0
    assert (tmp_path / "cc-that-must-not-run.ran").exists()  # another command: another key, tried
    ran = tmp_path / "cc-that-must-not-run.ran"
    ran.unlink()
    again = _problem(True).compile_report
    assert not ran.exists() and "delete" in " ".join(again.reasons) and again.interpreted > 0


@needs_cc
def test_a_damaged_manifest_is_built_again(cache_folder) -> None:
    _problem(True)
    manifests = sorted((cache_folder / "trajopt").glob("*.npz"))
    manifests[0].write_bytes(manifests[0].read_bytes()[:50])  # truncated
    report = _problem(True).compile_report
    assert 1 <= report.compiled <= 3 and report.interpreted == 0, report


@needs_cc
def test_an_unusable_cache_folder_plans_in_the_virtual_machine(monkeypatch, tmp_path) -> None:
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    monkeypatch.setenv("AFMPC_CACHE_DIR", str(blocker))  # its trajopt/ cannot be made
    problem = _problem(True)
    assert problem.compile_report.interpreted > 0 and problem.compile_report.compiled == 0
    assert "cache folder" in problem.compile_report.summary
    assert problem.solve(_course()).report.success


@needs_cc
@pytest.mark.parametrize("cc, why", [("true", "wrote no library"), ("", None)])
def test_odd_compiler_commands(monkeypatch, tmp_path, cc, why) -> None:
    monkeypatch.setenv("AFMPC_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", cc)  # "" counts as unset: the default compiler
    report = _problem(True).compile_report
    if why is None:
        assert report.compiled > 0 and report.interpreted == 0, report
    else:
        assert report.compiled == 0 and why in report.summary


@needs_cc
def test_two_processes_building_at_once_share_one_build(tmp_path) -> None:
    """Two cold ``afmpc plan`` runs started together on an empty cache folder: one builds each
    block while the other waits for its lock and loads it; both plans are the same."""
    course = tmp_path / "course.json"
    assert main(["terrain", "--seed", "11", "--stones", "2", "-o", str(course)]) == 0
    env = {**os.environ, "AFMPC_CACHE_DIR": str(tmp_path / "cache"), "OPENBLAS_NUM_THREADS": "1"}
    cli = "import sys; from afmpc.cli import main; sys.exit(main(sys.argv[1:]))"
    cmd = [sys.executable, "-c", cli, "plan", str(course), "-o"]
    runs = [
        subprocess.Popen([*cmd, str(tmp_path / f"p{k}.npz")], env=env, stdout=subprocess.PIPE, text=True)
        for k in range(2)
    ]
    outputs = [r.communicate(timeout=300)[0] for r in runs]
    assert [r.returncode for r in runs] == [0, 0], outputs
    assert not any("virtual machine" in o or "interpreted" in o for o in outputs), outputs
    plans = [np.load(tmp_path / f"p{k}.npz") for k in range(2)]
    for key in ("x", "u", "dt", "q", "p_foot"):
        np.testing.assert_array_equal(plans[0][key], plans[1][key])


def test_a_blocks_cache_key_is_the_same_in_every_process() -> None:
    """The key must not depend on the interpreter's string-hash seed (a set's order does)."""
    code = (
        "import casadi as ca; from afmpc.trajopt.blocks import block_derivatives as m; "
        "from afmpc.trajopt.compiled import _key; x = ca.SX.sym('x'); "
        "print(_key(ca.Function('f', [x], [x * x]), ['cc'], m))"
    )
    keys = {
        subprocess.run([sys.executable, "-c", code], env={**os.environ, "PYTHONHASHSEED": str(seed)},
                       capture_output=True, text=True, check=True).stdout
        for seed in range(10)
    }
    assert len(keys) == 1, keys


def test_a_failed_build_interprets_the_derivatives_it_made_without_making_them_again(
    monkeypatch, tmp_path
) -> None:
    """Differentiating a block is the slow part: a block whose compile fails keeps the SX
    derivatives made for it instead of having ``make`` run a second time."""
    import casadi as ca

    from afmpc.trajopt.compiled import CompileReport, cached_derivatives

    monkeypatch.setenv("AFMPC_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "false")  # found on the PATH, exits 1
    x = ca.SX.sym("x", 2)
    blocks = [ca.Function(f"blk{k}", [x], [ca.sumsqr(x) * (k + 1)]) for k in range(2)]
    calls = []

    def make(block):
        calls.append(block.name())
        jac = ca.Function(f"{block.name()}_jac", [x], [ca.jacobian(block(x), x)])
        return [("jac", jac, np.array([0, 0]), np.array([0, 1]))]

    report = CompileReport()
    out = cached_derivatives(blocks, make, report)
    assert sorted(calls) == ["blk0", "blk1"]  # once each
    assert report.interpreted == 2 and report.compiled == 0
    assert [d[0][0] for d in out] == ["jac", "jac"]
