"""Use the adaptive-frequency MPC on its own, on a hand-made horizon.

    python examples/mpc_alone.py

The robot stands with its feet 0.1 m either side of the CoM; the horizon asks it to hold still over
ten steps of different sampling times (the adaptive-frequency part: every step has its own dt).
Prints the forces the MPC plans; at rest they carry the robot's weight.
"""

from __future__ import annotations

import numpy as np

import afmpc


def main() -> None:
    config = afmpc.MpcConfig()
    k = config.horizon
    x0 = np.zeros(12)  # [roll, pitch, yaw, p_c, omega, pdot_c]
    x0[3:6] = (0.0, 0.0, 0.55)  # CoM 0.55 m above the ground
    feet = np.array([[0.0, 0.1, 0.0], [0.0, -0.1, 0.0]])  # left, right [m]
    dt = np.array([0.02, 0.03, 0.05, 0.04, 0.02, 0.03, 0.05, 0.04, 0.02, 0.03])[:k]
    horizon = afmpc.Horizon(
        dt=dt,
        contact=np.ones((k, 2), dtype=bool),  # double support throughout
        p_feet=np.broadcast_to(feet, (k, 2, 3)).copy(),
        x_ref=np.tile(x0, (k, 1)),  # stay where you are
    )
    solution = afmpc.Mpc(config).solve(x0, horizon)
    weight = config.srb.mass_kg * -config.srb.gravity[2]
    print(f"status {solution.status}, {solution.iterations} iterations, solve {solution.solve_ms:.2f} ms")
    for i, (step_dt, u) in enumerate(zip(dt, solution.U, strict=True)):
        print(f"step {i} (dt {step_dt:.2f} s): F_L = {np.round(u[0:3], 1)} N, F_R = {np.round(u[3:6], 1)} N")
    total = solution.u0[2] + solution.u0[5]
    # about the weight: the small input weight R moves a few newtons between steps of different dt
    print(f"vertical force now {total:.1f} N for a weight of {weight:.1f} N")


if __name__ == "__main__":
    main()
