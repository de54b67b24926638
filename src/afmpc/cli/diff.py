"""``afmpc diff``: two sweeps on the same courses, course by course (:mod:`afmpc.paired`)."""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "diff",
        help="compare two sweeps on the same courses, course by course",
        description=(
            "Matches the runs of two 'afmpc compare' sweeps (their results.jsonl, or the folders "
            "holding them) by task: mode, course seed or file, stone count, speed and start "
            "platform, whatever code or --set settings made them (a results file resumed after a "
            "change holds a task twice: its later run counts; runs only one sweep has are left out "
            "and counted). Prints per mode and speed the "
            "crossings in A and in B, the courses B won (crossed where A did not) and lost, p: the "
            "exact two-sided McNemar test of that split (the chance of one at least as uneven if "
            "each course that changed outcome went either way alike; outcomes churn, so a p above "
            "about 0.05 does not tell B from A), the "
            "failures by kind (off a top, calf, thigh, tilted, too low, ...), the mean speed of the "
            "crossings and the medians of their plan_tracking (RMS height, RMS pitch, landing foot "
            "pitch). A is the base, B the change."
        ),
    )
    p.add_argument("a", type=Path, metavar="A", help="the base sweep: results.jsonl or its folder")
    p.add_argument("b", type=Path, metavar="B", help="the other sweep: results.jsonl or its folder")
    p.add_argument("--json", type=Path, default=None, metavar="FILE",
                   help="also write the comparison as JSON to FILE (one object per mode and speed)")
    p.set_defaults(run=run)
    return p


def _records(path: Path, label: str) -> list[dict]:
    """A sweep's run records in file order (:func:`afmpc.sweep.read_results`)."""
    from afmpc.errors import AfmpcError
    from afmpc.sweep import read_results

    file = path / "results.jsonl" if path.is_dir() else path
    if not file.is_file():
        raise AfmpcError(f"sweep {label}: no results file at {str(file)!r}")
    records = list(read_results(file).values())
    if not records:
        raise AfmpcError(f"sweep {label}: {str(file)!r} holds no run records")
    return records


def run(args: argparse.Namespace) -> int:
    from afmpc.cli._runs import write_json
    from afmpc.paired import index_runs, paired, paired_table

    (runs_a, old_a), (runs_b, old_b) = (index_runs(_records(path, label), label, "last")
                                        for path, label in ((args.a, "A"), (args.b, "B")))
    groups = paired(runs_a.values(), runs_b.values())
    print(f"A: {args.a}\nB: {args.b}")
    for label, runs, other, old in (("A", runs_a, runs_b, old_a), ("B", runs_b, runs_a, old_b)):
        alone = sum(k not in other for k in runs)
        if alone or old:
            print(f"{label}: {alone} run(s) the other sweep does not have, left out; "
                  f"{old} earlier run(s) of a task run again later, left out")
    print()
    print(paired_table(groups))
    for g in groups:
        if g.won or g.lost:
            print(f"{g.mode} at {g.speed_mps:g} m/s: won {g.won or '-'}; lost {g.lost or '-'}")
    if args.json is not None:
        write_json(args.json, {"a": str(args.a), "b": str(args.b), "groups": [g.to_dict() for g in groups]})
        print(f"wrote {args.json}")
    return 0
