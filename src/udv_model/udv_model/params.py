"""Parameters the paper does not print, derived or chosen (``docs/parameters.md``).

Numbers printed in the paper are imported from :mod:`udv_model.paper`; this
module only adds what the paper omits. Two of the values (the axle cornering
stiffness ``C`` and the COM position ``a0``/``b0``) are not chosen but solved
*exactly* from the paper's two stability factors (Fig. 9) by
:func:`derive_axle_parameters`, and the current-loop constant ``Ka`` is solved
from the paper's ``b0 = 0.08`` by :func:`current_constant_for_b0`, so that the
derivation is code and is tested.

Conventions
-----------
* Cornering stiffnesses are POSITIVE, ``C1 = -k1``, ``C2 = -k2`` [N/rad, per
  axle]; Eq. 5-8 use Yu's negative ``k1``, ``k2``. Eq. 8 becomes
  ``K = m/L**2 * (b/C1 - a/C2)``; ``K > 0`` is understeer.
* Slider X axis: positive toward the REAR of the vehicle (vehicular state),
  read from Fig. 9 (a -0.289 m move raises K, so it moves the COM forward).
  With slider position ``y_x`` the COM moves ``-(m_s/m)*y_x`` along the
  vehicle's forward axis: ``a(y_x) = a0 + (m_s/m)*y_x``,
  ``b(y_x) = b0 - (m_s/m)*y_x``.
* Units: SI throughout; slider positions in m, slider voltage in V.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import cached_property
from typing import NamedTuple

from udv_model import paper

__all__ = [
    "DEFAULT_SLIDER",
    "DEFAULT_VEHICLE",
    "AxleDerivation",
    "SliderAxisParams",
    "SliderParams",
    "VehicleParams",
    "current_constant_for_b0",
    "derive_axle_parameters",
    "make_slider_axis",
    "make_vehicle",
]

# --------------------------------------------------------------------------
# Chosen values (each one argued in docs/parameters.md)
# --------------------------------------------------------------------------
#: Total mass in the vehicular state, battery included [kg] (chosen).
MASS = 200.0
#: Battery = COM slider payload [kg] (chosen).
SLIDER_MASS = 30.0
#: Wheelbase in the vehicular state [m] (chosen).
WHEELBASE = 1.2
#: Wheel (hub motor) rolling radius [m] (chosen).
WHEEL_RADIUS = 0.25
#: Track width [m] (chosen; not used by the single-track models).
TRACK_WIDTH = 0.8
#: Tyre-road friction coefficient, dry asphalt (chosen).
FRICTION_COEFFICIENT = 0.9
#: Time constant of the hub-motor speed loop in the plant [s] (chosen).
SPEED_TIME_CONSTANT = 0.5
#: Below this longitudinal speed the slip angles use this speed [m/s] (chosen).
MIN_SLIP_SPEED = 0.5

#: Ball-screw lead [m/rev] (chosen).
SCREW_LEAD = 0.020
#: Motor rotor + coupling + screw inertia at the motor shaft [kg m^2] (chosen).
DRIVE_INERTIA = 6.0e-5
#: Motor torque constant [N m/A] (chosen).
TORQUE_CONSTANT = 0.05
#: Drive voltage limit [V] (chosen: 24 V battery bus).
VOLTAGE_LIMIT = 24.0
#: Rated slider speed at the voltage limit [m/s] (chosen: a 3000 rpm servo on a
#: 20 mm lead).
RATED_SLIDER_SPEED = 1.0
#: Equivalent viscous damping at the motor shaft [N m s/rad]: derived so that
#: the top speed b0*u_max/a equals RATED_SLIDER_SPEED, i.e.
#: Bz = J * b0 * u_max / v_rated (docs/parameters.md, section 6).
VISCOUS_DAMPING = (DRIVE_INERTIA + SLIDER_MASS * (SCREW_LEAD / (2 * math.pi)) ** 2) \
    * paper.SLIDER_B0 * VOLTAGE_LIMIT / RATED_SLIDER_SPEED
#: Rail hard end stops, +-[m] (chosen).
HARD_STOP = 0.35
#: Rail soft limits for controllers, +-[m] (chosen).
SOFT_LIMIT = 0.33


def _require(cls_name: str, field_name: str, ok: bool, value, what: str) -> None:
    if not ok:
        raise ValueError(f"{cls_name}.{field_name} {what}, got {value!r}")


def _require_finite(obj) -> None:
    for f in fields(obj):
        v = getattr(obj, f.name)
        if isinstance(v, (int, float)) and not math.isfinite(v):
            raise ValueError(f"{type(obj).__name__}.{f.name} must be finite, got {v!r}")


# --------------------------------------------------------------------------
# Vehicle
# --------------------------------------------------------------------------
class AxleDerivation(NamedTuple):
    """Result of :func:`derive_axle_parameters`."""

    #: Cornering stiffness of each axle, C1 = C2 = C [N/rad].
    C: float
    #: COM to front axle with the slider at the rail centre [m].
    a0: float
    #: COM to rear axle with the slider at the rail centre [m].
    b0: float


def derive_axle_parameters(
    m: float = MASS,
    m_s: float = SLIDER_MASS,
    L: float = WHEELBASE,
    K0: float = paper.K_UNCONTROLLED,
    K1: float = paper.K_DESIRED,
    y1: float = paper.SLIDER_X_AT_K_DESIRED,
) -> AxleDerivation:
    """Solve ``C`` and ``a0``, ``b0`` exactly from two stability factors.

    With equal axle stiffnesses ``C1 = C2 = C`` Eq. 8 reads
    ``K(y) = m/(L**2 C) * (b(y) - a(y)) = m/(L**2 C) * (d0 - 2 s y)`` with
    ``d0 = b0 - a0`` and ``s = m_s/m``: linear in the slider position ``y``.
    ``K(0) = K0`` and ``K(y1) = K1`` give
    ``m/(L**2 C) = (K1 - K0)/(-2 s y1)``, ``d0 = K0 L**2 C/m`` and
    ``a0 = (L - d0)/2``, ``b0 = (L + d0)/2``.

    Raises ``ValueError`` when the data admit no physical solution.
    """
    if m <= 0 or L <= 0:
        raise ValueError("m and L must be > 0")
    if not 0 < m_s < m:
        raise ValueError("m_s must satisfy 0 < m_s < m")
    s = m_s / m
    if y1 == 0:
        raise ValueError("y1 must be non-zero")
    g = (K1 - K0) / (-2.0 * s * y1)  # = m / (L**2 C)
    if not g > 0:
        raise ValueError(
            f"K1={K1!r} at y1={y1!r} needs a negative cornering stiffness: moving the "
            "COM forward (negative slider X) must raise K"
        )
    C = m / (L * L * g)
    d0 = K0 / g
    a0 = 0.5 * (L - d0)
    b0 = 0.5 * (L + d0)
    if a0 <= 0 or b0 <= 0:
        raise ValueError(f"derived COM lies outside the wheelbase (a0={a0!r}, b0={b0!r})")
    return AxleDerivation(C=C, a0=a0, b0=b0)


@dataclass(frozen=True)
class VehicleParams:
    """Vehicular-state parameters of the single-track (bicycle) models.

    ``a0``/``b0`` are the COM-to-axle distances with the X slider at the rail
    centre; the slider moves them by ``(m_s/m)*y_x`` (see module docstring).
    """

    m: float  #: total mass incl. battery [kg]
    m_s: float  #: battery (slider payload) mass [kg]
    L: float  #: wheelbase [m]
    a0: float  #: COM to front axle, slider centred [m]
    b0: float  #: COM to rear axle, slider centred [m]
    C1: float  #: front axle cornering stiffness, positive [N/rad]
    C2: float  #: rear axle cornering stiffness, positive [N/rad]
    Iz: float  #: yaw inertia about the COM [kg m^2]
    wheel_radius: float = WHEEL_RADIUS  #: [m]
    track_width: float = TRACK_WIDTH  #: [m]
    mu: float = FRICTION_COEFFICIENT  #: tyre-road friction coefficient [-]
    tyre_linear_limit_g: float = paper.TYRE_LINEAR_LIMIT_G  #: linear tyre up to |F| <= this * Fz [-]
    speed_time_constant: float = SPEED_TIME_CONSTANT  #: [s]; 0 = speed prescribed exactly
    min_slip_speed: float = MIN_SLIP_SPEED  #: slip-angle small-speed guard [m/s]
    g: float = paper.GRAVITY  #: [m/s^2]

    def __post_init__(self) -> None:
        self.validate()

    @property
    def slider_ratio(self) -> float:
        """``m_s/m``: COM shift per metre of slider travel [-]."""
        return self.m_s / self.m

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first non-physical field."""
        n = type(self).__name__
        _require_finite(self)
        for name in ("m", "L", "C1", "C2", "Iz", "wheel_radius", "track_width", "mu",
                     "tyre_linear_limit_g", "min_slip_speed", "g"):
            v = getattr(self, name)
            _require(n, name, v > 0, v, "must be > 0")
        _require(n, "m_s", 0 < self.m_s < self.m, self.m_s, "must satisfy 0 < m_s < m")
        _require(n, "a0", self.a0 > 0, self.a0, "must be > 0 (COM behind the front axle)")
        _require(n, "b0", self.b0 > 0, self.b0, "must be > 0 (COM ahead of the rear axle)")
        _require(n, "b0", math.isclose(self.a0 + self.b0, self.L, rel_tol=1e-9, abs_tol=1e-12),
                 self.b0, f"must satisfy a0 + b0 == L = {self.L!r} (a0 = {self.a0!r})")
        _require(n, "tyre_linear_limit_g", self.tyre_linear_limit_g < self.mu,
                 self.tyre_linear_limit_g, f"must be below mu = {self.mu!r}")
        _require(n, "speed_time_constant", self.speed_time_constant >= 0,
                 self.speed_time_constant, "must be >= 0")


def make_vehicle(
    m: float = MASS,
    m_s: float = SLIDER_MASS,
    L: float = WHEELBASE,
    K0: float = paper.K_UNCONTROLLED,
    K1: float = paper.K_DESIRED,
    y1: float = paper.SLIDER_X_AT_K_DESIRED,
    **overrides: float,
) -> VehicleParams:
    """Vehicle whose ``C1 = C2 = C``, ``a0``, ``b0`` satisfy ``K(0) = K0``,
    ``K(y1) = K1`` exactly; ``Iz = m*a0*b0`` unless overridden."""
    d = derive_axle_parameters(m, m_s, L, K0, K1, y1)
    kw = {"m": m, "m_s": m_s, "L": L, "a0": d.a0, "b0": d.b0, "C1": d.C, "C2": d.C,
          "Iz": m * d.a0 * d.b0}
    kw.update(overrides)
    return VehicleParams(**kw)


# --------------------------------------------------------------------------
# COM slider (Eq. 1-4)
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class SliderAxisParams:
    """One ball-screw axis of the COM adjustment mechanism (Eq. 1-4).

    ``y'' = -a y' + b0 u`` with ``a = Bz/J`` and ``b0 = Ka Kt r_g / J``
    (Eq. 4), ``r_g = lead/(2 pi)`` (Eq. 3), ``J = J_drive + payload_mass*r_g**2``
    (motor, coupling and screw plus the battery reflected to the motor).
    """

    lead: float  #: ball-screw lead p_r [m/rev]
    J_drive: float  #: motor rotor + coupling + screw inertia [kg m^2]
    payload_mass: float  #: mass carried by the axis (battery) [kg]
    Bz: float  #: equivalent viscous damping at the motor [N m s/rad]
    Ka: float  #: current-loop constant [A/V]
    Kt: float  #: torque constant [N m/A]
    u_max: float = VOLTAGE_LIMIT  #: voltage limit, +-[V]
    hard_stop: float = HARD_STOP  #: rail end stops, +-[m]
    soft_limit: float = SOFT_LIMIT  #: controller limits, +-[m]

    def __post_init__(self) -> None:
        self.validate()

    # The derived constants are read at every control step (the rail guard, the plants):
    # computed once per (frozen) instance.

    @cached_property
    def r_g(self) -> float:
        """Transmission ratio ``p_r/(2 pi)`` [m/rad] (Eq. 3)."""
        return self.lead / (2.0 * math.pi)

    @cached_property
    def J(self) -> float:
        """Equivalent inertia at the motor shaft [kg m^2] (Eq. 2)."""
        return self.J_drive + self.payload_mass * self.r_g ** 2

    @cached_property
    def b0(self) -> float:
        """``Ka Kt r_g / J`` [m/(s^2 V)] (Eq. 4, Eq. 19 of the ADRC)."""
        return self.Ka * self.Kt * self.r_g / self.J

    @cached_property
    def a(self) -> float:
        """``Bz / J`` [1/s] (Eq. 4)."""
        return self.Bz / self.J

    @property
    def top_speed(self) -> float:
        """Asymptotic speed at ``u_max``, ``b0 u_max / a`` [m/s] (inf if a = 0)."""
        return math.inf if self.a == 0 else self.b0 * self.u_max / self.a

    @property
    def max_acceleration(self) -> float:
        """Acceleration from rest at ``u_max``, ``b0 u_max`` [m/s^2]."""
        return self.b0 * self.u_max

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first non-physical field."""
        n = type(self).__name__
        _require_finite(self)
        for name in ("lead", "J_drive", "Ka", "Kt", "u_max", "hard_stop"):
            v = getattr(self, name)
            _require(n, name, v > 0, v, "must be > 0")
        for name in ("payload_mass", "Bz"):
            v = getattr(self, name)
            _require(n, name, v >= 0, v, "must be >= 0")
        _require(n, "soft_limit", 0 < self.soft_limit < self.hard_stop, self.soft_limit,
                 f"must satisfy 0 < soft_limit < hard_stop = {self.hard_stop!r}")


def current_constant_for_b0(b0: float, J: float, Kt: float, r_g: float) -> float:
    """``Ka`` such that ``Ka Kt r_g / J == b0`` [A/V]."""
    return b0 * J / (Kt * r_g)


def make_slider_axis(
    b0: float = paper.SLIDER_B0,
    lead: float = SCREW_LEAD,
    J_drive: float = DRIVE_INERTIA,
    payload_mass: float = SLIDER_MASS,
    Bz: float = VISCOUS_DAMPING,
    Kt: float = TORQUE_CONSTANT,
    **overrides: float,
) -> SliderAxisParams:
    """Axis whose ``Ka`` is solved so that its ``b0`` equals the given one."""
    r_g = lead / (2.0 * math.pi)
    J = J_drive + payload_mass * r_g ** 2
    Ka = current_constant_for_b0(b0, J, Kt, r_g)
    return SliderAxisParams(lead=lead, J_drive=J_drive, payload_mass=payload_mass,
                            Bz=Bz, Ka=Ka, Kt=Kt, **overrides)


@dataclass(frozen=True)
class SliderParams:
    """The two axes of the T-shaped COM adjustment mechanism."""

    x: SliderAxisParams
    y: SliderAxisParams

    def __post_init__(self) -> None:
        self.validate()

    @property
    def axes(self) -> tuple[SliderAxisParams, SliderAxisParams]:
        """``(x, y)``: the axes in slider index order."""
        return (self.x, self.y)

    def validate(self) -> None:
        """Raise ``TypeError`` for an axis that is no :class:`SliderAxisParams`,
        ``ValueError`` naming the axis and its first non-physical field."""
        for name in ("x", "y"):
            v = getattr(self, name)
            if not isinstance(v, SliderAxisParams):
                raise TypeError(f"SliderParams.{name} must be a SliderAxisParams, got {v!r}")
            try:
                v.validate()
            except ValueError as exc:
                raise ValueError(f"SliderParams.{name}: {exc}") from None


#: The vehicle of docs/parameters.md.
DEFAULT_VEHICLE = make_vehicle()
#: Both axes share the mechanism constants (section 5.2 gives b0 = 0.08 for both).
DEFAULT_SLIDER = SliderParams(x=make_slider_axis(), y=make_slider_axis())
