"""The NLP's derivative blocks compiled to C, cached on disk: a faster cold ``afmpc plan``.

IPOPT spends about 40 % of a solve evaluating the NLP's functions, most of it the blocks'
Lagrangian Hessians and Jacobians (:mod:`afmpc.trajopt.blocks`), which CasADi runs in its SX
virtual machine. Each block function is small (a few dozen inputs) and the same for every course
with the same options, so its derivatives are generated as C (``casadi.CodeGenerator``), compiled
once by the system's C compiler into shared libraries in the user's cache folder, and loaded with
``casadi.external``; their sparsity is kept beside them, so a later build neither differentiates
the block nor compiles. The generated code performs the virtual machine's operations in its order
(no fast-math), so a plan comes out the same bit for bit (tests/test_trajopt_compiled.py).

Where there is no C compiler, or compiling fails, a block keeps its SX function: the planner is
slower, not different. A block's files are named by a hash of its function's serialisation, the
CasADi version and the compiler's command, so a changed model or option compiles anew, and are
written under temporary names and renamed, so parallel sweep workers can share the folder.

Environment: ``AFMPC_CACHE_DIR`` (default ``$XDG_CACHE_HOME/afmpc`` or ``~/.cache/afmpc``);
``CC`` (default ``cc``, then ``gcc``, ``clang``): the compiler.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["CompileReport", "Derivative", "cache_dir", "cached_derivatives", "compiler"]

#: A block derivative: (kind, function of the block's nonzeros, their rows, their columns).
Derivative = tuple[str, ca.Function, np.ndarray, np.ndarray]

#: Optimisation level of the generated code: -O1 evaluates the largest Hessian block as fast as
#: -O2 (0.79 ms per 100 calls both) and compiles in 1.9 s instead of 2.4 s; -O0 is 2x slower.
#: No contraction of a * b + c into one fused multiply-add (GCC's default on FMA machines, e.g.
#: aarch64): the virtual machine rounds the product, so must the library.
CFLAGS = ("-O1", "-ffp-contract=off", "-fPIC", "-shared")
#: A compile taking longer than this is abandoned (the block stays in the virtual machine) [s].
COMPILE_TIMEOUT_S = 120.0


@dataclass
class CompileReport:
    """What :func:`cached_derivatives` did: derivative functions loaded from the cache, compiled
    now, and left in CasADi's virtual machine (with why)."""

    loaded: int = 0
    compiled: int = 0
    interpreted: int = 0
    reasons: list[str] = field(default_factory=list)

    @property
    def summary(self) -> str:
        """One line for a plan report, e.g. 'derivatives compiled (20 cached)'."""
        if not (self.loaded or self.compiled):
            why = f": {self.reasons[0]}" if self.reasons else ""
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


def _load_block(manifest: Path, name: str) -> list[Derivative] | None:
    """A block's derivatives from its manifest (kinds and sparsity) and libraries; None: absent or
    unreadable (then built again)."""
    try:
        with np.load(manifest, allow_pickle=False) as data:
            kinds = [str(k) for k in data["kinds"]]
            rc = [(data[f"{k}_rows"], data[f"{k}_cols"]) for k in kinds]
        return [
            (k, ca.external(f"{name}_{k}", str(manifest.with_suffix(f".{k}.so"))), r, c)
            for k, (r, c) in zip(kinds, rc, strict=True)
        ]
    except (OSError, KeyError, ValueError, RuntimeError):
        return None


def cached_derivatives(
    blocks: list[ca.Function],
    make: Callable[[ca.Function], list[Derivative]],
    report: CompileReport | None = None,
) -> list[list[Derivative]]:
    """Each block function's derivatives (``make(block)``, SX) as compiled functions: loaded from
    the cache folder with their sparsity (``make`` not called), or made and compiled now (all
    blocks' in parallel) and stored; where that fails, ``make``'s SX functions. ``report``
    (optional) is filled in."""
    report = report if report is not None else CompileReport()
    cc = compiler()
    folder = cache_dir() / "trajopt"
    if cc is not None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            report.reasons.append(f"cache folder {folder}: {exc.strerror}")
            cc = None
    elif not report.reasons:
        report.reasons.append("no C compiler found (set CC)")
    if cc is None:
        made = [make(b) for b in blocks]
        report.interpreted += sum(map(len, made))
        return made
    manifests = [folder / f"{b.name()}_{_key(b, cc)}.npz" for b in blocks]
    out = [_load_block(m, b.name()) for b, m in zip(blocks, manifests, strict=True)]
    report.loaded += sum(len(d) for d in out if d is not None)
    todo = [i for i, d in enumerate(out) if d is None]
    made = {i: make(blocks[i]) for i in todo}
    for i in todo:
        for kind, _, _, _ in made[i]:
            manifests[i].with_suffix(f".{kind}.so").unlink(missing_ok=True)
    jobs = [(i, d) for i in todo for d in made[i]]
    with ThreadPoolExecutor(max_workers=max(1, os.cpu_count() or 1)) as pool:
        errors = list(pool.map(
            lambda job: _build(job[1][1], cc, folder, manifests[job[0]].with_suffix(f".{job[1][0]}.so")), jobs
        ))
    failed = {i for (i, _), err in zip(jobs, errors, strict=True) if err is not None}
    report.reasons += [err for err in errors if err is not None]
    for i in todo:
        if i not in failed:
            _save_manifest(manifests[i], made[i])
            out[i] = _load_block(manifests[i], blocks[i].name())
        if out[i] is None:
            out[i] = made[i]
            report.interpreted += len(made[i])
            if i not in failed:
                report.reasons.append(f"{manifests[i].name}: compiled but not loaded")
        else:
            report.compiled += len(made[i])
    return out


def _save_manifest(manifest: Path, derivatives: list[Derivative]) -> None:
    """Write a block's kinds and sparsity (atomically: a reader sees all of it or nothing)."""
    arrays = {"kinds": np.array([k for k, _, _, _ in derivatives])}
    for kind, _, r, c in derivatives:
        arrays[f"{kind}_rows"], arrays[f"{kind}_cols"] = np.asarray(r), np.asarray(c)
    with tempfile.NamedTemporaryFile(dir=manifest.parent, suffix=".npz", delete=False) as tmp:
        np.savez(tmp, **arrays)
    os.replace(tmp.name, manifest)
