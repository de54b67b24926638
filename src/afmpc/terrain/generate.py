"""Random stepping-stone courses with the paper's ranges (section IV), and the built-in default course."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from afmpc.errors import ConfigError
from afmpc.terrain.course import (
    MAX_TILT_RAD,
    MIN_START_LENGTH_M,
    NOMINAL_SIZE_X_M,
    SHAPES,
    START_FOOT_OFFSET_M,
    Stone,
    Terrain,
)


@dataclass(frozen=True)
class CourseParams:
    """Ranges of a random stepping-stone course; defaults are the paper's (section IV).

    Distance rule at the platforms: a platform edge counts as the centre of a virtual nominal stone
    half a nominal stone inside it, so the start platform's front edge is
    ``distance - nominal_size_x_m/2`` behind the first stone's centre, and the goal platform's rear
    edge the same amount ahead of the last stone's centre, with ``distance`` drawn from the same
    range as between stones. A foothold half a nominal stone from the edge then steps onto the
    course exactly like one stone centre to the next.
    """

    distance_min_m: float = 0.15
    """Smallest centre-to-centre distance between consecutive stones."""
    distance_max_m: float = 0.30
    """Largest centre-to-centre distance between consecutive stones."""
    height_perturbation_m: float = 0.05
    """Stone tops are uniform in nominal height ± this (nominal = start platform top)."""
    size_x_min_m: float = 0.04
    """Smallest stone extent along x."""
    size_x_max_m: float = 0.10
    """Largest stone extent along x."""
    size_y_m: float = 0.6
    """Lateral extent of every stepping stone."""
    shapes: tuple[str, ...] = SHAPES
    """Shapes drawn (uniformly) for stepping stones."""
    tilt_max_rad: float = 0.15
    """Tilted stones draw pitch and roll uniformly in ± this."""
    radius_min_m: float = 0.06
    """Smallest arc radius of a rounded stone (must be ≥ size_x_max_m / 2)."""
    radius_max_m: float = 0.20
    """Largest arc radius of a rounded stone."""
    nominal_size_x_m: float = NOMINAL_SIZE_X_M
    """Stone size of the nominal map, used by the platform distance rule."""
    start_length_m: float = 1.6
    """Start platform length: with the feet 0.2 m from its rear edge, 1.4 m of run-up."""
    goal_length_m: float = 1.2
    """Goal platform length: room to stop from walking speed."""
    platform_size_y_m: float = 1.0
    """Lateral extent of both platforms."""
    start_rear_x_m: float = -START_FOOT_OFFSET_M
    """Rear edge of the start platform, so that the feet start at x = 0."""
    platform_top_m: float = 0.0
    """Top height of both platforms (and so the nominal stone height)."""

    def __post_init__(self) -> None:
        # a list would make the params unhashable
        object.__setattr__(self, "shapes", tuple(self.shapes))
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, float) and not math.isfinite(value):
                raise ConfigError(f"CourseParams: '{f.name}' must be finite (got {value})")
        positive = ("distance_min_m", "size_x_min_m", "size_y_m", "radius_min_m",
                    "nominal_size_x_m", "goal_length_m", "platform_size_y_m")
        for name in positive:
            if getattr(self, name) <= 0.0:
                raise ConfigError(f"CourseParams: '{name}' must be > 0 (got {getattr(self, name)})")
        for name in ("height_perturbation_m", "tilt_max_rad"):
            if getattr(self, name) < 0.0:
                raise ConfigError(
                    f"CourseParams: '{name}' must be >= 0 (got {getattr(self, name)})"
                )
        for low, high in (("distance_min_m", "distance_max_m"), ("size_x_min_m", "size_x_max_m"),
                          ("radius_min_m", "radius_max_m")):
            if getattr(self, high) < getattr(self, low):
                raise ConfigError(
                    f"CourseParams: '{high}' must be >= {low} = {getattr(self, low)} "
                    f"(got {getattr(self, high)})"
                )
        if not self.shapes or any(s not in SHAPES for s in self.shapes):
            raise ConfigError(
                f"CourseParams: 'shapes' must be a non-empty subset of {SHAPES} (got {self.shapes})"
            )
        if self.tilt_max_rad > MAX_TILT_RAD:
            raise ConfigError(
                f"CourseParams: 'tilt_max_rad' must be <= {MAX_TILT_RAD} (got {self.tilt_max_rad})"
            )
        if self.radius_min_m < 0.5 * self.size_x_max_m:
            raise ConfigError(
                f"CourseParams: 'radius_min_m' must be >= size_x_max_m/2 = "
                f"{0.5 * self.size_x_max_m} (got {self.radius_min_m})"
            )
        # Two of the largest stones at the smallest distance must not overlap.
        if self.distance_min_m < self.size_x_max_m:
            raise ConfigError(
                f"CourseParams: 'distance_min_m' must be >= size_x_max_m = {self.size_x_max_m} "
                f"so stones cannot overlap (got {self.distance_min_m})"
            )
        # Nor may the largest stone at the smallest distance reach into a platform.
        edge_gap_min = self.distance_min_m - 0.5 * self.nominal_size_x_m - 0.5 * self.size_x_max_m
        if edge_gap_min < 0.0:
            raise ConfigError(
                f"CourseParams: 'nominal_size_x_m' must be <= 2*distance_min_m - size_x_max_m = "
                f"{2 * self.distance_min_m - self.size_x_max_m} (got {self.nominal_size_x_m})"
            )
        if self.start_length_m < MIN_START_LENGTH_M:
            raise ConfigError(
                f"CourseParams: 'start_length_m' must be >= {MIN_START_LENGTH_M} "
                f"(got {self.start_length_m})"
            )


def _draw_stone(rng: np.random.Generator, x: float, params: CourseParams) -> Stone:
    """One random stepping stone centred at ``x``; the order of draws is part of the seed."""
    size_x = float(rng.uniform(params.size_x_min_m, params.size_x_max_m))
    top = params.platform_top_m + float(
        rng.uniform(-params.height_perturbation_m, params.height_perturbation_m)
    )
    shape = params.shapes[int(rng.integers(len(params.shapes)))]
    common = {"x": x, "top": top, "size_x": size_x, "size_y": params.size_y_m, "shape": shape}
    if shape == "tilted":
        pitch, roll = (float(v) for v in rng.uniform(-params.tilt_max_rad, params.tilt_max_rad, 2))
        return Stone(**common, pitch=pitch, roll=roll)
    if shape == "rounded":
        radius = float(rng.uniform(max(params.radius_min_m, 0.5 * size_x), params.radius_max_m))
        return Stone(**common, radius=radius)
    return Stone(**common)


def generate_course(seed: int, n_stones: int, params: CourseParams = CourseParams()) -> Terrain:
    """A random course of ``n_stones`` stepping stones between two platforms, drawn from ``params``.

    Deterministic: the same (seed, n_stones, params) always gives the identical course. The start
    platform's rear edge is at ``params.start_rear_x_m`` (feet at x = 0 by default).
    """
    if isinstance(n_stones, bool) or not isinstance(n_stones, int) or n_stones < 0:
        raise ConfigError(f"generate_course: 'n_stones' must be an int >= 0 (got {n_stones!r})")
    rng = np.random.default_rng(seed)
    start = Stone(
        x=params.start_rear_x_m + 0.5 * params.start_length_m,
        top=params.platform_top_m,
        size_x=params.start_length_m,
        size_y=params.platform_size_y_m,
        shape="flat",
    )
    # The platform edge stands for a virtual nominal stone half a nominal stone inside it.
    x = start.x_max - 0.5 * params.nominal_size_x_m
    stones = [start]
    for _ in range(n_stones):
        x += float(rng.uniform(params.distance_min_m, params.distance_max_m))
        stones.append(_draw_stone(rng, x, params))
    x += float(rng.uniform(params.distance_min_m, params.distance_max_m))
    goal_rear_x = x - 0.5 * params.nominal_size_x_m
    stones.append(
        Stone(
            x=goal_rear_x + 0.5 * params.goal_length_m,
            top=params.platform_top_m,
            size_x=params.goal_length_m,
            size_y=params.platform_size_y_m,
            shape="flat",
        )
    )
    return Terrain(tuple(stones))


DEFAULT_COURSE_SEED = 2  # the first seed whose six stones show all three shapes
DEFAULT_COURSE_STONES = 6


def default_course() -> Terrain:
    """The built-in course of ``make demo``: six stepping stones of all three shapes."""
    return generate_course(seed=DEFAULT_COURSE_SEED, n_stones=DEFAULT_COURSE_STONES)
