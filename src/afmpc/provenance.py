"""What produced a result: the package version, a fingerprint of its code, the git revision, and a
digest of a configuration.

A sweep's resume key (:attr:`afmpc.sweep.CourseTask.key`) carries :func:`code_fingerprint` and a
:func:`config_digest` of the run's resolved options, so records written by other code or under
other settings are not taken for this run's: after a change the tasks run again.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np

#: The package's own files: its Python modules and the assets they read (the robot's MJCF).
PACKAGE_DIR = Path(__file__).resolve().parent
_CODE_SUFFIXES = (".py", ".xml", ".json")


def _fingerprint_files() -> str:
    h = hashlib.sha256()
    for path in sorted(p for p in PACKAGE_DIR.rglob("*") if p.suffix in _CODE_SUFFIXES and p.is_file()):
        h.update(path.relative_to(PACKAGE_DIR).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


#: Taken when the package is imported, so that it describes the code this process runs even if the
#: files change afterwards (a worker started after an edit has another fingerprint than its driver).
_FINGERPRINT = _fingerprint_files()


def code_fingerprint() -> str:
    """SHA-256 (first 16 hex digits) of every source and asset file of the package, as they were
    when this process imported it.

    Unlike the git revision it also sees uncommitted edits, and it is the same on every machine
    that runs the same code (a Ray worker with the package shipped to it computes the same value).
    """
    return _FINGERPRINT


@cache
def git_revision() -> str | None:
    """The commit of the checkout the package runs from (``+dirty`` with uncommitted changes), or
    None when it is not a git checkout (an installed wheel) or git is missing."""
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=PACKAGE_DIR, capture_output=True, text=True, timeout=5
        )
        if rev.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "."], cwd=PACKAGE_DIR, capture_output=True,
            text=True, timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return rev.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def config_digest(*configs: object) -> str:
    """SHA-256 (first 16 hex digits) of the configurations' reprs, arrays printed in full precision.

    Frozen dataclasses print every field, nested ones included, so a changed default anywhere in
    the tree changes the digest.
    """
    with np.printoptions(threshold=sys.maxsize, precision=17, floatmode="unique"):
        text = "\n".join(repr(c) for c in configs)
    return hashlib.sha256(text.encode()).hexdigest()[:16]
