"""Two sweeps on the same courses, run by run: which courses one crossed and the other did not.

A change is judged on courses, not on totals: 53 of 60 against 55 of 60 may be two courses lost,
or five lost and three won. :func:`paired` matches the runs of two results files (``afmpc compare``'s
``results.jsonl``) by what makes a run the same task, whatever code or settings made it (mode,
course seed or file, stone count, speed, start platform), and reduces each (mode, speed) group:
successes in each, the courses won and lost, the failures by kind, the mean speed of the
crossings and the medians of their ``plan_tracking``, and how likely a split of the courses won and
lost at least that uneven is if B changed nothing (:func:`mcnemar_p`). ``afmpc diff A B`` prints it.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

from afmpc.errors import AfmpcError
from afmpc.report import mean_of, median_of

__all__ = [
    "FAILURE_KINDS", "PairedGroup", "failure_kind", "index_runs", "mcnemar_p", "paired", "paired_table",
    "run_identity",
]

#: (text in a failed run's reason, its kind), checked in order.
FAILURE_KINDS = (
    ("missed a stone top", "off a top"),
    ("_calf_link", "calf"),
    ("_thigh_link", "thigh"),
    ("non-foot contact", "other contact"),
    ("trunk tilted", "tilted"),
    ("trunk too low", "too low"),
    ("plan failed", "no plan"),
    ("crashed", "crashed"),
    ("error", "error"),
)

#: The ``plan_tracking`` fields whose medians over the crossings a group reports.
TRACKING = ("rms_com_x_m", "rms_com_z_m", "rms_pitch_rad", "touchdown_foot_pitch_median_rad")


def failure_kind(record: Mapping[str, Any]) -> str | None:
    """A failed run's kind ("off a top", "calf", "tilted", ...; "other" if none fits); None if it
    succeeded."""
    if record.get("success"):
        return None
    reason = str(record.get("reason", ""))
    for text, kind in FAILURE_KINDS:
        if text in reason:
            return kind
    return "other"


def mcnemar_p(won: int, lost: int) -> float:
    """Exact two-sided McNemar (sign) test of a paired comparison: the probability, were each of
    the won + lost courses that changed outcome as likely to go either way, of a split at least as
    uneven as ``won`` against ``lost`` (1 when none changed). Runs of a walking robot on courses
    churn: a change that moves nothing can win 6 and lose 9 of 100 at 2.0 m/s (p = 0.61); a
    small p says the courses' split is more than that churn."""
    if won + lost == 0:
        return 1.0
    from scipy.stats import binomtest  # only here: afmpc diff's tables

    return float(binomtest(won, won + lost, 0.5).pvalue)


def run_identity(record: Mapping[str, Any]) -> tuple:
    """What makes two records runs of the same task, whatever code or settings made them."""
    platform = record.get("platform_m")
    return (
        record.get("mode"),
        record.get("seed"),
        record.get("terrain_file"),
        record.get("n_stones"),
        record.get("speed_cmd_mps"),
        None if platform is None else round(float(platform), 9),
    )


@dataclass
class PairedGroup:
    """One (mode, speed) of a paired comparison of sweeps A and B.

    Attributes:
        mode, speed_mps: the group.
        runs: the runs both sweeps have.
        successes: (A, B) crossings among them.
        won, lost: course seeds (or files) B crossed and A did not, and the reverse.
        failures: (A, B) failures by kind (:func:`failure_kind`).
        mean_speed_mps: (A, B) mean average speed of the crossings [m/s] (None: none).
        tracking: per ``plan_tracking`` field, (A, B) medians over the crossings (None: none).
        p_value: :func:`mcnemar_p` of the courses won and lost.
    """

    mode: str
    speed_mps: float
    runs: int
    successes: tuple[int, int]
    won: list
    lost: list
    failures: tuple[dict[str, int], dict[str, int]]
    mean_speed_mps: tuple[float | None, float | None]
    tracking: dict[str, tuple[float | None, float | None]]
    p_value: float = 1.0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _course(record: Mapping[str, Any]):
    return record.get("seed") if record.get("seed") is not None else record.get("terrain_file")


def paired(
    a: Iterable[Mapping[str, Any]], b: Iterable[Mapping[str, Any]], repeated: str = "error"
) -> list[PairedGroup]:
    """The (mode, speed) groups of the runs records ``a`` and ``b`` share (:func:`run_identity`),
    sorted by mode and speed. A sweep with two runs of one task (a results file resumed after a
    change of code or settings appends new runs) raises AfmpcError with ``repeated`` "error", and
    keeps the later run with "last". Raises AfmpcError when the sweeps share no run."""
    by_a, by_b = index_runs(a, "A", repeated)[0], index_runs(b, "B", repeated)[0]
    common = [k for k in by_a if k in by_b]
    if not common:
        raise AfmpcError("the two sweeps share no run (same mode, course, stone count, speed and platform)")
    groups: dict[tuple[str, float], list[tuple]] = {}
    for key in common:
        groups.setdefault((key[0], key[4]), []).append(key)
    order = sorted(groups.items(), key=lambda kv: (str(kv[0][0]), kv[0][1] if kv[0][1] is not None else -1.0))
    return [_group(mode, speed, [by_a[k] for k in keys], [by_b[k] for k in keys])
            for (mode, speed), keys in order]


def _group(mode, speed, ra: list[Mapping[str, Any]], rb: list[Mapping[str, Any]]) -> PairedGroup:
    """One group from the paired runs ra[i], rb[i]."""
    ok_a = [r for r in ra if r.get("success")]
    ok_b = [r for r in rb if r.get("success")]
    pairs = list(zip(ra, rb, strict=True))

    def tracking(ok: list, name: str) -> float | None:
        return median_of((r.get("plan_tracking") or {}).get(name) for r in ok)

    def speed_of(ok: list) -> float | None:
        return mean_of(r.get("avg_speed_mps") for r in ok)

    won = sorted((_course(y) for x, y in pairs if y.get("success") and not x.get("success")), key=str)
    lost = sorted((_course(x) for x, y in pairs if x.get("success") and not y.get("success")), key=str)
    return PairedGroup(
        mode=str(mode),
        speed_mps=float(speed) if speed is not None else float("nan"),
        runs=len(pairs),
        successes=(len(ok_a), len(ok_b)),
        won=won,
        lost=lost,
        failures=(dict(Counter(filter(None, map(failure_kind, ra)))),
                  dict(Counter(filter(None, map(failure_kind, rb))))),
        mean_speed_mps=(speed_of(ok_a), speed_of(ok_b)),
        tracking={name: (tracking(ok_a, name), tracking(ok_b, name)) for name in TRACKING},
        p_value=mcnemar_p(len(won), len(lost)),
    )


def index_runs(
    records: Iterable[Mapping[str, Any]], label: str, repeated: str = "error"
) -> tuple[dict[tuple, Mapping[str, Any]], int]:
    """A sweep's records by :func:`run_identity` (the later of two runs of one task with
    ``repeated`` "last"), and how many earlier runs that left out."""
    if repeated not in ("error", "last"):
        raise ValueError(f"repeated must be 'error' or 'last', got {repeated!r}")
    out: dict[tuple, Mapping[str, Any]] = {}
    dropped = 0
    for r in records:
        key = run_identity(r)
        if key in out:
            if repeated == "error":
                raise AfmpcError(
                    f"sweep {label} has two runs of one task ({key[0]} mode, course {_course(r)}, "
                    f"{key[4]} m/s), as a results file resumed after a change of code or settings has"
                )
            dropped += 1
        out[key] = r
    return out, dropped


def _pair(values: tuple, spec: str, scale: float = 1.0) -> str:
    def one(v):
        return "–" if v is None else f"{scale * v:{spec}}"

    return f"{one(values[0])} → {one(values[1])}"


def _kinds(counts: Mapping[str, int]) -> str:
    return ", ".join(f"{k} {n}" for k, n in sorted(counts.items(), key=lambda kv: -kv[1])) or "–"


def paired_table(groups: Sequence[PairedGroup]) -> str:
    """The groups as a Markdown table, one row per (mode, speed), A → B."""
    lines = [
        "| mode | speed | crossed A → B | won | lost | p | failures A | failures B | mean speed [m/s] "
        "| RMS height [cm] | RMS pitch [rad] | landing foot pitch [rad] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for g in groups:
        t = g.tracking
        lines.append(
            f"| {g.mode} | {g.speed_mps:g} m/s | {g.successes[0]} → {g.successes[1]} of {g.runs} "
            f"| {len(g.won)} | {len(g.lost)} | {g.p_value:.2g} "
            f"| {_kinds(g.failures[0])} | {_kinds(g.failures[1])} "
            f"| {_pair(g.mean_speed_mps, '.2f')} | {_pair(t['rms_com_z_m'], '.1f', 100.0)} "
            f"| {_pair(t['rms_pitch_rad'], '.3f')} | {_pair(t['touchdown_foot_pitch_median_rad'], '.3f')} |"
        )
    return "\n".join(lines) + "\n"
