"""The trajectory optimization's result: a :class:`Plan`, its ``.npz`` file, 1 kHz references, a plot.

A plan is the discrete optimum of the adaptive-frequency trajectory optimization: knots k = 0..N at
times ``t[k]``, spaced by the variable ``dt[k]`` (K_l equal ones in step l). Between knots the
controllers read it by linear interpolation (paper section II-B): :meth:`Plan.interpolate` at any
time, :meth:`Plan.resample` on a uniform grid (1 kHz for the WBC and swing control). The MPC takes
the knots themselves (same dynamics, same dt).

Conventions: ``x`` rows are the 12-D state [Theta, p_c, omega, pdot_c] of :mod:`afmpc.dynamics`;
``u[k]`` acts over [t[k], t[k+1]); ``contact[k, n] = 1`` when foot n (0 = L, 1 = R) is the stance
foot of the interval that starts at knot k (the last knot carries the foot that has just touched
down, i.e. the stance foot of the step that would follow).
"""

from __future__ import annotations

import bisect
import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from afmpc.errors import AfmpcError

if TYPE_CHECKING:
    from scipy.interpolate import BSpline

#: Keys of the .npz file, all required by :meth:`Plan.load` (report keys are prefixed "report_").
_ARRAY_KEYS = (
    "t", "dt", "x", "p_foot", "q", "u", "contact", "step_dt", "step_stance", "step_stone",
    "inertia", "gravity",
)
#: Written by :meth:`Plan.save`, optional in :meth:`Plan.load`: files from before per-step knot
#: counts have none, and every step there has :data:`afmpc.contact.KNOTS_PER_STEP` (n_intervals / S).
_KNOTS_KEY = "step_knots"
#: Optional too: files from before planned double supports swing through every step.
_SWING_KEY = "step_swing_knots"
_SCALAR_KEYS = ("mass_kg", "speed_mps", "terrain_json")
FORMAT_VERSION = 1


class PlanFileError(AfmpcError):
    """A plan file that cannot be read or lacks a field."""


@dataclass(frozen=True)
class SolverReport:
    """How the plan was solved.

    Attributes:
        solver: "ipopt".
        status: the solver's return status, e.g. "Solve_Succeeded".
        success: whether the solver reports convergence.
        iterations: solver iterations.
        solve_time_s: wall time of the solve call [s] (the NLP already built).
        build_time_s: wall time it took to build the NLP that solved [s] (paid once per gait
            layout: a cached NLP reports its original build time).
        max_violation: worst violation of a constraint or bound at the solution [SI units].
        cost: objective value at the solution.
        first_stone_speed_mps: the plan's forward speed at the touchdown on the first stepping
            stone [m/s] (nan: no stepping stone); below the command where the run-up is too short
            to reach it, and the plan accelerates over the stones.
        full_speed_stone: where the plan's speed profile reaches the command: 0 by the touchdown
            on the first stepping stone, else the stone (index into the course's stones) of the
            first foothold at or past that point, -1 never.
        derivatives: how the NLP that solved evaluated its derivative blocks, e.g. "derivatives
            compiled (20 cached)" (:mod:`afmpc.trajopt.compiled`; "": not recorded).
    """

    solver: str = "ipopt"
    status: str = "unknown"
    success: bool = False
    iterations: int = -1
    solve_time_s: float = float("nan")
    build_time_s: float = float("nan")
    max_violation: float = float("nan")
    cost: float = float("nan")
    first_stone_speed_mps: float = float("nan")
    full_speed_stone: int = -1
    derivatives: str = ""


@dataclass(frozen=True)
class StepInfo:
    """One step of the gait.

    Attributes:
        index: step number l.
        t_start: touchdown time of the stance foot [s].
        duration: stance time K_l dt_l [s] (equal to the swing time of the other foot).
        dt: the step's sampling time dt_l [s].
        n_knots: the step's sampling intervals K_l.
        stance: stance foot (0 = L, 1 = R).
        foothold: stance foot position (3,) [m].
        swing_target: where the swing foot lands at the end of the step (3,) [m].
        stone: index into the terrain's stones of the stance foothold.
    """

    index: int
    t_start: float
    duration: float
    dt: float
    n_knots: int
    stance: int
    foothold: np.ndarray
    swing_target: np.ndarray
    stone: int


@dataclass(frozen=True)
class Trajectory:
    """A plan resampled on a uniform grid: t (M,), x (M, 12), p_foot (M, 2, 3), contact (M, 2)."""

    t: np.ndarray
    x: np.ndarray
    p_foot: np.ndarray
    contact: np.ndarray


@dataclass(frozen=True, eq=False)  # arrays: compare fields explicitly
class Plan:
    """Optimal CoM trajectory, footholds, joint angles, inputs and gait periods of one course.

    Attributes:
        t: (N+1,) knot times [s], t[0] = 0.
        dt: (N,) sampling times [s]; dt[k] = t[k+1] - t[k].
        x: (N+1, 12) states [rad, m, rad/s, m/s].
        p_foot: (N+1, 2, 3) foot (sole centre) positions [m], world frame.
        q: (N+1, 10) joint angles [rad].
        u: (N, 10) inputs [N, N m]: forces and moments of :mod:`afmpc.dynamics`.
        contact: (N+1, 2) 1 = stance (see the module docstring for the last knot).
        step_dt: (S,) the dt of each step [s]; step l lasts step_knots[l] step_dt[l].
        step_stance: (S,) stance foot of each step.
        step_stone: (S+1,) stone index (into the stored terrain) of footholds P_0..P_S.
        mass_kg: model mass [kg].
        inertia: (3, 3) body-frame inertia of the model [kg m^2].
        gravity: (3,) [m/s^2].
        speed_mps: commanded speed [m/s].
        terrain_json: the course's terrain file contents (JSON).
        report: the solver's report.
        step_knots: (S,) sampling intervals of each step (None: n_intervals / S each, as in the
            plans before per-step counts).
        step_swing_knots: (S,) the intervals of each step that swing, its last ones; the ones
            before are a planned double support (None: every step swings throughout).
    """

    t: np.ndarray
    dt: np.ndarray
    x: np.ndarray
    p_foot: np.ndarray
    q: np.ndarray
    u: np.ndarray
    contact: np.ndarray
    step_dt: np.ndarray
    step_stance: np.ndarray
    step_stone: np.ndarray
    mass_kg: float
    inertia: np.ndarray
    gravity: np.ndarray
    speed_mps: float
    terrain_json: str
    report: SolverReport = field(default_factory=SolverReport)
    step_knots: np.ndarray | None = None
    step_swing_knots: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.step_knots is None:
            if self.n_intervals % self.n_steps:
                raise PlanFileError(f"{self.n_intervals} intervals do not split into {self.n_steps} steps")
            object.__setattr__(
                self, "step_knots", np.full(self.n_steps, self.n_intervals // self.n_steps, np.int64)
            )
        object.__setattr__(self, "step_knots", np.asarray(self.step_knots, np.int64))
        if self.step_knots.shape != (self.n_steps,) or int(self.step_knots.sum()) != self.n_intervals:
            raise PlanFileError(
                f"step_knots {self.step_knots.tolist()} do not add up to {self.n_intervals} intervals"
            )
        swing = self.step_knots if self.step_swing_knots is None else self.step_swing_knots
        object.__setattr__(self, "step_swing_knots", np.asarray(swing, np.int64))
        if self.step_swing_knots.shape != (self.n_steps,) or not (
            np.all(self.step_swing_knots >= 1) and np.all(self.step_swing_knots <= self.step_knots)
        ):
            raise PlanFileError(
                f"step_swing_knots {self.step_swing_knots.tolist()} must be 1..step_knots per step"
            )

    # ------------------------------------------------------------------ sizes
    @property
    def n_intervals(self) -> int:
        return int(self.dt.size)

    @property
    def n_steps(self) -> int:
        return int(self.step_dt.size)

    @property
    def step_start_knots(self) -> np.ndarray:
        """(S+1,) knot index where each step starts; the last is N, the final touchdown."""
        return np.concatenate([[0], np.cumsum(self.step_knots)]).astype(np.int64)

    @property
    def step_periods(self) -> np.ndarray:
        """(S,) step periods K_l dt_l [s]."""
        return self.step_knots * self.step_dt

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def terrain(self):
        """The stored course as a :class:`afmpc.terrain.Terrain`."""
        from afmpc.terrain import Terrain

        return Terrain.from_dict(json.loads(self.terrain_json))

    # ------------------------------------------------------------------ reading the references
    def interpolate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x_ref (12,), p_foot (2, 3), contact (2,)) at time ``t`` [s] by linear interpolation.

        Outside [0, duration] the end knot is held (the plan ends on the goal platform at speed;
        what follows is the controller's business).

        The last time's answer is kept (the tracker's body target and its foothold correction
        both ask for the plan at the same time every tick) and handed out as fresh copies.
        """
        t = float(t)
        last = self._last_interpolation
        if last.get("t") != t:
            # _values and _knot for one time, with Python's min/max for numpy's clip (~5 us each)
            times = self._knot_times
            y = self._spline_at(min(max(t, times[0]), times[-1]))
            knot = min(max(bisect.bisect_right(times, t) - 1, 0), self.n_intervals)
            last["t"], last["value"] = t, (y[:12], y[12:].reshape(2, 3), self.contact[knot])
        x, p, c = last["value"]
        return x.copy(), p.copy(), c.copy()

    @cached_property
    def _last_interpolation(self) -> dict:
        """{"t": time, "value": (x, p_foot, contact)} of the last :meth:`interpolate` (empty: none)."""
        return {}

    def resample(self, rate_hz: float = 1000.0) -> Trajectory:
        """The references on the grid 0, 1/rate, ... up to the plan's duration (inclusive)."""
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0 (got {rate_hz})")
        n = int(np.floor(self.duration * rate_hz + 1e-9)) + 1
        t = np.arange(n) / rate_hz
        x, p = self._values(t)
        return Trajectory(t=t, x=x, p_foot=p, contact=self.contact[self._knot(t)])

    @cached_property
    def _spline(self) -> BSpline:
        """Piecewise-linear interpolant (degree-1 B-spline) of [x (12), p_foot (6)] over the knots.

        Built once per plan: :meth:`states` evaluates it for a horizon, :meth:`_spline_at` (its
        arithmetic, bit for bit) for the one time of a tick. (Blending the two knots by hand is
        equal to it only to 1e-14: another order of operations.) scipy.interpolate is
        imported here, not with the module: its import (0.5-1.3 s) was most of a cold ``afmpc
        plan``, which never interpolates."""
        from scipy.interpolate import make_interp_spline

        y = np.concatenate([self.x, self.p_foot.reshape(self.t.size, 6)], axis=1)
        return make_interp_spline(self.t, y, k=1)

    @cached_property
    def _knot_times(self) -> list[float]:
        """The knot times as Python floats, the spline's knots without their repeated ends: bisect
        on them is np.searchsorted's answer for one time at a tenth of its cost."""
        return self._spline_knots[0][1:-1]

    @cached_property
    def _spline_knots(self) -> tuple[list[float], np.ndarray]:
        """The spline's knots (as Python floats, for bisect) and coefficients (n, 18)."""
        spline = self._spline
        return spline.t.tolist(), np.ascontiguousarray(spline.c)

    def _spline_at(self, t: float) -> np.ndarray:
        """The spline (18,) at one time t within the knots, as ``self._spline(t)`` gives it, bit for
        bit: the same interval (``t_l <= t < t_l+1``, the last one at the end) and the same de Boor
        arithmetic for degree 1 (scipy's ``_deBoor_D`` and ``evaluate_spline``), without the
        ~15 us of BSpline's per-call checks (the tracker reads the plan once per 1 kHz tick)."""
        knots, c = self._spline_knots
        n = len(knots) - 2  # coefficients of a degree-1 spline
        l = min(max(bisect.bisect_right(knots, t) - 1, 1), n - 1)
        xa, xb = knots[l], knots[l + 1]
        w = 1.0 / (xb - xa)
        h0 = 0.0 + w * (xb - t)  # de Boor's basis: h[0] = 0, h[0] += w (xb - t); h[1] = w (t - xa)
        h1 = w * (t - xa)
        return (c[l - 1] * h0 + 0.0) + c[l] * h1  # out = 0; out += c h0; out += c h1

    def states(self, t: np.ndarray) -> np.ndarray:
        """x_ref (len(t), 12) at times ``t`` [s], as :meth:`interpolate` gives each (the same values,
        bit for bit: one spline evaluation for all, ~1 us a time instead of ~10 us)."""
        return self._values(np.asarray(t, float))[0]

    def _values(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """x (..., 12) and p_foot (..., 2, 3) at times ``t``, the end knots held outside the plan."""
        y = self._spline(np.clip(t, self.t[0], self.t[-1]))
        return y[..., :12], y[..., 12:].reshape(*np.shape(t), 2, 3)

    def _knot(self, t: np.ndarray) -> np.ndarray:
        """Index of the knot whose contact holds at ``t``: the interval's start knot, the last knot
        from the end of the plan on (the foot that has just touched down)."""
        return np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.n_intervals)

    def step_schedule(self) -> list[StepInfo]:
        """Per step: start time, duration, dt, stance foot, foothold, swing target, stone."""
        k = self.step_start_knots
        steps = []
        for l in range(self.n_steps):
            n = int(self.step_stance[l])
            steps.append(
                StepInfo(
                    index=l,
                    t_start=float(self.t[k[l]]),
                    duration=float(self.step_periods[l]),
                    dt=float(self.step_dt[l]),
                    n_knots=int(self.step_knots[l]),
                    stance=n,
                    foothold=self.p_foot[k[l], n].copy(),
                    swing_target=self.p_foot[k[l + 1], 1 - n].copy(),
                    stone=int(self.step_stone[l]),
                )
            )
        return steps

    def footholds(self) -> np.ndarray:
        """(S+1, 3) footholds P_0..P_S: each step's stance position, then the final touchdown."""
        k = self.step_start_knots
        P = [self.p_foot[k[l], int(self.step_stance[l])] for l in range(self.n_steps)]
        P.append(self.p_foot[-1, 1 - int(self.step_stance[-1])])
        return np.array(P)

    # ------------------------------------------------------------------ file
    def save(self, path: str | Path) -> None:
        """Write the plan as an uncompressed ``.npz`` (numpy arrays and strings; no pickles)."""
        r = self.report
        np.savez(
            Path(path),
            format_version=np.int64(FORMAT_VERSION),
            **{k: np.asarray(getattr(self, k)) for k in (*_ARRAY_KEYS, _KNOTS_KEY, _SWING_KEY)},
            mass_kg=np.float64(self.mass_kg),
            speed_mps=np.float64(self.speed_mps),
            terrain_json=np.str_(self.terrain_json),
            report_solver=np.str_(r.solver),
            report_status=np.str_(r.status),
            report_success=np.bool_(r.success),
            report_iterations=np.int64(r.iterations),
            report_solve_time_s=np.float64(r.solve_time_s),
            report_build_time_s=np.float64(r.build_time_s),
            report_max_violation=np.float64(r.max_violation),
            report_cost=np.float64(r.cost),
            report_first_stone_speed_mps=np.float64(r.first_stone_speed_mps),
            report_full_speed_stone=np.int64(r.full_speed_stone),
            report_derivatives=np.str_(r.derivatives),
        )

    @classmethod
    def load(cls, path: str | Path) -> Plan:
        """Read a plan written by :meth:`save`; :class:`PlanFileError` on a bad or foreign file."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as f:
                data = {k: f[k] for k in f.files}
        except (OSError, ValueError) as exc:
            raise PlanFileError(f"plan file {str(path)!r}: cannot read ({exc})") from exc
        missing = [k for k in (*_ARRAY_KEYS, *_SCALAR_KEYS) if k not in data]
        if missing:
            raise PlanFileError(f"plan file {str(path)!r}: missing {', '.join(missing)}")
        version = int(data.get("format_version", FORMAT_VERSION))
        if version != FORMAT_VERSION:
            raise PlanFileError(
                f"plan file {str(path)!r}: format version {version}, expected {FORMAT_VERSION}"
            )

        def rep(key: str, default, kind):
            return kind(data[f"report_{key}"]) if f"report_{key}" in data else default

        report = SolverReport(
            solver=rep("solver", "ipopt", str),
            status=rep("status", "unknown", str),
            success=rep("success", False, bool),
            iterations=rep("iterations", -1, int),
            solve_time_s=rep("solve_time_s", float("nan"), float),
            build_time_s=rep("build_time_s", float("nan"), float),
            max_violation=rep("max_violation", float("nan"), float),
            cost=rep("cost", float("nan"), float),
            first_stone_speed_mps=rep("first_stone_speed_mps", float("nan"), float),
            full_speed_stone=rep("full_speed_stone", -1, int),
            derivatives=rep("derivatives", "", str),
        )
        return cls(
            **{k: np.array(data[k]) for k in _ARRAY_KEYS},
            mass_kg=float(data["mass_kg"]),
            speed_mps=float(data["speed_mps"]),
            terrain_json=str(data["terrain_json"]),
            report=report,
            step_knots=np.array(data[_KNOTS_KEY]) if _KNOTS_KEY in data else None,
            step_swing_knots=np.array(data[_SWING_KEY]) if _SWING_KEY in data else None,
        )


def plot_plan(plan: Plan, path: str | Path) -> Path:
    """Save a figure of the plan (matplotlib, Agg): CoM path and footholds over the stones (x-z),
    forward speed along the course (x-vx) and the gait period of every step."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    terrain = plan.terrain()
    P = plan.footholds()
    stance = np.concatenate([plan.step_stance, [1 - plan.step_stance[-1]]])
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), constrained_layout=True)

    ax = axes[0]
    for i, stone in enumerate(terrain.stones):
        depth = 0.15 if 0 < i < len(terrain.stones) - 1 else 0.1
        ax.add_patch(
            Rectangle((stone.x_min, stone.top - depth), stone.size_x, depth,
                      facecolor="0.75", edgecolor="0.3", lw=0.8)
        )
    ax.plot(plan.x[:, 3], plan.x[:, 5], "-", color="tab:blue", lw=1.5, label="CoM")
    for n, (name, color) in enumerate((("left", "tab:green"), ("right", "tab:red"))):
        ax.plot(plan.p_foot[:, n, 0], plan.p_foot[:, n, 2], ":", color=color, lw=0.8)
        sel = stance == n
        ax.plot(P[sel, 0], P[sel, 2], "v", color=color, ms=7, label=f"{name} foothold")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title("CoM path and footholds (planned on the nominal map) over the true stones")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper right", fontsize=8)

    ax = axes[1]
    ax.plot(plan.x[:, 3], plan.x[:, 9], ".-", color="tab:blue", label="pdot_x")
    ax.plot(plan.x[:, 3], plan.x[:, 10], ".-", color="tab:orange", lw=0.8, label="pdot_y")
    ax.axhline(plan.speed_mps, color="k", ls="--", lw=0.8, label="command")
    for stone in terrain.stepping_stones:
        ax.axvspan(stone.x_min, stone.x_max, color="0.85")
    ax.set_xlabel("CoM x [m]")
    ax.set_ylabel("velocity [m/s]")
    ax.legend(loc="lower right", fontsize=8)

    ax = axes[2]
    colors = np.where(plan.step_stance == 0, "tab:green", "tab:red")
    on_stone = [0 < s < len(terrain.stones) - 1 for s in plan.step_stone[: plan.n_steps]]
    ax.bar(np.arange(plan.n_steps), plan.step_periods, color=colors,
           edgecolor=["k" if s else "none" for s in on_stone])
    ax.set_xlabel("step (black edge: stance on a stepping stone; green L, red R)")
    ax.set_ylabel("step period K dt [s]")
    r = plan.report
    ax.set_title(f"{r.status}, {r.iterations} iterations, {r.solve_time_s:.2f} s")

    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
