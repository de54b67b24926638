"""Stepping-stone terrain: the stone model and terrain file (:mod:`afmpc.terrain.course`) and random
courses (:mod:`afmpc.terrain.generate`). See :mod:`afmpc.terrain.course` for frames, shapes and the
file format."""

from afmpc.terrain.course import (  # noqa: F401
    FORMAT_NAME,
    FORMAT_VERSION,
    MAX_TILT_RAD,
    MIN_START_LENGTH_M,
    NOMINAL_SIZE_X_M,
    SHAPES,
    START_FOOT_OFFSET_M,
    Stone,
    Terrain,
)
from afmpc.terrain.generate import (  # noqa: F401
    DEFAULT_COURSE_SEED,
    DEFAULT_COURSE_STONES,
    CourseParams,
    default_course,
    generate_course,
)
