"""Potential flows around a Joukowski foil (§7.1): uniform stream, obstacle, Karman street.

Geometry and units
------------------
Lengths (positions ``z``, ``R``, ``ξ0``, obstacle diameter ``d``) are in **cm**; flow
velocities in **m/s**; circulations and source strengths in **(m/s)·cm** so that
``f = ∂W/∂ξ`` is in m/s. Time is in s; a vortex moving with flow ``f`` m/s moves
``100 f`` cm/s (:data:`CM_PER_M`).

The foil is the image of the disk ``ξ = R e^{iθ} + ξ0`` (``ξ0 < 0`` real, a symmetric foil)
under the Joukowski map (7.1) ``z = ξ + c0²/ξ`` with ``c0 = R − |ξ0|``: the disk passes
through ``ξ = c0``, where ``dz/dξ = 0``, which becomes the cusped trailing edge ``z = 2 c0``
on the positive real axis (polar angle 0°); the nose is the image of ``ξ = ξ0 − R`` on the
negative real axis (polar angle 180°). The oncoming stream ``f → U e^{iα}`` far away, so at
``α = 0`` it flows from the nose to the tail.

Every flow follows the :class:`trajopt.flows.base.Flow` protocol: ``velocity(z, theta)``
returns ``u + i v`` at complex positions, ``theta`` of shape (G,) or (*S, G) a leading batch
of parameter vectors (e.g. the 2G perturbed points of an empirical Gramian), and
``param_sensitivity(z, theta)`` returns ``∂f/∂θ`` — analytic for the uniform flow (so the
single-sensor Gramians (2.17) are exact), central differences with a stated step elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.base import Flow, split_params
from trajopt.checks import finite_float

__all__ = [
    "CM_PER_M",
    "JoukowskiFoil",
    "FoilFlow",
    "FoilUniformFlow",
    "FoilObstacleFlow",
    "FoilVortexFlow",
    "KarmanStreet",
    "StreetState",
    "routh_velocity",
]

#: Centimetres per metre: a flow of ``f`` m/s displaces a point by ``CM_PER_M * f`` cm/s.
CM_PER_M = 100.0

_TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class JoukowskiFoil:
    """Symmetric Joukowski foil (7.1) with disk radius ``R`` and offset ``ξ0``.

    Parameters
    ----------
    R : float
        Radius of the disk in the ξ plane, cm (> 0).
    xi0 : float
        Real offset of the disk centre, cm, in ``(−R, 0)``; ``c0 = R − |ξ0|``.

    Notes
    -----
    (7.1) ``z = ξ + c0²/ξ``; (7.5) the inverse ``ξ = (z ± √(z² − 4c0²))/2`` on the root
    outside the disk. Sensor positions are polar angles of ``z`` about the origin of (7.1).
    """

    R: float = 4.35
    xi0: float = -1.5
    _table: tuple = field(init=False, repr=False, compare=False, hash=False, default=())

    def __post_init__(self) -> None:
        r = finite_float(self.R, "R")
        x0 = finite_float(self.xi0, "xi0")
        if not r > 0:
            raise ProblemValueError("R", f"must be > 0 cm, got {self.R}")
        if not -r < x0 < 0:
            raise ProblemValueError("xi0", f"must be in (−R, 0) = ({-r:g}, 0) cm for a symmetric foil, got {self.xi0}")
        # polar angle of the surface against the disk angle θ, for the inversion of surface_point
        theta = np.linspace(0.0, _TWO_PI, 8193)
        phi = np.unwrap(np.angle(self.to_z(self.disk(theta))))
        phi[0], phi[-1] = 0.0, _TWO_PI
        if np.any(np.diff(phi) <= 0):  # pragma: no cover - every foil in the accepted range is star-shaped
            raise ProblemValueError("foil", "the foil is not star-shaped about the origin; polar angles are ambiguous")
        object.__setattr__(self, "_table", (theta, phi))

    # ------------------------------------------------------------------ the map (7.1), (7.5)
    @property
    def c0(self) -> float:
        """Joukowski parameter ``c0 = R − |ξ0|``, cm."""
        return float(self.R - abs(self.xi0))

    @property
    def trailing_edge(self) -> complex:
        """Trailing edge ``z = 2 c0`` (image of ``ξ = c0``), cm."""
        return complex(2.0 * self.c0)

    @property
    def nose(self) -> complex:
        """Leading edge (nose), the image of ``ξ = ξ0 − R``, cm."""
        return complex(self.to_z(np.array(self.xi0 - self.R, dtype=complex)))

    @property
    def chord(self) -> float:
        """Chord length from the nose to the trailing edge, cm."""
        return float(self.trailing_edge.real - self.nose.real)

    def to_z(self, xi: ArrayLike) -> NDArray[np.complex128]:
        """Joukowski map (7.1), ``z = ξ + c0²/ξ``."""
        xi = np.asarray(xi, dtype=complex)
        return xi + self.c0**2 / xi

    def dz_dxi(self, xi: ArrayLike) -> NDArray[np.complex128]:
        """``dz/dξ = 1 − c0²/ξ²``."""
        xi = np.asarray(xi, dtype=complex)
        return 1.0 - self.c0**2 / xi**2

    def d2z_dxi2(self, xi: ArrayLike) -> NDArray[np.complex128]:
        """``d²z/dξ² = 2 c0²/ξ³``."""
        xi = np.asarray(xi, dtype=complex)
        return 2.0 * self.c0**2 / xi**3

    def to_xi(self, z: ArrayLike) -> NDArray[np.complex128]:
        """Inverse map (7.5) on the root outside the disk.

        Parameters
        ----------
        z : array_like of complex, cm

        Returns
        -------
        ndarray of complex, same shape, cm
        """
        z = np.asarray(z, dtype=complex)
        root = np.sqrt(z * z - 4.0 * self.c0**2)
        a = 0.5 * (z + root)
        b = 0.5 * (z - root)
        return np.where(np.abs(a - self.xi0) >= np.abs(b - self.xi0), a, b)

    # ------------------------------------------------------------------ the surface
    def disk(self, theta: ArrayLike) -> NDArray[np.complex128]:
        """Disk points ``ξ = R e^{iθ} + ξ0``."""
        return self.R * np.exp(1j * np.asarray(theta, dtype=float)) + self.xi0

    def surface(self, theta: ArrayLike) -> NDArray[np.complex128]:
        """Foil surface ``z(θ)`` for disk angles θ (rad), cm."""
        return self.to_z(self.disk(theta))

    def polar_to_theta(self, polar_deg: ArrayLike) -> NDArray[np.float64]:
        """Disk angle θ (rad, in [0, 2π)) of the surface point at a polar angle (degrees).

        The polar angle of ``z(θ)`` about the origin increases monotonically with θ; the table
        interpolation is refined by three Newton steps on ``arg z(θ) = φ``.
        """
        phi = np.deg2rad(np.mod(np.asarray(polar_deg, dtype=float), 360.0))
        tab_t, tab_p = self._table
        th = np.interp(phi, tab_p, tab_t)
        for _ in range(3):
            xi = self.disk(th)
            z = self.to_z(xi)
            dz = self.dz_dxi(xi) * 1j * self.R * np.exp(1j * th)
            with np.errstate(divide="ignore", invalid="ignore"):
                dphi = np.imag(dz / z)
                step = np.angle(np.exp(1j * (phi - np.angle(z)))) / dphi
            th = np.where(np.isfinite(step), th + step, th)
        return np.mod(th, _TWO_PI)

    def surface_point(self, polar_deg: ArrayLike) -> NDArray[np.complex128]:
        """Point of the foil surface at a polar angle (degrees) about the origin, cm."""
        return self.surface(self.polar_to_theta(polar_deg))

    def normal(self, polar_deg: ArrayLike) -> NDArray[np.complex128]:
        """Outward unit normal of the surface at a polar angle (degrees), as a complex number.

        The disk normal ``e^{iθ}`` rotated by ``arg dz/dξ``; undefined at the cusp (θ = 0).
        """
        th = self.polar_to_theta(polar_deg)
        d = self.dz_dxi(self.disk(th))
        with np.errstate(divide="ignore", invalid="ignore"):
            n = np.exp(1j * th) * d / np.abs(d)
        return n

    def tangent(self, polar_deg: ArrayLike) -> NDArray[np.complex128]:
        """Unit tangent (counter-clockwise along the surface), ``i`` × the outward normal."""
        return 1j * self.normal(polar_deg)

    def offset_point(self, polar_deg: ArrayLike, length: float) -> NDArray[np.complex128]:
        """Point ``length`` cm out along the outward normal from the surface at a polar angle."""
        return self.surface_point(polar_deg) + float(length) * self.normal(polar_deg)

    def contains(self, z: ArrayLike) -> NDArray[np.bool_]:
        """Whether positions lie outside the foil (the flow's domain), as for every flow."""
        xi = self.to_xi(z)
        return np.abs(xi - self.xi0) >= self.R * (1.0 - 1e-12)


# ====================================================================== flows
@dataclass(frozen=True)
class FoilFlow(Flow):
    """Base class of the foil flows. Shared machinery: ``f*(z) = (∂W/∂ξ)(∂z/∂ξ)⁻¹`` (7.3)–(7.4) with a Kutta circulation.

    Subclasses implement :meth:`_dw` returning ``(W'(ξ), W''(ξ))`` of every term except the
    circulation about the disk centre, which is added here: ``Γ`` such that ``W'`` vanishes
    at the trailing-edge point ``ξ = c0`` (the Kutta condition), or — with
    ``kutta="uniform"`` — the uniform-flow value ``Γ = −4πRU sin α`` alone.
    """

    foil: JoukowskiFoil = field(default_factory=JoukowskiFoil)
    kutta: str = "total"
    fd_step: ClassVar[float] = 1e-6  # relative central-difference step of param_sensitivity

    def __post_init__(self) -> None:
        if not isinstance(self.foil, JoukowskiFoil):
            raise ProblemValueError("foil", f"expected a JoukowskiFoil, got {type(self.foil).__name__}")
        if self.kutta not in ("total", "uniform"):
            raise ProblemValueError("kutta", f"must be 'total' or 'uniform', got {self.kutta!r}")

    # -- to be implemented: derivatives of the potential without the centre circulation
    def _dw(self, xi: NDArray, p: list[NDArray]) -> tuple[NDArray, NDArray]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _uniform_gamma(self, p: list[NDArray]) -> NDArray:
        u, alpha = p[0], p[1]
        return -4.0 * np.pi * self.foil.R * u * np.sin(alpha)

    def circulation(self, theta: ArrayLike | None = None) -> NDArray:
        """Circulation ``Γ`` about the disk centre that satisfies the Kutta condition, (m/s)·cm.

        Parameters
        ----------
        theta : array_like, shape (G,) or (*S, G), optional

        Returns
        -------
        ndarray, shape S
        """
        th = self.params if theta is None else np.asarray(theta, dtype=float)
        z = np.zeros(th.shape[:-1], dtype=complex)
        return self._gamma(split_params(th, z, len(self.param_names)), z.shape)

    def _gamma(self, p: list[NDArray], shape: tuple[int, ...]) -> NDArray:
        f = self.foil
        if self.kutta == "uniform":
            return np.broadcast_to(self._uniform_gamma(p), shape) if shape else self._uniform_gamma(p)
        te = np.full(shape if shape else (), f.c0, dtype=complex)
        w1, _ = self._dw(te, p)
        # −iΓ/(2π s) at s = R cancels the (purely tangential) W' of the other terms at ξ = c0
        return np.real(-1j * _TWO_PI * f.R * w1)

    def _dw_total(self, xi: NDArray, p: list[NDArray]) -> tuple[NDArray, NDArray]:
        lead = np.broadcast_shapes(*(np.shape(q) for q in p))
        gam = self._gamma(p, lead)
        s = xi - self.foil.xi0
        w1, w2 = self._dw(xi, p)
        w1 = w1 - 1j * gam / (_TWO_PI * s)
        w2 = w2 + 1j * gam / (_TWO_PI * s * s)
        return w1, w2

    def conjugate_velocity_xi(self, xi: ArrayLike, theta: ArrayLike | None = None) -> NDArray[np.complex128]:
        """``f*(ξ) = ∂W/∂ξ`` (7.3) in the ξ plane, m/s."""
        xi = np.asarray(xi, dtype=complex)
        return self._dw_total(xi, self._split(xi, theta))[0]

    def _velocity(self, z: NDArray, *p: NDArray) -> NDArray:
        xi = self.foil.to_xi(z)
        w1, _ = self._dw_total(xi, list(p))
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.conj(w1 / self.foil.dz_dxi(xi))

    def _jacobian(self, z: NDArray, *p: NDArray) -> tuple[NDArray, NDArray]:
        xi = self.foil.to_xi(z)
        w1, w2 = self._dw_total(xi, list(p))
        d1, d2 = self.foil.dz_dxi(xi), self.foil.d2z_dxi2(xi)
        with np.errstate(divide="ignore", invalid="ignore"):
            dfc = (w2 * d1 - w1 * d2) / d1**3  # d f*/dz, f* analytic in z
        # f = conj(f*):  ∂f/∂x = conj(df*/dz),  ∂f/∂y = conj(i df*/dz)
        return np.conj(dfc), np.conj(1j * dfc)

    def contains(self, z: ArrayLike) -> NDArray[np.bool_]:
        return self.foil.contains(z)

    def param_sensitivity(self, z: ArrayLike, theta: ArrayLike | None = None) -> NDArray[np.complex128]:
        """``∂f/∂θ_g`` at positions ``z``: central differences with step ``fd_step·max(|θ_g|, 1)``.

        Returns
        -------
        ndarray of complex, shape ``broadcast(z, theta[..., 0]).shape + (G,)``, m/s per unit
        of each parameter.
        """
        z = np.asarray(z, dtype=complex)
        th = np.asarray(self.params if theta is None else theta, dtype=float)
        g = len(self.param_names)
        out = []
        for i in range(g):
            h = self.fd_step * max(float(np.max(np.abs(th[..., i]))), 1.0)
            tp, tm = th.copy(), th.copy()
            tp[..., i] += h
            tm[..., i] -= h
            out.append((self.velocity(z, tp) - self.velocity(z, tm)) / (2.0 * h))
        return np.stack(np.broadcast_arrays(*out), axis=-1)


@dataclass(frozen=True)
class FoilUniformFlow(FoilFlow):
    """Uniform stream past the foil with the Kutta condition (7.2)–(7.4).

    Parameters
    ----------
    U : float
        Free-stream speed, m/s (≥ 0).
    alpha : float
        Angle of attack, rad (the model is meant for |α| ≤ 15°).
    foil : JoukowskiFoil

    Notes
    -----
    (7.2) ``W = U s e^{−iα} + U R² e^{iα}/s − (iΓ/2π) ln s`` with ``s = ξ − ξ0`` and the Kutta
    circulation ``Γ = −4πRU sin α``; (7.3)–(7.4) ``f*(z) = W'(ξ)/z'(ξ)``. The flow is linear in
    U, and ``param_sensitivity`` is analytic:
    ``∂f*/∂U = f*/U``, ``∂f*/∂α = U(−i e^{−iα} − i R² e^{iα}/s² + 2iR cos α/s)/z'``.
    """

    U: float = 0.2
    alpha: float = 0.0
    param_names: ClassVar[tuple[str, ...]] = ("U", "alpha")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (np.isfinite(self.U) and self.U >= 0):
            raise ProblemValueError("U", f"must be >= 0 m/s, got {self.U}")
        if not np.isfinite(self.alpha):
            raise ProblemValueError("alpha", f"must be finite (rad), got {self.alpha}")

    def _dw(self, xi: NDArray, p: list[NDArray]) -> tuple[NDArray, NDArray]:
        u, alpha = p[0], p[1]
        r2 = self.foil.R**2
        s = xi - self.foil.xi0
        ea = np.exp(1j * alpha)
        w1 = u * np.conj(ea) - u * r2 * ea / (s * s)
        w2 = 2.0 * u * r2 * ea / (s * s * s)
        return w1, w2

    def param_sensitivity(self, z: ArrayLike, theta: ArrayLike | None = None) -> NDArray[np.complex128]:
        """Analytic ``∂f/∂(U, α)``, shape ``broadcast(z, theta[..., 0]).shape + (2,)``."""
        z = np.asarray(z, dtype=complex)
        u, alpha = self._split(z, theta)
        f = self.foil
        xi = f.to_xi(z)
        s = xi - f.xi0
        ea = np.exp(1j * alpha)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / f.dz_dxi(xi)
            # the Kutta circulation of the uniform flow is the same under either ``kutta`` setting
            g = (np.conj(ea) - f.R**2 * ea / (s * s) + 2j * f.R * np.sin(alpha) / s) * inv
            ga = (-1j * np.conj(ea) - 1j * f.R**2 * ea / (s * s) + 2j * f.R * np.cos(alpha) / s) * inv
        d_u = np.conj(g)
        d_a = np.conj(u * ga)
        d_u, d_a = np.broadcast_arrays(d_u, d_a)
        return np.stack([d_u, d_a], axis=-1)


@dataclass(frozen=True)
class FoilObstacleFlow(FoilFlow):
    """Uniform stream with an upstream obstacle modelled as a source and its mirror (7.6).

    Parameters
    ----------
    U, alpha : float
        Free stream, m/s and rad.
    x_obs, y_obs : float
        Obstacle position in the z plane, cm (upstream: ``x_obs`` below the nose).
    d : float
        Obstacle diameter, cm (> 0).
    foil : JoukowskiFoil
    kutta : {"total", "uniform"}
        ``"total"`` (default): the centre circulation keeps the trailing edge a stagnation
        point of the disk flow with the source present; ``"uniform"``: Γ = −4πRU sin α as in
        (7.2) alone.

    Notes
    -----
    (7.6) with the source strength ``m = U d`` (a Rankine half body whose far wake is ``d``
    wide; (7.6) writes the coefficient as ``d/2`` without units) and Milne-Thomson's mirror
    about the disk centre ``ξ0``: ``W_src = (m/2π)[ln(s − a) + ln(R²/s − ā)]``, ``a = ξ_obs − ξ0``,
    ``s = ξ − ξ0``. The mirror term holds a source at ``ξ0 + R²/ā`` and a sink at ``ξ0``, so
    no fluid crosses the disk.
    """

    U: float = 0.2
    alpha: float = 0.0
    x_obs: float = -15.0
    y_obs: float = 0.0
    d: float = 5.0
    param_names: ClassVar[tuple[str, ...]] = ("U", "alpha", "x_obs", "y_obs", "d")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (np.isfinite(self.U) and self.U >= 0):
            raise ProblemValueError("U", f"must be >= 0 m/s, got {self.U}")
        if not (np.isfinite(self.d) and self.d > 0):
            raise ProblemValueError("d", f"must be > 0 cm, got {self.d}")
        z = complex(self.x_obs, self.y_obs)
        if not bool(self.foil.contains(z)):
            raise ProblemValueError("x_obs", f"the obstacle at {z} cm lies inside the foil")

    def _dw(self, xi: NDArray, p: list[NDArray]) -> tuple[NDArray, NDArray]:
        u, alpha, xo, yo, d = p
        f = self.foil
        r2 = f.R**2
        s = xi - f.xi0
        ea = np.exp(1j * alpha)
        w1 = u * np.conj(ea) - u * r2 * ea / (s * s)
        w2 = 2.0 * u * r2 * ea / (s * s * s)
        a = f.to_xi(xo + 1j * yo) - f.xi0
        ab = np.conj(a)
        k = u * d / _TWO_PI
        q = r2 - ab * s
        w1 = w1 + k * (1.0 / (s - a) - r2 / (s * q))
        w2 = w2 + k * (-1.0 / (s - a) ** 2 + r2 * (r2 - 2.0 * ab * s) / (s * s * q * q))
        return w1, w2


def _vortex_terms(s: NDArray, b: NDArray, gam: NDArray, r2: float) -> tuple[NDArray, NDArray]:
    """``W'`` and ``W''`` of a vortex at ``s = b`` with its images (circulation Γ, counter-clockwise)."""
    img = r2 / np.conj(b)
    c = -1j * gam / _TWO_PI
    w1 = c * (1.0 / (s - b) - 1.0 / (s - img) + 1.0 / s)
    w2 = c * (-1.0 / (s - b) ** 2 + 1.0 / (s - img) ** 2 - 1.0 / (s * s))
    return w1, w2


@dataclass(frozen=True)
class FoilVortexFlow(FoilFlow):
    """Uniform stream with ``n_v`` point vortices near the foil (7.7)–(7.8).

    Parameters
    ----------
    U, alpha : float
        Free stream, m/s and rad.
    vortices : tuple of complex
        Vortex positions in the z plane, cm (outside the foil).
    gammas : tuple of float
        Circulations, (m/s)·cm, counter-clockwise positive (the convention of (7.2)).
    foil : JoukowskiFoil
    kutta : {"total", "uniform"}
        As in :class:`FoilObstacleFlow`.

    Notes
    -----
    (7.7) written with the circulation sign of (7.2): each vortex ``Γ_k`` at ``b = ξ_vk − ξ0``
    brings an image ``−Γ_k`` at ``R²/b̄`` and ``+Γ_k`` at the centre (Milne-Thomson), so the
    disk is a streamline; (7.8) adds the uniform flow (7.2). The parameter vector is
    ``Ω_Kar = (U, α, x_1..x_n, y_1..y_n, Γ_1..Γ_n)`` — the positions as real pairs.
    """

    U: float = 0.2
    alpha: float = 0.0
    vortices: tuple = ()
    gammas: tuple = ()

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (np.isfinite(self.U) and self.U >= 0):
            raise ProblemValueError("U", f"must be >= 0 m/s, got {self.U}")
        if len(self.vortices) != len(self.gammas):
            raise ProblemValueError("gammas", f"need one circulation per vortex ({len(self.vortices)}), got {len(self.gammas)}")
        zv = np.asarray(self.vortices, dtype=complex)
        if zv.size and not np.all(self.foil.contains(zv)):
            raise ProblemValueError("vortices", "every vortex must lie outside the foil")

    @property
    def n_vortices(self) -> int:
        return len(self.vortices)

    @property
    def param_names(self) -> tuple[str, ...]:  # type: ignore[override]
        n = self.n_vortices
        return ("U", "alpha") + tuple(f"x_{k}" for k in range(n)) + tuple(f"y_{k}" for k in range(n)) + tuple(f"gamma_{k}" for k in range(n))

    @property
    def params(self) -> NDArray[np.float64]:
        zv = np.asarray(self.vortices, dtype=complex).reshape(-1)
        return np.concatenate([[self.U, self.alpha], zv.real, zv.imag, np.asarray(self.gammas, dtype=float).reshape(-1)])

    def _dw(self, xi: NDArray, p: list[NDArray]) -> tuple[NDArray, NDArray]:
        n = self.n_vortices
        u, alpha = p[0], p[1]
        f = self.foil
        r2 = f.R**2
        s = xi - f.xi0
        ea = np.exp(1j * alpha)
        w1 = u * np.conj(ea) - u * r2 * ea / (s * s)
        w2 = 2.0 * u * r2 * ea / (s * s * s)
        for k in range(n):
            b = f.to_xi(p[2 + k] + 1j * p[2 + n + k]) - f.xi0
            a1, a2 = _vortex_terms(s, b, p[2 + 2 * n + k], r2)
            w1 = w1 + a1
            w2 = w2 + a2
        return w1, w2


# ====================================================================== Routh's rule, Karman street
def routh_velocity(
    foil: JoukowskiFoil,
    U: float,
    alpha: float,
    vortices: ArrayLike,
    gammas: ArrayLike,
    *,
    kutta: str = "total",
) -> NDArray[np.complex128]:
    """Velocity ``ż_k`` (m/s, as ``u + i v``) of each free vortex by Routh's rule (7.9)–(7.10).

    Parameters
    ----------
    foil : JoukowskiFoil
    U, alpha : float
        Free stream, m/s and rad.
    vortices : array_like of complex, shape (n_v,)
        Vortex positions in the z plane, cm.
    gammas : array_like, shape (n_v,)
        Circulations, (m/s)·cm, counter-clockwise positive.
    kutta : {"total", "uniform"}

    Returns
    -------
    ndarray of complex, shape (n_v,)
        ``g(z_k)``; multiply by :data:`CM_PER_M` for cm/s.

    Notes
    -----
    (7.9): ``g* = [∂W_k/∂ξ + (iΓ_k/4π) z''/z'] / z'`` at ``ξ_k``, where ``W_k`` omits the
    vortex's own singular term and ``z''/z' = 2c0²/(ξ(ξ² − c0²))`` — the correction (7.9)
    writes as ``c0²/(ξ(ξ² − c0²))`` with the vortex coefficient ``iΓ/2π`` understood. It is the
    limit of the z-plane conjugate velocity minus the vortex's own ``Γ/(2πi(z − z_k))``.
    """
    zv = np.atleast_1d(np.asarray(vortices, dtype=complex))
    gv = np.atleast_1d(np.asarray(gammas, dtype=float))
    n = zv.size
    if gv.shape != zv.shape:
        raise ProblemValueError("gammas", f"need one circulation per vortex ({n}), got shape {gv.shape}")
    if n == 0:
        return np.zeros(0, dtype=complex)
    full = FoilVortexFlow(foil=foil, U=U, alpha=alpha, vortices=tuple(zv), gammas=tuple(gv), kutta=kutta)
    gam_c = full.circulation()  # the Kutta circulation about the disk centre
    xi = foil.to_xi(zv)
    s = xi - foil.xi0
    r2 = foil.R**2
    # everything but each vortex's own singular term, at its own position
    ea = np.exp(1j * alpha)
    w1 = U * np.conj(ea) - U * r2 * ea / (s * s) - 1j * gam_c / (_TWO_PI * s)
    for k in range(n):
        b = s[k]
        img = r2 / np.conj(b)
        c = -1j * gv[k] / _TWO_PI
        self_term = np.where(np.arange(n) == k, 0.0, 1.0 / np.where(np.arange(n) == k, 1.0, s - b))
        w1 = w1 + c * (self_term - 1.0 / (s - img) + 1.0 / s)
    d1 = foil.dz_dxi(xi)
    corr = 1j * gv / (4.0 * np.pi) * foil.d2z_dxi2(xi) / d1
    return np.conj((w1 + corr) / d1)


@dataclass(frozen=True)
class StreetState:
    """Vortices of a Karman street at one time: positions (cm) and circulations ((m/s)·cm)."""

    t: float
    positions: NDArray[np.complex128]
    gammas: NDArray[np.float64]


@dataclass(frozen=True)
class KarmanStreet:
    """Karman vortex street shed by a virtual obstacle upstream of the foil (§7.1.3).

    Parameters
    ----------
    foil : JoukowskiFoil
    U : float
        Free-stream speed, m/s (> 0).
    alpha : float
        Angle of attack, rad.
    x_obs, y_obs : float
        Obstacle position, cm.
    d : float
        Obstacle diameter, cm (> 0).
    strouhal : float
        Strouhal number (≈ 0.22): each edge sheds at ``ω = St U/d`` Hz (U/d in 1/s), so a
        vortex leaves the obstacle every ``1/(2ω)`` s, alternating edges.
    circulation : float, optional
        Magnitude of each shed circulation, (m/s)·cm; default ``2 U d`` (with d in cm) — the
        text gives no value.
    x_end : float
        Vortices downstream of this x (cm) leave the simulation.

    Notes
    -----
    Shedding at ``z_obs ± i d/2`` (the upper edge sheds clockwise, Γ < 0); each vortex is
    advected by Routh's rule (7.9)–(7.10) with a midpoint (RK2) step; a vortex that would
    enter the foil is removed.
    """

    foil: JoukowskiFoil = field(default_factory=JoukowskiFoil)
    U: float = 0.2
    alpha: float = 0.0
    x_obs: float = -30.0
    y_obs: float = 0.0
    d: float = 5.87
    strouhal: float = 0.22
    circulation: float | None = None
    x_end: float = 20.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.U) and self.U > 0):
            raise ProblemValueError("U", f"must be > 0 m/s, got {self.U}")
        if not (np.isfinite(self.d) and self.d > 0):
            raise ProblemValueError("d", f"must be > 0 cm, got {self.d}")
        if not (np.isfinite(self.strouhal) and self.strouhal > 0):
            raise ProblemValueError("strouhal", f"must be > 0, got {self.strouhal}")
        if self.circulation is not None and not (np.isfinite(self.circulation) and self.circulation > 0):
            raise ProblemValueError("circulation", f"must be > 0 (m/s)·cm, got {self.circulation}")

    @property
    def shedding_frequency(self) -> float:
        """``ω = St U/d`` per edge, Hz (U in cm/s over d in cm)."""
        return self.strouhal * self.U * CM_PER_M / self.d

    @property
    def gamma0(self) -> float:
        """Magnitude of each shed circulation, (m/s)·cm."""
        return float(self.circulation) if self.circulation is not None else 2.0 * self.U * self.d

    def flow(self, state: StreetState) -> FoilVortexFlow:
        """The flow (7.8) of a street state."""
        return FoilVortexFlow(foil=self.foil, U=self.U, alpha=self.alpha, vortices=tuple(state.positions),
                              gammas=tuple(state.gammas))

    def simulate(self, t_end: float, dt: float = 0.02) -> list[StreetState]:
        """Shed and advect vortices from ``t = 0`` to ``t_end`` s with step ``dt`` s.

        Returns
        -------
        list of StreetState, one per step (``t = 0, dt, ..., t_end``)
        """
        if not (np.isfinite(t_end) and t_end > 0):
            raise ProblemValueError("t_end", f"must be > 0 s, got {t_end}")
        if not (np.isfinite(dt) and 0 < dt <= t_end):
            raise ProblemValueError("dt", f"must be in (0, t_end], got {dt}")
        n_steps = int(round(t_end / dt))
        period = 0.5 / self.shedding_frequency
        pos = np.zeros(0, dtype=complex)
        gam = np.zeros(0)
        next_shed, upper = 0.0, True
        out = [StreetState(0.0, pos.copy(), gam.copy())]
        for k in range(n_steps):
            t = k * dt
            while next_shed <= t + 1e-12:
                z_new = complex(self.x_obs, self.y_obs + (0.5 if upper else -0.5) * self.d)
                pos = np.append(pos, z_new)
                gam = np.append(gam, -self.gamma0 if upper else self.gamma0)
                upper = not upper
                next_shed += period
            v1 = routh_velocity(self.foil, self.U, self.alpha, pos, gam)
            mid = pos + 0.5 * dt * CM_PER_M * v1
            keep = np.asarray(self.foil.contains(mid))
            v2 = np.zeros_like(v1)
            if keep.any():
                v2[keep] = routh_velocity(self.foil, self.U, self.alpha, mid[keep], gam[keep])
            new = pos + dt * CM_PER_M * v2
            alive = keep & np.asarray(self.foil.contains(new)) & (new.real <= self.x_end)
            pos, gam = new[alive], gam[alive]
            out.append(StreetState((k + 1) * dt, pos.copy(), gam.copy()))
        return out
