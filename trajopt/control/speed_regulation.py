"""Altitude-induced speed regulation, §4.3.1: (4.19), (4.22), (4.25).

The horizontal speed ``s_k`` of (4.15) is steered by a speed rate ``ξ_k`` (Theorem 6,
Corollary 3), realised through the desired climb rate (4.14) and the vertical acceleration
control (4.25) (Proposition 1: ``|λ_k| ≤ z2_max / K_λ``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.checks import positive_float

__all__ = ["SpeedControl", "SpeedConsensus", "ClimbRateControl"]


@dataclass(frozen=True)
class SpeedControl:
    """Speed control with a known reference (4.19): ``ξ_k = K_sp (s0 − s_k)``.

    Parameters
    ----------
    reference : float
        ``s0`` (m/s), > 0.
    gain : float
        ``K_sp`` (1/s), > 0.

    Notes
    -----
    ``V_s = ½ Σ (s0 − s_k)²`` (4.17) has ``V̇_s = −Σ (s0 − s_k) ξ_k`` (4.18) ``≤ 0``.
    """

    reference: float
    gain: float = 0.1

    def __post_init__(self) -> None:
        positive_float(self.reference, "reference")
        positive_float(self.gain, "gain")

    def __call__(self, s: ArrayLike) -> NDArray:
        """``ξ`` for speeds of shape ``(..., n)``."""
        return self.gain * (self.reference - np.asarray(s))


@dataclass(frozen=True)
class SpeedConsensus:
    """Speed consensus with informed vehicles (4.22).

    ``ξ_k = K_sp (a_k0 (s0 − s_k) + (1/n) Σ_j (s_j − s_k))``.

    Parameters
    ----------
    reference : float
        ``s0`` (m/s), > 0.
    gain : float
        ``K_sp`` (1/s), > 0.
    informed : array of bool, shape (n,), optional
        ``a_k0``; at least one must be set (Corollary 3). Default: all.
    """

    reference: float
    gain: float = 0.1
    informed: ArrayLike | None = None

    def __post_init__(self) -> None:
        positive_float(self.reference, "reference")
        positive_float(self.gain, "gain")
        if self.informed is not None and not np.any(np.asarray(self.informed, dtype=bool)):
            raise ProblemValueError("informed", "at least one vehicle must know the reference speed (Corollary 3)")

    def __call__(self, s: ArrayLike) -> NDArray:
        """``ξ`` for speeds of shape ``(..., n)``."""
        s = np.asarray(s, dtype=float)
        n = s.shape[-1]
        a = np.ones(n) if self.informed is None else np.asarray(self.informed, dtype=float)
        if a.shape != (n,):
            raise ProblemValueError("informed", f"must have one entry per vehicle ({n}), got shape {a.shape}")
        return self.gain * (a * (self.reference - s) + (s.mean(axis=-1, keepdims=True) - s))


@dataclass(frozen=True)
class ClimbRateControl:
    """Vertical acceleration control (4.25): ``u2 = K_λ λ``, ``λ = z2^d − z2``.

    Parameters
    ----------
    gain : float
        ``K_λ`` (1/s), > 0. Proposition 1/2: ``|λ| ≤ z2_max / K_λ`` once settled.
    """

    gain: float = 0.1

    def __post_init__(self) -> None:
        positive_float(self.gain, "gain")

    def __call__(self, z2_desired: ArrayLike, z2: ArrayLike) -> NDArray:
        return self.gain * (np.asarray(z2_desired) - np.asarray(z2))

    def error_bound(self, climb_rate_max: float) -> float:
        """The climb-rate error bound ``z2_max / K_λ`` of Propositions 1 and 2."""
        return float(climb_rate_max) / self.gain
