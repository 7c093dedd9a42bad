"""Holland (1980) parametric hurricane profile, a library flow beside the Rankine vortex (3.34).

Holland's surface-pressure profile ``p(r) = p_c + Δp exp(−(R/r)^B)`` gives, in the cyclostrophic
limit (Coriolis neglected, as in the dissertation's Rankine model), the tangential wind

    V(r)² = (B Δp / ρ_air) (R/r)^B exp(−(R/r)^B),

whose maximum ``V_max² = B Δp / (ρ_air e)`` lies at ``r = R``. In the parameters a user knows,

    V(r) = V_max [ (R/r)^B exp(1 − (R/r)^B) ]^{1/2},

so ``(r_max, v_max, b)`` play the roles of Rankine's ``(r_max, v_max, μ)``: far out the profile
decays as ``V ≈ V_max √e (R/r)^{B/2}`` (a power law of exponent ``B/2``), and inside ``R`` it
falls to 0 at the centre faster than any power.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.base import Flow
from trajopt.jit import njit

__all__ = ["HollandVortex", "holland_speed", "holland_at", "holland_jacobian_at"]


@njit(cache=True, nogil=True)
def _holland_gain(x: float, y: float, r_max: float, v_max: float, b: float) -> tuple[float, float, float]:
    """``(g, m, ρ²)`` at one point: the gain ``g = V/ρ`` and ``m = 1 − (B/2)(x − 1)`` (``0, 0`` at
    the centre and where ``g`` underflows)."""
    rho2 = x * x + y * y
    if rho2 <= 0.0:
        return 0.0, 0.0, 0.0
    rho = math.sqrt(rho2)
    q = (r_max / rho) ** b
    arg = q * math.exp(1.0 - q)
    if not arg > 0.0:
        return 0.0, 0.0, rho2
    g = v_max * math.sqrt(arg) / rho
    return g, 1.0 - 0.5 * b * (q - 1.0), rho2


@njit(cache=True, nogil=True)
def holland_at(x: float, y: float, r_max: float, v_max: float, b: float) -> tuple[float, float]:
    """The Holland flow ``(u, v) = g · (−y, x)`` at one point (compiled; what the any-flow kernel calls)."""
    g, _, _ = _holland_gain(x, y, r_max, v_max, b)
    return -g * y, g * x


@njit(cache=True, nogil=True)
def holland_jacobian_at(x: float, y: float, r_max: float, v_max: float, b: float) -> tuple[float, float, float, float]:
    """``(u_x, u_y, v_x, v_y)`` of the Holland flow at one point (the class's analytic Jacobian)."""
    g, m, rho2 = _holland_gain(x, y, r_max, v_max, b)
    w = m / rho2 if rho2 > 0.0 and g > 0.0 else 0.0
    return g * w * x * y, -g * (1.0 - w * y * y), g * (1.0 - w * x * x), -g * w * x * y


def holland_speed(rho: NDArray | float, r_max: NDArray | float, v_max: NDArray | float,
                  b: NDArray | float) -> NDArray:
    """Tangential wind speed of the Holland profile at distance ``rho`` from the centre.

    Parameters
    ----------
    rho : array_like
        Distance ``|r|`` from the centre (≥ 0).
    r_max, v_max, b : array_like
        Radius of maximum wind (> 0), maximum wind speed and Holland's shape parameter ``B``
        (> 0), broadcastable against ``rho``.

    Returns
    -------
    ndarray
        ``V = v_max [x e^{1−x}]^{1/2}`` with ``x = (r_max/rho)^b``; 0 at ``rho = 0``.
    """
    rho = np.asarray(rho, dtype=float)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore", under="ignore"):
        x = (r_max / np.where(rho > 0, rho, 1.0)) ** b
        speed = v_max * np.sqrt(x * np.exp(1.0 - x))
    return np.where((rho > 0) & np.isfinite(speed), speed, 0.0)


@dataclass(frozen=True)
class HollandVortex(Flow):
    """Counter-clockwise Holland (1980) hurricane profile centred at the origin.

    Parameters
    ----------
    r_max : float
        Radius of maximum wind ``R`` (> 0).
    v_max : float
        Maximum tangential wind speed (≥ 0), reached at ``r_max``.
    b : float
        Holland's shape parameter ``B`` (> 0; observed hurricanes have 1 ≤ B ≤ 2.5).

    Notes
    -----
    ``f = i r g(|r|)`` with ``g = V(|r|)/|r|`` (:func:`holland_speed`). Writing
    ``m = −d ln g / d ln|r| = 1 − (B/2)(x − 1)``, ``x = (R/|r|)^B``, the directional derivative is
    ``Df·dz = i g (dz − m r <r, dz>/|r|²)``, the form of (3.34)'s Jacobian with Rankine's
    piecewise-constant ``m`` replaced by a smooth one. The pressure-deficit form: ``v_max² =
    B Δp/(ρ_air e)``, so a user with a central pressure deficit ``Δp`` sets
    ``v_max = sqrt(B Δp/(ρ_air e))``.
    """

    r_max: float = 30.0  # [L] radius of maximum wind R
    v_max: float = 0.6  # [L/T] maximum tangential wind speed, reached at r_max
    b: float = 1.5  # [-] Holland's shape parameter B
    param_names: ClassVar[tuple[str, ...]] = ("r_max", "v_max", "b")

    def __post_init__(self) -> None:
        if not (math.isfinite(self.r_max) and self.r_max > 0):
            raise ProblemValueError("r_max", f"must be finite and > 0, got {self.r_max}")
        if not (math.isfinite(self.v_max) and self.v_max >= 0):
            raise ProblemValueError("v_max", f"must be finite and >= 0, got {self.v_max}")
        if not (math.isfinite(self.b) and self.b > 0):
            raise ProblemValueError("b", f"must be finite and > 0, got {self.b}")

    def _gain(self, z: NDArray, r_max: NDArray, v_max: NDArray, b: NDArray) -> tuple[NDArray, NDArray]:
        rho = np.abs(z)
        safe = np.where(rho > 0, rho, 1.0)
        g = np.where(rho > 0, holland_speed(rho, r_max, v_max, b) / safe, 0.0)
        with np.errstate(over="ignore", invalid="ignore"):
            x = (r_max / safe) ** b
            m = 1.0 - 0.5 * b * (x - 1.0)
        # where g underflowed to 0 (deep inside R) the product g·m is 0: keep m finite there
        m = np.where(g > 0, m, 0.0)
        return g, m

    def _velocity(self, z: NDArray, r_max: NDArray, v_max: NDArray, b: NDArray) -> NDArray:
        g, _ = self._gain(z, r_max, v_max, b)
        return 1j * z * g

    def _jacobian(self, z: NDArray, r_max: NDArray, v_max: NDArray, b: NDArray) -> tuple[NDArray, NDArray]:
        g, m = self._gain(z, r_max, v_max, b)
        rho2 = (z * np.conj(z)).real
        w = np.where(rho2 > 0, m / np.where(rho2 > 0, rho2, 1.0), 0.0)
        x, y = z.real, z.imag
        # f = i r g = (−g y) + i (g x); ∂/∂x and ∂/∂y of each component, as in rankine_components
        ux, uy = g * w * x * y, -g * (1.0 - w * y * y)
        vx, vy = g * (1.0 - w * x * x), -g * w * x * y
        return ux + 1j * vx, uy + 1j * vy

    @staticmethod
    def scalar_velocity(x: float, y: float, t: float, p) -> tuple[float, float]:
        """``(u, v)`` at one point for parameters ``p = (r_max, v_max, b)`` (the compiled path,
        :mod:`trajopt.kernels.any_flow`)."""
        return holland_at(x, y, p[0], p[1], p[2])

    @staticmethod
    def scalar_jacobian(x: float, y: float, t: float, p) -> tuple[float, float, float, float]:
        """``(u_x, u_y, v_x, v_y)`` at one point (the compiled path)."""
        return holland_jacobian_at(x, y, p[0], p[1], p[2])

    def max_speed_radius(self) -> float:
        """Radius at which the wind speed peaks (``r_max``)."""
        return float(self.r_max)
