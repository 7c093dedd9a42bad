"""Steering to a parallel formation with a prescribed course, §3.4.1: (3.53)–(3.55)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.geometry import inner, sat

__all__ = ["ParallelFormation", "course_order_parameter"]


def course_order_parameter(e_gamma: ArrayLike) -> NDArray:
    """``p_γ = (1/n) Σ_k e^{iγ_k}`` over the last axis (3.53); ``|p_γ| = 1`` when all courses agree."""
    return np.mean(np.asarray(e_gamma), axis=-1)


@dataclass(frozen=True)
class ParallelFormation:
    """Steering law to a parallel formation: all inertial courses equal, informed ones at ``γ0``.

    Parameters
    ----------
    course : float or None
        Desired course ``γ0`` (rad). None leaves only the synchronisation term (any common
        course).
    gain : float
        ``K_γ > 0``.
    informed : array of bool, shape (n,), optional
        ``a_k0``: vehicles that know ``γ0`` (default: all).
    nu_max : float
        Saturation of the course rate; ``inf`` disables it.

    Notes
    -----
    The potential (3.54) ``U = 1 - |p_γ|² + Σ_k a_k0 (1 - cos(γ0 - γ_k))`` has
    ``dU/dt = -Σ_k [(2/n) <p_γ, ie^{iγ_k}> + a_k0 sin(γ0 - γ_k)] ν_k``, so

        ``ν_k = K_γ ((2/n) <p_γ, ie^{iγ_k}> + a_k0 sin(γ0 - γ_k))``            (3.55)

    gives ``dU/dt ≤ 0``. In a strong flow the formation is reached only if ``γ0`` is a
    feasible course along the way (Theorem 1 with a straight line).
    """

    course: float | None = 0.0
    gain: float = 0.1
    informed: ArrayLike | None = None
    nu_max: float = np.pi / 2

    def __post_init__(self) -> None:
        if self.course is not None and not np.isfinite(self.course):
            raise ProblemValueError("course", "must be finite")
        if not (np.isfinite(self.gain) and self.gain > 0):
            raise ProblemValueError("gain", f"must be finite and > 0, got {self.gain}")
        if not self.nu_max > 0:
            raise ProblemValueError("nu_max", f"must be > 0, got {self.nu_max}")

    def potential(self, e_gamma: NDArray) -> NDArray:
        """``U`` (3.54) over the last axis."""
        e = np.asarray(e_gamma)
        p = course_order_parameter(e)
        u = 1.0 - np.abs(p) ** 2
        if self.course is not None:
            a = self._informed(e.shape[-1])
            u = u + np.sum(a * (1.0 - inner(np.exp(1j * self.course), e)), axis=-1)
        return u

    def _informed(self, n: int) -> NDArray:
        a = np.ones(n) if self.informed is None else np.asarray(self.informed, dtype=float)
        if a.shape != (n,):
            raise ProblemValueError("informed", f"must have one entry per vehicle ({n}), got shape {a.shape}")
        return a

    def __call__(self, r: NDArray, e_gamma: NDArray, s: NDArray) -> NDArray:
        """Course rate ``ν`` (3.55) for course directions of shape ``(B, n)``."""
        e = np.asarray(e_gamma)
        n = e.shape[-1]
        p = course_order_parameter(e)[..., None]
        nu = (2.0 / n) * inner(p, 1j * e)
        if self.course is not None:
            # sin(γ0 - γ_k) = <e^{iγ_k} i, e^{iγ0}> = Im(conj(e_k) e^{iγ0})
            nu = nu + self._informed(n) * inner(1j * e, np.exp(1j * self.course))
        return sat(self.gain * nu, self.nu_max)
