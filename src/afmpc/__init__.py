"""afmpc: adaptive-frequency MPC for a bipedal robot walking fast over uneven stepping stones.

Data flows one way: terrain -> trajopt (plan) -> gait/mpc -> wbc/swing -> sim.
"""

from afmpc import reproducible

reproducible.select_qp_build()  # before mpc.py and wbc.py import proxsuite (afmpc.reproducible)

from afmpc.errors import (  # noqa: E402
    AfmpcError,
    ConfigError,
    IKError,
    InfeasiblePlanError,
    SolverError,
    TerrainError,
)

__version__ = "0.1.0"

__all__ = [
    "AfmpcError",
    "ConfigError",
    "IKError",
    "InfeasiblePlanError",
    "SolverError",
    "TerrainError",
    "__version__",
]
