"""afmpc: adaptive-frequency MPC for a bipedal robot walking fast over uneven stepping stones.

Data flows one way: terrain -> trajopt (plan) -> gait/mpc -> wbc/swing -> sim.
"""

from afmpc.errors import (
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
