"""Fuzzy-PID control law of section 4.2-2 (Table 2) and its fixed-gain twin.

Error convention (written down because the paper's words "the deviation
between K_d and K" do not fix the sign): e = K - K_d, so at the start of the
section 5.1 step (K = 0.00097 < K_d) the error is negative. With this sign
Table 2 does what a Fuzzy-PID rule base is designed to do: a large error with
a small rate (Ke = NB, Kec = ZE) raises kp (PM) for a fast rise; as the error
shrinks and its rate grows (Kec = PS..PB) kp falls back and kd rises to damp
the overshoot. The opposite sign would cut kp at the start (NM).

Quantisation (section 4.2-2 gives the universes, not the factors):
  Ke  = k_e  * e          clipped to [-0.1, 0.1]
  Kec = k_ec * de/dt      clipped to [-0.05, 0.05]
  u_x = k_u * (kp Ke + ki integral(Ke) + kd dKe/dt)   saturated to +-u_max
with kp = kp0 + dkp, ki = ki0 + dki, kd = kd0 + dkd from Table 2 (gains
floored at 0). k_e maps the whole section 5.1 error, K_d - K_0 = 0.00143, to
the edge of the Ke universe; k_ec maps the error rate of the slider moving at
its nominal 0.5 m/s to the edge of the Kec universe; k_u converts the PID's
dimensionless output to volts (docs/parameters.md derives the three values).

Positive voltage moves the X slider rearward and lowers K (dK/dy < 0), so
e < 0 giving u < 0 drives the slider forward and raises K: no extra sign.

Anti-windup: the integrator is frozen while the output is saturated in the
direction of the error (conditional integration), it only integrates while
|Ke| <= integral_band (integral separation: the large initial error of a
step is the P and D terms' work; integrating it onto an integrating plant,
the ball screw, would cost a long unwinding tail), and it is clamped to
+-i_max.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from udv_model import paper


@dataclass(frozen=True)
class FuzzyPidGains:
    """Gains of the Fuzzy-PID: kp0, ki0, kd0 (section 4.2-2), quantisation, limits, Table 2 on or off."""

    kp0: float = paper.FPID_KP0
    ki0: float = paper.FPID_KI0
    kd0: float = paper.FPID_KD0
    k_e: float = 70.0
    k_ec: float = 20.0
    k_u: float = 8.0
    u_max: float = 24.0
    i_max: float = 1.0
    integral_band: float = 0.1
    derivative_tau: float = 0.01
    fuzzy: bool = True
    ke_sign: float = 1.0
    kec_sign: float = 1.0


@dataclass(frozen=True)
class PidOutput:
    """One :meth:`FuzzyPid.step`: voltage u [V], the quantised Ke and Kec, the gains used, saturation."""

    u: float
    ke: float
    kec: float
    kp: float
    ki: float
    kd: float
    saturated: bool


class FuzzyPid:
    """Discrete Fuzzy-PID (or fixed-gain PID when ``gains.fuzzy`` is False)."""

    _KE = paper.FPID_KE_UNIVERSE
    _KEC = paper.FPID_KEC_UNIVERSE

    def __init__(self, gains: FuzzyPidGains, dt: float) -> None:
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"dt must be positive and finite, got {dt!r}")
        self.g = gains
        self.dt = dt
        if gains.fuzzy:
            from udv_model.rulebases import table2_fuzzy_pid

            self.engine = table2_fuzzy_pid()
        else:
            self.engine = None
        self.reset()

    def retune(self, gains: FuzzyPidGains) -> None:
        """New gains from the next step on, the state kept. The integral, the previous error and
        its filtered derivative are kept in quantised units (``k_e`` times the error), so a new
        ``k_e`` rescales them: the controller goes on as if it had always quantised with it (up
        to the integral's clamp and band; no derivative kick), and a change of the other gains leaves them as they are. ``fuzzy``
        (the control law) cannot change here."""
        if gains.fuzzy != self.g.fuzzy:
            raise ValueError("the control law (fuzzy or fixed-gain PID) cannot change while it runs")
        ratio = gains.k_e / self.g.k_e  # 1.0 exactly when k_e stays: the state is unchanged
        self.integral = min(max(self.integral * ratio, -gains.i_max), gains.i_max)
        if self.prev_ke is not None:
            self.prev_ke *= ratio
        self.dke *= ratio
        self.g = gains

    def reset(self) -> None:
        """Forget the past (called on activation: no bump from old state)."""
        self.integral = 0.0
        self.prev_ke: float | None = None
        self.dke = 0.0

    def step(self, error: float) -> PidOutput:
        """One control period for the physical error e = K - K_d."""
        if not math.isfinite(error):
            raise ValueError(f"non-finite error {error!r}")
        g = self.g
        ke_raw = g.k_e * error
        ke = min(max(ke_raw, self._KE[0]), self._KE[1])
        if self.prev_ke is None:
            self.prev_ke = ke_raw
        # Filtered derivative of the (unclipped) quantised error.
        raw_rate = (ke_raw - self.prev_ke) / self.dt
        alpha = self.dt / (g.derivative_tau + self.dt)
        self.dke += alpha * (raw_rate - self.dke)
        self.prev_ke = ke_raw
        # Kec = k_ec * de/dt = (k_ec / k_e) * dKe/dt
        kec = min(max(self.dke * g.k_ec / g.k_e, self._KEC[0]), self._KEC[1])
        kp, ki, kd = g.kp0, g.ki0, g.kd0
        if self.engine is not None:
            dkp, dki, dkd = self.engine.evaluate(g.ke_sign * ke, g.kec_sign * kec)
            kp, ki, kd = max(kp + dkp, 0.0), max(ki + dki, 0.0), max(kd + dkd, 0.0)
        # The P and D terms act on the quantised error Ke (clipped: a far-off
        # K does not ask for more than the edge of the universe).
        u_unsat = g.k_u * (kp * ke + ki * self.integral + kd * self.dke)
        u = min(max(u_unsat, -g.u_max), g.u_max)
        saturated = u != u_unsat
        # Conditional integration: do not integrate further into saturation.
        if abs(ke) <= g.integral_band and not (saturated and (u_unsat > 0) == (ke > 0)):
            self.integral = min(max(self.integral + ke * self.dt, -g.i_max), g.i_max)
        return PidOutput(u, ke, kec, kp, ki, kd, saturated)
