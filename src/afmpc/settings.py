"""Settings changed by name: ``swing.kd_foot=0,1,1`` on afmpc's frozen option dataclasses.

A researcher trying another gain, weight or limit should not have to edit the package, and a sweep
that changed one should say so in its records. A setting is a dotted path into the options and a
value written as on a command line (``afmpc walk --set ...``, ``afmpc compare --set ...``):

- ``GROUP.FIELD=VALUE`` (or a bare ``FIELD`` of the controller, e.g. ``touchdown_phase=0.4``): the
  controller's settings, :class:`afmpc.controller_config.ControllerConfig` (groups ``mpc``, ``wbc``,
  ``swing``, ``step_qp``, ``step_timing``, ``liftoff_hold``, ``tracking``, nested as deep as they go:
  ``mpc.srb.mass_kg=11``); ``limits.FIELD=VALUE`` sets the contact limits the planner, the MPC
  and the WBC share (``limits.mu=0.4``: all three, as one source of truth);
- ``walk.FIELD=VALUE``: a run's :class:`afmpc.factory.WalkOptions` (``walk.swing_samples=5``);
- ``plan.FIELD=VALUE``: the planner's :class:`afmpc.trajopt.TrajOptOptions` (``plan.w_speed=20``);
  its contact limits are ``limits.FIELD``, with the controller's.

A value is read by the type of the field's current value: a number, ``true``/``false``, ``none``
(where the field may be None), comma-separated numbers for a tuple or an array (as many as it has),
or text. The dataclass then checks the value as it checks any other (its ``__post_init__``; a field
it does not check is taken as given). Every
error is one line naming the setting: an unknown field (with the close names), a group set as a
value, a value of the wrong kind, or the dataclass's own refusal.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import types
import typing
from collections.abc import Iterable, Sequence
from typing import Any, TypeVar

import numpy as np

from afmpc.errors import ConfigError

__all__ = [
    "Setting", "apply_controller_settings", "apply_settings", "apply_walk_settings", "only", "parse_setting",
    "planner_settings", "split_settings",
]

#: One setting: (dotted path, value as written).
Setting = tuple[str, str]

#: The prefixes that select another options object than the controller's.
ROOTS = ("walk", "plan")

#: Fields (and everything under them) that have their own options: set them there, so a run has
#: one source of truth and its records say what it ran.
OWN_OPTIONS = {
    "walk.mode": "--mode",
    "walk.speed_mps": "--speed",
    "walk.duration_s": "--duration",
    "walk.fixed_dt_s": "--fixed-dt",
    "walk.controller": "the controller's own names (no 'walk.')",
    "plan.speed_mps": "--speed",
    "plan.step_to": "--step-to / --no-step-to",
    **dict.fromkeys(("plan.limits", "mpc.limits", "wbc.limits", "tracking.limits"),
                    "limits.FIELD (the planner's, the MPC's and the WBC's contact limits at once)"),
    "controller": "--controller",
    "step_qp.enabled": "--step-qp / --no-step-qp",
    "mpc.srb.inertia_body": "--mpc-inertia",
}

_TRUE = ("true", "yes", "on", "1")
_FALSE = ("false", "no", "off", "0")

T = TypeVar("T")


def parse_setting(text: str) -> Setting:
    """``"PATH=VALUE"`` as (path, value); a ConfigError without '=' or with an empty path."""
    path, sep, value = text.partition("=")
    path = path.strip()
    if not sep or not path:
        raise ConfigError(f"setting {text!r}: expected NAME=VALUE, e.g. swing.kd_foot=0,1,1")
    parts = path.split(".")
    if any(not p.isidentifier() for p in parts):
        raise ConfigError(f"setting {text!r}: '{path}' is not a dotted field name")
    return path, value.strip()


def split_settings(
    settings: Iterable[Setting], own: dict[str, str] | None = None
) -> dict[str, list[Setting]]:
    """The settings per options object: {"controller": [...], "walk": [...], "plan": [...]},
    each path without its "walk." / "plan." prefix; ``limits.FIELD`` goes to the controller (the
    MPC's and the WBC's limits) and to the planner (its ``limits``), so the three stay one.
    Refuses the fields that have their own option (:data:`OWN_OPTIONS`, and a command's ``own``)."""
    refused = {**OWN_OPTIONS, **(own or {})}
    out: dict[str, list[Setting]] = {"controller": [], "walk": [], "plan": []}
    for path, value in settings:
        for name, option in refused.items():
            if path == name or path.startswith(name + "."):
                raise ConfigError(f"setting '{path}': use {option} instead")
        root, _, rest = path.partition(".")
        if root in (*ROOTS, "limits") and not rest:
            raise ConfigError(f"setting '{path}': '{root}' is a group of settings; name one of its fields, "
                              f"e.g. {root}.{_example(root)}")
        if root in ROOTS:
            out[root].append((rest, value))
        else:
            out["controller"].append((path, value))
            if root == "limits":
                out["plan"].append((path, value))
    return out


def only(groups: dict[str, list[Setting]], takes: str, command: str) -> dict[str, list[Setting]]:
    """``groups`` (of :func:`split_settings`) for a command that takes one options object's
    settings ("controller" or "plan"; ``limits.FIELD`` acts on both); a ConfigError naming the
    first setting of another."""
    others = [("walk." + path, value) for path, value in groups["walk"]]
    if takes != "plan":
        others += planner_settings(groups)
    if takes != "controller":
        others += [(path, value) for path, value in groups["controller"] if not path.startswith("limits.")]
    if others:
        whose = {"controller": "the controller's", "plan": "the planner's"}[takes]
        raise ConfigError(f"setting '{others[0][0]}': afmpc {command} takes {whose} settings only")
    return groups


def planner_settings(groups: dict[str, list[Setting]]) -> list[Setting]:
    """The settings of ``split_settings``'s groups that act on the planner alone (its "plan." ones;
    not ``limits.FIELD``, which acts on the controller too), as written (with "plan.")."""
    return [("plan." + path, value) for path, value in groups["plan"] if not path.startswith("limits.")]


def _example(root: str) -> str:
    return {"walk": "swing_samples", "plan": "w_speed", "limits": "mu"}[root]


def apply_settings(options: T, settings: Sequence[Setting], prefix: str = "") -> T:
    """A copy of the frozen dataclass ``options`` with each (path, value) set, in order; ``prefix``
    (e.g. "plan.") only names the paths in error messages."""
    for path, value in settings:
        options = _set(options, path.split("."), value, prefix + path)
    return options


def apply_walk_settings(walk: T, settings: Iterable[Setting]) -> T:
    """A copy of a run's :class:`afmpc.factory.WalkOptions` with the "walk." settings and the
    controller's (``walk.controller``) set; the "plan." ones are left to the planner's options."""
    groups = split_settings(settings)
    walk = apply_settings(walk, groups["walk"], "walk.")
    controller = apply_controller_settings(walk.controller, groups["controller"])  # type: ignore[attr-defined]
    return dataclasses.replace(walk, controller=controller)  # type: ignore[type-var]


def apply_controller_settings(controller: T, settings: Iterable[Setting]) -> T:
    """A copy of a :class:`afmpc.controller_config.ControllerConfig` with the controller's
    settings (no prefix) set; ``limits.FIELD`` sets the MPC's and the WBC's contact limits at once,
    and the two must agree afterwards."""
    for path, value in settings:
        if path.startswith("limits."):  # the contact limits the MPC and the WBC share
            for part in ("mpc", "wbc"):
                controller = _set(controller, [part, *path.split(".")], value, path)
        else:
            controller = _set(controller, path.split("."), value, path)
    if controller.mpc.limits != controller.wbc.limits:  # type: ignore[attr-defined]
        raise ConfigError(
            "settings: the MPC's and the WBC's contact limits must agree; set them as limits.FIELD "
            "(all at once), not as mpc.limits or wbc.limits"
        )
    return controller


def _set(obj: Any, parts: list[str], text: str, full: str) -> Any:
    name = parts[0]
    fields = {f.name: f for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj) else {}
    if name not in fields:
        raise ConfigError(f"setting '{full}': unknown field '{name}'{_suggest(name, fields)}")
    current = getattr(obj, name)
    if len(parts) > 1:
        if not dataclasses.is_dataclass(current):
            raise ConfigError(f"setting '{full}': '{name}' is a value, not a group of settings")
        value = _set(current, parts[1:], text, full)
    else:
        if dataclasses.is_dataclass(current):
            first = dataclasses.fields(current)[0].name
            raise ConfigError(
                f"setting '{full}': '{name}' is a group of settings; set one of its fields, e.g. "
                f"{full}.{first}"
            )
        value = _parse(text, current, _hint(type(obj), name), full)
    try:
        return dataclasses.replace(obj, **{name: value})
    except ConfigError as exc:
        raise ConfigError(f"setting '{full}={text}': {exc}") from None
    except (TypeError, ValueError) as exc:  # a dataclass that checks with plain exceptions
        raise ConfigError(f"setting '{full}={text}': {exc}") from None


def _suggest(name: str, fields: dict) -> str:
    close = difflib.get_close_matches(name, list(fields), n=3)
    if close:
        return " (did you mean " + " or ".join(f"'{c}'" for c in close) + "?)"
    return f" (the fields: {', '.join(fields)})" if fields else ""


def _hint(cls: type, name: str) -> tuple[bool, type | None]:
    """(whether the dataclass field admits None, its one non-None type if it names one)."""
    try:
        hint = typing.get_type_hints(cls)[name]
    except Exception:  # an annotation that does not resolve: read its text
        return "None" in str(cls.__dataclass_fields__[name].type), None
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        return len(args) < len(typing.get_args(hint)), args[0] if len(args) == 1 else None
    return hint is type(None), hint if isinstance(hint, type) else None


def _parse(text: str, current: Any, hint: tuple[bool, type | None], full: str) -> Any:
    """``text`` as a value of the kind of ``current`` (or of the field's type when it is None)."""
    allows_none, kind = hint
    if text.lower() == "none":
        if allows_none or current is None:
            return None
        raise ConfigError(f"setting '{full}': it cannot be none")
    if current is None:  # a None default: the field's type says what to read
        if kind in (int, float):
            return _number(text, kind, full)
        if kind is str:
            return text
        raise ConfigError(f"setting '{full}': its default is none and its type cannot be read from text")
    if isinstance(current, bool):
        low = text.lower()
        if low in _TRUE or low in _FALSE:
            return low in _TRUE
        raise ConfigError(f"setting '{full}': expected true or false, got {text!r}")
    if isinstance(current, int | float):  # the declared type first: a float field may hold an int
        return _number(text, kind if kind in (int, float) else type(current), full)
    if isinstance(current, np.ndarray | tuple | list):
        return _sequence(text, current, full)
    if isinstance(current, str):
        return text
    raise ConfigError(f"setting '{full}': a {type(current).__name__} cannot be set from text")


def _number(text: str, kind: type, full: str) -> int | float:
    try:
        value = int(text) if kind is int else float(text)
    except ValueError:
        what = "an integer" if kind is int else "a number"
        raise ConfigError(f"setting '{full}': expected {what}, got {text!r}") from None
    if kind is float and not math.isfinite(value):
        raise ConfigError(f"setting '{full}': expected a finite number, got {text!r}")
    return value


def _sequence(text: str, current: np.ndarray | tuple | list, full: str) -> Any:
    items = [s.strip() for s in text.split(",")]
    n = np.size(current)
    if n and len(items) != n:
        raise ConfigError(f"setting '{full}': expected {n} comma-separated values, got {len(items)}")
    if isinstance(current, np.ndarray):
        values = [_number(s, float, full) for s in items]
        return np.asarray(values, dtype=current.dtype).reshape(current.shape)
    kinds = [type(v) if isinstance(v, int | float) and not isinstance(v, bool) else float for v in current]
    kinds = kinds or [float] * len(items)
    values = [_number(s, k, full) for s, k in zip(items, kinds, strict=True)]
    return type(current)(values)
