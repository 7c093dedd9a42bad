"""Rankine vortex (3.34), the idealised hurricane of Chapters 3 and 5."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.base import Flow

__all__ = ["RankineVortex"]


@dataclass(frozen=True)
class RankineVortex(Flow):
    """Counter-clockwise Rankine vortex centred at the origin.

    Parameters
    ----------
    r_max : float
        Radius of maximum wind (> 0).
    v_max : float
        Maximum tangential flow speed (≥ 0), reached at ``r_max``.
    mu : float
        Decay exponent outside ``r_max`` (≥ 0).

    Notes
    -----
    (3.34): ``arg f = arg(i r)`` and ``|f| = v_max |r|/r_max`` for ``|r| ≤ r_max``,
    ``v_max (|r|/r_max)^(-mu)`` outside. Written as ``f = i r g(|r|)`` with
    ``g = v_max/r_max`` inside and ``g = v_max r_max^mu |r|^(-1-mu)`` outside, the directional
    derivative is ``Df·dz = i g (dz - m r <r, dz>/|r|^2)`` with ``m = 0`` inside and
    ``m = 1 + mu`` outside (``<a, b> = Re(conj(a) b)``). The profile has a kink at ``r_max``.
    """

    r_max: float = 30.0
    v_max: float = 0.6
    mu: float = 0.8
    param_names: ClassVar[tuple[str, ...]] = ("r_max", "v_max", "mu")

    def __post_init__(self) -> None:
        if not (np.isfinite(self.r_max) and self.r_max > 0):
            raise ProblemValueError("flow.r_max", f"must be > 0, got {self.r_max}")
        if not (np.isfinite(self.v_max) and self.v_max >= 0):
            raise ProblemValueError("flow.v_max", f"must be >= 0, got {self.v_max}")
        if not (np.isfinite(self.mu) and self.mu >= 0):
            raise ProblemValueError("flow.mu", f"must be >= 0, got {self.mu}")

    @staticmethod
    def _gain(rho: NDArray, r_max: NDArray, v_max: NDArray, mu: NDArray) -> tuple[NDArray, NDArray]:
        outside = rho > r_max
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(outside, rho / r_max, 1.0)
            g_out = (v_max / r_max) * ratio ** (-1.0 - mu)
        g = np.where(outside, g_out, v_max / r_max)
        m = np.where(outside, 1.0 + mu, 0.0)
        return g, m

    def _velocity(self, z: NDArray, r_max: NDArray, v_max: NDArray, mu: NDArray) -> NDArray:
        g, _ = self._gain(np.abs(z), r_max, v_max, mu)
        return 1j * z * g

    def _jacobian(self, z: NDArray, r_max: NDArray, v_max: NDArray, mu: NDArray) -> tuple[NDArray, NDArray]:
        rho2 = z.real**2 + z.imag**2
        g, m = self._gain(np.sqrt(rho2), r_max, v_max, mu)
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(rho2 > 0, m / np.where(rho2 > 0, rho2, 1.0), 0.0)
        # d/dx: dz = 1, <r, 1> = x ; d/dy: dz = i, <r, i> = y
        fx = 1j * g * (1.0 - w * z * z.real)
        fy = 1j * g * (1j - w * z * z.imag)
        return fx, fy

    def max_speed_radius(self) -> float:
        """Radius at which the flow speed peaks (``r_max``)."""
        return float(self.r_max)
