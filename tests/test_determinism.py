"""Issue 12 item 8: the same run twice gives a bit-identical summary and log.

Two subprocesses with different PYTHONHASHSEED and OpenBLAS thread counts: their heaps differ, which
is what made ProxQP's AVX builds round differently (see afmpc.reproducible): the runs use its portable
build (the default; AFMPC_DETERMINISTIC=0 opts out). With the AVX build this test fails (the log differs
from tick 3 on).
"""

from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

#: Summary fields that measure wall-clock time.
TIMING = {"mpc_solve_ms", "wbc_solve_ms", "real_time_factor"}
#: Log channels that measure wall-clock time.
TIMING_LOG = {"mpc_ms", "wbc_ms"}

_RUN = """
import json, sys
import numpy as np
from afmpc.episode import run_walk
from afmpc.factory import WalkOptions
import proxsuite
summary, ep = run_walk(None, WalkOptions(mode="fixed", speed_mps=1.0, duration_s=1.0))
np.savez(sys.argv[1] + ".npz", **ep.log)
d = summary.to_dict()
d["_qp_build"] = proxsuite._submodule.__name__
json.dump(d, open(sys.argv[1] + ".json", "w"))
"""


def _run(out: Path, hash_seed: str, blas_threads: str) -> tuple[dict, dict]:
    src = Path(__file__).resolve().parents[1] / "src"
    env = dict(os.environ, PYTHONHASHSEED=hash_seed, OPENBLAS_NUM_THREADS=blas_threads, MUJOCO_GL="egl")
    env.pop("AFMPC_DETERMINISTIC", None)  # the default
    env["PYTHONPATH"] = os.pathsep.join([str(src), env.get("PYTHONPATH", "")])
    subprocess.run([sys.executable, "-c", _RUN, str(out)], env=env, check=True, timeout=120)
    summary = json.loads(out.with_suffix(".json").read_text())
    with np.load(out.with_suffix(".npz")) as z:
        log = {k: z[k] for k in z.files}
    return summary, log


def test_same_run_twice_is_bit_identical(tmp_path: Path) -> None:
    s1, log1 = _run(tmp_path / "a", "1", "1")
    s2, log2 = _run(tmp_path / "b", "2", "2")
    assert s1["_qp_build"] == s2["_qp_build"] == "proxsuite.proxsuite_pywrap"
    drop = TIMING | {"_qp_build"}
    assert {k: v for k, v in s1.items() if k not in drop} == {k: v for k, v in s2.items() if k not in drop}
    assert log1.keys() == log2.keys()
    for k in log1.keys() - TIMING_LOG:
        a, b = log1[k], log2[k]
        assert a.shape == b.shape, k
        # Bitwise: the same bytes (NaN == NaN, +0 != -0).
        assert a.tobytes() == b.tobytes(), f"log[{k!r}] differs: max |a - b| = {np.nanmax(np.abs(a - b))}"


_IMPORTS = """
import sys
import afmpc
print(sorted(m for m in ("proxsuite", "scipy") if m in sys.modules))
import proxsuite  # a user's import after afmpc's: the hook picks the build
print(proxsuite._submodule.__name__)
"""


def _imports(env_extra: dict[str, str]) -> list[str]:
    src = Path(__file__).resolve().parents[1] / "src"
    env = dict(os.environ, **env_extra)
    env["PYTHONPATH"] = os.pathsep.join([str(src), env.get("PYTHONPATH", "")])
    out = subprocess.run([sys.executable, "-c", _IMPORTS], env=env, check=True, timeout=60,
                         capture_output=True, text=True)
    return out.stdout.split("\n")


def test_import_afmpc_defers_proxsuite_and_keeps_the_portable_build() -> None:
    """``import afmpc`` loads neither proxsuite nor scipy (a cold 'afmpc plan' needs neither), and a
    later ``import proxsuite`` still loads the portable build, unless AFMPC_DETERMINISTIC=0."""
    loaded, build = _imports({"AFMPC_DETERMINISTIC": "1"})[:2]
    assert loaded == "[]"
    assert build == "proxsuite.proxsuite_pywrap"
    # opting out: proxsuite picks its build itself (not the hook's portable one, on an AVX CPU)
    importlib.import_module("afmpc.qp")  # first: this process's proxsuite is the portable build
    import proxsuite.instructionset as simd

    if simd.has_AVX2() or simd.has_AVX512F():
        assert _imports({"AFMPC_DETERMINISTIC": "0"})[1] != "proxsuite.proxsuite_pywrap"
