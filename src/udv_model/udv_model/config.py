"""Parameters declared once: type, range, unit and description per field.

Every node's parameters are a frozen dataclass whose fields are made with
:func:`param`. The same declaration serves three readers:

* the ROS 2 node declares its parameters from it (with descriptors and
  ranges, see ``udv_msgs_py.ros_params``), so ``--ros-args --params-file`` works;
* the library loop loads the same ROS 2 parameter YAML with :func:`load_yaml`;
* the README's parameter tables come from :func:`describe`.

A bad value raises :class:`ParameterError` naming the parameter; nodes stop
with that message at start-up.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path
from typing import Any, Mapping, TypeVar

import yaml

T = TypeVar("T")


class ParameterError(ValueError):
    """A parameter value is missing, of the wrong type or out of range."""


#: A node's exit status when it stopped on a :class:`ParameterError` (``udv_msgs_py.node_tools.run_node``,
#: the recorder, the live view) or on a bad command line (``udv_compose``): the launcher does not
#: respawn such a node, since the next start would read the same values.
PARAMETER_ERROR_EXIT = 2


#: The largest seed a run takes (its noise streams are seeded with it; a ROS integer
#: parameter, kept within 31 bits).
SEED_MAX = 2**31 - 1


def param(default: Any, description: str, *, lo: float | None = None,
          hi: float | None = None, unit: str = "", choices: tuple | None = None,
          tunable: bool = False) -> Any:
    """A dataclass field with its ROS parameter metadata. ``tunable``: the node takes a new value
    while it runs (``ros2 param set``; a controller's gains), where every other parameter is
    read-only once the node has started."""
    meta = {"description": description, "lo": lo, "hi": hi, "unit": unit, "choices": choices,
            "tunable": tunable}
    if isinstance(default, (list, dict)):
        raise TypeError("use tuples for sequence parameters")
    return dataclasses.field(default=default, metadata=meta)


def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def is_group(tp: Any) -> bool:
    """True when ``tp`` is a dataclass type: a group of nested parameters."""
    return dataclasses.is_dataclass(tp) and isinstance(tp, type)


def flat_fields(cls: type, prefix: str = "") -> list[tuple[str, Any, dataclasses.Field]]:
    """``(dotted name, type, field)`` for every leaf parameter of ``cls``."""
    out = []
    hints = _hints(cls)
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        name = prefix + f.name
        if is_group(tp):
            out.extend(flat_fields(tp, name + "."))
        else:
            out.append((name, tp, f))
    return out


def defaults(cls: type) -> dict[str, Any]:
    """Flat ``{dotted name: default}`` of ``cls``."""
    inst = cls()
    out = {}
    for name, _tp, _f in flat_fields(cls):
        v: Any = inst
        for part in name.split("."):
            v = getattr(v, part)
        out[name] = v
    return out


def _coerce(name: str, tp: Any, value: Any, f: dataclasses.Field) -> Any:
    meta = f.metadata
    origin = typing.get_origin(tp)
    if tp is bool:
        if not isinstance(value, bool):
            raise ParameterError(f"parameter '{name}': expected a bool, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(f"parameter '{name}': expected an integer, got {value!r}")
        out: Any = value
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParameterError(f"parameter '{name}': expected a number, got {value!r}")
        out = float(value)
        if not math.isfinite(out):
            raise ParameterError(f"parameter '{name}': must be finite, got {value!r}")
    elif tp is str:
        if not isinstance(value, str):
            raise ParameterError(f"parameter '{name}': expected a string, got {value!r}")
        out = value
    elif origin is tuple:
        args = typing.get_args(tp)
        elem = args[0]
        if not isinstance(value, (list, tuple)):
            raise ParameterError(f"parameter '{name}': expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            pass
        elif len(value) != len(args):
            raise ParameterError(f"parameter '{name}': expected {len(args)} values, got {len(value)}")
        out = tuple(_coerce(name, elem, v, f) for v in value)
        return out
    else:
        raise ParameterError(f"parameter '{name}': unsupported type {tp!r}")
    lo, hi, choices = meta.get("lo"), meta.get("hi"), meta.get("choices")
    if lo is not None and out < lo:
        raise ParameterError(f"parameter '{name}': {out!r} is below its minimum {lo}")
    if hi is not None and out > hi:
        raise ParameterError(f"parameter '{name}': {out!r} is above its maximum {hi}")
    if choices is not None and out not in choices:
        raise ParameterError(f"parameter '{name}': {out!r} is not one of {choices}")
    return out


def check(inst: Any, prefix: str = "") -> None:
    """The declared types, ranges and choices (:func:`param`) of an instance built in code, as
    :func:`build` checks a file's values; :class:`ParameterError` naming the first bad field
    (``prefix`` + its name; groups in turn). Cross-field checks stay with the class's
    ``validate``."""
    hints = _hints(type(inst))
    for f in dataclasses.fields(inst):
        tp, name, value = hints[f.name], prefix + f.name, getattr(inst, f.name)
        if is_group(tp):
            check(value, name + ".")
        else:
            _coerce(name, tp, value, f)


def build(cls: type[T], values: Mapping[str, Any] | None = None) -> T:
    """Make ``cls`` from flat dotted ``values`` (missing ones take defaults).

    Unknown names are an error (a typo in a YAML file must not pass silently).
    Groups may define ``validate()`` for cross-field checks; it is called.
    """
    values = dict(values or {})
    known = {name for name, _tp, _f in flat_fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ParameterError(f"unknown parameter(s): {', '.join(unknown)}")
    return _build(cls, values, "")


def _build(cls: type, values: dict[str, Any], prefix: str) -> Any:
    hints = _hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        name = prefix + f.name
        if is_group(tp):
            kwargs[f.name] = _build(tp, values, name + ".")
        elif name in values:
            kwargs[f.name] = _coerce(name, tp, values[name], f)
    inst = cls(**kwargs)
    validate = getattr(inst, "validate", None)
    if callable(validate):
        try:
            validate()
        except ParameterError:
            raise
        except ValueError as exc:
            raise ParameterError(f"{prefix.rstrip('.') or cls.__name__}: {exc}") from exc
    return inst


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested YAML mapping to flat dotted names."""
    out: dict[str, Any] = {}
    for k, v in tree.items():
        name = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, name + "."))
        else:
            out[name] = v
    return out


def load_sections(path: str | Path) -> dict[str, dict[str, Any]]:
    """Every section of a ROS 2 parameter file: ``{section name: flat parameters}``.

    :class:`ParameterError` for a file that is missing, unreadable, not YAML, or not laid out
    as one (``NODE: {ros__parameters: {...}}`` at the top level)."""
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except FileNotFoundError as exc:
        raise ParameterError(f"parameter file {path} does not exist") from exc
    except (OSError, UnicodeDecodeError) as exc:  # a directory, no permission, not text
        raise ParameterError(f"parameter file {path} cannot be read: {exc}") from exc
    except yaml.YAMLError as exc:
        raise ParameterError(f"parameter file {path} is not valid YAML: {exc}") from exc
    if doc is None:
        return {}
    if not isinstance(doc, Mapping):
        raise ParameterError(f"parameter file {path}: top level must be a mapping of node names")
    out: dict[str, dict[str, Any]] = {}
    for key, section in doc.items():
        if not isinstance(section, Mapping) or "ros__parameters" not in section:
            raise ParameterError(f"parameter file {path}: section '{key}' has no ros__parameters")
        params = section["ros__parameters"]
        if params is not None and not isinstance(params, Mapping):
            raise ParameterError(f"parameter file {path}: section '{key}': ros__parameters must be a mapping "
                                 f"of parameter names, got {params!r}")
        out[str(key)] = flatten(params or {})
    return out


def load_yaml(path: str | Path, node_name: str) -> dict[str, Any]:
    """Read a ROS 2 parameter file and return ``node_name``'s flat parameters.

    Both ``node_name:`` and ``/**:`` sections are honoured (the node's own
    section wins), as rcl does.
    """
    sections = load_sections(path)
    out: dict[str, Any] = {}
    for key in ("/**", node_name, "/" + node_name):
        out.update(sections.get(key, {}))
    return out


def describe(cls: type) -> list[dict[str, Any]]:
    """Rows ``name, type, default, range, unit, description`` for docs."""
    rows = []
    dflt = defaults(cls)
    for name, tp, f in flat_fields(cls):
        m = f.metadata
        rng = ""
        if m.get("lo") is not None or m.get("hi") is not None:
            rng = f"[{m.get('lo', '')}, {m.get('hi', '')}]"
        if m.get("choices"):
            rng = " / ".join(map(str, m["choices"]))
        rows.append({"name": name, "type": getattr(tp, "__name__", str(tp)), "default": dflt[name],
                     "range": rng, "unit": m.get("unit", ""), "description": m.get("description", ""),
                     "tunable": bool(m.get("tunable"))})
    return rows


def tunable_names(cls: type) -> tuple[str, ...]:
    """The dotted names of ``cls``'s parameters declared ``tunable`` (:func:`param`)."""
    return tuple(name for name, _tp, f in flat_fields(cls) if f.metadata.get("tunable"))


def values_of(inst: Any) -> dict[str, Any]:
    """Flat dotted ``{name: value}`` of a parameter dataclass instance (:func:`build`'s inverse)."""
    out: dict[str, Any] = {}
    for name, _tp, _f in flat_fields(type(inst)):
        v = inst
        for part in name.split("."):
            v = getattr(v, part)
        out[name] = v
    return out
