"""The Q2 walking controller: modes, signs in closed loop, limits, telemetry, parameters."""

import math

import numpy as np
import pytest

from udv_model import config, humanoid, slider
from udv_model.params import DEFAULT_SLIDER
from udv_walking_ctrl.controller import (
    CONTROLLERS,
    DEFAULT_LEVELS,
    TELEMETRY_KEYS,
    WalkingController,
    WalkingParams,
)
from udv_walking_ctrl.levels import TABLE1_PRESET, Levels, save_levels

ZERO = (0.0, 0.0)


def static_zmp_gain(params=humanoid.DEFAULT_HUMANOID):
    """dZMP/d(slider) per axis of the humanoid model (Eq. 15) standing still."""
    hip, jr, jl = humanoid.standing_posture(params)
    m = humanoid.link_masses(params)

    def zmp(s):
        pos = humanoid.link_com_positions(hip, jr, jl, params, np.array(s))
        return humanoid.zmp(pos, np.zeros_like(pos), m, params.g)

    d = 0.1
    return tuple((zmp(step) - zmp((0.0, 0.0)))[i] / d for i, step in enumerate(((d, 0.0), (0.0, d))))


def test_default_slider_signs_match_the_humanoid_model():
    gx, gy = static_zmp_gain()
    p = WalkingParams()
    assert np.sign(gx) == p.slider_sign_x and np.sign(gy) == p.slider_sign_y
    assert gx == pytest.approx(humanoid.DEFAULT_HUMANOID.slider_mass
                               / humanoid.link_masses().sum())  # the battery's mass share
    flipped = humanoid.HumanoidParams(slider_x_sign=-1.0)
    assert static_zmp_gain(flipped)[0] == pytest.approx(-gx)


def quasi_static_loop(controller, gain=None, offset=(0.03, -0.02), seconds=3.0):
    """ZMP = offset + gain * slider with the humanoid model's static gain
    (the battery's mass share, 0.15), desired ZMP = 0, sliders on udv_model.slider."""
    gain = static_zmp_gain() if gain is None else gain
    s = np.zeros((2, 2))
    err = []
    pos_max = 0.0
    for k in range(int(seconds / controller.dt)):
        zmp = (offset[0] + gain[0] * s[0, 0], offset[1] + gain[1] * s[1, 0])
        ux, uy, _ = controller.step(k * controller.dt, ZERO, zmp, (s[0, 0], s[1, 0]))
        s = slider.step(s, [ux, uy], controller.dt, DEFAULT_SLIDER)
        err.append(zmp)
        pos_max = max(pos_max, float(np.abs(s[:, 0]).max()))
    return np.array(err), pos_max


@pytest.mark.parametrize("name", CONTROLLERS)
def test_every_controller_is_negative_feedback(name):
    c = WalkingController(WalkingParams(controller=name))
    err, pos_max = quasi_static_loop(c)
    final = np.abs(err[-1])
    assert np.all(final < 0.75 * np.abs(err[0])), final  # the error shrank on both axes
    assert pos_max < DEFAULT_SLIDER.x.soft_limit


@pytest.mark.parametrize("name", ["pid", "vufc-adrc-kmeans"])
def test_slider_sign_parameter_flips_the_command(name):
    # A mechanism whose slider +x moves the ZMP -x: with slider_sign -1 the loop still closes.
    c = WalkingController(WalkingParams(controller=name, slider_sign_x=-1.0, slider_sign_y=-1.0))
    err, _ = quasi_static_loop(c, gain=(-0.15, -0.15))
    assert np.all(np.abs(err[-1]) < 0.75 * np.abs(err[0]))
    c1 = WalkingController(WalkingParams(controller=name))
    c2 = WalkingController(WalkingParams(controller=name, slider_sign_x=-1.0))
    u1 = c1.step(0.0, ZERO, (0.02, 0.0), ZERO)[0]
    u2 = c2.step(0.0, ZERO, (0.02, 0.0), ZERO)[0]
    assert u1 < 0.0 < u2


def test_positive_zmp_error_drives_the_slider_negative():
    for name in CONTROLLERS:
        c = WalkingController(WalkingParams(controller=name))
        ux, uy, tel = c.step(0.0, (0.0, 0.0), (0.02, -0.02), ZERO)
        assert ux < 0.0 < uy, name
        if name != "pid":
            assert tel["yd_x"] < 0.0 < tel["yd_y"]


def test_kmeans_and_fixed_modes_differ_only_by_scaling():
    ck = WalkingController(WalkingParams(controller="vufc-adrc-kmeans"))
    cf = WalkingController(WalkingParams(controller="vufc-adrc"))
    _, _, tk = ck.step(0.0, ZERO, (0.1, 0.05), ZERO)
    _, _, tf = cf.step(0.0, ZERO, (0.1, 0.05), ZERO)
    assert (tf["zeta_x"], tf["xi_x"], tf["gamma_x"]) == (1.0, 1.0, 1.0)
    assert tk["level_x"] == tf["level_x"] == 4  # |e| = 0.1: between Table 1's L4 and L5 centres
    assert tk["gamma_x"] == pytest.approx(1.25)
    assert abs(tk["yd_x"]) > abs(tf["yd_x"])


@pytest.mark.parametrize("name", CONTROLLERS)
def test_outputs_finite_and_bounded_on_random_inputs(name):
    p = WalkingParams(controller=name)
    c = WalkingController(p)
    rng = np.random.default_rng(42)
    for k in range(3000):
        scale = 10.0 ** rng.integers(-3, 3)
        zd = tuple(rng.normal(0, scale, 2))
        zm = tuple(rng.normal(0, scale, 2))
        pos = tuple(rng.uniform(-0.4, 0.4, 2))
        ux, uy, tel = c.step(k * c.dt, zd, zm, pos)
        for u in (ux, uy):
            assert math.isfinite(u) and abs(u) <= p.voltage_limit
        assert set(tel) == set(TELEMETRY_KEYS)
        assert all(math.isfinite(float(v)) for v in tel.values())
        assert 1 <= tel["level_x"] <= 5 and 1 <= tel["level_y"] <= 5
    ux, uy, _ = c.step(0.0, (1e300, -1e300), (-1e300, 1e300), (1e3, -1e3))
    assert math.isfinite(ux) and math.isfinite(uy)


def test_pid_is_zero_on_an_axis_that_would_push_beyond_the_soft_limit():
    p = WalkingParams(controller="pid")
    soft = p.soft_limit
    # ZMP behind its target -> the controller wants the slider toward +x / +y.
    c = WalkingController(p)
    ux, uy, tel = c.step(0.0, ZERO, (-0.1, -0.05), (soft + 0.001, soft - 0.05))
    assert ux == 0.0 and tel["soft_limited_x"] and not tel["soft_limited_y"]
    assert uy > 0.0
    c = WalkingController(p)
    ux, uy, tel = c.step(0.0, ZERO, (0.1, 0.05), (-soft, -soft - 0.01))
    assert ux == 0.0 and uy == 0.0 and tel["soft_limited_x"] and tel["soft_limited_y"]
    # Pulling back inward from beyond the limit is allowed.
    c = WalkingController(p)
    ux, _, tel = c.step(0.0, ZERO, (0.1, 0.0), (soft + 0.001, 0.0))
    assert ux < 0.0 and not tel["soft_limited_x"]


def run_inward_from_beyond_the_limit(c):
    """Slider reported beyond the soft limit, coasting inward at 0.5 m/s: the
    ADRC brakes with positive voltage, i.e. pushes outward, which is cut. The
    target itself is always inside (clipped to soft_limit - target_margin)."""
    soft = c.p.soft_limit
    out = []
    for k in range(20):
        y = soft + 0.015 - 0.5 * k * c.dt
        out.append(c.step(k * c.dt, ZERO, (-0.1, 0.0), (y, 0.0)))
    return out


@pytest.mark.parametrize("name", ["vufc-adrc", "vufc-adrc-kmeans"])
def test_adrc_is_zero_on_an_axis_that_would_push_beyond_the_soft_limit(name):
    c = WalkingController(WalkingParams(controller=name))
    out = run_inward_from_beyond_the_limit(c)
    cut = [tel["soft_limited_x"] for _, _, tel in out]
    assert any(cut)
    for ux, _, tel in out:
        if tel["soft_limited_x"]:
            assert ux == 0.0
        assert ux <= 0.0  # never an outward push while beyond the limit
    # The observer was told the cut voltage, not the SEF's +24 V.
    assert c._axes[0].adrc.u_applied == out[-1][0]
    assert out[-1][2]["soft_limited_x"] and c._axes[0].adrc.u_applied == 0.0


@pytest.mark.parametrize("arg", [1, 2, 3])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_inputs_raise(arg, bad):
    c = WalkingController()
    args = [0.0, (0.0, 0.0), (0.01, 0.0), (0.0, 0.0)]
    args[arg] = (0.0, bad)
    with pytest.raises(ValueError):
        c.step(*args)
    with pytest.raises(ValueError):
        c.step(bad, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))
    with pytest.raises(ValueError, match="pair"):
        c.step(0.0, (0.0,), (0.0, 0.0), (0.0, 0.0))
    # State is untouched by the rejected call: the next good step still works.
    ux, _, _ = c.step(0.0, (0.0, 0.0), (0.01, 0.0), (0.0, 0.0))
    assert math.isfinite(ux)


def test_reset_restarts_from_scratch():
    c = WalkingController()
    seq = [(k * c.dt, ZERO, (0.02 * math.sin(k / 50), 0.01), (0.001 * k, 0.0)) for k in range(200)]
    first = [c.step(*a)[:2] for a in seq]
    c.reset()
    again = [c.step(*a)[:2] for a in seq]
    assert first == again
    c2 = WalkingController()
    c2.step(*seq[0])
    assert [c2.step(*a)[:2] for a in seq[1:3]] == first[1:3]


def test_adrc_starts_at_the_slider_position():
    c = WalkingController(WalkingParams(controller="vufc-adrc"))
    _, _, tel = c.step(0.0, ZERO, ZERO, (0.2, -0.1))
    assert tel["z1_x"] == pytest.approx(0.2) and tel["z1_y"] == pytest.approx(-0.1)
    # Zero error: the target is the centre; the TD moves there gradually, not in one step.
    assert abs(tel["rd1_x"] - 0.2) < 1e-3


def test_levels_selection(tmp_path):
    assert WalkingController(WalkingParams(levels_file="")).levels is DEFAULT_LEVELS
    assert WalkingController(WalkingParams(levels_file="table1")).levels == TABLE1_PRESET
    custom = Levels(x=tuple((e * 2, ec * 2) for e, ec in TABLE1_PRESET.x), y=TABLE1_PRESET.y,
                    source="custom")
    path = tmp_path / "levels.json"
    save_levels(custom, path)
    c = WalkingController(WalkingParams(levels_file=str(path)))
    assert c.levels == custom
    _, _, tel = c.step(0.0, ZERO, (0.0611, 0.0), ZERO)
    assert tel["level_x"] == 2  # Table 1's L3 |e| is near the doubled L2 centre
    with pytest.raises(FileNotFoundError, match="missing.json"):
        WalkingController(WalkingParams(levels_file=str(tmp_path / "missing.json")))
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match="bad.json.*missing key"):
        WalkingController(WalkingParams(levels_file=str(tmp_path / "bad.json")))


def test_parameters_build_from_flat_values_and_validate():
    p = config.build(WalkingParams, {"controller": "pid", "adrc_y.omega_c": 300.0, "vufc_x.k_e": 10.0})
    assert p.controller == "pid" and p.adrc_y.omega_c == 300.0 and p.vufc_x.k_e == 10.0
    assert p.adrc_y.omega_o == 1200.0 and p.adrc_x.omega_o == 1000.0  # per-axis defaults kept
    assert p.vufc_y.k_e == 16.0
    names = {row["name"] for row in config.describe(WalkingParams)}
    assert {"controller", "levels_file", "adrc_x.omega_o", "adrc_y.omega_o", "vufc_y.k_ec",
            "pid.kp"} <= names
    with pytest.raises(config.ParameterError):
        config.build(WalkingParams, {"controller": "lqr"})
    with pytest.raises(config.ParameterError, match="k_y"):
        config.build(WalkingParams, {"vufc_x.k_y": 0.5})
    with pytest.raises(config.ParameterError, match="td_h0"):
        config.build(WalkingParams, {"control_rate_hz": 100.0})


@pytest.mark.parametrize("controller", ["pid", "vufc-adrc"])
def test_feedback_filter_slows_the_law_but_not_the_grading(controller):
    """feedback_filter_tau low-passes ZMP_e for the control law only: after an
    error step the filtered law has moved less, the level is the same."""
    runs = {}
    for tau in (0.0, 0.2):
        c = WalkingController(WalkingParams(controller=controller, feedback_filter_tau=tau))
        c.step(0.0, ZERO, ZERO, ZERO)
        for k in range(1, 21):
            ux, _, tel = c.step(k * 1e-3, ZERO, (0.04, 0.0), ZERO)
        runs[tau] = (abs(ux), abs(tel["yd_x"]), tel["level_x"])
    assert runs[0.2][2] == runs[0.0][2]
    if controller == "pid":
        assert 0.0 < runs[0.2][0] < 0.5 * runs[0.0][0]
    else:
        assert 0.0 < runs[0.2][1] < 0.9 * runs[0.0][1]  # ZMP_ec of the filtered error still acts


def test_shipped_default_levels_are_the_trained_file():
    """The default levels file is the output of `udv levels train --seed 1`:
    five ordered levels per axis whose L1 and L5 bracket the data's errors,
    distinct from Table 1, and it installs with the package."""
    from udv_walking_ctrl.controller import DEFAULT_LEVELS_FILE
    from udv_walking_ctrl.levels import load_levels

    assert DEFAULT_LEVELS_FILE.is_file()
    lv = load_levels(DEFAULT_LEVELS_FILE)
    assert lv == DEFAULT_LEVELS and lv != TABLE1_PRESET
    for axis in ("x", "y"):
        c = np.asarray(lv.centres(axis))
        norm = np.sqrt(0.7 * c[:, 0] ** 2 + 0.3 * c[:, 1] ** 2)
        assert np.all(np.diff(norm) > 0)
        assert 0.001 < c[0, 0] < 0.02 and 0.05 < c[-1, 0] < 0.3


def test_adrc_starts_from_the_measured_slider_velocity():
    """At the gait's first step the ADRC starts from the encoders' state (bumpless), not at rest:
    its velocity estimate is the slider's, and the first command is small."""
    v0 = (0.0084, -0.003)
    ctrl = WalkingController(WalkingParams(control_rate_hz=200.0))
    ux, uy, tel = ctrl.step(0.0, (0.06, -0.15), (0.06, -0.15), (0.0006, 0.0), v0)
    assert (tel["z2_x"], tel["z2_y"]) == pytest.approx(v0, abs=1e-12)
    assert max(abs(ux), abs(uy)) < 2.5
    _, _, tel = WalkingController(WalkingParams(control_rate_hz=200.0)).step(
        0.0, (0.06, -0.15), (0.06, -0.15), (0.0006, 0.0))
    assert (tel["z2_x"], tel["z2_y"]) == (0.0, 0.0)  # no velocity given: at rest
    with pytest.raises(ValueError, match="slider_vel"):
        WalkingController().step(0.0, ZERO, ZERO, ZERO, (math.nan, 0.0))
