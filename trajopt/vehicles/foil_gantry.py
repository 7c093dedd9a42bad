"""Gantry-mounted foil under kinematic control (7.11): cross-stream position and orientation.

The foil hangs from a gantry that sets its cross-stream velocity ``u_1`` and its turn rate
``u_2`` directly (§7.2), so the motion is a first-order integrator per coordinate; the flow is
treated as quasi-static (the foil's motion does not disturb it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from trajopt.errors import ProblemValueError

__all__ = ["GantryState", "FoilGantry"]


@dataclass(frozen=True)
class GantryState:
    """Pose of the foil in the lab frame ``I``.

    Attributes
    ----------
    y : float
        Cross-stream position, cm.
    alpha : float
        Orientation of the body frame ``B`` relative to the oncoming flow (angle of attack), degrees.
    """

    y: float = 0.0
    alpha: float = 0.0


@dataclass(frozen=True)
class FoilGantry:
    """Kinematic gantry (7.11) ``ẏ = u_1``, ``α̇ = u_2`` with optional actuator limits.

    Parameters
    ----------
    max_speed : float
        Limit on ``|u_1|``, cm/s (``inf``: none).
    max_rate : float
        Limit on ``|u_2|``, degrees/s (``inf``: none).
    """

    max_speed: float = math.inf
    max_rate: float = math.inf

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_rate"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0) or math.isnan(v):
                raise ProblemValueError(name, f"must be > 0 (or inf), got {v!r}")

    def command(self, u1: float, u2: float) -> tuple[float, float]:
        """The commands the gantry executes: ``(u_1, u_2)`` clipped to its limits."""
        return (max(-self.max_speed, min(self.max_speed, float(u1))),
                max(-self.max_rate, min(self.max_rate, float(u2))))

    def step(self, state: GantryState, u1: float, u2: float, dt: float) -> GantryState:
        """One forward-Euler step of (7.11) (exact for commands held over the step).

        Parameters
        ----------
        state : GantryState
        u1 : float
            Cross-stream velocity command, cm/s.
        u2 : float
            Turn-rate command, degrees/s.
        dt : float
            Step, s (> 0).

        Returns
        -------
        GantryState
            ``(y + u_1 dt, α + u_2 dt)`` with the clipped commands.
        """
        if not (math.isfinite(dt) and dt > 0):
            raise ProblemValueError("dt", f"must be > 0 s, got {dt}")
        a, b = self.command(u1, u2)
        return GantryState(state.y + a * dt, state.alpha + b * dt)
