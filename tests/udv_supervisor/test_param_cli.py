"""``udv param get|set``: the value read as ``ros2 param set`` reads it, bad arguments, no node."""

from __future__ import annotations

import pytest
from rcl_interfaces.msg import ParameterType as T

from udv_supervisor import cli
from udv_supervisor.param_cli import parse_value
from udv_supervisor.param_client import as_type


@pytest.mark.parametrize("text,value", [("60", 60), ("0.5", 0.5), ("true", True), ("pid", "pid"),
                                        ("[1, 2.5]", [1, 2.5]), ("'60'", "60"), ("-1.0e-3", -1e-3),
                                        ("-1e-3", "-1e-3")])  # YAML 1.1: no dot, no float
def test_a_value_is_read_as_yaml(text, value):
    v = parse_value(text)
    assert v == value and type(v) is type(value)


@pytest.mark.parametrize("text", ["", "~", "{a: 1}", "[1, 2"])
def test_what_no_parameter_holds_is_refused(text):
    with pytest.raises(ValueError, match="VALUE"):
        parse_value(text)


def test_a_whole_number_for_a_double_is_that_double_and_nothing_else_is_changed():
    assert as_type(60, T.PARAMETER_DOUBLE) == 60.0 and type(as_type(60, T.PARAMETER_DOUBLE)) is float
    assert as_type([1, 2.5], T.PARAMETER_DOUBLE_ARRAY) == [1.0, 2.5]
    assert all(type(v) is float for v in as_type([1, 2], T.PARAMETER_DOUBLE_ARRAY))
    assert as_type(True, T.PARAMETER_DOUBLE) is True  # the node refuses it, with its own words
    assert as_type(60, T.PARAMETER_INTEGER) == 60 and type(as_type(60, T.PARAMETER_INTEGER)) is int
    assert as_type("pid", T.PARAMETER_DOUBLE) == "pid"
    assert as_type("-1e-3", T.PARAMETER_DOUBLE) == -1e-3 and as_type("-1e-3", T.PARAMETER_STRING) == "-1e-3"


@pytest.mark.parametrize("argv,why", [
    (["param", "set", "udv_steering_ctrl", "gains.kp0"], "VALUE is missing"),
    (["param", "get", "udv_steering_ctrl", "gains.kp0", "3"], "takes no VALUE"),
    (["param", "set", "udv_steering_ctrl", "gains.kp0", "{a: 1}"], "not a parameter value"),
    (["param", "get", "udv_steering_ctrl", "gains.kp0", "--domain-id", "300"], "--domain-id"),
])
def test_bad_arguments_exit_2_naming_them(argv, why, capsys):
    assert cli.main(argv) == 2
    assert why in capsys.readouterr().err


def test_a_node_that_is_not_there_exits_1_naming_it_and_the_domain(capsys):
    assert cli.main(["param", "get", "udv_nobody_here", "gains.kp0", "--wait", "0.5"]) == 1
    err = capsys.readouterr().err
    assert "no node /udv_nobody_here answered on ROS_DOMAIN_ID" in err and "Traceback" not in err, err
