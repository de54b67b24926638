"""The scripts in examples/ run as a user runs them (a fresh interpreter, the public API only)."""

from __future__ import annotations

import importlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import afmpc

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run_example(name: str, *args: str) -> str:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    out = subprocess.run([sys.executable, str(EXAMPLES / name), *args], capture_output=True, text=True,
                         env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    return out.stdout


def test_public_api_is_documented_and_lazy() -> None:
    for name in afmpc.__all__:
        if name != "__version__":
            assert (getattr(afmpc, name).__doc__ or "").strip(), f"afmpc.{name} has no docstring"
    heavy = ("casadi", "mujoco", "ray", "rerun")
    code = f"import sys, afmpc; print(sorted(m for m in {heavy} if m in sys.modules))"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert loaded.stdout.strip() == "[]"  # 'import afmpc' loads none of the heavy libraries
    with pytest.raises(AttributeError):
        _ = afmpc.no_such_name


def test_mpc_alone_carries_the_weight() -> None:
    out = run_example("mpc_alone.py")
    assert "status DAQP_OPTIMAL" in out and len(re.findall(r"^step \d", out, flags=re.M)) == 10
    found = re.search(r"vertical force now ([\d.]+) N for a weight of ([\d.]+) N", out)
    total, weight = map(float, found.groups())
    assert total == pytest.approx(weight, rel=0.05)


@pytest.mark.slow
def test_plan_and_walk_example(tmp_path) -> None:
    out = run_example("plan_and_walk.py", "--out", str(tmp_path), "--duration", "1.0")
    assert "plan: Solve_Succeeded" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stepping_stones"] == 4 and summary["steps"] > 0
    assert afmpc.Terrain.load(tmp_path / "course.json").stones[2].shape == "tilted"
    assert (tmp_path / "walk.png").stat().st_size > 20_000


@pytest.mark.slow
def test_sweep_example_resumes(tmp_path) -> None:
    args = ("--out", str(tmp_path), "--courses", "1", "--duration", "0.4")
    first = run_example("sweep_from_python.py", *args)
    assert re.search(r"^course 0 fixed .*duration reached", first, flags=re.M)
    assert re.search(r"^course 0 optimized", first, flags=re.M)
    assert "| fixed | 0/1 (0 %) |" in first and "| optimized |" in first
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    assert len(lines) == 2
    assert run_example("sweep_from_python.py", *args) == first  # the same records, read back
    assert (tmp_path / "results.jsonl").read_text().splitlines() == lines  # nothing ran again


def test_public_api_lists_agree() -> None:
    """__all__, the lazy table and the TYPE_CHECKING imports name the same API (static tools need
    the literal lists; this keeps them in step)."""
    import ast

    tree = ast.parse(Path(afmpc.__file__).read_text())
    typed = {
        alias.asname or alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING"
        for sub in node.body
        if isinstance(sub, ast.ImportFrom)
        for alias in sub.names
    }
    lazy = set(afmpc._LAZY)
    errors = {name for name in afmpc.__all__ if name.endswith("Error")} - lazy
    assert typed == lazy
    assert set(afmpc.__all__) == lazy | errors | {"__version__"}
    for name in lazy:  # each lazy name lives where the table says
        assert getattr(importlib.import_module(afmpc._LAZY[name]), name) is getattr(afmpc, name)
