"""Controller timings: one MPC update (build, solve), one WBC update, and the closed loop's real-time factor.

Run from the repository root:

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_controllers.py [--reps 1000] [--out out]

What is timed:

* MPC: ``Mpc.solve`` (its own ``build_ms`` and ``solve_ms``, and the wall time of the whole call) on
  three sequences of horizons, each solved in order by one ``Mpc`` (warm-started as in the loop):
  the horizons the controller really solved while walking on flat ground with a step period that
  changes every step (replayed until ``--reps`` solves), ``--reps`` synthetic walking horizons (single
  support, step dt drawn in [0.02, 0.05] s and different at every step, a step boundary inside every
  horizon), and the double-support horizons of the height-tracking run. ``Mpc.build`` alone as well.
* WBC: ``Wbc.solve`` on the (state, stance, MPC input, target) of every tick of the walking run,
  replayed in order by a fresh ``Wbc`` until ``--reps`` updates; wall time of the call, and its own
  ``total_ms`` / ``solve_ms`` (the ProxQP part).
* Closed loop: 3 s of height tracking (``HeightReference``, 5 cm at 1 Hz, double stance) and 3 s of
  flat walking (``VelocityReference``, 1.0 m/s after a 0.2 s settle and a 1 s ramp), real-time
  factor = simulated time / wall time, and the per-tick split between the controller and MuJoCo.
* Where the time goes: parts of ``Mpc.build`` timed alone, and cProfile over the WBC and MPC replays
  (own time per update of the top functions).

Prints Markdown (the body of the ``## Controller timings`` section of BENCHMARKS.md) and, with
``--out``, writes every number to ``bench_controllers.json`` there.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # small matrices: threads only cost; before numpy

import argparse
import cProfile
import json
import platform
import pstats
import subprocess
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import proxsuite

from afmpc.controller import LocomotionController
from afmpc.dynamics import discrete_horizon_matrices
from afmpc.factory import HeightOptions, WalkOptions, flat_terrain, height_controller, policy_controller
from afmpc.gait import GaitSchedule
from afmpc.model import RobotModel
from afmpc.mpc import Horizon, Mpc
from afmpc.sim import Simulator
from afmpc.wbc import Wbc

SEED = 7
SETTLE_S = 0.2
WALK_SPEED_MPS = 1.0
WALK_DT_CYCLE_S = (0.03, 0.035, 0.025, 0.04)  # the step period changes every step
SIM_S = 3.0


# ---------------------------------------------------------------------------------------- helpers
def stats(ms: list[float] | np.ndarray) -> dict[str, float]:
    a = np.asarray(ms, float)
    return {
        "n": int(a.size),
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "mean": float(a.mean()),
        "max": float(a.max()),
    }


def _snapshot(value):
    """A deep-enough copy of one call argument (arrays, targets, dicts of arrays)."""
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, dict):
        return {k: _snapshot(v) for k, v in value.items()}
    if hasattr(value, "__dataclass_fields__"):
        return replace(value, **{f: _snapshot(getattr(value, f)) for f in value.__dataclass_fields__})
    return value


class Recorder:
    """Wraps a controller's Mpc.solve and Wbc.solve to keep copies of every call's arguments."""

    def __init__(self, ctl: LocomotionController) -> None:
        self.mpc_calls: list[tuple[np.ndarray, Horizon]] = []
        self.wbc_calls: list[tuple] = []
        mpc_solve, wbc_solve = ctl.mpc.solve, ctl.wbc.solve

        def rec_mpc(x0, horizon):
            self.mpc_calls.append((np.array(x0), _snapshot(horizon)))
            return mpc_solve(x0, horizon)

        def rec_wbc(*args, **kwargs):  # (q, v, contact, u, target, ...) as the controller calls it
            self.wbc_calls.append((_snapshot(args), _snapshot(kwargs)))
            return wbc_solve(*args, **kwargs)

        ctl.mpc.solve, ctl.wbc.solve = rec_mpc, rec_wbc


def height_run(robot: RobotModel):
    """``afmpc height``'s controller (the factory's), 5 cm at 1 Hz."""
    sim = Simulator(flat_terrain(20.0), robot)
    options = HeightOptions(amplitude_m=0.05, frequency_hz=1.0, duration_s=SIM_S, start_s=0.5)
    ctl, ref = height_controller(robot, sim.state(), options)
    return sim, ctl, ref


def walk_run(robot: RobotModel):
    """The fixed mode's controller (the factory's) with a step period that changes every step."""
    sim = Simulator(flat_terrain(20.0), robot)
    n_steps = int(SIM_S / (5 * min(WALK_DT_CYCLE_S))) + 10
    dts = [WALK_DT_CYCLE_S[i % len(WALK_DT_CYCLE_S)] for i in range(n_steps)]
    options = WalkOptions(mode="fixed", speed_mps=WALK_SPEED_MPS, settle_s=SETTLE_S, ramp_s=1.0)
    ctl = policy_controller(robot, sim.state(), options, sim.terrain, dts)
    return sim, ctl, ctl.reference


def closed_loop(make, robot: RobotModel, record: bool = False) -> dict:
    """Run SIM_S seconds; real-time factor and per-tick times. ``record``: keep the calls instead."""
    sim, ctl, _ = make(robot)
    rec = Recorder(ctl) if record else None
    n = round(SIM_S / sim.config.control_dt_s)
    ctl_ms, sim_ms, mpc_tick_ms = np.empty(n), np.empty(n), []
    fell = None
    t_start = time.perf_counter()
    for i in range(n):
        t0 = time.perf_counter()
        st = sim.state()
        tau, info = ctl.step(st)
        t1 = time.perf_counter()
        sim.step(tau)
        t2 = time.perf_counter()
        ctl_ms[i], sim_ms[i] = 1e3 * (t1 - t0), 1e3 * (t2 - t1)
        if info.mpc_solved:
            mpc_tick_ms.append(ctl_ms[i])
        reason = sim.fall_reason()
        if reason:
            fell = reason
            break
    wall = time.perf_counter() - t_start
    st = sim.state()
    k = i + 1
    out = {
        "simulated_s": st.t,
        "wall_s": wall,
        "real_time_factor": st.t / wall,
        "fell": fell,
        "controller_tick_ms": stats(ctl_ms[:k]),
        "mujoco_tick_ms": stats(sim_ms[:k]),
        "mpc_ticks_ms": stats(mpc_tick_ms),
        "ticks_over_1ms": int(np.sum(ctl_ms[:k] + sim_ms[:k] > 1.0)),
        "mpc_failures": ctl.mpc_failures,
        "wbc_failures": ctl.wbc_failures,
        "final_x": st.x.tolist(),
    }
    return (out, rec) if record else out


def synthetic_walk_horizons(n: int, seed: int) -> list[tuple[np.ndarray, Horizon]]:
    """n consecutive walking horizons: single support, a new dt every step, 1 m/s forward."""
    rng = np.random.default_rng(seed)
    n_steps = n // 5 + 4
    dts = [float(rng.uniform(0.02, 0.05))]
    while len(dts) < n_steps:
        d = float(rng.uniform(0.02, 0.05))
        if abs(d - dts[-1]) >= 0.005:
            dts.append(d)
    sched = GaitSchedule.walking(dts)
    out = []
    v = 1.0
    for i0 in range(n):
        dt, contact, t0 = sched.horizon(i0, 10)
        t_now = t0[0]
        x0 = np.zeros(12)
        x0[0:3] = rng.normal(0.0, 0.02, 3)
        x0[3:6] = [v * t_now + rng.normal(0, 0.01), rng.normal(0, 0.01), 0.55 + rng.normal(0, 0.005)]
        x0[6:9] = rng.normal(0.0, 0.1, 3)
        x0[9:12] = [v + rng.normal(0, 0.05), rng.normal(0, 0.05), rng.normal(0, 0.05)]
        t_end = t0 + dt
        x_ref = np.zeros((10, 12))
        x_ref[:, 3] = v * t_end
        x_ref[:, 5] = 0.55
        x_ref[:, 9] = v
        p_feet = np.empty((10, 2, 3))
        for k in range(10):  # stance foot under its hip at the middle of its step
            phase = sched.phase_at(t0[k] + 1e-9)
            t_mid = phase.t_step_start_s + 0.5 * phase.step.duration_s
            for foot in range(2):
                p_feet[k, foot] = [v * t_mid, 0.09 if foot == 0 else -0.09, 0.0]
        out.append((x0, Horizon(dt=dt, contact=contact, p_feet=p_feet, x_ref=x_ref)))
    return out


def replay_mpc(calls, reps: int) -> dict:
    mpc = Mpc()
    build, solve, total, iters = [], [], [], []
    fails = 0
    for i in range(reps):
        x0, hz = calls[i % len(calls)]
        t0 = time.perf_counter()
        sol = mpc.solve(x0, hz)
        total.append(1e3 * (time.perf_counter() - t0))
        build.append(sol.build_ms)
        solve.append(sol.solve_ms)
        iters.append(sol.iterations)
        fails += not sol.ok
    build_only = []
    for i in range(reps):
        x0, hz = calls[i % len(calls)]
        t0 = time.perf_counter()
        mpc.build(x0, hz)
        build_only.append(1e3 * (time.perf_counter() - t0))
    return {
        "n_z": sorted({int(hz.contact.sum()) * 5 for _, hz in calls}),
        "build_ms": stats(build),
        "solve_ms": stats(solve),
        "update_ms": stats(total),
        "build_only_ms": stats(build_only),
        "iterations": stats(iters),
        "failures": fails,
    }


def replay_wbc(robot: RobotModel, calls, reps: int) -> dict:
    wbc = Wbc(robot)
    wall, total, qp, single = [], [], [], []
    fails = 0
    for i in range(reps):
        args, kwargs = calls[i % len(calls)]
        contact = args[2]
        t0 = time.perf_counter()
        robot.update(args[0], args[1])  # as the controller does once per tick
        res = wbc.solve(*args, **kwargs)
        wall.append(1e3 * (time.perf_counter() - t0))
        total.append(getattr(res, "total_ms", np.nan))
        qp.append(res.solve_ms)
        single.append(int(contact.sum()) == 1)
        fails += not res.ok
    wall_a, single_a = np.array(wall), np.array(single)
    return {
        "update_ms": stats(wall),
        "update_single_support_ms": stats(wall_a[single_a]) if single_a.any() else None,
        "update_double_support_ms": stats(wall_a[~single_a]) if (~single_a).any() else None,
        "total_ms_reported": stats(total),
        "qp_solve_ms": stats(qp),
        "failures": fails,
    }


def profile(fn, n_updates: int, top: int = 12) -> list[dict]:
    """cProfile of fn(): the ``top`` functions by own time, per update [us] (cProfile adds overhead
    to every Python-level call, so the Python parts look somewhat bigger than they are)."""
    pr = cProfile.Profile()
    pr.enable()
    fn()
    pr.disable()
    st = pstats.Stats(pr)
    rows = []
    for (file, line, name), (_, ncalls, tottime, cumtime, _) in st.stats.items():
        label = name if file == "~" else f"{Path(file).name}:{line}({name})"
        rows.append(
            {
                "function": label,
                "calls_per_update": ncalls / n_updates,
                "own_us_per_update": 1e6 * tottime / n_updates,
                "cum_us_per_update": 1e6 * cumtime / n_updates,
            }
        )
    rows.sort(key=lambda x: -x["own_us_per_update"])
    total = sum(x["own_us_per_update"] for x in rows)
    for x in rows:
        x["share"] = x["own_us_per_update"] / total
    return rows[:top]


def mpc_build_pieces(calls, reps: int) -> dict:
    """The per-step discretization timed alone on the recorded horizons against the whole
    ``Mpc.build`` (medians [us]); the rest of the build is condensing and the cost."""
    mpc = Mpc()
    cfg = mpc.config
    t: dict[str, list[float]] = {k: [] for k in ("discrete_horizon_matrices", "whole build")}
    for i in range(reps):
        x0, hz = calls[i % len(calls)]
        x_lin = np.vstack([x0[None], hz.x_ref[:-1]])
        c = time.perf_counter
        a = c()
        discrete_horizon_matrices(x_lin[:, 2], x_lin[:, 3:6], hz.p_feet, hz.dt, cfg.srb)
        b = c()
        mpc.build(x0, hz)
        d = c()
        t["discrete_horizon_matrices"].append(b - a)
        t["whole build"].append(d - b)
    return {k: 1e6 * float(np.median(v)) for k, v in t.items()}


def machine() -> dict[str, str]:
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    date = subprocess.run(["date"], capture_output=True, text=True).stdout.strip()
    import mujoco

    return {
        "cpu": cpu,
        "cores": str(os.cpu_count()),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "proxsuite": proxsuite.__version__,
        "pinocchio": pin.__version__,
        "mujoco": mujoco.__version__,
        "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", ""),
        "date": date,
        "load_average": " ".join(f"{x:.2f}" for x in os.getloadavg()),
    }


# ---------------------------------------------------------------------------------------- report
def _row(name: str, s: dict | None) -> str:
    if not s:
        return f"| {name} | – | – | – | – |"
    return f"| {name} | {s['median']:.3f} | {s['p99']:.3f} | {s['max']:.3f} | {s['n']} |"


def markdown(r: dict) -> str:
    m = r["machine"]
    w, s, st = r["mpc_walk_recorded"], r["mpc_walk_synthetic"], r["mpc_stand_recorded"]
    wb = r["wbc"]
    lines = [
        f"Command: `OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_controllers.py` "
        f"(--reps {r['reps']}). Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, "
        f"NumPy {m['numpy']}, ProxQP {m['proxsuite']}, Pinocchio {m['pinocchio']}, MuJoCo {m['mujoco']}, "
        f"OPENBLAS_NUM_THREADS={m['OPENBLAS_NUM_THREADS']}. Date: {m['date']} "
        f"(load average at the end {m['load_average']}).",
        "",
        "| update [ms] | median | p99 | max | n |",
        "|---|---|---|---|---|",
        _row(f"MPC walking, recorded (n_z {w['n_z']}): whole solve()", w["update_ms"]),
        _row("  of which build", w["build_ms"]),
        _row("  of which ProxQP solve", w["solve_ms"]),
        _row(f"MPC walking, synthetic dt in [0.02, 0.05] (n_z {s['n_z']}): whole solve()", s["update_ms"]),
        _row("  of which build", s["build_ms"]),
        _row("  of which ProxQP solve", s["solve_ms"]),
        _row(f"MPC double support, height run (n_z {st['n_z']}): whole solve()", st["update_ms"]),
        _row("  of which build", st["build_ms"]),
        _row("  of which ProxQP solve", st["solve_ms"]),
        _row("WBC walking, recorded: whole solve()", wb["update_ms"]),
        _row("  single support ticks", wb["update_single_support_ms"]),
        _row("  double support ticks", wb["update_double_support_ms"]),
        _row("  of which ProxQP (solve_ms)", wb["qp_solve_ms"]),
        "",
        f"MPC iterations (ProxQP inner, median / max): walking recorded "
        f"{w['iterations']['median']:.0f} / {w['iterations']['max']:.0f}, synthetic "
        f"{s['iterations']['median']:.0f} / {s['iterations']['max']:.0f}, double support "
        f"{st['iterations']['median']:.0f} / {st['iterations']['max']:.0f}; failures "
        f"{w['failures']} / {s['failures']} / {st['failures']}; WBC failures {wb['failures']}.",
        "",
        "| closed loop (3 s simulated) | real-time factor | controller tick median / p99 [ms] | "
        "MPC ticks median [ms] | MuJoCo tick median [ms] | ticks > 1 ms | failures MPC / WBC |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, key in (("height tracking 5 cm, 1 Hz", "loop_height"), ("flat walking 1.0 m/s", "loop_walk")):
        c = r[key]
        lines.append(
            f"| {name}{' (fell: ' + c['fell'] + ')' if c['fell'] else ''} | {c['real_time_factor']:.2f} | "
            f"{c['controller_tick_ms']['median']:.3f} / {c['controller_tick_ms']['p99']:.3f} | "
            f"{c['mpc_ticks_ms']['median']:.3f} | {c['mujoco_tick_ms']['median']:.3f} | "
            f"{c['ticks_over_1ms']} of {c['controller_tick_ms']['n']} | "
            f"{c['mpc_failures']} / {c['wbc_failures']} |"
        )
    lines += [
        "",
        "MPC build, parts timed alone on the recorded walking horizons (medians [us]): "
        + ", ".join(f"{k} {v:.1f}" for k, v in r["mpc_build_pieces"].items())
        + ".",
    ]
    for title, key in (("WBC", "wbc_profile"), ("MPC", "mpc_profile")):
        lines += [
            "",
            f"cProfile of the {title} replay, top functions by own time [us per update]:",
            "",
            "| function | calls / update | own | cumulative | share of all own time |",
            "|---|---|---|---|---|",
        ]
        for x in r[key]:
            lines.append(
                f"| `{x['function']}` | {x['calls_per_update']:.1f} | {x['own_us_per_update']:.1f} | "
                f"{x['cum_us_per_update']:.1f} | {100 * x['share']:.0f} % |"
            )
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--reps", type=int, default=1000, help="updates per micro-benchmark (default 1000)")
    ap.add_argument("--out", type=Path, default=None, help="folder for bench_controllers.json")
    args = ap.parse_args()
    if args.reps < 10:
        ap.error("--reps must be >= 10")
    robot = RobotModel()

    r: dict = {"reps": args.reps}
    # Closed loops first (timed, no recording), then the same runs recorded for the replays.
    r["loop_height"] = closed_loop(height_run, robot)
    r["loop_walk"] = closed_loop(walk_run, robot)
    _, rec_walk = closed_loop(walk_run, robot, record=True)
    _, rec_height = closed_loop(height_run, robot, record=True)

    r["mpc_walk_recorded"] = replay_mpc(
        [c for c in rec_walk.mpc_calls if not c[1].contact.all(axis=1).any()], args.reps
    )
    r["mpc_walk_synthetic"] = replay_mpc(synthetic_walk_horizons(args.reps, SEED), args.reps)
    r["mpc_stand_recorded"] = replay_mpc(rec_height.mpc_calls, args.reps)
    r["mpc_build_pieces"] = mpc_build_pieces(
        [c for c in rec_walk.mpc_calls if not c[1].contact.all(axis=1).any()], args.reps
    )
    r["wbc"] = replay_wbc(robot, rec_walk.wbc_calls, max(args.reps, len(rec_walk.wbc_calls)))
    wbc = Wbc(robot)
    wcalls = rec_walk.wbc_calls
    n_w = min(args.reps, len(wcalls))
    r["wbc_profile"] = profile(
        lambda: [(robot.update(a[0], a[1]), wbc.solve(*a, **kw)) for a, kw in wcalls[:n_w]], n_w
    )
    mpc = Mpc()
    mcalls = [c for c in rec_walk.mpc_calls if not c[1].contact.all(axis=1).any()]
    r["mpc_profile"] = profile(
        lambda: [mpc.solve(*mcalls[i % len(mcalls)]) for i in range(args.reps)], args.reps
    )
    r["machine"] = machine()

    print(markdown(r))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "bench_controllers.json").write_text(json.dumps(r, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
