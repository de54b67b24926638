"""The package's exceptions: one base class, so a caller (and the CLI) can catch every afmpc error.

Each message is one line that names the offending item (stone, field, option, solver) and the reason.
"""

from __future__ import annotations


class AfmpcError(Exception):
    """Base class of every error afmpc raises on purpose."""


class TerrainError(AfmpcError):
    """A terrain file or course that breaks the format or is physically impossible."""


class ConfigError(AfmpcError):
    """An option or parameter outside its allowed range."""


class IKError(AfmpcError):
    """A foot pose the leg cannot reach."""


class InfeasiblePlanError(AfmpcError):
    """A course the planner can prove it cannot cross before solving (names the stone)."""


class SolverError(AfmpcError):
    """A numerical solver (QP or NLP) that failed; carries the solver's own status."""

    def __init__(self, solver: str, status: str, detail: str = "") -> None:
        self.solver = solver
        self.status = status
        msg = f"{solver} failed: {status}"
        super().__init__(f"{msg} ({detail})" if detail else msg)
