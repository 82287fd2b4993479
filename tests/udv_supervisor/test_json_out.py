"""JSON outputs: an undefined figure is null, never NaN (which no strict parser reads)."""

import json
import math

import numpy as np

from udv_supervisor import cli, json_out


def strict(text: str):
    def refuse(name):
        raise ValueError(f"{name} in the JSON")
    return json.loads(text, parse_constant=refuse)


def test_non_finite_floats_become_null_at_any_depth():
    obj = {"a": math.nan, "b": [1.0, math.inf, {"c": -math.inf}], "d": (np.float64("nan"), np.int64(3)),
           "e": np.array([1.5, np.nan]), "f": "nan", "g": True}
    assert strict(json_out.dumps(obj)) == {"a": None, "b": [1.0, None, {"c": None}], "d": [None, 3],
                                           "e": [1.5, None], "f": "nan", "g": True}


def test_a_steady_turn_too_short_to_settle_has_null_times(capsys):
    """4 s: K has not risen to 90 % of its step, so the rise and settling times are undefined.
    They were written as NaN."""
    assert cli.main(["sim", "steering", "--duration", "4", "--json"]) == 0
    out = strict(capsys.readouterr().out)
    assert out["rise_time_s"] is None and out["settling_time_s"] is None
    assert isinstance(out["K_final"], float) and 0.00097 < out["K_final"] < 0.0024  # defined: a number
