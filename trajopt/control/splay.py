"""Symmetric (splay) circular formations with speed regulation, §4.3.2: U^{m,n}, (4.27)–(4.29).

The phase of vehicle ``k`` is its course, ``ψ_k = γ_k`` (constant speed on the circle). The
(m, n)-pattern potential is minimised by ``m`` evenly spaced clusters of ``n/m`` vehicles;
``m = n`` is the splay formation (phase spacing ``2π/n``, Theorem 7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.control.circle import circle_center
from trajopt.errors import ProblemValueError
from trajopt.geometry import inner, sat

__all__ = ["PhasePotential", "SplaySteering", "dimensionless_gain", "phase_spacing_error"]


@dataclass(frozen=True)
class PhasePotential:
    """The (m, n)-pattern phase potential ``U^{m,n} = Σ_{j=1}^{m} K_j U_j`` (§4.3.2).

    Parameters
    ----------
    n : int
        Number of vehicles, ≥ 1.
    m : int, optional
        Number of clusters, divides ``n`` (default ``n``: the splay formation).
    gains : sequence of float, optional
        ``K_1 … K_M``, one per harmonic. For ``m < n``, ``M = m`` with ``K_j > 0`` for ``j < m`` and
        ``K_m < 0`` (default ``K_j = 1``, ``K_m = −1``). For the splay formation (``m = n``) the
        harmonics ``j = 1 … ⌊n/2⌋`` suffice (those above ``n/2`` vanish in the splay state too) and
        all gains are positive (default 1), so that the splay state is the only minimum.

    Notes
    -----
    ``U_j = (n/2) |p_jγ|²`` with ``p_jγ = (1/(j n)) Σ_l e^{i j ψ_l}``, so that
    ``∂U_j/∂ψ_k = <p_jγ, i e^{i j ψ_k}>``.
    """

    n: int
    m: int | None = None
    gains: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not (isinstance(self.n, (int, np.integer)) and self.n >= 1):
            raise ProblemValueError("n", f"must be an integer >= 1, got {self.n}")
        m = self.clusters
        if not (1 <= m <= self.n and self.n % m == 0):
            raise ProblemValueError("m", f"must divide n = {self.n}, got {m}")
        k = self.coefficients
        if len(k) != self.harmonics:
            raise ProblemValueError("gains", f"needs one gain per harmonic 1..{self.harmonics}, got {len(k)}")
        if m == self.n:
            if np.any(k <= 0):
                raise ProblemValueError("gains", "the splay potential (m = n) needs K_j > 0")
        elif np.any(k[:-1] <= 0) or (m > 1 and k[-1] >= 0):
            raise ProblemValueError("gains", "need K_j > 0 for j < m and K_m < 0")

    @property
    def clusters(self) -> int:
        return int(self.n if self.m is None else self.m)

    @property
    def harmonics(self) -> int:
        """Number of harmonics ``M`` in the sum."""
        m = self.clusters
        return max(1, self.n // 2) if m == self.n else m

    @property
    def coefficients(self) -> NDArray:
        if self.gains is not None:
            return np.asarray(self.gains, dtype=float)
        k = np.ones(self.harmonics)
        if self.clusters < self.n and self.clusters > 1:
            k[-1] = -1.0
        return k

    def _p(self, psi: NDArray) -> NDArray:
        j = np.arange(1, self.harmonics + 1)
        return np.exp(1j * j[:, None] * psi[..., None, :]).sum(axis=-1) / (j * self.n)  # (..., m)

    def value(self, psi: ArrayLike) -> NDArray:
        """``U^{m,n}(ψ)`` for phases of shape ``(..., n)``."""
        p = self._p(np.asarray(psi, dtype=float))
        return (self.coefficients * (self.n / 2.0) * np.abs(p) ** 2).sum(axis=-1)

    def gradient(self, psi: ArrayLike) -> NDArray:
        """``∂U/∂ψ_k``, shape of ``psi``."""
        return self.gradient_from_directions(np.exp(1j * np.asarray(psi, dtype=float)))

    def gradient_from_directions(self, e_psi: ArrayLike) -> NDArray:
        """``∂U/∂ψ_k`` from the unit phasors ``e^{iψ_k}`` (no trigonometry), shape of ``e_psi``."""
        e = np.asarray(e_psi, dtype=complex)
        j = np.arange(1, self.harmonics + 1)
        powers = e[..., None, :] ** j[:, None]  # e^{i j ψ_k}, (..., M, n)
        p = powers.sum(axis=-1, keepdims=True) / (j[:, None] * self.n)  # p_jγ, (..., M, 1)
        # <p_j, i e^{i j ψ_k}> = Re(conj(p_j) i e^{i j ψ_k}) = -Im(conj(p_j) e^{i j ψ_k})
        return -(self.coefficients[:, None] * (np.conj(p) * powers).imag).sum(axis=-2)


def phase_spacing_error(psi: ArrayLike) -> NDArray:
    """Largest deviation of the sorted phase gaps from ``2π/n`` (rad), over the last axis."""
    psi = np.mod(np.asarray(psi, dtype=float), 2 * np.pi)
    n = psi.shape[-1]
    srt = np.sort(psi, axis=-1)
    gaps = np.diff(np.concatenate([srt, srt[..., :1] + 2 * np.pi], axis=-1), axis=-1)
    return np.max(np.abs(gaps - 2 * np.pi / n), axis=-1)


@dataclass(frozen=True)
class SplaySteering:
    """Steering to a symmetric circular formation about ``c0`` (4.29), in consistent units.

    Parameters
    ----------
    radius : float
        ``|ω0|⁻¹`` (m), > 0.
    center : complex
        ``c0`` (m).
    gain : float
        ``K_γ`` (s/m², > 0), the gain of (4.29) on the bracket, whose terms are in m²/s.
        Its dimensionless value is ``K̂_γ = K_γ s0 |ω0|⁻¹`` (:func:`dimensionless_gain`).
    phase : PhasePotential
        The phase potential ``U``.
    phase_weight : float
        Dimensionless weight ``w ≥ 0`` of ``U`` in the composite potential (4.27) (default 1,
        the reference's weight in its units).
    informed : array of bool, shape (n,), optional
        ``a_k0``: which vehicles know ``c0`` (default: all).
    direction : {+1, -1}
        +1 counter-clockwise.
    nu_max : float
        Saturation of the course rate (rad/s).

    Notes
    -----
    (4.29) reads

    ``ν_k = ω0 s_k [1 + K_γ (s_k <e^{iγ_k}, P_k c> + a_k0 s_k <e^{iγ_k}, c_k − c0> − κ_k ∂U/∂ψ_k)]``

    with ``c_k = r_k + i ω0⁻¹ e^{iγ_k}`` (3.49), ``P = I − 1 1ᵀ/n`` and the phase ``ψ_k = γ_k``.
    The reference writes ``κ_k = 1``: its composite potential (4.27),
    ``S_c = S_m + (T/2π) U`` with ``T/2π = (ω0 s)⁻¹``, adds a potential in m² (3.72) to one in
    seconds, which is consistent only in units with ``|ω0|⁻¹ = s0 = 1``. Written in any units,

    ``S_c = S_m + w ω0⁻² U``,

    which equals (4.27) in those units, and whose derivative along (4.15) at a common speed
    (``Σ_k ∂U/∂ψ_k = 0``, the rotational symmetry of ``U``) is (4.28) with
    ``κ_k = w s_k / ω0`` (m²/s, like the other terms). Then (4.29) gives
    ``Ṡ_c = −K_γ Σ_k (…)² ≤ 0`` for either direction of rotation.

    On the circle the relative phases can only move by a transient change of radius: with
    ``K̂_γ = K_γ s0 |ω0|⁻¹ ≫ 1`` that radial mode relaxes at the rate ``s0 |ω0| / ((1 + a_k0) K̂_γ)``
    and the phase error decays no faster than ``exp(−t / (2 (1 + a_k0) K_γ ω0⁻²))``, whatever the
    phase weight; ``K̂_γ`` of order 1 is needed for convergence within a few orbits.
    """

    radius: float
    gain: float
    center: complex = 0j
    phase: PhasePotential | None = None
    phase_weight: float = 1.0
    informed: ArrayLike | None = None
    direction: int = 1
    nu_max: float = 0.5

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise ProblemValueError("radius", f"must be > 0, got {self.radius}")
        if not (np.isfinite(self.gain) and self.gain > 0):
            raise ProblemValueError("gain", f"must be finite and > 0, got {self.gain}")
        if not (np.isfinite(self.phase_weight) and self.phase_weight >= 0):
            raise ProblemValueError("phase_weight", f"must be finite and >= 0, got {self.phase_weight}")
        if self.direction not in (1, -1):
            raise ProblemValueError("direction", f"must be +1 or -1, got {self.direction}")
        if self.informed is not None and not np.any(np.asarray(self.informed, dtype=bool)):
            raise ProblemValueError("informed", "at least one vehicle must know the centre (Corollary 4)")

    @property
    def omega0(self) -> float:
        """``ω0`` (rad/m), signed by the direction of rotation."""
        return self.direction / self.radius

    def bracket(self, r: NDArray, e_gamma: NDArray, s: NDArray) -> NDArray:
        """The bracket of (4.29), ``s_k <e^{iγ_k}, P_k c> + a_k0 s_k <e^{iγ_k}, c_k − c0> − κ_k ∂U/∂ψ_k`` (m²/s)."""
        w0 = self.omega0
        c = circle_center(r, e_gamma, w0)
        n = c.shape[-1]
        a = np.ones(n) if self.informed is None else np.asarray(self.informed, dtype=float)
        term = s * inner(e_gamma, c - c.mean(axis=-1, keepdims=True)) + a * s * inner(e_gamma, c - self.center)
        if self.phase is not None and self.phase_weight > 0:
            term = term - (self.phase_weight / w0) * s * self.phase.gradient_from_directions(e_gamma)
        return term

    def __call__(self, r: NDArray, e_gamma: NDArray, s: NDArray) -> NDArray:
        """Course rate ``ν`` (4.29) (rad/s) for arrays of shape ``(..., n)``: positions (m), unit
        course directions, speeds (m/s)."""
        return sat(self.omega0 * s * (1.0 + self.gain * self.bracket(r, e_gamma, s)), self.nu_max)


def dimensionless_gain(gain: float, speed: float, radius: float) -> float:
    """``K̂_γ = K_γ s0 |ω0|⁻¹``: the gain of (4.29) in units of the circle radius and the speed.

    Parameters
    ----------
    gain : float
        ``K_γ`` (s/m²).
    speed : float
        ``s0`` (m/s).
    radius : float
        ``|ω0|⁻¹`` (m).
    """
    return float(gain) * float(speed) * float(radius)
