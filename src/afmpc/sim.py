"""MuJoCo simulation of the full multibody robot on the true stones, stepped at the control rate.

The simulator takes joint torques every control period (1 kHz) and gives the paper's feedback out:
x (12,) = [roll, pitch, yaw, p_c, omega (world), pdot_c], the 10 joint angles and rates, foot
contacts and the Pinocchio (q, v) of the same state. It also decides when the robot has fallen.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from afmpc.errors import ConfigError
from afmpc.model import FOOT_GEOMS, ROOT_JOINT, TRUNK_BODY, RobotModel, mj_to_pin, pin_to_mj
from afmpc.model import rpy_from_matrix as _rpy
from afmpc.scene import build_spec
from afmpc.terrain import Terrain
from afmpc.types import RobotState


@dataclass(frozen=True)
class SimConfig:
    """Simulation settings.

    Attributes:
        control_dt_s: period at which torques are applied and state is read [s] (1 kHz).
        physics_dt_s: MuJoCo time step [s]; must divide control_dt_s.
        fall_height_m: the robot has fallen when the trunk CoM is less than this above the stone
            top below it (or the start platform top when over a gap).
        fall_tilt_rad: ... or when the trunk's roll or pitch exceeds this.
        hold_trunk: weld the trunk to the world where it starts (for hanging tests).
    """

    control_dt_s: float = 0.001
    physics_dt_s: float = 0.0005
    fall_height_m: float = 0.30
    fall_tilt_rad: float = 0.8
    hold_trunk: bool = False

    def __post_init__(self) -> None:
        if not 0.0 < self.control_dt_s <= 0.01:
            raise ConfigError(f"control_dt_s must be in (0, 0.01] s, got {self.control_dt_s}")
        ratio = self.control_dt_s / self.physics_dt_s
        if self.physics_dt_s <= 0.0 or abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(
                f"physics_dt_s must divide control_dt_s ({self.control_dt_s}), "
                f"got {self.physics_dt_s}"
            )

    @property
    def substeps(self) -> int:
        return round(self.control_dt_s / self.physics_dt_s)


class Logger:
    """Collects named signals tick by tick; ``save`` writes them to a compressed .npz.

    Each channel is a float array that grows by doubling and is written row by row: a tick's ~20
    signals cost one assignment each instead of a new array each (30 us a tick at 1 kHz); a value
    is converted to float as ``np.array(value, dtype=float)`` would, so the arrays are the same.
    """

    def __init__(self) -> None:
        # name -> [buffer, rows written]: one dict lookup per signal (two dicts cost twice that)
        self._channels: dict[str, list] = {}

    def log(self, **signals) -> None:
        channels = self._channels
        for name, value in signals.items():
            channel = channels.get(name)
            if channel is None:
                first = np.asarray(value, dtype=float)
                channel = channels[name] = [np.empty((1024, *first.shape)), 0]
            buf, n = channel
            if n == len(buf):
                buf = channel[0] = np.concatenate([buf, np.empty_like(buf)])
            buf[n] = value
            channel[1] = n + 1

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: buf[:n].copy() for k, (buf, n) in self._channels.items()}

    def save(self, path: str | Path, **extra) -> None:
        np.savez_compressed(path, **self.arrays(), **extra)


class Simulator:
    """The robot on a terrain in MuJoCo. ``step(tau)`` advances one control period."""

    def __init__(
        self,
        terrain: Terrain,
        robot: RobotModel | None = None,
        config: SimConfig | None = None,
    ) -> None:
        self.robot = robot if robot is not None else RobotModel()
        self.terrain = terrain
        self.config = config if config is not None else SimConfig()
        spec = build_spec(terrain, self.robot.xml_path)
        spec.option.timestep = self.config.physics_dt_s
        if self.config.hold_trunk:
            weld = spec.add_equality(
                type=mujoco.mjtEq.mjEQ_WELD, name1=TRUNK_BODY, objtype=mujoco.mjtObj.mjOBJ_BODY
            )
            weld.solref = [2.0 * self.config.physics_dt_s, 1.0]
        self.model = spec.compile()
        self._substeps = self.config.substeps
        self.data = mujoco.MjData(self.model)
        m = self.model
        # Geom ids as Python ints and lookups as tuples and dicts: the contact checks run twice a
        # tick over a handful of contacts, where indexing numpy arrays costs more than the work.
        self._foot_geoms = tuple(int(m.geom(name).id) for name in FOOT_GEOMS)
        self._trunk_body = m.body(TRUNK_BODY).id
        robot_bodies = {b for b in range(m.nbody) if self._is_descendant(b, self._trunk_body)}
        self._robot_geom = tuple(bool(m.geom_bodyid[g] in robot_bodies) for g in range(m.ngeom))
        self._stone_of_geom = {int(m.geom(f"stone_{i}").id): i for i in range(len(terrain.stones))}
        self._rpy_of: tuple[bytes, np.ndarray] = (b"", np.zeros(3))  # (trunk rotation, its rpy)
        qadr = m.jnt_qposadr[m.joint(ROOT_JOINT).id]
        if qadr != 0:
            raise ValueError("the robot's root joint must be the first joint of the scene")
        self.reset()

    def _is_descendant(self, body: int, root: int) -> bool:
        while body > 0:
            if body == root:
                return True
            body = int(self.model.body_parentid[body])
        return False

    # ------------------------------------------------------------------ state
    def reset(self, q_pin: np.ndarray | None = None, v_pin: np.ndarray | None = None) -> None:
        """Put the robot in ``q_pin`` (default: standing on the start platform) at rest."""
        mujoco.mj_resetData(self.model, self.data)
        if q_pin is None:
            q_pin = self.standing_pose()
        if v_pin is None:
            v_pin = np.zeros(16)
        qpos, qvel = pin_to_mj(q_pin, v_pin)
        self.data.qpos[:17] = qpos
        self.data.qvel[:16] = qvel
        if self.config.hold_trunk:
            # Weld data: anchor (3), relative pose (3 + 4), torque scale. The relative pose is that
            # of body 2 (the world) in body 1's (the trunk's) frame, at the pose being held.
            eq = self.model.eq_data[0]
            eq[:] = 0.0
            eq[10] = 1.0
            R = np.empty(9)
            mujoco.mju_quat2Mat(R, qpos[3:7])
            R = R.reshape(3, 3)
            eq[3:6] = -R.T @ qpos[0:3]
            neg = np.empty(4)
            mujoco.mju_negQuat(neg, qpos[3:7])
            eq[6:10] = neg
        mujoco.mj_forward(self.model, self.data)

    def standing_pose(self) -> np.ndarray:
        """Nominal stance with both feet flat at ``terrain.start_foot_x`` on the start platform."""
        robot = self.robot
        start = self.terrain.start
        foot_x = self.terrain.start_foot_x
        q = robot.standing_configuration()
        robot.update(q)
        feet = robot.foot_positions()
        q[0] = foot_x - feet[:, 0].mean()
        q[2] = start.top - feet[:, 2].mean()
        return q

    def _trunk_rpy(self) -> np.ndarray:
        """Roll, pitch, yaw (3,) of the trunk's rotation now (not to be written): kept with the
        rotation it was computed from, since the fall check after a step and the next tick's
        state read the same one."""
        R = self.data.xmat[self._trunk_body].reshape(3, 3)
        key = R.tobytes()
        if key != self._rpy_of[0]:
            self._rpy_of = (key, _rpy(R))
        return self._rpy_of[1]

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def state(self) -> RobotState:
        d = self.data
        q_pin, v_pin = mj_to_pin(d.qpos[:17], d.qvel[:16])
        R = d.xmat[self._trunk_body].reshape(3, 3)
        x = np.empty(12)
        x[0:3] = self._trunk_rpy()
        x[3:6] = d.qpos[0:3]
        x[6:9] = R @ d.qvel[3:6]
        x[9:12] = d.qvel[0:3]
        contact, stone = self.foot_contacts()
        return RobotState(
            t=float(d.time),
            x=x,
            q=d.qpos[7:17].copy(),
            qd=d.qvel[6:16].copy(),
            q_pin=q_pin,
            v_pin=v_pin,
            contact=contact,
            stone=stone,
        )

    def foot_contacts(self) -> tuple[np.ndarray, tuple[int | None, int | None]]:
        """Which feet touch something, and the index of the stone each touches (None: no stone)."""
        touching = np.zeros(2, dtype=bool)
        stones: list[int | None] = [None, None]
        # the (ncon, 2) geom pairs in one read (d.contact[i] builds a struct view per contact)
        for g1, g2 in self.data.contact.geom.tolist():
            for foot, g in enumerate(self._foot_geoms):
                other = g2 if g1 == g else g1 if g2 == g else None
                if other is None:
                    continue
                touching[foot] = True
                if other in self._stone_of_geom:
                    stones[foot] = self._stone_of_geom[other]
        return touching, (stones[0], stones[1])

    def fall_reason(self) -> str | None:
        """Why the robot counts as fallen now, or None while it is up."""
        d = self.data
        cfg = self.config
        roll, pitch, _ = self._trunk_rpy()
        if max(abs(roll), abs(pitch)) > cfg.fall_tilt_rad:
            return f"trunk tilted (roll {roll:.2f}, pitch {pitch:.2f} rad)"
        p = d.qpos[0:3]
        support = self.terrain.height_at(p[0], p[1])
        if support is None:
            support = self.terrain.start.top
        if p[2] - support < cfg.fall_height_m:
            return f"trunk too low ({p[2] - support:.2f} m above the support at x = {p[0]:.2f} m)"
        robot_geoms = self._robot_geom
        for i, (g1, g2) in enumerate(d.contact.geom.tolist()):
            robot_geom = g1 if robot_geoms[g1] else g2 if robot_geoms[g2] else None
            if robot_geom is None:
                continue
            other = g2 if robot_geom == g1 else g1
            if robot_geom not in self._foot_geoms:
                part = (
                    self.model.geom(robot_geom).name
                    or self.model.body(int(self.model.geom_bodyid[robot_geom])).name
                )
                where = self.model.geom(other).name or "the floor"
                return f"non-foot contact ({part} on {where} at x = {d.contact.pos[i, 0]:.2f} m)"
            if other not in self._stone_of_geom:
                return "foot touched the floor below the stones"
        return None

    # ------------------------------------------------------------------ stepping
    def step(self, tau: np.ndarray) -> None:
        """Apply joint torques ``tau`` (10,) [N m] for one control period (clipped by MuJoCo)."""
        self.data.ctrl[:10] = tau
        # the substeps in one call (mj_step repeated nstep times, as the loop over it was)
        mujoco.mj_step(self.model, self.data, nstep=self._substeps)
