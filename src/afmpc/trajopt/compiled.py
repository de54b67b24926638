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
``CC`` (default ``cc``, then ``gcc``, ``clang``): the compiler's command (it may carry words,
e.g. ``ccache gcc``). A block is built by one process at a time (a lock file per block, where
``fcntl`` exists); a second waits and loads what the first built. A library is checked against
the SHA-256 the manifest keeps before it is loaded (a truncated file would crash the process).
A block the compiler failed on is remembered (a ``.failed`` file beside its manifest, to delete
to retry), so a broken compiler does not cost its time on every plan.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import inspect
import os
import platform
import shlex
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
#: "-x c": the generated file is C whatever the compiler (g++ would mangle the names).
CFLAGS = ("-x", "c", "-O1", "-ffp-contract=off", "-fPIC", "-shared")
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


def compiler() -> list[str] | None:
    """The C compiler's command, or None: ``$CC`` if set and found (split into words), else the
    first of cc, gcc, clang on the PATH."""
    return _compiler()[0]


def _compiler() -> tuple[list[str] | None, str]:
    """(command or None, why None)."""
    cc = os.environ.get("CC", "").strip()
    if cc:
        words = shlex.split(cc)
        path = shutil.which(words[0])
        return ([path, *words[1:]], "") if path else (None, f"CC={cc!r} not found")
    for name in ("cc", "gcc", "clang"):
        path = shutil.which(name)
        if path:
            return [path], ""
    return None, "no C compiler found (set CC)"


@functools.cache
def _code_hash(make: Callable) -> bytes:
    """SHA-256 of the code that derives and generates a block's libraries (this module and
    ``make``'s, in a fixed order) and of CasADi's version and the machine: read once a process."""
    h = hashlib.sha256()
    for part in (ca.__version__, platform.machine()):
        h.update(part.encode() + b"\0")
    for source in sorted({__file__, inspect.getsourcefile(make) or ""}):
        h.update(Path(source).read_bytes() if source else b"")
    return h.digest()


def _key(fn: ca.Function, cc: list[str], make: Callable) -> str:
    """What the block's libraries depend on: its function, the code that derives and generates
    them, CasADi, the machine and the compiler's command."""
    h = hashlib.sha256(_code_hash(make))
    h.update(" ".join((*cc, *CFLAGS)).encode() + b"\0")
    h.update(fn.serialize().encode())
    return h.hexdigest()[:24]


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _replace_durably(src: Path | str, dst: Path) -> None:
    """Rename ``src`` to ``dst`` once its bytes are on disk (a reader sees all of it or nothing)."""
    with open(src, "rb") as f:
        os.fsync(f.fileno())
    os.replace(src, dst)


def _build(fn: ca.Function, cc: list[str], folder: Path, lib: Path) -> str | None:
    """Generate and compile ``fn`` into ``lib``; None on success, else why not."""
    gen = ca.CodeGenerator(f"{fn.name()}.c", {"with_header": False})
    gen.add(fn)
    name = Path(cc[0]).name
    try:
        with tempfile.TemporaryDirectory(dir=folder) as tmp:
            src = Path(tmp) / f"{fn.name()}.c"
            src.write_text(gen.dump())
            out = Path(tmp) / lib.name
            run = subprocess.run(
                [*cc, *CFLAGS, str(src), "-o", str(out)], capture_output=True, text=True,
                timeout=COMPILE_TIMEOUT_S,
            )
            if run.returncode != 0:
                first = (run.stderr.strip().splitlines() or ["no message"])[0]
                return f"{name} exited {run.returncode}: {first}"
            if not out.is_file():
                return f"{name} wrote no library"
            _replace_durably(out, lib)
    except subprocess.TimeoutExpired:
        return f"{name} took over {COMPILE_TIMEOUT_S:.0f} s"
    except OSError as exc:
        return f"{name}: {exc.strerror or exc}"
    return None


def _load_block(manifest: Path, name: str) -> list[Derivative] | None:
    """A block's derivatives from its manifest (kinds, sparsity, the libraries' SHA-256) and its
    libraries; None: absent, unreadable or not matching (then built again)."""
    try:
        with np.load(manifest, allow_pickle=False) as data:
            kinds = [str(k) for k in data["kinds"]]
            saved = [(data[f"{k}_rows"], data[f"{k}_cols"], str(data[f"{k}_sha256"])) for k in kinds]
        out = []
        for kind, (r, c, sha) in zip(kinds, saved, strict=True):
            lib = manifest.with_suffix(f".{kind}.so")
            if _sha(lib) != sha:
                return None
            out.append((kind, ca.external(f"{name}_{kind}", str(lib)), r, c))
        return out
    except Exception:  # any damaged or foreign file is rebuilt, not fatal
        return None


def _save_manifest(manifest: Path, derivatives: list[Derivative]) -> None:
    """Write a block's kinds, sparsity and libraries' SHA-256 (after the libraries)."""
    arrays = {"kinds": np.array([k for k, _, _, _ in derivatives])}
    for kind, _, r, c in derivatives:
        arrays[f"{kind}_rows"], arrays[f"{kind}_cols"] = np.asarray(r), np.asarray(c)
        arrays[f"{kind}_sha256"] = np.array(_sha(manifest.with_suffix(f".{kind}.so")))
    tmp = manifest.with_name(f"{manifest.name}.{os.getpid()}.tmp")  # created as any file (umask)
    with open(tmp, "wb") as f:
        np.savez(f, **arrays)
    _replace_durably(tmp, manifest)


@contextlib.contextmanager
def _locked(paths: list[Path]):
    """Hold an exclusive lock on each of ``paths`` (in sorted order: no two builders deadlock);
    nothing where ``fcntl`` is missing."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    with contextlib.ExitStack() as stack:
        for path in sorted(paths):
            f = stack.enter_context(open(path, "a"))
            fcntl.flock(f.fileno(), fcntl.LOCK_EX)
        yield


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
    cc, why = _compiler()
    folder = cache_dir() / "trajopt"
    if cc is not None:
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            cc, why = None, f"cache folder {folder}: {exc.strerror}"
    if cc is None:
        report.reasons.append(why)
        made = [make(b) for b in blocks]
        report.interpreted += sum(map(len, made))
        return made
    manifests = [folder / f"{b.name()}_{_key(b, cc, make)}.npz" for b in blocks]
    out = [_load_block(m, b.name()) for b, m in zip(blocks, manifests, strict=True)]
    todo = []
    for i, d in enumerate(out):
        if d is not None:
            continue
        marker = manifests[i].with_suffix(".failed")
        if not marker.is_file():
            todo.append(i)
        else:  # this compiler failed on this block before: not again
            with contextlib.suppress(OSError):
                report.reasons.append(f"{marker.read_text().strip()} (before; delete {marker} to retry)")
    built: set[int] = set()
    made: dict[int, list[Derivative]] = {}  # SX derivatives already made (a failed build keeps them)
    try:
        with _locked([manifests[i].with_suffix(".lock") for i in todo]):
            # another process may have built them while this one waited
            for i in todo:
                out[i] = _load_block(manifests[i], blocks[i].name())
            todo = [i for i in todo if out[i] is None]
            made = {i: make(blocks[i]) for i in todo}
            built = _build_missing(blocks, made, cc, folder, manifests, out, report)
    except OSError as exc:  # no lock file (a read-only folder): build nothing, interpret
        report.reasons.append(f"cache folder {folder}: {exc.strerror or exc}")
    for i, d in enumerate(out):
        if d is None:
            out[i] = made[i] if i in made else make(blocks[i])
            report.interpreted += len(out[i])
        elif i in built:
            report.compiled += len(d)
        else:
            report.loaded += len(d)
    return out


def _build_missing(
    blocks: list[ca.Function],
    made: dict[int, list[Derivative]],
    cc: list[str],
    folder: Path,
    manifests: list[Path],
    out: list[list[Derivative] | None],
    report: CompileReport,
) -> set[int]:
    """Compile, store and load the derivatives ``made`` of the blocks they index (into ``out``);
    returns the indices of those now loaded."""
    jobs = [(i, kind, fn) for i, derivatives in made.items() for kind, fn, _, _ in derivatives]

    def build(job: tuple[int, str, ca.Function]) -> str | None:
        i, kind, fn = job
        return _build(fn, cc, folder, manifests[i].with_suffix(f".{kind}.so"))

    with ThreadPoolExecutor(max_workers=max(1, os.cpu_count() or 1)) as pool:
        errors = list(pool.map(build, jobs))
    failed: dict[int, str] = {}
    for (i, _, _), err in zip(jobs, errors, strict=True):
        if err is not None:
            failed.setdefault(i, err)
    report.reasons += [err for err in errors if err is not None]
    built = set()
    for i in made:
        if i in failed:  # remembered: the next build of this key does not try again
            with contextlib.suppress(OSError):
                manifests[i].with_suffix(".failed").write_text(failed[i] + "\n")
            continue
        try:
            _save_manifest(manifests[i], made[i])
        except OSError as exc:
            report.reasons.append(f"{manifests[i].name}: {exc.strerror or exc}")
            continue
        out[i] = _load_block(manifests[i], blocks[i].name())
        if out[i] is None:
            report.reasons.append(f"{manifests[i].name}: compiled but not loaded")
        else:
            built.add(i)
    return built
