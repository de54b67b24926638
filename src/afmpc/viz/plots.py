"""Tracking plots of a run (matplotlib, Agg): velocity, height and pitch, footholds, gait periods, Fig. 5."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.patches import Polygon

from afmpc.gait import KNOTS_PER_STEP
from afmpc.terrain import Terrain
from afmpc.viz.common import (
    COM_X,
    COM_Z,
    FOOT_COLORS,
    FOOT_MARKERS,
    FOOT_NAMES,
    PITCH,
    STYLE,
    VEL_X,
    Log,
    _save,
    log_time,
    step_starts,
    stone_profile,
    touchdown_ticks,
)

# --- figure helpers --------------------------------------------------------------------------------


def _legend(ax: Axes, lines: Sequence) -> None:
    """Legend in one row above the axes' top right, clear of the data and of the left title."""
    if lines:
        ax.legend(lines, [ln.get_label() for ln in lines], loc="lower right", bbox_to_anchor=(1.0, 1.0),
                  ncol=len(lines), fontsize=STYLE.legend_font_pt, frameon=False, borderaxespad=0.2,
                  handlelength=1.6, columnspacing=1.0)


def _finish(ax: Axes, title: str, twin: Axes | None = None) -> None:
    """Grid, left-aligned title and a legend over both y axes."""
    ax.grid(True, alpha=0.35)
    ax.set_title(title, loc="left", fontsize=STYLE.title_font_pt)
    lines = ax.get_legend_handles_labels()[0]
    if twin is not None:
        lines = lines + twin.get_legend_handles_labels()[0]
    _legend(ax, lines)


def _no_data(ax: Axes, what: str) -> None:
    ax.text(0.5, 0.5, f"no {what} in the log", transform=ax.transAxes, ha="center", va="center",
            color="0.4")


def _velocity_panel(ax: Axes, log: Log, planned: Mapping[str, np.ndarray] | None,
                    title: str = "CoM forward velocity") -> None:
    """Forward CoM velocity vs the command and the plan (the paper's Fig. 7)."""
    t = log_time(log)
    drawn = False
    if planned is not None and "t" in planned and "vx" in planned:
        ax.plot(planned["t"], planned["vx"], "-", color="tab:orange", lw=STYLE.planned_lw, alpha=0.8,
                label="planned")
        drawn = True
    if "v_ref" in log:
        ax.plot(t, log["v_ref"][:, 0], "--", color="k", lw=STYLE.command_lw, label="command")
        drawn = True
    if "x" in log:
        ax.plot(t, log["x"][:, VEL_X], "-", color="tab:blue", lw=STYLE.actual_lw, label="simulation")
        drawn = True
    if not drawn:
        _no_data(ax, "velocity")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("forward velocity [m/s]")
    _finish(ax, title)


def _height_pitch_panel(ax: Axes, log: Log, title: str = "CoM height and trunk pitch") -> None:
    """CoM height (left axis) and trunk pitch (right axis)."""
    t = log_time(log)
    ax.set_xlabel("time [s]")
    if "x" not in log:
        _no_data(ax, "state x")
        _finish(ax, title)
        return
    ax.plot(t, log["x"][:, COM_Z], "-", color="tab:blue", lw=STYLE.actual_lw, label="CoM height")
    if "p_ref" in log:
        ax.plot(t, log["p_ref"][:, 2], "--", color="k", lw=STYLE.command_lw, label="height command")
    ax.set_ylabel("CoM height [m]")
    twin = ax.twinx()
    twin.plot(t, np.degrees(log["x"][:, PITCH]), "-", color="tab:purple", lw=0.9, label="trunk pitch")
    twin.set_ylabel("pitch [deg]", color="tab:purple")
    twin.tick_params(axis="y", colors="tab:purple")
    _finish(ax, title, twin)


def draw_terrain(ax: Axes, terrain: Terrain) -> None:
    """Stones in side view (x-z): platforms grey-blue, stepping stones in the stone colour."""
    last = len(terrain.stones) - 1
    for i, stone in enumerate(terrain.stones):
        outline = stone_profile(stone, STYLE.stone_surface_samples, STYLE.stone_draw_depth_m)
        platform = i in (0, last)
        ax.add_patch(Polygon(outline, closed=True, lw=0.8, edgecolor=STYLE.stone_edge,
                             facecolor=STYLE.platform_rgb if platform else STYLE.stone_rgb, zorder=1))
    ax.autoscale_view()


def _footholds_panel(ax: Axes, log: Log, terrain: Terrain | None,
                     planned: Mapping[str, np.ndarray] | None,
                     title: str = "Footholds on the stones (side view)") -> None:
    """Stones, CoM path and the touchdown point of every step, in side view."""
    if terrain is not None:
        draw_terrain(ax, terrain)
    elif not any(key in log for key in ("x", "foot")) and not (planned and "footholds" in planned):
        _no_data(ax, "terrain, CoM or foot positions")
    if "x" in log:
        ax.plot(log["x"][:, COM_X], log["x"][:, COM_Z], "-", color="tab:blue", lw=STYLE.actual_lw,
                label="CoM", zorder=3)
    contact = log.get("contact", log.get("stance"))
    if "foot" in log and contact is not None:
        foot = np.asarray(log["foot"])
        for n, ticks in enumerate(touchdown_ticks(contact)):
            ax.plot(foot[ticks, n, 0], foot[ticks, n, 2], FOOT_MARKERS[n], color=FOOT_COLORS[n],
                    ms=STYLE.foothold_ms, mec="k", mew=0.5, ls="none", zorder=4,
                    label=f"{FOOT_NAMES[n]} touchdown")
    if planned is not None and "footholds" in planned:
        p = np.asarray(planned["footholds"]).reshape(-1, 3)
        ax.plot(p[:, 0], p[:, 2], "o", mfc="none", mec="k", ms=STYLE.foothold_ms + 2, mew=1.0,
                ls="none", zorder=5, label="planned foothold")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    _finish(ax, title)


def _gait_panel(ax: Axes, log: Log, title: str = "Gait periods") -> None:
    """Step period K·dt of every step (left axis) and the MPC rate 1/dt (right axis); logs older
    than the per-step sample counts lack ``step_period``: 5·dt then."""
    ax.set_xlabel("time [s]")
    if "step_dt" not in log:
        _no_data(ax, "step_dt")
        _finish(ax, title)
        return
    t = log_time(log)
    step_dt = np.asarray(log["step_dt"], dtype=float)
    starts = step_starts(log["step_index"]) if "step_index" in log else np.arange(len(step_dt))
    if "step_period" in log:
        period_s = np.asarray(log["step_period"], dtype=float)
    else:
        period_s = KNOTS_PER_STEP * step_dt
    ax.step(t, period_s, where="post", color="tab:blue", lw=STYLE.actual_lw, label="step period K·dt")
    if "step_index" in log:
        ax.plot(t[starts], period_s[starts], "o", color="tab:blue", ms=4, label="step start")
    ax.set_ylabel("step period [s]")
    twin = ax.twinx()
    with np.errstate(divide="ignore"):
        rate_hz = np.where(step_dt > 0.0, 1.0 / step_dt, np.nan)
    twin.step(t, rate_hz, where="post", color="tab:orange", lw=0.9, ls="--", label="MPC rate 1/dt")
    twin.set_ylabel("MPC rate [Hz]", color="tab:orange")
    twin.tick_params(axis="y", colors="tab:orange")
    _finish(ax, title, twin)


def _timing_summary(log: Log) -> str:
    """One line on the solvers: share of MPC solves that succeeded, mean solve times."""
    parts = []
    if "mpc_solved" in log and len(log["mpc_solved"]):
        parts.append(f"MPC solved {100.0 * np.mean(np.asarray(log['mpc_solved']) > 0.5):.1f} % of ticks")
    for key, name in (("mpc_ms", "MPC"), ("wbc_ms", "WBC")):
        if key in log and len(log[key]):
            parts.append(f"{name} mean {np.nanmean(log[key]):.2f} ms")
    return ", ".join(parts)


def height_command(log: Log) -> np.ndarray | None:
    """(T,) commanded CoM height [m]: ``z_ref``, else the reference body height, else None."""
    if "z_ref" in log:
        return np.asarray(log["z_ref"], dtype=float)
    if "p_ref" in log:
        return np.asarray(log["p_ref"], dtype=float)[:, 2]
    return None


# --- plots -----------------------------------------------------------------------------------------


def plot_height(results: Mapping[str, Log], path: str | Path,
                title: str = "CoM height command tracking") -> Path:
    """Commanded vs actual CoM height of one or more controllers, and the height error below.

    Args:
        results: controller name -> log; the command is the log's ``z_ref``, else ``p_ref[:, 2]``.
        path: PNG to write.
        title: figure title.
    """
    fig, (ax, ax_err) = plt.subplots(
        2, 1, sharex=True, figsize=(STYLE.panel_width_in, 2 * STYLE.panel_height_in + 1.0),
        gridspec_kw={"height_ratios": (2, 1)}, layout="constrained",
    )
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    command_drawn: list[np.ndarray] = []
    for k, (name, log) in enumerate(results.items()):
        color = colors[k % len(colors)]
        t = log_time(log)
        command = height_command(log)
        if command is not None:
            # one dashed command line when all controllers were given the same command
            same = any(c.shape == command.shape and np.allclose(c, command) for c in command_drawn)
            if not same:
                label = "command" if not command_drawn else f"command ({name})"
                ax.plot(t, command, "--", color="k", lw=STYLE.command_lw, label=label)
                command_drawn.append(command)
        if "x" not in log:
            continue
        z = np.asarray(log["x"])[:, COM_Z]
        ax.plot(t, z, "-", color=color, lw=STYLE.actual_lw, label=name)
        if command is not None:
            ax_err.plot(t, 1e3 * (z - command), "-", color=color, lw=STYLE.actual_lw, label=name)
    ax.set_ylabel("CoM height [m]")
    _finish(ax, title)
    ax_err.axhline(0.0, color="k", lw=0.6)
    ax_err.set_xlabel("time [s]")
    ax_err.set_ylabel("height error [mm]")
    _finish(ax_err, "Height error (actual - command)")
    return _save(fig, path)


def plot_walk(log: Log, terrain: Terrain | None, path: str | Path,
              planned: Mapping[str, np.ndarray] | None = None) -> Path:
    """Four panels of a walk: (a) forward velocity vs command and plan (Fig. 7), (b) CoM height and
    trunk pitch, (c) foot placements over the stones in side view, (d) step periods and MPC rate.

    Args:
        log: the run's log.
        terrain: the true course, drawn under the footholds; None to leave it out.
        path: PNG to write.
        planned: optional plan: ``t`` [s] and ``vx`` [m/s] (same length), ``footholds`` (K, 3) [m].
    """
    fig = plt.figure(figsize=(STYLE.panel_width_in, 4 * STYLE.panel_height_in + 1.0),
                     layout="constrained")
    ax_v, ax_h, ax_f, ax_g = fig.subplots(4, 1)
    ax_h.sharex(ax_v)
    ax_g.sharex(ax_v)
    _velocity_panel(ax_v, log, planned, title="(a) CoM forward velocity")
    _height_pitch_panel(ax_h, log, title="(b) CoM height and trunk pitch")
    _footholds_panel(ax_f, log, terrain, planned, title="(c) Footholds on the stones (side view)")
    _gait_panel(ax_g, log, title="(d) Gait periods")
    summary = _timing_summary(log)
    if summary:
        fig.suptitle(summary, fontsize=STYLE.legend_font_pt + 1)
    return _save(fig, path)


def plot_velocity(log: Log, path: str | Path, planned: Mapping[str, np.ndarray] | None = None) -> Path:
    """Forward CoM velocity vs the command and (if given) the planned ``planned["t"], ["vx"]``."""
    fig, ax = plt.subplots(figsize=STYLE.velocity_size_in, layout="constrained")
    _velocity_panel(ax, log, planned)
    return _save(fig, path)
