"""Point-mass aircraft with thrust, drag and flight-path angle (4.1), Aerosonde-like numbers.

Used to check the Chapter 4 laws when the simplifying assumptions of (4.5) — zero flight-path
angle and constant flow-relative speed — are relaxed: the airspeed obeys

    ``v̇ = (T/m − D/m − g sin χ) cos χ``,  ``χ = tan⁻¹(z2 / v)``                    (4.1)

with the parabolic drag polar ``D = ½ ρ v² S (C_D0 + k C_L²)``, ``C_L = 2 m g / (ρ v² S)``, and
the thrust of a proportional airspeed-hold throttle about the level-flight trim of the cruise
speed ``v0``: ``T = clip(D(v0) + m K_T (v0 − v), 0, T_max)``. A fixed trim thrust cannot hold a
sustained climb (the minimum drag exceeds what is left after ``m g sin χ``); with a finite
``K_T`` the airspeed still sags in climbs and grows in descents, which is the relaxation of
the constant-speed assumption of (4.5).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError

__all__ = ["Aerosonde"]


@dataclass(frozen=True)
class Aerosonde:
    """Airspeed dynamics (4.1) of an Aerosonde-like aircraft.

    Parameters
    ----------
    mass : float
        ``m`` (kg).
    wing_area : float
        ``S`` (m²).
    air_density : float
        ``ρ`` (kg/m³).
    cd0 : float
        Zero-lift drag coefficient ``C_D0``.
    induced_drag : float
        ``k = 1/(π e AR)`` of the drag polar.
    cruise_speed : float
        ``v0`` (m/s) at which thrust balances drag in level flight.
    gravity : float
        ``g`` (m/s²).
    speed_hold_gain : float
        ``K_T`` (1/s), ≥ 0; 0 holds the thrust at trim.
    max_thrust : float
        ``T_max`` (N), > 0.
    """

    mass: float = 13.5
    wing_area: float = 0.55
    air_density: float = 1.2682
    cd0: float = 0.043
    induced_drag: float = 0.0232
    cruise_speed: float = 25.7
    gravity: float = 9.81
    speed_hold_gain: float = 0.2
    max_thrust: float = 40.0

    def __post_init__(self) -> None:
        for name in ("mass", "wing_area", "air_density", "cruise_speed", "gravity", "max_thrust"):
            if not getattr(self, name) > 0:
                raise ProblemValueError(name, f"must be > 0, got {getattr(self, name)}")
        for name in ("cd0", "induced_drag", "speed_hold_gain"):
            if not getattr(self, name) >= 0:
                raise ProblemValueError(name, f"must be >= 0, got {getattr(self, name)}")

    def drag(self, v: ArrayLike) -> NDArray:
        """Drag ``D(v)`` (N) in level flight, parabolic polar."""
        v = np.asarray(v, dtype=float)
        q = 0.5 * self.air_density * v * v * self.wing_area
        cl = self.mass * self.gravity / q
        return q * (self.cd0 + self.induced_drag * cl * cl)

    @property
    def trim_thrust(self) -> float:
        """Level-flight trim thrust ``D(v0)`` (N)."""
        return float(self.drag(self.cruise_speed))

    def thrust(self, v: ArrayLike) -> NDArray:
        """Throttle ``T(v) = clip(D(v0) + m K_T (v0 − v), 0, T_max)`` (N)."""
        t = self.trim_thrust + self.mass * self.speed_hold_gain * (self.cruise_speed - np.asarray(v, dtype=float))
        return np.clip(t, 0.0, self.max_thrust)

    def airspeed_rate(self, v: ArrayLike, z2: ArrayLike) -> NDArray:
        """``v̇`` of (4.1) at airspeed ``v`` (m/s) and climb rate ``z2`` (m/s)."""
        v = np.asarray(v, dtype=float)
        chi = np.arctan2(z2, v)
        return ((self.thrust(v) - self.drag(v)) / self.mass - self.gravity * np.sin(chi)) * np.cos(chi)
