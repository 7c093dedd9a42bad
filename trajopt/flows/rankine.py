"""Rankine vortex (3.34), the idealised hurricane of Chapters 3 and 5.

The profile is written once, over an array namespace ``xp`` (numpy, or a namespace whose
``where`` is CasADi's ``if_else``): :func:`rankine_profile` gives the radial shape and the
Jacobian coefficient, :func:`rankine_components` the flow and its Jacobian in real components.
:class:`RankineVortex`, the grid filter's predictions (through :meth:`Flow.evaluate`) and the
CasADi sensitivity model (:mod:`trajopt.observability.sensitivity`) all use them; the compiled kernel
:mod:`trajopt.kernels.planar_circle` keeps a numba copy that ``tests/test_model_copies.py`` pins
against :func:`rankine_components`.

The velocity itself, :meth:`RankineVortex.velocity`, is one compiled scalar function
(:func:`rankine_velocity_at`) applied as a ufunc: compiled loops that measure the flow (the
adaptive mission's steps, :mod:`trajopt.adaptive.interval`) call the same function, so they get
the numbers the array interface gives bit for bit, whatever SIMD paths numpy takes on the machine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.base import Flow
from trajopt.jit import njit, vectorize

__all__ = ["RankineVortex", "rankine_profile", "rankine_components", "rankine_velocity_at"]


def rankine_profile(rho: Any, r_max: Any, v_max: Any, mu: Any, xp: ModuleType | Any = np) -> tuple[Any, Any]:
    """Radial gain ``g`` and Jacobian exponent ``m`` of the Rankine vortex (3.34).

    Parameters
    ----------
    rho : array
        Distance ``|r|`` from the vortex centre.
    r_max, v_max, mu : array
        Radius of maximum wind (> 0), maximum flow speed and decay exponent, broadcastable
        against ``rho``.
    xp : namespace
        Provides ``where(condition, a, b)``: ``numpy``, or a CasADi namespace (``if_else``).

    Returns
    -------
    (g, m) : arrays of the broadcast shape of the arguments
        The flow is ``f = i r g`` and its directional derivative is
        ``Df·dz = i g (dz − m r <r, dz>/|r|²)`` (``<a, b> = Re(conj(a) b)``).

    Notes
    -----
    (3.34): ``|f| = v_max |r|/r_max`` for ``|r| ≤ r_max`` and ``v_max (|r|/r_max)^(-μ)``
    outside, so ``g = (v_max/r_max) (|r|/r_max)^(-1-μ)`` outside and ``v_max/r_max`` inside
    (including ``r = 0``, where the power's base is set to exactly 1); ``m = 1 + μ`` outside
    and 0 inside. The profile has a kink at ``|r| = r_max``, where both branches give
    ``g = v_max/r_max``.
    """
    outside = rho > r_max
    ratio = xp.where(outside, rho / r_max, 1.0)
    g = (v_max / r_max) * ratio ** (-1.0 - mu)
    m = xp.where(outside, 1.0 + mu, 0.0)
    return g, m


def rankine_components(x: Any, y: Any, r_max: Any, v_max: Any, mu: Any,
                       xp: ModuleType | Any = np) -> tuple[Any, Any, Any, Any, Any, Any]:
    """Rankine flow (3.34) and its spatial Jacobian in real components.

    Parameters
    ----------
    x, y : array
        Position components.
    r_max, v_max, mu : array
        Vortex parameters, broadcastable against ``x``.
    xp : namespace
        Provides ``where`` and ``sqrt`` (numpy, or a CasADi namespace).

    Returns
    -------
    (u, v, u_x, u_y, v_x, v_y) : arrays
        ``f = u + i v = i r g`` (:func:`rankine_profile`) and its partial derivatives.
    """
    rho2 = x * x + y * y
    g, m = rankine_profile(xp.sqrt(rho2), r_max, v_max, mu, xp)
    w = xp.where(rho2 > 0, m / xp.where(rho2 > 0, rho2, 1.0), 0.0)
    gw = g * w
    return -g * y, g * x, gw * x * y, -g * (1.0 - w * y * y), g * (1.0 - w * x * x), -gw * x * y


@njit(cache=True, nogil=True)
def rankine_velocity_at(x: float, y: float, r_max: float, v_max: float, mu: float) -> complex:
    """Flow (3.34) at one point ``x + iy``: ``i r g`` with the gain ``g`` of :func:`rankine_profile`.

    Compiled; the scalar the ufunc of :meth:`RankineVortex.velocity` applies, callable from other
    compiled code. ``|r| = hypot(x, y)``; inside ``r_max`` (and at ``r = 0``) the power's base is 1.
    """
    rho = math.hypot(x, y)
    ratio = rho / r_max if rho > r_max else 1.0
    g = (v_max / r_max) * ratio ** (-1.0 - mu)
    return complex(-g * y, g * x)


@vectorize(["complex128(float64, float64, float64, float64, float64)"], cache=True)
def _rankine_velocity(x: float, y: float, r_max: float, v_max: float, mu: float) -> complex:  # pragma: no cover
    return rankine_velocity_at(x, y, r_max, v_max, mu)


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
    (3.34): ``f = i r g(|r|)`` (:func:`rankine_velocity_at`, the gain of :func:`rankine_profile`)
    and ``Df·dz = i g (dz − m r <r, dz>/|r|²)``.
    """

    r_max: float = 30.0
    v_max: float = 0.6
    mu: float = 0.8
    param_names: ClassVar[tuple[str, ...]] = ("r_max", "v_max", "mu")

    def __post_init__(self) -> None:
        if not (np.isfinite(self.r_max) and self.r_max > 0):
            raise ProblemValueError("r_max", f"must be finite and > 0, got {self.r_max}")
        if not (np.isfinite(self.v_max) and self.v_max >= 0):
            raise ProblemValueError("v_max", f"must be finite and >= 0, got {self.v_max}")
        if not (np.isfinite(self.mu) and self.mu >= 0):
            raise ProblemValueError("mu", f"must be finite and >= 0, got {self.mu}")

    def _velocity(self, z: NDArray, r_max: NDArray, v_max: NDArray, mu: NDArray) -> NDArray:
        return _rankine_velocity(z.real, z.imag, r_max, v_max, mu)

    def _jacobian(self, z: NDArray, r_max: NDArray, v_max: NDArray, mu: NDArray) -> tuple[NDArray, NDArray]:
        _, _, ux, uy, vx, vy = rankine_components(z.real, z.imag, r_max, v_max, mu)
        return ux + 1j * vx, uy + 1j * vy

    def max_speed_radius(self) -> float:
        """Radius at which the flow speed peaks (``r_max``)."""
        return float(self.r_max)
