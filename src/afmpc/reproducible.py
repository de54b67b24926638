"""Bit-reproducible runs: ProxQP's portable build, and one BLAS thread in the control loop.

1. ProxQP. Load its portable (SSE2) build instead of its AVX2/AVX-512 one, unless
``AFMPC_DETERMINISTIC=0`` is in the environment.
The AVX2 and AVX-512 builds of ProxQP 0.8 give results that differ in the last bit (4e-16 on the
WBC's dqdd) for the same inputs and the same call history, depending on where its internal buffers
land on the heap (the vectorized kernels' peeling depends on the 32/64-byte alignment that malloc
does not guarantee); through the closed loop this grew to 1e-8..3e-7 in the log of one seed. The
portable build is deterministic (its 16-byte SIMD alignment is always met). Measured on the recorded
QPs of a 2 s walk: the WBC's QP costs the same, the MPC's QP ~30 % more (0.69 -> 0.91 ms median, the
whole MPC ~+14 %). Reproducible results are worth more to a researcher than 0.2 ms per MPC update,
so the portable build is the default; ``AFMPC_DETERMINISTIC=0`` trades reproducibility for the
faster build. Only one ProxQP build can live in a process, so this runs when afmpc is imported,
before anything imports proxsuite.

2. BLAS. numpy's OpenBLAS gives products that differ in the last bit with its thread count
(OPENBLAS_NUM_THREADS=1 vs 2: the MPC's input differed from its first solve on). The closed loop runs
under :func:`blas_threads` (one thread: the loop's products are small, and two threads were not
faster on them).
"""

from __future__ import annotations

import importlib.util
import os
import sys
import types
import warnings
from contextlib import AbstractContextManager

from threadpoolctl import threadpool_limits

PORTABLE = "proxsuite.proxsuite_pywrap"


def select_qp_build() -> str:
    """Unless ``AFMPC_DETERMINISTIC=0``, make ``import proxsuite`` load the portable build; returns
    the name of the build that is loaded."""
    simd = os.environ.get("AFMPC_DETERMINISTIC", "1") == "0"
    if not simd and "proxsuite" not in sys.modules and importlib.util.find_spec("proxsuite") is not None:
        # proxsuite/__init__.py asks proxsuite.instructionset which build the CPU can run.
        no_simd = types.ModuleType("proxsuite.instructionset")
        no_simd.has_AVX512F = no_simd.has_AVX2 = lambda: False
        sys.modules["proxsuite.instructionset"] = no_simd
        try:
            import proxsuite  # noqa: F401
        finally:
            del sys.modules["proxsuite.instructionset"]
    loaded = getattr(sys.modules.get("proxsuite"), "_submodule", None)
    name = getattr(loaded, "__name__", "")
    if name and name != PORTABLE and not simd:
        warnings.warn(
            f"proxsuite was imported before afmpc and runs {name}: runs are not bit-reproducible",
            stacklevel=2,
        )
    return name


def blas_threads(n: int = 1) -> AbstractContextManager:
    """Pin the BLAS libraries loaded so far (numpy's and scipy's OpenBLAS) to ``n`` threads."""
    return threadpool_limits(limits=n, user_api="blas")
