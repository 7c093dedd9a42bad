"""Separable shear flow (4.3) with the logarithmic wind profile (4.4)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.base import Flow, split_params
from trajopt.flows.rankine import RankineVortex

__all__ = ["LogShearFlow", "log_profile"]


def log_profile(altitude: ArrayLike, w_ref: ArrayLike, h0: ArrayLike, h_ref: ArrayLike) -> NDArray:
    """Logarithmic wind profile (4.4): ``w_ref · ln(a/h0) / ln(h_ref/h0)``.

    Parameters
    ----------
    altitude : array_like
        Altitude ``a`` (same unit as ``h0`` and ``h_ref``), > 0.
    w_ref, h0, h_ref : array_like
        Reference speed, roughness height and reference altitude.
    """
    a = np.asarray(altitude, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return w_ref * np.log(a / h0) / np.log(h_ref / h0)


@dataclass(frozen=True)
class LogShearFlow(Flow):
    """Three-dimensional separable flow ``f(r, a) = f_vert(a) f_hor(r)`` (4.3)–(4.4).

    Parameters
    ----------
    w_ref : float
        Reference wind speed at ``h_ref`` (m/s).
    h0 : float
        Roughness height (m), > 0.
    h_ref : float
        Reference altitude (m), > h0.
    horizontal : Flow
        Horizontal pattern ``f_hor`` (non-dimensional; default a Rankine vortex with unit peak).

    Notes
    -----
    The parameter vector is ``(w_ref, h0, h_ref, *horizontal.params)``. Positions are complex
    horizontal positions; pass the altitude with the ``altitude`` keyword (same shape as ``z``,
    or broadcastable). ``jacobian`` returns the horizontal derivatives; :meth:`altitude_derivative`
    gives ``∂f/∂a = w_ref / (a ln(h_ref/h0)) f_hor``.
    """

    w_ref: float = 25.7
    h0: float = 12.0
    h_ref: float = 1000.0
    horizontal: Flow = field(default_factory=lambda: RankineVortex(r_max=20_100.0, v_max=1.0, mu=0.6))
    param_names: ClassVar[tuple[str, ...]] = ("w_ref", "h0", "h_ref")

    def __post_init__(self) -> None:
        if not self.h0 > 0:
            raise ProblemValueError("h0", f"must be > 0, got {self.h0}")
        if not self.h_ref > self.h0:
            raise ProblemValueError("h_ref", f"must be > h0 = {self.h0}, got {self.h_ref}")

    @property
    def all_param_names(self) -> tuple[str, ...]:
        """Names of the full parameter vector, vertical then horizontal."""
        return self.param_names + tuple(self.horizontal.param_names)

    @property
    def params(self) -> NDArray[np.float64]:
        return np.concatenate([[self.w_ref, self.h0, self.h_ref], self.horizontal.params])

    def _parts(self, z: NDArray, theta: ArrayLike | None) -> tuple[list[NDArray], NDArray]:
        g_h = len(self.horizontal.param_names)
        th = np.asarray(self.params if theta is None else theta, dtype=float)
        vert = split_params(th[..., :3], z, 3)
        return vert, th[..., 3:3 + g_h]

    def velocity(self, z: ArrayLike, theta: ArrayLike | None = None, *, altitude: ArrayLike = 1000.0) -> NDArray:
        z = np.asarray(z, dtype=complex)
        (w_ref, h0, h_ref), th_h = self._parts(z, theta)
        return log_profile(altitude, w_ref, h0, h_ref) * self.horizontal.velocity(z, th_h)

    def jacobian(self, z: ArrayLike, theta: ArrayLike | None = None, *, altitude: ArrayLike = 1000.0):
        z = np.asarray(z, dtype=complex)
        (w_ref, h0, h_ref), th_h = self._parts(z, theta)
        fv = log_profile(altitude, w_ref, h0, h_ref)
        fx, fy = self.horizontal.jacobian(z, th_h)
        return fv * fx, fv * fy

    def altitude_derivative(self, z: ArrayLike, theta: ArrayLike | None = None, *, altitude: ArrayLike = 1000.0) -> NDArray:
        """``∂f/∂a``, complex, same shape as the velocity."""
        z = np.asarray(z, dtype=complex)
        (w_ref, h0, h_ref), th_h = self._parts(z, theta)
        a = np.asarray(altitude, dtype=float)
        return w_ref / (a * np.log(h_ref / h0)) * self.horizontal.velocity(z, th_h)
