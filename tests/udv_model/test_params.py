"""Derived and chosen parameters (docs/parameters.md): derivation and validation."""

from __future__ import annotations

import dataclasses
import math

import pytest
from udv_model.params import (
    DEFAULT_SLIDER,
    DEFAULT_VEHICLE,
    SliderAxisParams,
    SliderParams,
    VehicleParams,
    current_constant_for_b0,
    derive_axle_parameters,
    make_slider_axis,
    make_vehicle,
)

from udv_model import paper, params


def _K(m, L, a, b, C1, C2):
    # Eq. 8 with positive stiffnesses, written out independently of vehicle.py.
    return m / L**2 * (b / C1 - a / C2)


def test_derivation_reproduces_both_paper_stability_factors():
    v = DEFAULT_VEHICLE
    s = v.m_s / v.m
    y1 = paper.SLIDER_X_AT_K_DESIRED
    K0 = _K(v.m, v.L, v.a0, v.b0, v.C1, v.C2)
    K1 = _K(v.m, v.L, v.a0 + s * y1, v.b0 - s * y1, v.C1, v.C2)
    assert K0 == pytest.approx(paper.K_UNCONTROLLED, abs=1e-9, rel=1e-9)
    assert K1 == pytest.approx(paper.K_DESIRED, abs=1e-9, rel=1e-9)


def test_derived_values():
    v = DEFAULT_VEHICLE
    assert v.C1 == v.C2
    assert v.C1 == pytest.approx(8420.7459, rel=1e-7)
    assert v.b0 - v.a0 == pytest.approx(0.0588105, rel=1e-5)
    assert v.a0 + v.b0 == pytest.approx(v.L, rel=1e-12)
    # COM ahead of the wheelbase centre: understeer with equal axle stiffness.
    assert v.a0 < v.L / 2 < v.b0
    assert v.Iz == pytest.approx(v.m * v.a0 * v.b0, rel=1e-12)
    assert (v.m, v.m_s, v.L, v.mu) == (200.0, 30.0, 1.2, 0.9)
    assert v.tyre_linear_limit_g == paper.TYRE_LINEAR_LIMIT_G


def test_derivation_round_trip_on_other_vehicle():
    # Build K0, K1 from a known vehicle and recover its C and a0.
    m, m_s, L, C, a0 = 350.0, 40.0, 1.6, 20000.0, 0.7
    b0 = L - a0
    s = m_s / m
    y1 = -0.2
    K0 = _K(m, L, a0, b0, C, C)
    K1 = _K(m, L, a0 + s * y1, b0 - s * y1, C, C)
    d = derive_axle_parameters(m, m_s, L, K0, K1, y1)
    assert d.C == pytest.approx(C, rel=1e-10)
    assert d.a0 == pytest.approx(a0, rel=1e-10)
    assert d.b0 == pytest.approx(b0, rel=1e-10)


def test_derivation_rejects_unphysical_data():
    # K falling when the COM moves forward needs negative stiffness.
    with pytest.raises(ValueError, match="negative cornering stiffness"):
        derive_axle_parameters(K0=0.0024, K1=0.00097, y1=-0.289)
    # A huge K0 puts the COM in front of the front axle.
    with pytest.raises(ValueError, match="outside the wheelbase"):
        derive_axle_parameters(K0=0.1, K1=0.1001, y1=-0.289)
    with pytest.raises(ValueError):
        derive_axle_parameters(m_s=250.0)


def test_characteristic_speeds_match_paper_statements():
    # u_ch = sqrt(1/K) depends only on K; checked here against section 6.2.
    after = math.sqrt(1 / paper.K_DESIRED) * 3.6
    before = math.sqrt(1 / paper.K_UNCONTROLLED) * 3.6
    assert after == pytest.approx(73.48, abs=0.01)
    assert abs(after - paper.CHARACTERISTIC_SPEED_AFTER_KMH) < 2.0  # "about 75"
    assert before > paper.CHARACTERISTIC_SPEED_BEFORE_MIN_KMH  # "exceeded 105"


def test_slider_b0_is_paper_value_exactly():
    for ax in DEFAULT_SLIDER.axes:
        assert ax.b0 == pytest.approx(paper.SLIDER_B0, rel=1e-12)
        assert ax.Ka * ax.Kt * ax.r_g / ax.J == pytest.approx(0.08, rel=1e-12)
        assert ax.r_g == pytest.approx(0.02 / (2 * math.pi), rel=1e-15)
        assert ax.J == pytest.approx(ax.J_drive + ax.payload_mass * ax.r_g**2, rel=1e-15)
        # Damping derived from the rated speed: b0 * u_max / a = 1 m/s.
        assert ax.top_speed == pytest.approx(params.RATED_SLIDER_SPEED, rel=1e-12)
        assert ax.a == pytest.approx(paper.SLIDER_B0 * ax.u_max / params.RATED_SLIDER_SPEED, rel=1e-12)
        assert ax.u_max == 24.0
        assert ax.soft_limit < ax.hard_stop
    assert DEFAULT_SLIDER.x == DEFAULT_SLIDER.y
    assert DEFAULT_SLIDER.x.payload_mass == DEFAULT_VEHICLE.m_s


def test_slider_derived_numbers():
    ax = DEFAULT_SLIDER.x
    assert ax.J == pytest.approx(3.6396e-4, rel=1e-4)
    assert ax.Ka == pytest.approx(0.18295, rel=1e-4)
    assert ax.max_acceleration == pytest.approx(0.08 * 24, rel=1e-12)
    assert ax.top_speed == pytest.approx(0.08 * 24 / ax.a, rel=1e-12)
    assert current_constant_for_b0(0.08, ax.J, ax.Kt, ax.r_g) == pytest.approx(ax.Ka, rel=1e-15)
    other = make_slider_axis(b0=0.05, lead=0.01)
    assert other.b0 == pytest.approx(0.05, rel=1e-12)


def test_slider_reaches_paper_target_inside_soft_limit():
    assert abs(paper.SLIDER_X_AT_K_DESIRED) < DEFAULT_SLIDER.x.soft_limit


@pytest.mark.parametrize("field, value", [
    ("m", 0.0), ("m", -5.0), ("m_s", 0.0), ("m_s", 250.0), ("L", -1.0),
    ("a0", 0.0), ("a0", -0.1), ("b0", 0.0), ("C1", 0.0), ("C2", -1.0), ("Iz", 0.0),
    ("wheel_radius", 0.0), ("track_width", -0.8), ("mu", 0.0), ("mu", 0.2),
    ("tyre_linear_limit_g", 0.0), ("speed_time_constant", -0.1),
    ("min_slip_speed", 0.0), ("m", float("nan")),
])
def test_vehicle_validate_names_field(field, value):
    # mu = 0.2 is positive but below the 0.3 linear limit: that field is named.
    bad = "tyre_linear_limit_g" if (field, value) == ("mu", 0.2) else field
    with pytest.raises(ValueError, match=rf"VehicleParams\.{bad}\b"):
        dataclasses.replace(DEFAULT_VEHICLE, **{field: value})


def test_vehicle_validate_checks_wheelbase_sum():
    with pytest.raises(ValueError, match=r"VehicleParams\.b0.*a0 \+ b0 == L"):
        dataclasses.replace(DEFAULT_VEHICLE, a0=0.7)


def test_valid_vehicle_passes_and_make_vehicle_overrides():
    DEFAULT_VEHICLE.validate()
    v = make_vehicle(Iz=80.0)
    assert v.Iz == 80.0 and v.C1 == DEFAULT_VEHICLE.C1
    assert isinstance(v, VehicleParams)


@pytest.mark.parametrize("field, value", [
    ("lead", 0.0), ("J_drive", 0.0), ("payload_mass", -1.0), ("Bz", -1e-5),
    ("Ka", 0.0), ("Kt", -0.05), ("u_max", 0.0), ("hard_stop", 0.0),
    ("soft_limit", 0.0), ("soft_limit", 0.36), ("Bz", float("inf")),
])
def test_slider_validate_names_field(field, value):
    with pytest.raises(ValueError, match=rf"SliderAxisParams\.{field}\b"):
        dataclasses.replace(DEFAULT_SLIDER.x, **{field: value})


def test_slider_params_validate_names_axis():
    ok = DEFAULT_SLIDER.x
    with pytest.raises(TypeError, match=r"SliderParams\.y"):
        SliderParams(x=ok, y="not an axis")
    bad = dataclasses.replace(ok)
    object.__setattr__(bad, "Ka", -1.0)  # bypass the frozen axis' own check
    with pytest.raises(ValueError, match=r"SliderParams\.y: SliderAxisParams\.Ka"):
        SliderParams(x=ok, y=bad)
    assert isinstance(SliderParams(x=ok, y=ok).y, SliderAxisParams)
