"""Parameters declared once: loading, validation, error messages."""

from dataclasses import dataclass, field

import pytest

from udv_model import config
from udv_model.config import ParameterError, param


@dataclass(frozen=True)
class Inner:
    gain: float = param(1.0, "a gain", lo=0.0, hi=10.0)
    mode: str = param("a", "a mode", choices=("a", "b"))


@dataclass(frozen=True)
class Outer:
    rate: float = param(100.0, "rate", lo=1.0, hi=1000.0, unit="Hz")
    n: int = param(3, "count", lo=1)
    flag: bool = param(False, "flag")
    inner: Inner = field(default_factory=Inner)


def test_build_defaults_and_overrides():
    o = config.build(Outer, {"rate": 50, "inner.gain": 2.5, "inner.mode": "b"})
    assert o.rate == 50.0 and isinstance(o.rate, float) and o.inner.gain == 2.5 and o.inner.mode == "b"
    assert config.build(Outer) == Outer()


@pytest.mark.parametrize("values, name", [
    ({"rate": 0.5}, "'rate': 0.5 is below its minimum 1.0"), ({"inner.gain": 11}, "'inner.gain'"),
    ({"n": 2.5}, "'n': expected an integer"), ({"flag": 1}, "'flag': expected a bool"),
    ({"inner.mode": "c"}, "'inner.mode'"), ({"rate": float("nan")}, "'rate': must be finite"),
    ({"rat": 1.0}, "unknown parameter"), ({"rate": "fast"}, "'rate': expected a number")])
def test_bad_values_name_the_parameter(values, name):
    with pytest.raises(ParameterError, match=name):
        config.build(Outer, values)


def test_load_ros_yaml(tmp_path):
    f = tmp_path / "p.yaml"
    f.write_text("/**:\n  ros__parameters:\n    rate: 10.0\nmy_node:\n  ros__parameters:\n"
                 "    rate: 20.0\n    inner:\n      gain: 3.0\n")
    vals = config.load_yaml(f, "my_node")
    assert vals == {"rate": 20.0, "inner.gain": 3.0}
    assert config.build(Outer, vals).inner.gain == 3.0
    assert config.load_yaml(f, "other") == {"rate": 10.0}


def test_load_yaml_errors(tmp_path):
    with pytest.raises(ParameterError, match="does not exist"):
        config.load_yaml(tmp_path / "missing.yaml", "n")
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ParameterError, match="not valid YAML"):
        config.load_yaml(bad, "n")
    nosec = tmp_path / "nosec.yaml"
    nosec.write_text("n:\n  rate: 1\n")
    with pytest.raises(ParameterError, match="ros__parameters"):
        config.load_yaml(nosec, "n")


def test_describe_lists_every_leaf():
    names = [r["name"] for r in config.describe(Outer)]
    assert names == ["rate", "n", "flag", "inner.gain", "inner.mode"]


def test_an_unreadable_or_misshapen_file_is_a_parameter_error(tmp_path):
    """Each of these raised a traceback (UnicodeDecodeError, IsADirectoryError, AttributeError)."""
    binary = tmp_path / "b.yaml"
    binary.write_bytes(b"\x00\xff\xfe")
    not_params = tmp_path / "n.yaml"
    not_params.write_text("my_node:\n  ros__parameters: 5\n")
    for path, why in ((binary, "cannot be read"), (tmp_path, "cannot be read"),
                      (not_params, "ros__parameters must be a mapping")):
        with pytest.raises(config.ParameterError, match=why):
            config.load_yaml(path, "my_node")


def test_an_instance_built_in_code_meets_the_declared_ranges():
    """``config.check``: the same rule for an instance built in code as for a file's values."""
    config.check(Outer())
    for bad, named in ((Outer(rate=0.5), "'rate': 0.5 is below its minimum"), (Outer(n=True), "'n': expected an integer"),
                       (Outer(inner=Inner(gain=11.0)), "'inner.gain'"), (Outer(inner=Inner(mode="c")), "'inner.mode'")):
        with pytest.raises(ParameterError, match=named):
            config.check(bad)
