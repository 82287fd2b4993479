"""A meta-test, as python-control has: every public class, function and method of the six
packages (the pure core, the models, control laws, estimators, automaton and plants, as much as
the nodes, the tools and the command line) says what it is in a docstring and has type hints on
every parameter and its return.

Public: a name without a leading underscore, defined in the module itself (not imported into
it); methods and properties defined in the class's own body, dunders left out. A method that
overrides a documented one may leave its docstring to the base (``inspect.getdoc`` looks it
up); a class may not (a node would pass on rclpy's ``Node`` docstring). A dataclass without a
docstring of its own gets one from ``dataclasses`` (its signature), which does not count.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("udv_model", "udv_msgs_py", "udv_steering_ctrl", "udv_walking_ctrl", "udv_sim_bridge", "udv_supervisor")


def package_modules() -> list[str]:
    """Every module of the six packages but ``__init__`` and ``__main__``."""
    out = []
    for pkg in PACKAGES:
        src = ROOT / "src" / pkg
        for f in sorted((src / pkg).rglob("*.py")):
            if f.stem not in ("__init__", "__main__"):
                out.append(".".join(f.relative_to(src).with_suffix("").parts))
    return out


MODULES = package_modules()


def _own_doc(cls: type) -> str | None:
    """The class's own docstring: not a base's (rclpy's Node has one), nor the signature that
    dataclasses writes for a dataclass without one."""
    own = vars(cls).get("__doc__")
    if not own or not own.strip():
        return None
    if dataclasses.is_dataclass(cls) and own.startswith(f"{cls.__name__}("):
        return None
    return own


def _signature_gaps(fn, name: str, is_method: bool) -> list[str]:
    try:
        sig = inspect.signature(fn)
    except (TypeError, ValueError):  # a builtin: nothing to read
        return []
    params = list(sig.parameters.values())
    if is_method and params and params[0].name in ("self", "cls"):
        params = params[1:]
    gaps = [f"{name}: parameter {p.name} has no type hint" for p in params if p.annotation is inspect.Parameter.empty]
    if sig.return_annotation is inspect.Signature.empty and fn.__name__ != "__init__":
        gaps.append(f"{name}: no return type hint")
    return gaps


def gaps_of_class(cls: type, prefix: str) -> list[str]:
    out = [] if _own_doc(cls) else [f"{prefix}: no docstring"]
    for attr, raw in vars(cls).items():
        if attr.startswith("_"):
            continue
        name = f"{prefix}.{attr}"
        if isinstance(raw, property):
            if raw.fget is None:
                continue
            if not inspect.getdoc(raw) and not _inherited_doc(cls, attr):
                out.append(f"{name}: no docstring")
            out += _signature_gaps(raw.fget, name, True)
            continue
        fn = raw.__func__ if isinstance(raw, (staticmethod, classmethod)) else raw
        if not inspect.isfunction(fn):
            continue
        if not inspect.getdoc(getattr(cls, attr)):
            out.append(f"{name}: no docstring")
        out += _signature_gaps(fn, name, not isinstance(raw, staticmethod))
    return out


def _inherited_doc(cls: type, attr: str) -> bool:
    return any(inspect.getdoc(vars(base)[attr]) for base in cls.__mro__[1:] if attr in vars(base))


def gaps_of_module(mod) -> list[str]:
    out = []
    for name, obj in vars(mod).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
            continue
        if inspect.isclass(obj):
            out += gaps_of_class(obj, name)
        elif inspect.isfunction(obj):
            if not inspect.getdoc(obj):
                out.append(f"{name}: no docstring")
            out += _signature_gaps(obj, name, False)
    return out


def test_the_check_finds_what_is_missing(monkeypatch):
    import sys
    import types

    mod = types.ModuleType("fake_core")
    monkeypatch.setitem(sys.modules, "fake_core", mod)  # dataclasses looks its module up
    src = '''
from dataclasses import dataclass
import numpy as np

def good(x: float) -> float:
    """Doubled."""
    return 2 * x

def no_doc(x: float) -> float:
    return x

def no_hints(x, y=1):
    """Undocumented types."""
    return x

@dataclass(frozen=True)
class Params:
    a: float = 1.0

class Base:
    """A base."""
    def step(self, u: float) -> float:
        """One step."""
        return u

class Undocumented(Base):
    pass

class Child(Base):
    """A child."""
    def step(self, u: float) -> float:
        return u
    @property
    def value(self):
        return 1.0
    def _private(self, x):
        return x
'''
    exec(compile(src, "fake_core", "exec"), mod.__dict__)
    gaps = gaps_of_module(mod)
    assert "good: no docstring" not in gaps and not any(g.startswith("good:") for g in gaps)
    assert "no_doc: no docstring" in gaps
    assert "no_hints: parameter x has no type hint" in gaps and "no_hints: parameter y has no type hint" in gaps
    assert "no_hints: no return type hint" in gaps
    assert "Params: no docstring" in gaps
    assert not any(g.startswith("Child.step") for g in gaps)  # the base's docstring stands
    assert "Undocumented: no docstring" in gaps  # a class's does not
    assert "Child.value: no docstring" in gaps and "Child.value: no return type hint" in gaps
    assert not any("_private" in g for g in gaps)


def test_every_package_module_is_checked():
    assert len(MODULES) > 80
    assert {"udv_model.vehicle", "udv_walking_ctrl.adrc", "udv_supervisor.cli", "udv_msgs_py.convert",
            "udv_supervisor.bench.graph"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_every_module_is_documented_and_typed(name: str):
    gaps = gaps_of_module(importlib.import_module(name))
    assert not gaps, f"{name}:\n  " + "\n  ".join(gaps)
