"""What a run's log says: touchdowns, whether they landed on a stone, planned against actual
footholds, and the success rule, each in one place (the CLI, the sweep and the tests read them
through :func:`afmpc.episode.run_walk`'s summary).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from afmpc.contact import foot_geometry
from afmpc.summary import FootholdError, PlanTracking, Touchdown
from afmpc.terrain import Terrain

#: The overlap of the line foot with a stone top that counts as standing on it [m].
MIN_OVERLAP_M = 0.01
#: The goal counts as reached when the trunk CoM is this far past the goal platform's near edge [m].
GOAL_MARGIN_M = 0.3
GOAL_REACHED = "reached the goal"
#: A contact onset is a landing, for the touchdown foot pitch, after at least this long in the air
#: [s]. A line foot bounces off its stone for 1-5 ms; swings last 47 ms or more (seed 5017 at 1.0
#: and 2.0 m/s, 2026-12-15), so the threshold sits in the gap between the two.
MIN_FLIGHT_S = 0.02


def on_stone_top(terrain: Terrain, stone: int, x: float) -> bool:
    """A foot centred at ``x`` touching ``stone`` stands on its top: it overlaps the top by at least
    MIN_OVERLAP_M (a foot on a stone's edge or side does not)."""
    if stone < 0:
        return False
    s = terrain.stones[stone]
    foot = foot_geometry()
    overlap = min(x + foot.toe_m, s.x_max) - max(x - foot.heel_m, s.x_min)
    return bool(overlap >= MIN_OVERLAP_M)


def touchdowns(log: dict[str, np.ndarray], terrain: Terrain | None = None) -> list[Touchdown]:
    """Every touchdown of the 1 kHz log, in time order: the first tick of each contact interval
    after a swing or a bounce, per foot (``on_stone`` needs the ``terrain``; without it, False)."""
    out = []
    contact = log["contact"].astype(bool)
    t = log["t"]
    for foot in range(2):
        onset = np.flatnonzero(contact[1:, foot] & ~contact[:-1, foot]) + 1
        # the first tick in the air before each onset (none for a foot that starts in the air)
        lift = np.flatnonzero(~contact[1:, foot] & contact[:-1, foot]) + 1
        before = np.searchsorted(lift, onset) - 1
        for i, k in zip(onset, before, strict=True):
            p = log["foot"][i, foot]
            stone = int(log["stone"][i, foot])
            out.append(
                Touchdown(
                    t=float(log["t"][i]),
                    foot="LR"[foot],
                    x=float(p[0]),
                    y=float(p[1]),
                    z=float(p[2]),
                    stone=stone,
                    on_stone=terrain is not None and on_stone_top(terrain, stone, float(p[0])),
                    tick=int(i),
                    flight_s=float(t[i] - t[lift[k]]) if k >= 0 else float("nan"),
                )
            )
    out.sort(key=lambda td: td.t)
    return out


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(e)))) if e.size else float("nan")


def plan_tracking(log: dict[str, np.ndarray], tds: Sequence[Touchdown]) -> PlanTracking:
    """RMS CoM error against the logged reference (``p_ref``: the WBC's body target), RMS trunk
    pitch, and the landing feet's pitch at their touchdowns (``foot_pitch`` channel). Only landings
    count for the foot pitch: touchdowns after at least MIN_FLIGHT_S in the air. A foot's first
    contact of the run and its bounces are nearly level and, counted, pulled the median down (seed
    5017 at 2.0 m/s, 2026-12-15: 9 of 22 contacts, median 0.076 rad over all, 0.24 over landings)."""
    x, p_ref = log["x"], log["p_ref"]
    landed = [td for td in tds if td.tick >= 0 and np.isfinite(td.flight_s) and td.flight_s >= MIN_FLIGHT_S]
    pitch_td = np.array([abs(log["foot_pitch"][td.tick, "LR".index(td.foot)]) for td in landed])
    return PlanTracking(
        rms_com_x_m=_rms(x[:, 3] - p_ref[:, 0]),
        rms_com_z_m=_rms(x[:, 5] - p_ref[:, 2]),
        rms_pitch_rad=_rms(x[:, 1]),
        touchdown_foot_pitch_median_rad=float(np.median(pitch_td)) if pitch_td.size else float("nan"),
        touchdown_foot_pitch_max_rad=float(np.max(pitch_td)) if pitch_td.size else float("nan"),
    )


def walk_outcome(fell: bool, reason: str, flat: bool, missed_footholds: int) -> tuple[bool, str]:
    """The success rule: on flat ground, not falling; on a course, reaching the goal (trunk past its
    near edge by GOAL_MARGIN_M with a foot on it) with every touchdown on a stone top. Returns
    (success, reason)."""
    if flat:
        return not fell, reason
    if reason == GOAL_REACHED and missed_footholds:
        return False, f"{GOAL_REACHED}, but {missed_footholds} touchdown(s) missed a stone top"
    return (not fell) and reason == GOAL_REACHED, reason


@dataclass(frozen=True)
class Landing:
    """Where and when a plan puts a swing foot down.

    Attributes:
        step: the plan step l whose swing ends here (foothold P_{l+1}).
        foot: the landing foot (0 = L, 1 = R).
        t_s: planned touchdown time [s] (the optimized mode's sim time runs with the plan's).
        x_m: planned foothold along the course [m].
        stone: stone index of the planned foothold.
        window_s: a touchdown this close in time can be this landing [s].
    """

    step: int
    foot: int
    t_s: float
    x_m: float
    stone: int
    window_s: float


def planned_landings(plan) -> list[Landing]:
    """Every swing landing of a :class:`afmpc.plan.Plan`, in step order."""
    out = []
    for step in plan.step_schedule():
        out.append(
            Landing(
                step=step.index,
                foot=1 - step.stance,
                t_s=step.t_start + step.duration,
                x_m=float(step.swing_target[0]),
                stone=int(plan.step_stone[step.index + 1]),
                # the same foot lands every two steps: half that is about one step either side
                window_s=step.duration,
            )
        )
    return out


def foothold_errors(
    landings: Sequence[Landing], touchdowns: Sequence[Touchdown], end_s: float
) -> list[FootholdError]:
    """Planned vs actual footholds, one entry per planned landing due before ``end_s``.

    A landing is matched with a touchdown of the same foot on the same stone (each touchdown at most
    once): on a stone that this foot lands on once in the plan (every stepping stone), the first
    such touchdown, whenever it came (the optimized mode resizes steps online, so touchdowns drift
    from the planned times); on a platform, where a foot lands several times, the one nearest to the
    planned time within the landing's window; failing both, a touchdown of that foot elsewhere (a
    gap, another stone) within the window. An extra touchdown (a bounce) or a skipped step thus
    does not shift the later ones.
    """
    landings_on = Counter((landing.foot, landing.stone) for landing in landings)
    used: set[int] = set()
    out = []
    for landing in landings:
        if landing.t_s > end_s:
            break
        once = landings_on[(landing.foot, landing.stone)] == 1
        best, best_key = None, None
        for same_stone in (True, False):  # then any touchdown near the planned time (a miss)
            for i, td in enumerate(touchdowns):
                if i in used or "LR".index(td.foot) != landing.foot:
                    continue
                if same_stone != (td.stone == landing.stone):
                    continue
                dt = abs(td.t - landing.t_s)
                anytime = once and same_stone  # the first touchdown on it, whenever it came
                if not anytime and dt > landing.window_s:
                    continue
                key = td.t if anytime else dt
                if best_key is None or key < best_key:
                    best, best_key = i, key
            if best is not None:
                break
        if best is None:
            out.append(FootholdError(landing.step, landing.stone, landing.x_m, None, None, False))
            continue
        used.add(best)
        td = touchdowns[best]
        out.append(
            FootholdError(
                step=landing.step,
                stone=landing.stone,
                planned_x=landing.x_m,
                actual_x=td.x,
                error_m=td.x - landing.x_m,
                on_stone=bool(td.on_stone and td.stone == landing.stone),
            )
        )
    return out


def stepping_stone_error_median(errors: Sequence[FootholdError], n_stones: int) -> float:
    """Median |foothold error| [m] over the stepping stones (platform footholds may slide); NaN
    when none was matched."""
    on_stones = [abs(e.error_m) for e in errors if e.error_m is not None and 0 < e.stone < n_stones - 1]
    return float(np.median(on_stones)) if on_stones else float("nan")
