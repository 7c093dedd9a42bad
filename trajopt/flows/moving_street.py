"""A Karman street stepped in the frame of a foil that moves cross-stream (§7.1.3, (7.17)).

:class:`~trajopt.flows.foil.KarmanStreet` simulates a street behind a fixed obstacle. In a closed
loop the foil moves: in its frame the obstacle and every vortex shift by ``−Δy`` (7.17), the
next vortex is shed at the obstacle's current edge ``z_obs ± i d/2``, and between shifts the
vortices advect by Routh's rule (7.9)–(7.10) (midpoint steps of ``substep`` s).

The potential is evaluated here in the ξ plane directly, batched: :func:`street_dw` gives
``∂W/∂ξ`` of (7.8) — the uniform stream (7.2), every vortex with its two images of (7.7)
(``−Γ`` at the inverse point ``ξ0 + R²/(ξ̄_v − ξ̄0)``, ``+Γ`` at the centre ``ξ0``) and the
circulation about the centre that satisfies the Kutta condition at the trailing edge
``ξ = c0`` — for any leading batch shape (one street at many points, or many one-vortex models
at the same points, as the particle filter of (7.33) needs). :func:`street_routh_velocity` is
(7.9)–(7.10) from the same terms, each vortex's own singular term left out.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.foil import FoilVortexFlow, JoukowskiFoil, KarmanStreet
from trajopt.jit import njit

__all__ = ["MovingStreet", "to_xi", "street_dw", "street_routh_velocity", "kutta_circulation", "routh_midpoint_step"]

_TWO_PI = 2.0 * np.pi


def _vortex_sum(s: NDArray, b: NDArray, gam: NDArray, r2: float) -> NDArray:
    """``Σ_j (−iΓ_j/2π) [1/(s − b_j) − 1/(s − R²/b̄_j) + 1/s]`` over the last axis of ``b``, ``gam``.

    ``s`` has shape ``(..., S)``, ``b`` and ``gam`` ``(..., n)``; returns ``(..., S)``.
    """
    c = -1j * gam / _TWO_PI
    sb = s[..., :, None]
    terms = 1.0 / (sb - b[..., None, :]) - 1.0 / (sb - r2 / np.conj(b[..., None, :])) + 1.0 / sb
    return np.sum(c[..., None, :] * terms, axis=-1)


def _uniform_dw(s: NDArray, U: float, alpha: float, r2: float) -> NDArray:
    """``∂W_uni/∂ξ`` of (7.2) about the disk, without circulation."""
    ea = np.exp(1j * alpha)
    return U * np.conj(ea) - U * r2 * ea / (s * s)


def kutta_circulation(foil: JoukowskiFoil, U: float, alpha: float, xi_v: ArrayLike, gammas: ArrayLike) -> NDArray:
    """Circulation about the disk centre that makes ``∂W/∂ξ`` vanish at the trailing edge ``ξ = c0``.

    Parameters
    ----------
    foil : JoukowskiFoil
    U, alpha : float
        Free stream, m/s and rad.
    xi_v : array_like of complex, shape (..., n)
        Vortex positions in the ξ plane, cm.
    gammas : array_like, shape (..., n)
        Circulations, (m/s)·cm, counter-clockwise positive.

    Returns
    -------
    ndarray, shape (...)
        ``Γ_c`` such that ``W'_rest(c0) − iΓ_c/(2π R) = 0`` (``|c0 − ξ0| = R``).
    """
    b = np.asarray(xi_v, dtype=complex) - foil.xi0
    g = np.asarray(gammas, dtype=float)
    r2 = foil.R**2
    s_te = np.full(b.shape[:-1] + (1,), foil.c0 - foil.xi0, dtype=complex)
    w = _uniform_dw(s_te, U, alpha, r2) + _vortex_sum(s_te, b, g, r2)
    return np.real(-1j * _TWO_PI * foil.R * w[..., 0])


def street_dw(foil: JoukowskiFoil, U: float, alpha: float, xi: ArrayLike, xi_v: ArrayLike, gammas: ArrayLike) -> NDArray:
    """``∂W/∂ξ`` of (7.8) with the Kutta circulation, batched (module notes).

    Parameters
    ----------
    xi : array_like of complex, shape (..., S)
        Evaluation points in the ξ plane (outside the disk), cm.
    xi_v, gammas : shape (..., n)
        Vortices (ξ plane, cm) and circulations ((m/s)·cm, counter-clockwise positive).

    Returns
    -------
    ndarray of complex, shape (..., S)
        The conjugate velocity in the ξ plane, m/s; the z-plane flow is ``conj(W'/z'(ξ))`` (7.4).
    """
    xi = np.asarray(xi, dtype=complex)
    b = np.asarray(xi_v, dtype=complex) - foil.xi0
    g = np.asarray(gammas, dtype=float)
    r2 = foil.R**2
    s = xi - foil.xi0
    gam_c = kutta_circulation(foil, U, alpha, xi_v, g)
    return _uniform_dw(s, U, alpha, r2) + _vortex_sum(s, b, g, r2) - 1j * gam_c[..., None] / (_TWO_PI * s)


def street_routh_velocity(foil: JoukowskiFoil, U: float, alpha: float, positions: ArrayLike, gammas: ArrayLike) -> NDArray:
    """Velocity of each vortex by Routh's rule (7.9)–(7.10), m/s as ``u + i v``.

    Parameters
    ----------
    positions : array_like of complex, shape (n,)
        Vortices in the z plane, cm.
    gammas : array_like, shape (n,)

    Notes
    -----
    ``g* = [W'_k(ξ_k) + (iΓ_k/4π) z''(ξ_k)/z'(ξ_k)] / z'(ξ_k)``, with ``W'_k`` the whole of
    (7.8) less vortex ``k``'s own term ``(−iΓ_k/2π)/(ξ − ξ_k)``; ``z''/z' = 2c0²/(ξ(ξ² − c0²))``.
    """
    z = np.atleast_1d(np.asarray(positions, dtype=complex))
    g = np.atleast_1d(np.asarray(gammas, dtype=float))
    if z.size == 0:
        return np.zeros(0, dtype=complex)
    xi = foil.to_xi(z)
    s = xi - foil.xi0
    r2 = foil.R**2
    c = -1j * g / _TWO_PI
    diff = s[:, None] - s[None, :]
    np.fill_diagonal(diff, 1.0)
    others = 1.0 / diff
    np.fill_diagonal(others, 0.0)  # vortex k's own term left out
    images = -1.0 / (s[:, None] - r2 / np.conj(s[None, :])) + 1.0 / s[:, None]
    rest = (_uniform_dw(s, U, alpha, r2) + np.sum(c[None, :] * (others + images), axis=1)
            - 1j * kutta_circulation(foil, U, alpha, xi, g) / (_TWO_PI * s))
    d1 = foil.dz_dxi(xi)
    corr = 1j * g / (4.0 * np.pi) * foil.d2z_dxi2(xi) / d1
    return np.conj((rest + corr) / d1)


# ---------------------------------------------------------------------- the compiled midpoint step
@njit(cache=True, nogil=True)
def to_xi(z: complex, c0: float, xi0: float) -> complex:
    """Inverse Joukowski map (7.5), the root outside the disk."""
    root = np.sqrt(z * z - 4.0 * c0 * c0)
    a = 0.5 * (z + root)
    b = 0.5 * (z - root)
    return a if abs(a - xi0) >= abs(b - xi0) else b


@njit(cache=True, nogil=True)
def _routh_kernel(z, gam, alive, R, xi0, c0, U, alpha, out):
    """(7.9)–(7.10) for the vortices with ``alive[k]``, written into ``out`` (m/s); see
    :func:`street_routh_velocity`, which this equals."""
    n = z.size
    r2 = R * R
    ea = np.exp(1j * alpha)
    s = np.empty(n, dtype=np.complex128)
    img = np.empty(n, dtype=np.complex128)
    c = np.empty(n, dtype=np.complex128)
    for k in range(n):
        if alive[k]:
            s[k] = to_xi(z[k], c0, xi0) - xi0
            img[k] = r2 / np.conj(s[k])
            c[k] = -1j * gam[k] / (2.0 * np.pi)
    ste = c0 - xi0
    w = U * np.conj(ea) - U * r2 * ea / (ste * ste)
    for j in range(n):
        if alive[j]:
            w += c[j] * (1.0 / (ste - s[j]) - 1.0 / (ste - img[j]) + 1.0 / ste)
    gam_c = (-1j * 2.0 * np.pi * R * w).real
    for k in range(n):
        if not alive[k]:
            out[k] = 0.0
            continue
        sk = s[k]
        rest = U * np.conj(ea) - U * r2 * ea / (sk * sk) - 1j * gam_c / (2.0 * np.pi * sk)
        for j in range(n):
            if alive[j]:
                t = -1.0 / (sk - img[j]) + 1.0 / sk
                if j != k:
                    t += 1.0 / (sk - s[j])
                rest += c[j] * t
        xi = sk + xi0
        d1 = 1.0 - c0 * c0 / (xi * xi)
        d2 = 2.0 * c0 * c0 / (xi * xi * xi)
        out[k] = np.conj((rest + 1j * gam[k] / (4.0 * np.pi) * d2 / d1) / d1)


@njit(cache=True, nogil=True)
def _outside(z: complex, R: float, xi0: float, c0: float) -> bool:
    return abs(to_xi(z, c0, xi0) - xi0) >= R * (1.0 - 1e-12)


@njit(cache=True, nogil=True)
def routh_midpoint_step(z, gam, alive, h, R, xi0, c0, U, alpha, x_end):
    """One midpoint (RK2) step of ``h`` s of (7.10), in place; a vortex whose midpoint or end
    point falls inside the foil, or that passes ``x_end``, is marked dead (``alive[k] = False``).

    Parameters
    ----------
    z : ndarray of complex, shape (n,)
        Positions, cm (updated).
    gam : ndarray, shape (n,)
        Circulations, (m/s)·cm.
    alive : ndarray of bool, shape (n,)
        Which entries are vortices (updated).
    h : float
        Step, s.
    R, xi0, c0 : float
        The foil (7.1), cm.
    U, alpha : float
        Free stream, m/s and rad.
    x_end : float
        Downstream limit, cm.
    """
    n = z.size
    v = np.empty(n, dtype=np.complex128)
    _routh_kernel(z, gam, alive, R, xi0, c0, U, alpha, v)
    mid = z.copy()
    for k in range(n):
        if alive[k]:
            mid[k] = z[k] + 0.5 * h * 100.0 * v[k]
            if not _outside(mid[k], R, xi0, c0):
                alive[k] = False
    _routh_kernel(mid, gam, alive, R, xi0, c0, U, alpha, v)
    for k in range(n):
        if alive[k]:
            z[k] = z[k] + h * 100.0 * v[k]
            if not _outside(z[k], R, xi0, c0) or z[k].real > x_end:
                alive[k] = False


@dataclass
class MovingStreet:
    """Mutable street state in the foil's frame.

    Parameters
    ----------
    street : KarmanStreet
        Geometry, speed, obstacle and shedding; its ``y_obs`` is the initial offset.
    substep : float
        Routh advection step, s.
    vortices_per_cycle : {1, 2}
        Vortices leaving the obstacle per shedding cycle ``1/ω`` (alternate edges): 2, a vortex
        every ``1/(2ω)`` s, is :class:`KarmanStreet`'s; 1 sheds one every ``1/ω`` s ("vortices are
        shed from the obstacle at a rate of 0.75 Hz", §7.4.2), so consecutive vortices are
        ``U/ω`` apart downstream.
    """

    street: KarmanStreet
    substep: float = 0.02
    vortices_per_cycle: int = 2
    t: float = 0.0
    y_obs: float = field(init=False)
    positions: NDArray = field(init=False)
    gammas: NDArray = field(init=False)
    _next_shed: float = field(init=False, default=0.0)
    _upper: bool = field(init=False, default=True)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.substep) and self.substep > 0):
            raise ProblemValueError("substep", f"must be > 0 s, got {self.substep}")
        if self.vortices_per_cycle not in (1, 2):
            raise ProblemValueError("vortices_per_cycle", f"must be 1 or 2, got {self.vortices_per_cycle!r}")
        self.y_obs = float(self.street.y_obs)
        self.positions = np.zeros(0, dtype=complex)
        self.gammas = np.zeros(0)

    def flow(self) -> FoilVortexFlow:
        """The flow (7.8) of the current state."""
        s = self.street
        return FoilVortexFlow(foil=s.foil, U=s.U, alpha=s.alpha, vortices=tuple(self.positions), gammas=tuple(self.gammas))

    def velocity_at(self, xi_points: ArrayLike) -> NDArray:
        """The flow ``u + i v`` (m/s) of the current state at points given in the ξ plane (7.4)."""
        s = self.street
        xi = np.asarray(xi_points, dtype=complex)
        xv = s.foil.to_xi(self.positions)
        return np.conj(street_dw(s.foil, s.U, s.alpha, xi, xv, self.gammas) / s.foil.dz_dxi(xi))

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
        period = 1.0 / (self.vortices_per_cycle * s.shedding_frequency)
        n = max(1, int(round(dt / self.substep)))
        h = dt / n
        for _ in range(n):
            while self._next_shed <= self.t + 1e-12:
                self.positions = np.append(self.positions, complex(s.x_obs, self.y_obs + (0.5 if self._upper else -0.5) * s.d))
                self.gammas = np.append(self.gammas, -s.gamma0 if self._upper else s.gamma0)
                self._upper = not self._upper
                self._next_shed += period
            f = s.foil
            alive = np.ones(self.positions.size, dtype=np.bool_)
            routh_midpoint_step(self.positions, self.gammas, alive, h, f.R, f.xi0, f.c0, s.U, s.alpha, s.x_end)
            if not alive.all():
                self.positions, self.gammas = self.positions[alive], self.gammas[alive]
            self.t += h
