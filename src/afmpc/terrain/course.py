"""Stepping-stone terrain: the stone model and the terrain file (format version 1).

Frames and units: world frame x forward (walking direction), y left, z up; metres and radians.

A terrain is a row of stones in increasing ``x``. The first stone is the start platform (the robot
starts standing on it, feet ``START_FOOT_OFFSET_M`` ahead of its rear edge), the last one is the
goal platform, and the ones in between are the stepping stones.

Every stone is a prism with vertical sides over the axis-aligned rectangular footprint
``[x ± size_x/2] × [y ± size_y/2]``, with a top surface of one of three shapes:

- ``flat``: the horizontal plane ``z = top``.
- ``tilted``: the plane through the top centre ``(x, y, top)`` whose unit normal is
  ``n = R_y(pitch) · R_x(roll) · e_z = (sin pitch · cos roll, -sin roll, cos pitch · cos roll)``,
  i.e. ``z = top - tan(pitch) · (px - x) + tan(roll) / cos(pitch) · (py - y)``.
  Positive pitch slopes the top *down* towards +x (a stone whose front is lower), and along x the
  slope angle is exactly ``pitch``, so a foot lying along x on it is pitched by ``pitch``;
  positive roll raises the top towards +y. Both are right-handed rotations about y and x.
- ``rounded``: a cylinder arc about an axis parallel to y, ``radius`` ≥ ``size_x/2``, whose crest
  is the top centre: ``z = top - radius + sqrt(radius² - (px - x)²)``.

Terrain file, version 1 (JSON)::

    {"format": "afmpc.terrain", "version": 1,
     "stones": [
      {"x": 0.0,  "top": 0.0,   "size_x": 1.0,  "size_y": 0.6, "shape": "flat"},
      {"x": 0.62, "top": 0.03,  "size_x": 0.08, "size_y": 0.6, "shape": "tilted",
       "pitch": 0.1, "roll": -0.05},
      {"x": 0.85, "top": -0.02, "size_x": 0.06, "size_y": 0.6, "shape": "rounded", "radius": 0.08}]}

Required stone keys: ``x, top, size_x, size_y, shape``; optional ``y`` (default 0). ``pitch`` and
``roll`` (default 0) are allowed only on tilted stones, ``radius`` (required) only on rounded ones.
Anything else is rejected with a :class:`~afmpc.errors.TerrainError` that names the stone and field.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from afmpc.errors import TerrainError

FORMAT_NAME = "afmpc.terrain"
FORMAT_VERSION = 1

SHAPES: tuple[str, ...] = ("flat", "tilted", "rounded")

START_FOOT_OFFSET_M = 0.2
"""The robot's feet start this far ahead of the start platform's rear edge."""

MAX_TILT_RAD = 0.5
"""File-format limit on |pitch| and |roll|: beyond ~29° a stone is a wall, not a foothold."""

MIN_START_LENGTH_M = 0.4
"""The start platform must hold the feet at START_FOOT_OFFSET_M plus a line foot (toe 0.08 m)."""

NOMINAL_SIZE_X_M = 0.07
"""Uniform stone size of the nominal map: the middle of the paper's 4-10 cm range."""

_REQUIRED_KEYS = ("x", "top", "size_x", "size_y", "shape")
_SHAPE_KEYS: dict[str, tuple[str, ...]] = {
    "flat": (),
    "tilted": ("pitch", "roll"),
    "rounded": ("radius",),
}
_TOP_LEVEL_KEYS = ("format", "version", "stones")


@dataclass(frozen=True)
class Stone:
    """One stone: a prism with vertical sides whose top surface is flat, tilted or rounded.

    Attributes:
        x: Centre along the walking direction [m].
        top: Height of the top surface at the centre [m].
        size_x: Extent along x of the footprint [m].
        size_y: Lateral extent of the footprint [m].
        shape: ``"flat"``, ``"tilted"`` or ``"rounded"``.
        y: Lateral centre [m].
        pitch: Tilt about y [rad], tilted stones only; positive slopes the top down towards +x.
        roll: Tilt about x [rad], tilted stones only; positive raises the top towards +y.
        radius: Radius of the top arc [m], rounded stones only (≥ size_x/2).

    The sides are vertical for every shape, so the stone occupies exactly its footprint at any
    depth (a tilted stone is not a rotated box, whose sides would lean out into the gaps).

    A Stone is validated when it is put in a :class:`Terrain`, so the error can name its index.
    """

    x: float
    top: float
    size_x: float
    size_y: float
    shape: str
    y: float = 0.0
    pitch: float = 0.0
    roll: float = 0.0
    radius: float | None = None

    @property
    def x_min(self) -> float:
        """Rear edge of the footprint [m]."""
        return self.x - 0.5 * self.size_x

    @property
    def x_max(self) -> float:
        """Front edge of the footprint [m]."""
        return self.x + 0.5 * self.size_x

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) tilt of the top plane, ``R_y(pitch)·R_x(roll)``; its z column is the normal."""
        cp, sp = math.cos(self.pitch), math.sin(self.pitch)
        cr, sr = math.cos(self.roll), math.sin(self.roll)
        rot_y = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        rot_x = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
        return rot_y @ rot_x

    def height_at(self, x: float, y: float) -> float:
        """Height of the top surface above the point (x, y) [m].

        Outside the footprint this extrapolates (the plane continues; the arc is held at its
        end value past ±radius), so test :meth:`contains` first when that matters.
        """
        dx, dy = x - self.x, y - self.y
        if self.shape == "tilted":
            slope_y = math.tan(self.roll) / math.cos(self.pitch)
            return self.top - math.tan(self.pitch) * dx + slope_y * dy
        if self.shape == "rounded":
            r = self._radius()
            dx = min(max(dx, -r), r)
            return self.top - r + math.sqrt(r * r - dx * dx)
        return self.top

    def normal_at(self, x: float, y: float) -> np.ndarray:
        """(3,) unit outward normal of the top surface above the point (x, y)."""
        if self.shape == "tilted":
            return self.rotation[:, 2].copy()
        if self.shape == "rounded":
            r = self._radius()
            dx = min(max(x - self.x, -r), r)
            return np.array([dx, 0.0, math.sqrt(r * r - dx * dx)]) / r
        return np.array([0.0, 0.0, 1.0])

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """Whether (x, y) lies over the top face (the footprint) shrunk by ``margin`` [m]."""
        return (abs(x - self.x) <= 0.5 * self.size_x - margin
                and abs(y - self.y) <= 0.5 * self.size_y - margin)

    def to_dict(self) -> dict[str, Any]:
        """The stone's entry in a terrain file: required keys, ``y`` if non-zero, shape keys."""
        d: dict[str, Any] = {
            "x": self.x,
            "top": self.top,
            "size_x": self.size_x,
            "size_y": self.size_y,
            "shape": self.shape,
        }
        if self.y != 0.0:
            d["y"] = self.y
        for key in _SHAPE_KEYS.get(self.shape, ()):
            d[key] = getattr(self, key)
        return d

    def _radius(self) -> float:
        if self.radius is None:  # unreachable for a stone that is part of a validated Terrain
            raise TerrainError("stone: 'radius' is required for shape 'rounded'")
        return self.radius


def _stone_problem(stone: Stone) -> str | None:
    """Why a stone is invalid on its own (a ``'field' reason`` phrase), or None if it is fine."""
    for name in ("x", "y", "top", "size_x", "size_y", "pitch", "roll"):
        value = getattr(stone, name)
        if not math.isfinite(value):
            return f"'{name}' must be finite (got {value})"
    for name in ("size_x", "size_y"):
        value = getattr(stone, name)
        if value <= 0.0:
            return f"'{name}' must be > 0 (got {value})"
    if stone.shape not in SHAPES:
        return f"'shape' must be one of {', '.join(SHAPES)} (got {stone.shape!r})"
    if stone.shape != "tilted":
        for name in ("pitch", "roll"):
            if getattr(stone, name) != 0.0:
                return f"'{name}' must be 0 for shape {stone.shape!r} (got {getattr(stone, name)})"
    for name in ("pitch", "roll"):
        value = getattr(stone, name)
        if abs(value) > MAX_TILT_RAD:
            return f"'{name}' must be within ±{MAX_TILT_RAD} rad (got {value})"
    if stone.shape == "rounded":
        if stone.radius is None:
            return "'radius' is required for shape 'rounded'"
        if not math.isfinite(stone.radius):
            return f"'radius' must be finite (got {stone.radius})"
        if stone.radius < 0.5 * stone.size_x:
            return f"'radius' must be >= size_x/2 = {0.5 * stone.size_x} (got {stone.radius})"
    elif stone.radius is not None:
        return f"'radius' must be None for shape {stone.shape!r} (got {stone.radius})"
    return None


def _is_number(value: object) -> bool:
    # bool is an int subclass, but `"x": true` is a typo, not a coordinate
    return isinstance(value, int | float) and not isinstance(value, bool)


def _stone_from_dict(raw: object, index: int) -> Stone:
    """Parse one stone entry: keys and types only; values are checked by Terrain."""
    where = f"stone {index}"
    if not isinstance(raw, Mapping):
        raise TerrainError(f"{where}: must be a JSON object (got {type(raw).__name__})")
    for key in _REQUIRED_KEYS:
        if key not in raw:
            raise TerrainError(f"{where}: '{key}' is missing")
    shape = raw["shape"]
    if not isinstance(shape, str):
        raise TerrainError(f"{where}: 'shape' must be a string (got {type(shape).__name__})")
    if shape not in SHAPES:
        raise TerrainError(f"{where}: 'shape' must be one of {', '.join(SHAPES)} (got {shape!r})")
    allowed = (*_REQUIRED_KEYS, "y", *_SHAPE_KEYS[shape])
    for key in raw:
        if key not in allowed:
            raise TerrainError(
                f"{where}: '{key}' is not a key of a {shape} stone (allowed: {', '.join(allowed)})"
            )
    if shape == "rounded" and "radius" not in raw:
        raise TerrainError(f"{where}: 'radius' is missing (required for shape 'rounded')")
    values: dict[str, Any] = {"shape": shape}
    for key, value in raw.items():
        if key == "shape":
            continue
        if not _is_number(value):
            raise TerrainError(f"{where}: '{key}' must be a number (got {json.dumps(value)})")
        values[key] = float(value)
    return Stone(**values)


@dataclass(frozen=True)
class Terrain:
    """A validated row of stones: start platform, stepping stones, goal platform.

    Invariants (checked on construction, :class:`~afmpc.errors.TerrainError` otherwise): at least
    two stones; each stone valid; increasing ``x``; footprints do not overlap along x (touching is
    fine); both platforms flat; the start platform at least ``MIN_START_LENGTH_M`` long.
    """

    stones: tuple[Stone, ...]

    def __post_init__(self) -> None:
        stones = tuple(self.stones)
        object.__setattr__(self, "stones", stones)  # accept any sequence, store an immutable tuple
        if len(stones) < 2:
            raise TerrainError(
                f"terrain: 'stones' must hold at least 2 stones (start and goal platforms), "
                f"got {len(stones)}"
            )
        for i, stone in enumerate(stones):
            problem = _stone_problem(stone)
            if problem is not None:
                raise TerrainError(f"stone {i}: {problem}")
        for i, role in ((0, "start"), (len(stones) - 1, "goal")):
            if stones[i].shape != "flat":
                raise TerrainError(
                    f"stone {i}: 'shape' must be 'flat' for the {role} platform "
                    f"(got {stones[i].shape!r})"
                )
        if stones[0].size_x < MIN_START_LENGTH_M:
            raise TerrainError(
                f"stone 0: 'size_x' must be >= {MIN_START_LENGTH_M} for the start platform "
                f"(got {stones[0].size_x})"
            )
        for i in range(1, len(stones)):
            prev, cur = stones[i - 1], stones[i]
            if cur.x <= prev.x:
                raise TerrainError(
                    f"stone {i}: 'x' must be greater than stone {i - 1}'s x = {prev.x} "
                    f"(stones in increasing x; got {cur.x})"
                )
            if cur.x_min < prev.x_max:
                raise TerrainError(
                    f"stone {i}: 'x' overlaps stone {i - 1} (rear edge {cur.x_min} < "
                    f"stone {i - 1}'s front edge {prev.x_max})"
                )

    # --- file format -----------------------------------------------------------------------------

    @classmethod
    def from_dict(cls, d: object) -> Terrain:
        """Parse and validate a terrain-file dictionary (format version 1)."""
        if not isinstance(d, Mapping):
            raise TerrainError(f"terrain: must be a JSON object (got {type(d).__name__})")
        for key in d:
            if key not in _TOP_LEVEL_KEYS:
                raise TerrainError(
                    f"terrain: '{key}' is not a terrain key (allowed: {', '.join(_TOP_LEVEL_KEYS)})"
                )
        for key in _TOP_LEVEL_KEYS:
            if key not in d:
                raise TerrainError(f"terrain: '{key}' is missing")
        if d["format"] != FORMAT_NAME:
            raise TerrainError(f"terrain: 'format' must be {FORMAT_NAME!r} (got {d['format']!r})")
        version = d["version"]
        if isinstance(version, bool) or version != FORMAT_VERSION or not isinstance(version, int):
            raise TerrainError(
                f"terrain: 'version' must be {FORMAT_VERSION} (got {json.dumps(version)})"
            )
        raw_stones = d["stones"]
        if not isinstance(raw_stones, list):
            raise TerrainError(
                f"terrain: 'stones' must be a list (got {type(raw_stones).__name__})"
            )
        return cls(tuple(_stone_from_dict(raw, i) for i, raw in enumerate(raw_stones)))

    def to_dict(self) -> dict[str, Any]:
        """The terrain-file dictionary; ``Terrain.from_dict(t.to_dict()) == t`` exactly."""
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "stones": [stone.to_dict() for stone in self.stones],
        }

    @classmethod
    def load(cls, path: str | Path) -> Terrain:
        """Read and validate a terrain file."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise TerrainError(f"terrain file {str(path)!r}: cannot read ({exc.strerror})") from exc
        try:
            d = json.loads(text)
        except json.JSONDecodeError as exc:
            raise TerrainError(
                f"terrain file {str(path)!r}: not valid JSON ({exc.msg} at line {exc.lineno} "
                f"column {exc.colno})"
            ) from exc
        return cls.from_dict(d)

    def save(self, path: str | Path) -> None:
        """Write the terrain file, one stone per line; floats are written with repr, so exactly."""
        entries = ",\n  ".join(json.dumps(s, allow_nan=False) for s in self.to_dict()["stones"])
        text = (
            f'{{"format": {json.dumps(FORMAT_NAME)}, "version": {FORMAT_VERSION},\n'
            f' "stones": [\n  {entries}]}}\n'
        )
        Path(path).write_text(text, encoding="utf-8")

    # --- queries ---------------------------------------------------------------------------------

    @property
    def start(self) -> Stone:
        """The start platform (first stone)."""
        return self.stones[0]

    @property
    def goal(self) -> Stone:
        """The goal platform (last stone)."""
        return self.stones[-1]

    @property
    def stepping_stones(self) -> tuple[Stone, ...]:
        """The stones between the two platforms, in walking order (may be empty)."""
        return self.stones[1:-1]

    @property
    def start_foot_x(self) -> float:
        """Where the robot's feet start [m]: START_FOOT_OFFSET_M ahead of the start's rear edge."""
        return self.start.x_min + START_FOOT_OFFSET_M

    def stone_under(self, x: float, y: float, margin: float = 0.0) -> int | None:
        """Index of the stone whose top face shrunk by ``margin`` [m] contains (x, y), or None."""
        for i, stone in enumerate(self.stones):
            if stone.contains(x, y, margin):
                return i
        return None

    def height_at(self, x: float, y: float) -> float | None:
        """Height of the terrain surface above (x, y) [m], or None over a gap."""
        i = self.stone_under(x, y)
        return None if i is None else self.stones[i].height_at(x, y)

    def nominal(self, size_x_m: float = NOMINAL_SIZE_X_M) -> Terrain:
        """The nominal map the planner sees: only the stone centres are known.

        Same start and goal platforms; every stepping stone becomes a flat stone of size_x
        ``size_x_m`` (lateral size and centre kept) whose top is at the start platform's height.
        Raises TerrainError if uniform stones that wide would overlap.
        """
        nominal_top = self.start.top
        stones = tuple(
            Stone(x=s.x, y=s.y, top=nominal_top, size_x=size_x_m, size_y=s.size_y, shape="flat")
            for s in self.stepping_stones
        )
        return Terrain((self.start, *stones, self.goal))
