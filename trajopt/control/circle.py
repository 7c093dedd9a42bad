"""Curvature control to circular formations, Chapter 3: (3.48), (3.49), (3.57), (3.62), (3.71), (3.77)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.geometry import inner, sat

__all__ = ["all_to_all_laplacian", "circle_center", "CircleFormation"]


def all_to_all_laplacian(n: int) -> NDArray:
    """Laplacian of the all-to-all graph (2.9): ``I_n - 1 1ᵀ / n``."""
    if n < 1:
        raise ProblemValueError("n", f"must be >= 1, got {n}")
    return np.eye(n) - np.full((n, n), 1.0 / n)


def circle_center(r: ArrayLike, e_gamma: ArrayLike, omega0: ArrayLike) -> NDArray:
    """Instantaneous centre of rotation (3.49): ``c = r + i ω0⁻¹ e^{iγ}``."""
    return np.asarray(r) + 1j * np.asarray(e_gamma) / omega0


@dataclass(frozen=True)
class CircleFormation:
    """Steering law to a circular formation of radius ``|ω0|⁻¹``.

    Parameters
    ----------
    radius : float or array
        Circle radius ``|ω0|⁻¹`` (> 0); an array broadcastable to ``(B, 1)`` gives one radius
        per trajectory of the batch.
    center : complex or array, optional
        Prescribed centre ``c0`` (3.57)/(3.71).
    distance : float or array, optional
        Prescribed centre distance ``|c0|`` from the origin, azimuth free (3.62)/(3.77).
        Exactly one of ``center`` and ``distance`` may be given; with neither, only the
        multi-vehicle consensus term acts (centres coincide anywhere).
    direction : {+1, -1}
        +1 counter-clockwise (``ω0 > 0``), -1 clockwise.
    gain : float
        ``K > 0``.
    informed : array of bool, shape (n,), optional
        ``a_k0``: which vehicles know the prescription (default: all).
    nu_max : float
        Saturation of the course rate ``ν`` (3.56); ``inf`` disables it.

    Notes
    -----
    With ``c_k`` from (3.49) and the all-to-all Laplacian ``L`` (2.9),

    * centre (3.71): ``ν_k = sat(ω0 [s_k + K(<e^{iγ_k}, L_k c> + a_k0 <e^{iγ_k}, c_k − c0>)]; ν_max)``,
    * distance (3.77): ``ν_k = sat(ω0 [s_k + K(<e^{iγ_k}, L_k c> + a_k0 <r_k, e^{iγ_k}> (1 − |c0|/|c_k|))]; ν_max)``.

    For one vehicle ``L c = 0`` and these are (3.57) and (3.62); with ``K = 0`` the law is pure
    curvature control (3.48), ``ν = ω0 s``.
    """

    radius: ArrayLike = 10.0
    center: ArrayLike | None = None
    distance: ArrayLike | None = None
    direction: int = 1
    gain: float = 0.1
    informed: ArrayLike | None = None
    nu_max: float = np.pi / 2

    def __post_init__(self) -> None:
        if np.any(~(np.asarray(self.radius, dtype=float) > 0)):
            raise ProblemValueError("radius", "must be > 0")
        if self.center is not None and self.distance is not None:
            raise ProblemValueError("steering", "give either a centre or a centre distance, not both")
        if self.distance is not None and np.any(np.asarray(self.distance, dtype=float) < 0):
            raise ProblemValueError("distance", "must be >= 0")
        if self.direction not in (1, -1):
            raise ProblemValueError("direction", f"must be +1 or -1, got {self.direction}")
        if not (np.isfinite(self.gain) and self.gain >= 0):
            raise ProblemValueError("gain", f"must be finite and >= 0, got {self.gain}")
        if not self.nu_max > 0:
            raise ProblemValueError("nu_max", f"must be > 0, got {self.nu_max}")

    @property
    def omega0(self) -> NDArray:
        """Signed curvature ``ω0 = direction / radius``."""
        return self.direction / np.asarray(self.radius, dtype=float)

    def centers(self, r: NDArray, e_gamma: NDArray) -> NDArray:
        """Centres of rotation of all vehicles, shape of ``r``."""
        return circle_center(r, e_gamma, self.omega0)

    def __call__(self, r: NDArray, e_gamma: NDArray, s: NDArray) -> NDArray:
        """Course rate ``ν`` for positions, course directions and speeds of shape ``(B, n)``."""
        w0 = self.omega0
        c = circle_center(r, e_gamma, w0)
        n = r.shape[-1]
        a = np.ones(n) if self.informed is None else np.asarray(self.informed, dtype=float)
        lc = c - c.mean(axis=-1, keepdims=True) if n > 1 else np.zeros_like(c)
        term = inner(e_gamma, lc)
        if self.center is not None:
            term = term + a * inner(e_gamma, c - np.asarray(self.center))
        elif self.distance is not None:
            absc = np.abs(c)
            with np.errstate(divide="ignore", invalid="ignore"):
                shrink = np.where(absc > 0, 1.0 - np.asarray(self.distance) / np.where(absc > 0, absc, 1.0), 0.0)
            term = term + a * inner(r, e_gamma) * shrink
        return sat(w0 * (s + self.gain * term), self.nu_max)
