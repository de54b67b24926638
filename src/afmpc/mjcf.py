"""Reading the robot's MJCF file: what planning needs from it without importing MuJoCo.

The torque limits and the foot sites are read from the file as written (:func:`mjcf_motors`,
:func:`mjcf_site_positions`): MuJoCo's import (0.1-0.3 s) was a tenth of a cold ``afmpc plan``.
:func:`motor_limits` and :func:`site_positions` fall back to MuJoCo's compiled model for a file the
plain reader cannot take as written, so any file MuJoCo reads works.
"""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import mujoco


def mjcf_motors(xml_path: str | Path) -> tuple[tuple[str, ...], np.ndarray]:
    """The joints the MJCF's actuators drive, in actuator order, and their torque limits (10,) [N m]
    (the upper ends of their ``forcerange``), read from the file itself: planning needs them but
    not MuJoCo, whose import (0.1-0.3 s) was a tenth of a cold ``afmpc plan``. Every actuator
    must be a ``<motor>`` naming its joint and forcerange (the packaged robot's are);
    ``tests/test_model.py`` checks the values against MuJoCo's compiled model."""
    joints, limits = [], []
    for actuator in ElementTree.parse(xml_path).getroot().iterfind("actuator/*"):
        a = actuator.attrib
        if actuator.tag != "motor" or "joint" not in a or "forcerange" not in a:
            raise ValueError(f"{xml_path}: every actuator must be a <motor> with a joint and a forcerange")
        joints.append(a["joint"])
        limits.append(float(a["forcerange"].split()[1]))
    return tuple(joints), np.array(limits)


def mjcf_site_positions(xml_path: str | Path, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """Each named site's ``pos`` (3,) [m] in its body's frame, read from the MJCF file itself (see
    :func:`mjcf_motors`); the sites must give it explicitly."""
    out = {}
    for site in ElementTree.parse(xml_path).getroot().iter("site"):
        name = site.attrib.get("name")
        if name in names:
            if "pos" not in site.attrib:
                raise ValueError(f"{xml_path}: site {name} must give its pos")
            out[name] = np.array([float(x) for x in site.attrib["pos"].split()])
    missing = [n for n in names if n not in out]
    if missing:
        raise ValueError(f"{xml_path}: no site named {missing}")
    return out


def motor_limits(xml_path: str | Path) -> tuple[tuple[str, ...], np.ndarray]:
    """:func:`mjcf_motors`, or MuJoCo's compiled model of a file the plain reader cannot take as
    written (limits from default classes, included files): any file MuJoCo reads still works."""
    try:
        return mjcf_motors(xml_path)
    except ValueError:
        m = compiled_model(xml_path)
        joints = tuple(m.joint(int(m.actuator_trnid[a, 0])).name for a in range(m.nu))
        return joints, np.array(m.actuator_forcerange[:, 1])


def site_positions(xml_path: str | Path, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """:func:`mjcf_site_positions`, or MuJoCo's compiled model's when the plain reader cannot take
    the file as written (see :func:`motor_limits`)."""
    try:
        return mjcf_site_positions(xml_path, names)
    except ValueError:
        m = compiled_model(xml_path)
        return {name: np.array(m.site(name).pos) for name in names}


def compiled_model(xml_path: str | Path) -> mujoco.MjModel:
    """MuJoCo's compiled model of the file (MuJoCo imported on first use)."""
    import mujoco

    return mujoco.MjModel.from_xml_path(str(xml_path))
