"""Terrain model, file format (version 1) and course generation."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest

from afmpc.errors import ConfigError, TerrainError
from afmpc.terrain import (
    START_FOOT_OFFSET_M,
    CourseParams,
    Stone,
    Terrain,
    default_course,
    generate_course,
)

# The brief's example, with a flat goal platform appended (platforms must be flat).
EXAMPLE = {
    "format": "afmpc.terrain",
    "version": 1,
    "stones": [
        {"x": 0.0, "top": 0.0, "size_x": 1.0, "size_y": 0.6, "shape": "flat"},
        {"x": 0.62, "top": 0.03, "size_x": 0.08, "size_y": 0.6, "shape": "tilted",
         "pitch": 0.1, "roll": -0.05},
        {"x": 0.85, "top": -0.02, "size_x": 0.06, "size_y": 0.6, "shape": "rounded",
         "radius": 0.08},
        {"x": 1.6, "top": 0.0, "size_x": 1.2, "size_y": 1.0, "shape": "flat"},
    ],
}

SEEDS = (0, 1, 7, 1234)
COUNTS = (0, 1, 4, 7)


# --- generated courses ----------------------------------------------------------------------------


@pytest.mark.parametrize("n_stones", COUNTS)
@pytest.mark.parametrize("seed", SEEDS)
def test_generated_course_respects_every_range(seed: int, n_stones: int) -> None:
    p = CourseParams()
    t = generate_course(seed, n_stones, p)
    assert len(t.stones) == n_stones + 2
    assert len(t.stepping_stones) == n_stones

    # Platforms: flat, at z = 0, start rear edge at -0.2 so the feet start at x = 0.
    assert t.start.shape == t.goal.shape == "flat"
    assert t.start.top == t.goal.top == 0.0
    assert t.start.x_min == pytest.approx(-0.2, abs=1e-12)
    assert t.start_foot_x == pytest.approx(0.0, abs=1e-12)
    assert t.start.size_x == p.start_length_m
    assert t.goal.size_x == p.goal_length_m
    assert t.start.x_max - t.start_foot_x == pytest.approx(1.4)

    for s in t.stepping_stones:
        assert s.shape in p.shapes
        assert p.size_x_min_m <= s.size_x <= p.size_x_max_m
        assert s.size_y == p.size_y_m
        assert abs(s.top - t.start.top) <= p.height_perturbation_m
        assert s.y == 0.0
        if s.shape == "tilted":
            assert abs(s.pitch) <= p.tilt_max_rad and abs(s.roll) <= p.tilt_max_rad
        else:
            assert s.pitch == s.roll == 0.0
        if s.shape == "rounded":
            assert s.radius is not None
            assert max(p.radius_min_m, s.size_x / 2) <= s.radius <= p.radius_max_m
        else:
            assert s.radius is None

    # Centre-to-centre distances, with each platform edge standing for a virtual nominal stone
    # half a nominal stone inside it.
    half_nominal = 0.5 * p.nominal_size_x_m
    centres = [t.start.x_max - half_nominal, *(s.x for s in t.stepping_stones),
               t.goal.x_min + half_nominal]
    for d in np.diff(centres):
        assert p.distance_min_m - 1e-12 <= d <= p.distance_max_m + 1e-12

    for prev, cur in zip(t.stones, t.stones[1:], strict=False):
        assert cur.x > prev.x
        assert cur.x_min > prev.x_max  # strictly apart: a real gap before every stone


def test_same_seed_same_course_different_seeds_differ() -> None:
    assert generate_course(3, 6) == generate_course(3, 6)
    assert generate_course(3, 6).to_dict() == generate_course(3, 6).to_dict()
    courses = {generate_course(seed, 6) for seed in range(5)}
    assert len(courses) == 5


def test_generated_courses_use_all_shapes_and_the_whole_height_range() -> None:
    stones = [s for seed in range(20) for s in generate_course(seed, 7).stepping_stones]
    assert {s.shape for s in stones} == {"flat", "tilted", "rounded"}
    tops = [s.top for s in stones]
    # 140 uniform draws in ±0.05 reach well into both ends of the range
    assert min(tops) < -0.04 and max(tops) > 0.04


def test_shapes_param_restricts_shapes() -> None:
    t = generate_course(0, 7, CourseParams(shapes=("rounded",)))
    assert {s.shape for s in t.stepping_stones} == {"rounded"}


def test_default_course_is_a_valid_six_stone_course() -> None:
    t = default_course()
    assert len(t.stepping_stones) == 6
    assert Terrain.from_dict(t.to_dict()) == t


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"distance_max_m": 0.1}, "distance_max_m"),
        ({"size_x_min_m": -0.01}, "size_x_min_m"),
        ({"size_x_max_m": 0.16, "radius_min_m": 0.1}, "distance_min_m"),  # could overlap
        ({"nominal_size_x_m": 0.25}, "nominal_size_x_m"),  # a stone could reach a platform
        ({"radius_min_m": 0.03}, "radius_min_m"),
        ({"tilt_max_rad": 0.7}, "tilt_max_rad"),
        ({"shapes": ("flat", "spiky")}, "shapes"),
        ({"shapes": ()}, "shapes"),
        ({"height_perturbation_m": math.nan}, "height_perturbation_m"),
        ({"start_length_m": 0.3}, "start_length_m"),
    ],
)
def test_bad_course_params_are_rejected(kwargs: dict, field: str) -> None:
    with pytest.raises(ConfigError, match=f"'{field}'"):
        CourseParams(**kwargs)


def test_bad_stone_count_is_rejected() -> None:
    with pytest.raises(ConfigError, match="'n_stones'"):
        generate_course(0, -1)


# --- file format ----------------------------------------------------------------------------------


def test_json_round_trip_is_exact(tmp_path: Path) -> None:
    for t in (generate_course(11, 7), Terrain.from_dict(EXAMPLE)):
        path = tmp_path / "course.json"
        t.save(path)
        loaded = Terrain.load(path)
        assert loaded == t
        assert loaded.to_dict() == t.to_dict()
        # bit-exact floats, not merely approximately equal ones
        assert json.dumps(loaded.to_dict()) == json.dumps(t.to_dict())
    assert Terrain.from_dict(EXAMPLE).to_dict() == EXAMPLE


def test_optional_y_is_read_and_written() -> None:
    d = copy.deepcopy(EXAMPLE)
    d["stones"][1]["y"] = 0.05
    t = Terrain.from_dict(d)
    assert t.stones[1].y == 0.05 and t.stones[2].y == 0.0
    assert t.to_dict() == d


def _mutated(path: list, value: object) -> dict:
    """EXAMPLE with one entry set (value ``...`` deletes it)."""
    d = copy.deepcopy(EXAMPLE)
    target = d
    for key in path[:-1]:
        target = target[key]
    if value is ...:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return d


BAD_FILES = [
    # (id, file dict, strings the message must contain)
    ("wrong-format", _mutated(["format"], "afmpc.map"), ["'format'", "afmpc.terrain"]),
    ("wrong-version", _mutated(["version"], 2), ["'version'"]),
    ("version-string", _mutated(["version"], "1"), ["'version'"]),
    ("version-float", _mutated(["version"], 1.0), ["'version'"]),
    ("version-bool", _mutated(["version"], True), ["'version'"]),
    ("missing-version", _mutated(["version"], ...), ["'version'", "missing"]),
    ("unknown-top-key", {**EXAMPLE, "units": "m"}, ["'units'"]),
    ("stones-not-list", _mutated(["stones"], {"x": 0}), ["'stones'", "list"]),
    ("one-stone", _mutated(["stones"], EXAMPLE["stones"][:1]), ["'stones'", "at least 2"]),
    ("stone-not-object", _mutated(["stones", 2], [0.85]), ["stone 2", "object"]),
    ("missing-field", _mutated(["stones", 1, "top"], ...), ["stone 1", "'top'", "missing"]),
    ("missing-shape", _mutated(["stones", 2, "shape"], ...), ["stone 2", "'shape'", "missing"]),
    ("wrong-type", _mutated(["stones", 2, "x"], "0.85"), ["stone 2", "'x'", "number"]),
    ("bool-type", _mutated(["stones", 1, "size_y"], True), ["stone 1", "'size_y'", "number"]),
    ("null-type", _mutated(["stones", 1, "pitch"], None), ["stone 1", "'pitch'", "number"]),
    ("shape-type", _mutated(["stones", 1, "shape"], 3), ["stone 1", "'shape'", "string"]),
    ("nan", _mutated(["stones", 1, "top"], math.nan), ["stone 1", "'top'", "finite"]),
    ("inf", _mutated(["stones", 2, "size_x"], math.inf), ["stone 2", "'size_x'", "finite"]),
    ("nan-radius", _mutated(["stones", 2, "radius"], math.nan), ["stone 2", "'radius'", "finite"]),
    ("negative-size", _mutated(["stones", 1, "size_x"], -0.1), ["stone 1", "'size_x'", "> 0"]),
    ("zero-size", _mutated(["stones", 2, "size_y"], 0), ["stone 2", "'size_y'", "> 0"]),
    ("unknown-shape", _mutated(["stones", 1, "shape"], "spiky"), ["stone 1", "'shape'", "spiky"]),
    ("unknown-key", _mutated(["stones", 1, "colour"], 1.0), ["stone 1", "'colour'"]),
    ("key-of-other-shape", _mutated(["stones", 1, "radius"], 0.1), ["stone 1", "'radius'"]),
    ("tilt-on-flat", _mutated(["stones", 0, "pitch"], 0.0), ["stone 0", "'pitch'"]),
    ("no-radius", _mutated(["stones", 2, "radius"], ...), ["stone 2", "'radius'", "missing"]),
    ("small-radius", _mutated(["stones", 2, "radius"], 0.029), ["stone 2", "'radius'", "size_x/2"]),
    ("big-pitch", _mutated(["stones", 1, "pitch"], 0.6), ["stone 1", "'pitch'", "0.5"]),
    ("big-roll", _mutated(["stones", 1, "roll"], -0.51), ["stone 1", "'roll'", "0.5"]),
    ("overlap", _mutated(["stones", 2, "x"], 0.67), ["stone 2", "'x'", "overlaps stone 1"]),
    ("not-increasing", _mutated(["stones", 2, "x"], 0.5), ["stone 2", "'x'", "increasing"]),
    ("start-not-flat", _mutated(["stones", 0], {**EXAMPLE["stones"][0], "shape": "tilted"}),
     ["stone 0", "'shape'", "start platform"]),
    ("goal-not-flat", _mutated(["stones", 3], {**EXAMPLE["stones"][3], "shape": "rounded",
                                               "radius": 1.0}),
     ["stone 3", "'shape'", "goal platform"]),
    ("start-too-short", _mutated(["stones", 0, "size_x"], 0.3),
     ["stone 0", "'size_x'", "start platform"]),
]


@pytest.mark.parametrize(("d", "needles"), [case[1:] for case in BAD_FILES],
                         ids=[case[0] for case in BAD_FILES])
def test_bad_file_is_rejected_with_a_one_line_message(d: dict, needles: list[str]) -> None:
    with pytest.raises(TerrainError) as info:
        Terrain.from_dict(d)
    message = str(info.value)
    assert "\n" not in message
    for needle in needles:
        assert needle in message, f"{needle!r} not in {message!r}"


def test_bad_file_on_disk_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "broken.json"
    path.write_text('{"format": "afmpc.terrain", "version": 1, "stones": [', encoding="utf-8")
    with pytest.raises(TerrainError, match="not valid JSON"):
        Terrain.load(path)
    # JSON's NaN literal parses in Python: it must still be caught, by stone and field
    path.write_text(json.dumps(EXAMPLE).replace('"top": 0.03', '"top": NaN'), encoding="utf-8")
    with pytest.raises(TerrainError, match=r"stone 1: 'top' must be finite"):
        Terrain.load(path)
    with pytest.raises(TerrainError, match="cannot read"):
        Terrain.load(tmp_path / "missing.json")


def test_direct_construction_is_validated_too() -> None:
    good = Terrain.from_dict(EXAMPLE).stones
    bad = Stone(x=0.62, top=0.0, size_x=0.08, size_y=0.6, shape="rounded")
    with pytest.raises(TerrainError, match=r"stone 1: 'radius' is required"):
        Terrain((good[0], bad, good[3]))


# --- geometry -------------------------------------------------------------------------------------


def _flat() -> Stone:
    return Stone(x=1.0, top=0.02, size_x=0.08, size_y=0.6, shape="flat", y=0.1)


def _tilted(pitch: float, roll: float) -> Stone:
    return Stone(x=1.0, top=0.02, size_x=0.08, size_y=0.6, shape="tilted", y=0.1,
                 pitch=pitch, roll=roll)


def _rounded(radius: float = 0.1) -> Stone:
    return Stone(x=1.0, top=0.02, size_x=0.08, size_y=0.6, shape="rounded", y=0.1, radius=radius)


def test_flat_height_and_normal() -> None:
    s = _flat()
    for x, y in [(1.0, 0.1), (0.97, -0.1), (1.039, 0.39)]:
        assert s.height_at(x, y) == 0.02
        np.testing.assert_array_equal(s.normal_at(x, y), [0.0, 0.0, 1.0])
    assert (s.x_min, s.x_max) == pytest.approx((0.96, 1.04))


def test_tilted_sign_conventions() -> None:
    p, r = 0.1, 0.2
    pitched = _tilted(p, 0.0)
    # positive pitch: the top slopes down towards +x
    assert pitched.height_at(1.03, 0.1) == pytest.approx(0.02 - math.tan(p) * 0.03, abs=1e-15)
    assert pitched.height_at(1.03, 0.1) < pitched.top < pitched.height_at(0.97, 0.1)
    np.testing.assert_allclose(pitched.normal_at(1.0, 0.1), [math.sin(p), 0, math.cos(p)])
    rolled = _tilted(0.0, r)
    # positive roll: the top rises towards +y
    assert rolled.height_at(1.0, 0.3) == pytest.approx(0.02 + math.tan(r) * 0.2, abs=1e-15)
    np.testing.assert_allclose(rolled.normal_at(1.0, 0.1), [0, -math.sin(r), math.cos(r)])
    both = _tilted(p, r)
    # n = R_y(pitch)·R_x(roll)·e_z
    np.testing.assert_allclose(
        both.normal_at(1.0, 0.1),
        [math.sin(p) * math.cos(r), -math.sin(r), math.cos(p) * math.cos(r)],
    )
    # along x the slope angle is the pitch itself, whatever the roll
    assert both.height_at(1.03, 0.1) - both.top == pytest.approx(-math.tan(p) * 0.03, abs=1e-15)
    assert both.height_at(1.0, 0.1) == 0.02  # the top centre is (x, y, top) whatever the tilt


def test_rounded_height_and_normal() -> None:
    s = _rounded(0.1)
    assert s.height_at(1.0, 0.4) == pytest.approx(0.02)
    dx = 0.04
    assert s.height_at(1.0 + dx, 0.1) == pytest.approx(0.02 - 0.1 + math.sqrt(0.1**2 - dx**2))
    assert s.height_at(1.0 - dx, 0.1) == pytest.approx(s.height_at(1.0 + dx, 0.1))
    np.testing.assert_allclose(s.normal_at(1.0 + dx, 0.0), [0.4, 0.0, math.sqrt(1 - 0.16)])
    np.testing.assert_allclose(s.normal_at(1.0, 0.0), [0.0, 0.0, 1.0])
    half_round = _rounded(0.04)  # radius = size_x/2: a half cylinder, vertical at its edges
    assert half_round.height_at(1.04, 0.1) == pytest.approx(0.02 - 0.04)
    np.testing.assert_allclose(half_round.normal_at(1.04, 0.1), [1.0, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("stone", [_flat(), _tilted(0.12, -0.08), _rounded(0.07)],
                         ids=["flat", "tilted", "rounded"])
def test_normal_is_the_unit_gradient_normal(stone: Stone) -> None:
    h = 1e-6
    for x, y in [(1.0, 0.1), (1.025, -0.05), (0.965, 0.3)]:
        dzdx = (stone.height_at(x + h, y) - stone.height_at(x - h, y)) / (2 * h)
        dzdy = (stone.height_at(x, y + h) - stone.height_at(x, y - h)) / (2 * h)
        expected = np.array([-dzdx, -dzdy, 1.0]) / math.hypot(dzdx, dzdy, 1.0)
        n = stone.normal_at(x, y)
        assert np.linalg.norm(n) == pytest.approx(1.0)
        np.testing.assert_allclose(n, expected, atol=1e-8)


@pytest.mark.parametrize("stone", [_flat(), _tilted(0.15, 0.15), _rounded()],
                         ids=["flat", "tilted", "rounded"])
def test_contains_is_the_top_face_shrunk_by_margin(stone: Stone) -> None:
    eps = 1e-6
    assert stone.contains(1.0, 0.1)
    assert stone.contains(stone.x_min + eps, 0.1) and stone.contains(stone.x_max - eps, 0.1)
    assert not stone.contains(stone.x_min - eps, 0.1)
    assert not stone.contains(stone.x_max + eps, 0.1)
    assert stone.contains(1.0, 0.1 + 0.3 - 1e-3) and not stone.contains(1.0, 0.1 + 0.3 + 1e-3)
    assert stone.contains(stone.x_max - 0.011, 0.1, margin=0.01)
    assert not stone.contains(stone.x_max - 0.009, 0.1, margin=0.01)


def test_terrain_queries() -> None:
    t = Terrain.from_dict(EXAMPLE)
    assert t.start is t.stones[0] and t.goal is t.stones[-1]
    assert t.stepping_stones == t.stones[1:3]
    assert t.start_foot_x == pytest.approx(-0.5 + START_FOOT_OFFSET_M)
    assert t.stone_under(0.0, 0.0) == 0
    assert t.stone_under(0.62, 0.0) == 1
    assert t.stone_under(0.85, 0.2) == 2
    assert t.stone_under(0.7, 0.0) is None  # the gap between stones 1 and 2
    assert t.stone_under(0.85, 0.31) is None  # beside the stone
    assert t.height_at(0.7, 0.0) is None
    assert t.height_at(0.86, 0.0) == pytest.approx(t.stones[2].height_at(0.86, 0.0))
    assert t.height_at(1.5, 0.4) == 0.0


def test_nominal_map() -> None:
    t = generate_course(5, 7)
    n = t.nominal()
    assert n.start == t.start and n.goal == t.goal
    assert len(n.stepping_stones) == len(t.stepping_stones)
    for true, nom in zip(t.stepping_stones, n.stepping_stones, strict=True):
        assert nom.shape == "flat"
        assert (nom.x, nom.y, nom.size_y) == (true.x, true.y, true.size_y)
        assert nom.size_x == 0.07
        assert nom.top == t.start.top
    assert n.nominal() == n
    assert {s.size_x for s in t.nominal(size_x_m=0.05).stepping_stones} == {0.05}
    with pytest.raises(TerrainError, match="overlaps"):
        t.nominal(size_x_m=0.2)  # wider than the smallest centre distance
