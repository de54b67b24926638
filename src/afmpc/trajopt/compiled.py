"""The NLP's derivative blocks compiled to C, cached on disk: a faster cold ``afmpc plan``.

IPOPT spends about 40 % of a solve evaluating the NLP's functions, most of it the blocks'
Lagrangian Hessians and Jacobians (:mod:`afmpc.trajopt.blocks`), which CasADi runs in its SX
virtual machine. Each block function is small (a few dozen inputs) and the same for every course
with the same options, so it is generated as C (``casadi.CodeGenerator``), compiled once by the
system's C compiler into a shared library in the user's cache folder, and loaded with
``casadi.external``. The generated code performs the virtual machine's operations in its order
(no fast-math), so a plan comes out the same bit for bit (tests/test_trajopt_compiled.py).

Where there is no C compiler, or compiling fails, a block keeps its SX function: the planner is
slower, not different. A library is named by a hash of the function's serialisation, the CasADi
version and the compiler's command, so a changed model or option compiles anew, and written under
a temporary name and renamed, so parallel sweep workers can share the folder.

Environment: ``AFMPC_CACHE_DIR`` (default ``$XDG_CACHE_HOME/afmpc`` or ``~/.cache/afmpc``);
``CC`` (default ``cc``, then ``gcc``, ``clang``): the compiler.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca

__all__ = ["CompileReport", "cache_dir", "compile_functions", "compiler"]

#: Optimisation level of the generated code: -O1 evaluates the largest Hessian block as fast as
#: -O2 (0.79 ms per 100 calls both) and compiles in 1.9 s instead of 2.4 s; -O0 is 2x slower.
#: No contraction of a * b + c into one fused multiply-add (GCC's default on FMA machines, e.g.
#: aarch64): the virtual machine rounds the product, so must the library.
CFLAGS = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")
#: A compile taking longer than this is abandoned (the block stays in the virtual machine) [s].
COMPILE_TIMEOUT_S = 120.0


@dataclass
class CompileReport:
    """What :func:`compile_functions` did: functions loaded from the cache, compiled now, and left
    in CasADi's virtual machine (with why)."""

    loaded: int = 0
    compiled: int = 0
    interpreted: int = 0
    reasons: list[str] = field(default_factory=list)

    @property
    def summary(self) -> str:
        """One line for a plan report, e.g. 'derivatives compiled (20 cached)'."""
        if not (self.loaded or self.compiled):
            why = f" ({self.reasons[0]})" if self.reasons else ""
            return f"derivatives in CasADi's virtual machine{why}"
        parts = [f"{self.loaded} cached"] if self.loaded else []
        if self.compiled:
            parts.append(f"{self.compiled} compiled now")
        if self.interpreted:
            parts.append(f"{self.interpreted} interpreted")
        return "derivatives compiled (" + ", ".join(parts) + ")"


def cache_dir() -> Path:
    """The folder compiled blocks are kept in (see the module's docstring)."""
    root = os.environ.get("AFMPC_CACHE_DIR")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "afmpc"


def compiler() -> str | None:
    """Path of the C compiler to use, or None: ``$CC`` if set (None if it is not found), else the
    first of cc, gcc, clang found on the PATH."""
    cc = os.environ.get("CC")
    if cc is not None:
        return shutil.which(cc)
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _key(fn: ca.Function, cc: str) -> str:
    h = hashlib.sha256()
    h.update(ca.__version__.encode())
    h.update(" ".join((cc, *CFLAGS)).encode())
    h.update(fn.serialize().encode())
    return h.hexdigest()[:24]


def _build(fn: ca.Function, cc: str, folder: Path, lib: Path) -> str | None:
    """Generate and compile ``fn`` into ``lib``; None on success, else why not."""
    gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
    gen.add(fn)
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        src = Path(tmp) / f"{fn.name()}.c"
        src.write_text(gen.dump())
        out = Path(tmp) / lib.name
        try:
            run = subprocess.run(
                [cc, *CFLAGS, str(src), "-o", str(out)],
                capture_output=True,
                text=True,
                timeout=COMPILE_TIMEOUT_S,
            )
        except (OSError, subprocess.TimeoutExpired) as exc:
            return f"{Path(cc).name} failed: {exc}"
        if run.returncode != 0:
            first = (run.stderr.strip().splitlines() or ["no message"])[0]
            return f"{Path(cc).name} exited {run.returncode}: {first}"
        os.replace(out, lib)  # atomic: a parallel worker sees the whole library or none
    return None


def compile_functions(functions: list[ca.Function], report: CompileReport | None = None) -> list[ca.Function]:
    """The compiled equivalents of the SX ``functions`` (same names, inputs and outputs), each
    loaded from the cache or compiled now (in parallel, one compiler per core); a function that
    cannot be compiled is returned as it is. ``report`` (optional) is filled in."""
    report = report if report is not None else CompileReport()
    cc = compiler()
    folder = cache_dir() / "trajopt"
    if cc is None:
        report.interpreted += len(functions)
        report.reasons.append("no C compiler found (set CC)")
        return list(functions)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        report.interpreted += len(functions)
        report.reasons.append(f"cache folder {folder}: {exc.strerror}")
        return list(functions)
    libs = [folder / f"{fn.name()}_{_key(fn, cc)}.so" for fn in functions]
    missing = sorted({i for i, lib in enumerate(libs) if not lib.exists()}, key=lambda i: str(libs[i]))
    unique = {str(libs[i]): i for i in missing}  # one compile per library
    with ThreadPoolExecutor(max_workers=max(1, os.cpu_count() or 1)) as pool:
        errors = dict(
            zip(
                unique,
                pool.map(lambda i: _build(functions[i], cc, folder, libs[i]), unique.values()),
                strict=True,
            )
        )
    out = []
    for i, (fn, lib) in enumerate(zip(functions, libs, strict=True)):
        err = errors.get(str(lib))
        loaded = None
        for attempt in range(2):  # a damaged library (an interrupted copy) is compiled again once
            if err is not None:
                break
            try:
                loaded = ca.external(fn.name(), str(lib))
                break
            except RuntimeError as exc:
                lib.unlink(missing_ok=True)
                err = f"{lib.name}: {str(exc).strip().splitlines()[0]}"
                if attempt == 0:
                    err = _build(fn, cc, folder, lib)
                    missing.append(i)
        if loaded is None:
            report.interpreted += 1
            report.reasons.append(err or "not loaded")
            out.append(fn)
            continue
        out.append(loaded)
        if i in missing:
            report.compiled += 1
        else:
            report.loaded += 1
    return out
