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
faster build. Only one ProxQP build can live in a process, so the choice must be made before
anything imports proxsuite: importing afmpc installs :class:`_PortableProxsuite`, an import hook
that applies it when proxsuite is first imported (by afmpc.qp or by anyone else), so that ``import
afmpc`` does not load proxsuite itself (0.1-0.3 s of a cold ``afmpc plan``, which never solves a QP;
DAQP is the default solver).

2. BLAS. numpy's OpenBLAS gives products that differ in the last bit with its thread count
(OPENBLAS_NUM_THREADS=1 vs 2: the MPC's input differed from its first solve on). The closed loop runs
under :func:`blas_threads` (one thread: the loop's products are small, and two threads were not
faster on them).
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import os
import sys
import types
import warnings
from contextlib import AbstractContextManager

PORTABLE = "proxsuite.proxsuite_pywrap"


def select_qp_build() -> str:
    """Import proxsuite, its portable build unless ``AFMPC_DETERMINISTIC=0`` (warns when another
    build was loaded before afmpc could choose); returns the name of the build that is loaded."""
    install_qp_build_hook()
    try:
        import proxsuite  # noqa: F401
    except ModuleNotFoundError:
        return ""
    return _warn_if_not_portable()


def _warn_if_not_portable() -> str:
    loaded = getattr(sys.modules.get("proxsuite"), "_submodule", None)
    name = getattr(loaded, "__name__", "")
    if name and name != PORTABLE and _portable_requested():
        warnings.warn(
            f"proxsuite was imported before afmpc and runs {name}: runs are not bit-reproducible",
            stacklevel=2,
        )
    return name


def _portable_requested() -> bool:
    return os.environ.get("AFMPC_DETERMINISTIC", "1") != "0"


class _PortableLoader(importlib.abc.Loader):
    """proxsuite's own loader, run with the instruction-set probe answering "no AVX"."""

    def __init__(self, loader: importlib.abc.Loader) -> None:
        self._loader = loader

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: types.ModuleType) -> None:
        # proxsuite/__init__.py asks proxsuite.instructionset which build the CPU can run.
        no_simd = types.ModuleType("proxsuite.instructionset")
        no_simd.has_AVX512F = no_simd.has_AVX2 = lambda: False
        sys.modules["proxsuite.instructionset"] = no_simd
        try:
            self._loader.exec_module(module)
        finally:
            del sys.modules["proxsuite.instructionset"]


class _PortableProxsuite(importlib.abc.MetaPathFinder):
    """Import hook: the first ``import proxsuite`` of the process loads its portable build."""

    def find_spec(self, name: str, path, target=None) -> importlib.machinery.ModuleSpec | None:
        # Consulted only while proxsuite is not in sys.modules (also by importlib.util.find_spec,
        # so it stays installed rather than removing itself on first use).
        if name != "proxsuite" or not _portable_requested():
            return None
        spec = importlib.machinery.PathFinder.find_spec(name, path)
        if spec is not None and spec.loader is not None:
            spec.loader = _PortableLoader(spec.loader)
        return spec


def install_qp_build_hook() -> None:
    """Make the first ``import proxsuite`` load the portable build (unless
    ``AFMPC_DETERMINISTIC=0``), without importing proxsuite now; if it is already imported, warn
    as :func:`select_qp_build` does."""
    if "proxsuite" in sys.modules:
        _warn_if_not_portable()
    elif not any(isinstance(f, _PortableProxsuite) for f in sys.meta_path):
        sys.meta_path.insert(0, _PortableProxsuite())


def blas_threads(n: int = 1) -> AbstractContextManager:
    """Pin the BLAS libraries loaded so far (numpy's and scipy's OpenBLAS) to ``n`` threads."""
    from threadpoolctl import threadpool_limits  # by the first run, not by ``import afmpc``

    return threadpool_limits(limits=n, user_api="blas")
