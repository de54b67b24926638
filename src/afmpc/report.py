"""The tables and figures of a sweep: per-mode success, stones, speed, foothold errors and timings
(``comparison.md/.json/.png`` of ``afmpc compare``), from the records of :mod:`afmpc.sweep`."""

from __future__ import annotations

import statistics
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from afmpc.types import MODES

#: A record's ``outcome``: the run walked (and succeeded or not), or never did and why.
WALKED, PLAN_FAILED, ERROR, CRASHED = "walked", "plan_failed", "error", "crashed"
NOT_WALKED = (PLAN_FAILED, ERROR, CRASHED)


def stepping_errors(record: Mapping[str, Any]) -> list[float]:
    """A record's foothold errors [m] on stepping stones (platform footholds are free to slide)."""
    n = record.get("stepping_stones") or 0
    return [
        f["error_m"]
        for f in record.get("footholds") or []
        if f["error_m"] is not None and 1 <= f["stone"] <= n
    ]


# ---------------------------------------------------------------------------- summary
def median_of(values: Iterable[float | None]) -> float | None:
    """Median of the values that are not None (None: none)."""
    values = [v for v in values if v is not None]
    return float(statistics.median(values)) if values else None


def mean_of(values: Iterable[float | None]) -> float | None:
    """Mean of the values that are not None (None: none)."""
    values = [v for v in values if v is not None]
    return float(statistics.fmean(values)) if values else None


def _stat(record: Mapping[str, Any], name: str, key: str) -> float | None:
    value = record.get(name)
    return value.get(key) if isinstance(value, Mapping) else None


def _fraction(record: Mapping[str, Any]) -> float:
    """Fraction of a course's stepping stones the robot reached (a course with stones)."""
    return record["stones_reached"] / record["stepping_stones"]


def summarize_mode(records: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per-mode numbers of :func:`summarize` for the records of one mode."""
    ok = [r for r in records if r["success"]]
    with_stones = [r for r in records if r.get("stepping_stones")]
    errors = [abs(e) for r in records for e in stepping_errors(r)]
    rates_min = [_stat(r, "mpc_rate_hz", "min") for r in records]
    rates_max = [_stat(r, "mpc_rate_hz", "max") for r in records]
    rates_min = [v for v in rates_min if v is not None]
    rates_max = [v for v in rates_max if v is not None]
    return {
        "courses": len(records),
        "successes": len(ok),
        "success_rate": len(ok) / len(records) if records else None,
        "plan_failures": sum(r.get("outcome") == PLAN_FAILED for r in records),
        "errors": sum(r.get("outcome") in (ERROR, CRASHED) for r in records),
        "stones_reached_fraction_mean": mean_of(_fraction(r) for r in with_stones),
        "stones_reached_total": sum(r["stones_reached"] or 0 for r in records),
        "stepping_stones_total": sum(r.get("stepping_stones") or 0 for r in records),
        "foothold_error_median_m": median_of(errors),
        "footholds_measured": len(errors),
        "avg_speed_mps_mean": mean_of(r["avg_speed_mps"] for r in ok),
        "mpc_rate_hz": {"min": min(rates_min, default=None), "max": max(rates_max, default=None)},
        "mpc_solve_ms_median": median_of(_stat(r, "mpc_solve_ms", "median") for r in records),
        "wbc_solve_ms_median": median_of(_stat(r, "wbc_solve_ms", "median") for r in records),
        "real_time_factor_median": median_of(r.get("real_time_factor") for r in records),
    }


def summarize(records: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per mode (in MODES order): runs, successes and rate, plan failures, errors (runs that never
    walked), mean fraction of stepping stones reached (over courses with stones) and the totals,
    median |foothold error| on stepping stones [m] (optimized mode) and how many, mean average speed
    of the successful runs [m/s], MPC rate range [Hz], medians of the per-run median MPC and WBC
    solve times [ms] and of the real-time factors. None where there is nothing to average."""
    records = list(records)
    return {
        mode: summarize_mode([r for r in records if r["mode"] == mode])
        for mode in MODES
        if any(r["mode"] == mode for r in records)
    }


def _fmt(value: float | None, spec: str, unit: str = "", scale: float = 1.0) -> str:
    return "–" if value is None else f"{scale * value:{spec}}{unit}"


def markdown_table(summary: Mapping[str, Mapping[str, Any]]) -> str:
    """The summary as a Markdown table, one row per mode."""
    header = (
        "mode",
        "success",
        "stones reached",
        "foothold error (median)",
        "avg speed (successes)",
        "MPC rate",
        "MPC solve (median)",
        "WBC solve (median)",
        "real-time factor",
    )
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for mode, s in summary.items():
        success = f"{s['successes']}/{s['courses']} ({_fmt(s['success_rate'], '.0f', ' %', 100)})"
        stones = (
            f"{_fmt(s['stones_reached_fraction_mean'], '.0f', ' %', 100)} "
            f"({s['stones_reached_total']}/{s['stepping_stones_total']})"
        )
        rate = s["mpc_rate_hz"]
        rate_txt = "–" if rate["min"] is None else f"{rate['min']:.0f}–{rate['max']:.0f} Hz"
        row = (
            mode,
            success,
            stones,
            _fmt(s["foothold_error_median_m"], ".1f", " mm", 1000),
            _fmt(s["avg_speed_mps_mean"], ".2f", " m/s"),
            rate_txt,
            _fmt(s["mpc_solve_ms_median"], ".2f", " ms"),
            _fmt(s["wbc_solve_ms_median"], ".3f", " ms"),
            _fmt(s["real_time_factor_median"], ".2f"),
        )
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------- figure
#: Bin width of the foothold error histogram [mm]: the scale of a stone (40-100 mm) in a few bins.
ERROR_BIN_MM = 10.0


def _error_bins(errors_mm: Sequence[float]) -> np.ndarray:
    """Bin edges ERROR_BIN_MM apart covering the errors, widened when there would be over 60."""
    lo, hi = min(errors_mm), max(errors_mm)
    width = max(ERROR_BIN_MM, (hi - lo) / 60.0)
    return np.arange(np.floor(lo / width) * width, hi + width, width)


def plot_comparison(records: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Success rate per mode (bars), fraction of stones reached per course (box and points) and the
    optimized mode's foothold errors on stepping stones (histogram); writes a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    from afmpc.viz import STYLE, save_figure

    summary = summarize(records)
    modes = list(summary)
    fig, axes = plt.subplots(1, 3, figsize=(13.0, 3.8), layout="constrained")
    colors = {"fixed": "tab:gray", "manual": "tab:orange", "optimized": "tab:blue"}
    xs = np.arange(len(modes))

    ax = axes[0]
    rates = [100.0 * (summary[m]["success_rate"] or 0.0) for m in modes]
    ax.bar(xs, rates, color=[colors[m] for m in modes])
    for x, m, r in zip(xs, modes, rates, strict=True):
        ax.text(x, r + 2.0, f"{summary[m]['successes']}/{summary[m]['courses']}", ha="center", fontsize=9)
    ax.set_ylim(0.0, 112.0)
    ax.set_ylabel("success rate [%]")
    ax.set_title("Courses crossed without a miss", loc="left", fontsize=STYLE.title_font_pt)

    ax = axes[1]
    fractions = [
        [100.0 * _fraction(r) for r in records if r["mode"] == m and r.get("stepping_stones")] for m in modes
    ]
    if any(fractions):
        ax.boxplot([f if f else [np.nan] for f in fractions], positions=xs, widths=0.5)
        jitter = np.random.default_rng(0)  # fixed: the same records draw the same figure
        for x, m, f in zip(xs, modes, fractions, strict=True):
            ax.plot(x + jitter.uniform(-0.12, 0.12, len(f)), f, "o", color=colors[m], ms=4, alpha=0.7)
    ax.set_ylim(-5.0, 105.0)
    ax.set_ylabel("stepping stones reached [%]")
    ax.set_title("Progress along each course", loc="left", fontsize=STYLE.title_font_pt)

    for ax in axes[:2]:
        ax.set_xticks(xs, modes)
        ax.grid(True, axis="y", alpha=0.35)

    ax = axes[2]
    errors = [1000.0 * e for r in records if r["mode"] == "optimized" for e in stepping_errors(r)]
    if errors:
        ax.hist(errors, bins=_error_bins(errors), color=colors["optimized"], alpha=0.85)
        ax.axvline(0.0, color="k", lw=0.8)
        median = 1000.0 * summary["optimized"]["foothold_error_median_m"]
        ax.text(
            0.02,
            0.97,
            f"{len(errors)} touchdowns\nmedian |error| {median:.1f} mm",
            transform=ax.transAxes,
            ha="left",
            va="top",
            fontsize=STYLE.legend_font_pt + 1,
        )
    else:
        ax.text(
            0.5,
            0.5,
            "no optimized footholds on stones",
            transform=ax.transAxes,
            ha="center",
            va="center",
            color="0.4",
        )
    ax.set_title("Optimized: foothold error on stepping stones", loc="left", fontsize=STYLE.title_font_pt)
    ax.set_xlabel("actual - planned foothold x [mm]")
    ax.set_ylabel("touchdowns")
    ax.yaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(True, alpha=0.35)

    return save_figure(fig, path)


#: Width of the start-platform bins of the robustness figure [m].
PLATFORM_BIN_M = 0.2


def success_by(records: Sequence[Mapping[str, Any]], field: str, bins: np.ndarray | None = None
               ) -> dict[str, list[tuple[float, int, int]]]:
    """Per mode, (value, successes, runs) grouped by a record field (``bins``: left edges of equal
    bins, each labelled by its centre)."""
    out: dict[str, dict[float, list[int]]] = {}
    for r in records:
        value = r.get(field)
        if value is None:
            continue
        if bins is not None:
            i = int(np.clip(np.searchsorted(bins, value, side="right") - 1, 0, len(bins) - 2))
            value = 0.5 * (bins[i] + bins[i + 1])
        cell = out.setdefault(r["mode"], {}).setdefault(round(float(value), 6), [0, 0])
        cell[0] += bool(r["success"])
        cell[1] += 1
    return {m: sorted((v, n_ok, n) for v, (n_ok, n) in cells.items()) for m, cells in out.items()}


def plot_robustness(records: Sequence[Mapping[str, Any]], path: str | Path) -> Path:
    """Success rate against the commanded speed and against the start platform's length (when the
    records have one), one line per mode; writes a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from afmpc.viz import STYLE, save_figure

    platforms = [r["platform_m"] for r in records if r.get("platform_m") is not None]
    panels = [("speed_cmd_mps", None, "commanded speed [m/s]")]
    if platforms:
        lo = np.floor(min(platforms) / PLATFORM_BIN_M) * PLATFORM_BIN_M
        edges = np.arange(lo, max(platforms) + PLATFORM_BIN_M, PLATFORM_BIN_M)
        panels.append(("platform_m", edges if len(edges) > 1 else None, "start platform length [m]"))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.5 * len(panels), 3.6), dpi=STYLE.dpi,
                             squeeze=False)
    for ax, (field, bins, label) in zip(axes[0], panels, strict=True):
        for mode, rows in success_by(records, field, bins).items():
            xs = [v for v, _, _ in rows]
            ax.plot(xs, [100.0 * k / n for _, k, n in rows], "o-", label=mode)
            for x, k, n in rows:
                ax.annotate(f"{k}/{n}", (x, 100.0 * k / n), textcoords="offset points", xytext=(0, 5),
                            ha="center", fontsize=7)
        ax.set_xlabel(label)
        ax.set_ylabel("success [%]")
        ax.set_ylim(-5, 110)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Robustness: success rate by speed and by run-up")
    fig.tight_layout()
    return save_figure(fig, path)
