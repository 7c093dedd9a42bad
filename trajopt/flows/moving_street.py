"""A Karman street stepped in the frame of a foil that moves cross-stream (§7.1.3, (7.17)).

:class:`~trajopt.flows.foil.KarmanStreet` simulates a street behind a fixed obstacle. In a closed
loop the foil moves: in its frame the obstacle and every vortex shift by ``−Δy`` (7.17), the
next vortex is shed at the obstacle's current edge ``z_obs ± i d/2``, and between shifts the
vortices advect by Routh's rule (7.9)–(7.10) (midpoint steps of ``substep`` s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.foil import CM_PER_M, FoilVortexFlow, KarmanStreet, routh_velocity

__all__ = ["MovingStreet"]


@dataclass
class MovingStreet:
    """Mutable street state in the foil's frame.

    Parameters
    ----------
    street : KarmanStreet
        Geometry, speed, obstacle and shedding; its ``y_obs`` is the initial offset.
    substep : float
        Routh advection step, s.
    """

    street: KarmanStreet
    substep: float = 0.02
    t: float = 0.0
    y_obs: float = field(init=False)
    positions: NDArray = field(init=False)
    gammas: NDArray = field(init=False)
    _next_shed: float = field(init=False, default=0.0)
    _upper: bool = field(init=False, default=True)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.substep) and self.substep > 0):
            raise ProblemValueError("substep", f"must be > 0 s, got {self.substep}")
        self.y_obs = float(self.street.y_obs)
        self.positions = np.zeros(0, dtype=complex)
        self.gammas = np.zeros(0)

    def flow(self) -> FoilVortexFlow:
        """The flow (7.8) of the current state."""
        s = self.street
        return FoilVortexFlow(foil=s.foil, U=s.U, alpha=s.alpha, vortices=tuple(self.positions), gammas=tuple(self.gammas))

    def shift(self, dy: float) -> None:
        """The foil moved ``dy`` cm cross-stream: everything else moves ``−dy`` in its frame (7.17)."""
        self.y_obs -= dy
        if self.positions.size:
            moved = self.positions - 1j * dy
            keep = np.asarray(self.street.foil.contains(moved))
            self.positions, self.gammas = moved[keep], self.gammas[keep]

    def advance(self, dt: float) -> None:
        """Shed and advect for ``dt`` s."""
        s = self.street
        period = 0.5 / s.shedding_frequency
        n = max(1, int(round(dt / self.substep)))
        h = dt / n
        for _ in range(n):
            while self._next_shed <= self.t + 1e-12:
                self.positions = np.append(self.positions, complex(s.x_obs, self.y_obs + (0.5 if self._upper else -0.5) * s.d))
                self.gammas = np.append(self.gammas, -s.gamma0 if self._upper else s.gamma0)
                self._upper = not self._upper
                self._next_shed += period
            pos, gam = self.positions, self.gammas
            v1 = routh_velocity(s.foil, s.U, s.alpha, pos, gam)
            mid = pos + 0.5 * h * CM_PER_M * v1
            keep = np.asarray(s.foil.contains(mid))
            v2 = np.zeros_like(v1)
            if keep.any():
                v2[keep] = routh_velocity(s.foil, s.U, s.alpha, mid[keep], gam[keep])
            new = pos + h * CM_PER_M * v2
            alive = keep & np.asarray(s.foil.contains(new)) & (new.real <= s.x_end)
            self.positions, self.gammas = new[alive], gam[alive]
            self.t += h
