"""Newtons <-> normalized collective thrust: the one explicit model used at the link boundary.

PX4 and ArduPilot take "thrust" as a normalized number in [0, 1].  PX4 maps it linearly to the allocator's
thrust space and then through THR_MDL_FAC to the motor signal, so when THR_MDL_FAC matches the motors the
newtons are linear in the command; any mismatch leaves a residual curve, modelled here as

    T / T_max = a u^2 + (1 - a) u,      u in [0, 1],  a = curve_factor in [0, 1]      (docs/theory.md, eq. N1)

T_max is either given (motor data: 4 x per-motor max thrust) or derived from a hover throttle u_h measured
with a known mass:  T_max = m g / (a u_h^2 + (1 - a) u_h).  Whatever the model gets wrong, the adaptive
mass estimate absorbs: a 10 % error in T_max shows up as a 10 % error in m_hat, not as a tracking error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from offboard.config import ConfigError, Section


@dataclass(frozen=True)
class ThrustModel:
    """max_thrust_n: collective thrust [N] at u = 1; curve_factor: residual curvature a (0 = linear)."""

    max_thrust_n: float
    curve_factor: float = 0.0

    def __post_init__(self):
        if not (self.max_thrust_n > 0 and math.isfinite(self.max_thrust_n)):
            raise ConfigError(f"thrust_model.max_thrust_n: must be a positive number, got {self.max_thrust_n}")
        if not 0.0 <= self.curve_factor <= 1.0:
            raise ConfigError(f"thrust_model.curve_factor: must be in [0, 1], got {self.curve_factor}")

    @staticmethod
    def from_hover(hover_throttle: float, mass_kg: float, gravity_m_s2: float = 9.80665,
                   curve_factor: float = 0.0) -> "ThrustModel":
        if not 0.0 < hover_throttle < 1.0:
            raise ConfigError(f"thrust_model.hover_throttle: must be in (0, 1), got {hover_throttle}")
        a = curve_factor
        rel = a * hover_throttle**2 + (1 - a) * hover_throttle
        return ThrustModel(mass_kg * gravity_m_s2 / rel, a)

    def to_newtons(self, u: float) -> float:
        u = min(max(u, 0.0), 1.0)
        a = self.curve_factor
        return self.max_thrust_n * (a * u * u + (1 - a) * u)

    def to_normalized(self, thrust_n: float) -> float:
        """Inverse of to_newtons, clamped to [0, 1]; NaN maps to 0 (never a NaN on the wire)."""
        if not thrust_n > 0.0:  # also catches NaN
            return 0.0
        r = thrust_n / self.max_thrust_n
        if r >= 1.0:
            return 1.0
        a = self.curve_factor
        if a < 1e-9:
            return r
        # a u^2 + (1-a) u - r = 0, positive root, written to stay accurate for small a
        b = 1.0 - a
        return 2.0 * r / (b + math.sqrt(b * b + 4.0 * a * r))


def thrust_model_from_section(sec: Section, nominal_mass_kg: float, gravity_m_s2: float) -> ThrustModel:
    """``{max_thrust_n: 100, curve_factor: 0}`` or ``{hover_throttle: 0.35, curve_factor: 0}``.

    With hover_throttle the mass is the controller's *nominal* mass (what the user believes), unless
    ``hover_mass_kg`` says with what mass the hover throttle was measured.
    """
    sec.check_keys({"max_thrust_n", "hover_throttle", "hover_mass_kg", "curve_factor"})
    a = sec.number("curve_factor", 0.0, lo=0.0, hi=1.0)
    if sec.has("max_thrust_n") == sec.has("hover_throttle"):
        raise sec.error("max_thrust_n", "give exactly one of max_thrust_n or hover_throttle")
    if sec.has("max_thrust_n"):
        return ThrustModel(sec.positive("max_thrust_n"), a)
    u = sec.number("hover_throttle", lo=0.0, lo_open=True, hi=0.99)
    return ThrustModel.from_hover(u, sec.positive("hover_mass_kg", nominal_mass_kg), gravity_m_s2, a)
