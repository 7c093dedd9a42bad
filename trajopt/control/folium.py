"""Curvature control to b-petalled folium (polar rose) formations, §3.3.2 and §3.4: (3.46)–(3.52), (3.71), (3.77).

The folium is not convex: its tangent turns through more than 2π in one circuit, so the
course ``γ`` alone does not say where on the curve a particle is. The lobe counter ``l`` of
(3.50) removes the ambiguity: the law works with the unwrapped course ``Γ = γ + 2π l``. Here
the counter lives in :class:`LobeCountingSteering`, a per-simulation callable that unwraps the
course between successive evaluations; the law itself (:class:`FoliumFormation`) is frozen
data and a pure function of ``Γ``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.geometry import inner, sat

__all__ = ["PolarRose", "FoliumFormation", "LobeCountingSteering"]


def _wrap(a: NDArray) -> NDArray:
    """Angle wrapped to ``[-π, π)``."""
    return (a + np.pi) % (2 * np.pi) - np.pi


@dataclass(frozen=True)
class PolarRose:
    """Geometry of the b-petalled folium ``ρ = a sin(g(b) φ)`` about its centre.

    Parameters
    ----------
    lobe : float
        Lobe length ``a`` (> 0): the maximum distance of the curve from its centre.
    petals : int
        Number of lobes ``b``: odd and ≥ 3, or divisible by four (footnote 4 of §3.3.2).
        ``b = 4`` is the quadrifolium.
    direction : {+1, -1}
        +1 traverses the curve counter-clockwise (positive curvature), -1 clockwise (the
        mirror image, negative curvature).
    orientation : float
        Rotation of the figure about its centre, rad.
    table_size : int
        Nodes of the tangent-angle look-up table used to start the inversion.

    Notes
    -----
    With ``k = g(b)`` (``b`` for odd ``b``, ``b/2`` for even ``b``) a counter-clockwise circuit
    is ``φ ∈ [0, Φ)``, ``Φ = π`` for odd ``k`` and ``2π`` for even ``k``. The offset from the
    centre is ``ρ(φ) = a sin(kφ) e^{iφ}`` and its tangent ``dρ/dφ = a(k cos kφ + i sin kφ) e^{iφ}``,
    so the unwrapped tangent angle is

        ``Γ(φ) = (1 + k) φ + atan[(1 - k) sin kφ cos kφ / (k cos² kφ + sin² kφ)]``,

    the smooth form of (3.52) (for ``b = 4``, ``k = 2`` it equals
    ``π/2 + φ - atan(cot φ - tan φ) + π⌊2φ/π⌋``). ``dΓ/dφ = 1 + k²/(k² cos² kφ + sin² kφ) ≥ 2``,
    so ``Γ`` is strictly increasing and one circuit turns the tangent through ``(1 + k) Φ``:
    ``6π`` for the quadrifolium (``2π(g(b) + 1)`` of the text for ``b`` divisible by four).
    The curvature, from ``κ = (ρ² + 2ρ'² - ρρ'')/(ρ² + ρ'²)^{3/2}`` with ``ρ = a sin kφ``, is

        ``κ(φ) = (k² + k² cos² kφ + sin² kφ) / (a (k² cos² kφ + sin² kφ)^{3/2})``.

    The printed (3.51) exchanges sine and cosine and writes ``b`` for ``k`` (it is the curvature
    of ``a cos(bφ)``); the form above is the one of ``ρ = a sin(g(b)φ)``. For ``b = 4`` the
    curvature ranges from ``1/a`` (through the centre) to ``5/a`` (lobe tips).

    The map ``Γ ↦ φ`` is inverted exactly: a look-up table in ``Γ`` (as the text does) gives
    the start and two Newton steps on the monotone ``Γ(φ)`` finish it to machine precision.
    """

    lobe: float = 20.0
    petals: int = 4
    direction: int = 1
    orientation: float = 0.0
    table_size: int = 1025

    def __post_init__(self) -> None:
        if not (np.isfinite(self.lobe) and self.lobe > 0):
            raise ProblemValueError("lobe", f"must be > 0, got {self.lobe}")
        b = self.petals
        if not (isinstance(b, (int, np.integer)) and b >= 3 and (b % 2 == 1 or b % 4 == 0)):
            raise ProblemValueError("petals", f"must be an odd integer >= 3 or a multiple of 4, got {b}")
        if self.direction not in (1, -1):
            raise ProblemValueError("direction", f"must be +1 or -1, got {self.direction}")
        if not np.isfinite(self.orientation):
            raise ProblemValueError("orientation", "must be finite")
        if not (isinstance(self.table_size, (int, np.integer)) and self.table_size >= 16):
            raise ProblemValueError("table_size", f"must be an integer >= 16, got {self.table_size}")

    @property
    def k(self) -> int:
        """``g(b)``: ``b`` for odd ``b``, ``b/2`` for even ``b``."""
        return int(self.petals) if self.petals % 2 else int(self.petals) // 2

    @property
    def polar_period(self) -> float:
        """Polar angle of one circuit, ``Φ`` (π for odd ``k``, 2π for even ``k``)."""
        return np.pi if self.k % 2 else 2 * np.pi

    @property
    def total_turning(self) -> float:
        """Tangent rotation over one circuit, ``(1 + k) Φ``."""
        return (1 + self.k) * self.polar_period

    @property
    def lobes_per_circuit(self) -> int:
        """Values the lobe counter takes, ``total_turning / 2π``."""
        return int(round(self.total_turning / (2 * np.pi)))

    # --- counter-clockwise, unrotated curve as a function of the polar angle -----------------
    def offset_polar(self, phi: ArrayLike) -> NDArray:
        """Offset from the centre ``a sin(kφ) e^{iφ}`` (counter-clockwise, unrotated)."""
        phi = np.asarray(phi, dtype=float)
        return self.lobe * np.sin(self.k * phi) * np.exp(1j * phi)

    def tangent_angle_polar(self, phi: ArrayLike) -> NDArray:
        """Unwrapped tangent angle ``Γ(φ)`` (smooth form of (3.52))."""
        phi = np.asarray(phi, dtype=float)
        k = self.k
        c, s = np.cos(k * phi), np.sin(k * phi)
        return (1 + k) * phi + np.arctan((1 - k) * s * c / (k * c * c + s * s))

    def _dtangent_polar(self, phi: NDArray) -> NDArray:
        k = self.k
        c, s = np.cos(k * phi), np.sin(k * phi)
        return 1.0 + k * k / (k * k * c * c + s * s)

    def curvature_polar(self, phi: ArrayLike) -> NDArray:
        """Curvature ``κ(φ)`` of the counter-clockwise curve (corrected (3.51))."""
        phi = np.asarray(phi, dtype=float)
        k = self.k
        c2, s2 = np.cos(k * phi) ** 2, np.sin(k * phi) ** 2
        q = k * k * c2 + s2
        return (k * k + k * k * c2 + s2) / (self.lobe * q**1.5)

    @cached_property
    def _table(self) -> tuple[NDArray, NDArray]:
        phi = np.linspace(0.0, self.polar_period, self.table_size)
        return self.tangent_angle_polar(phi), phi

    def polar_angle(self, course: ArrayLike) -> NDArray:
        """Polar angle ``φ ∈ [0, Φ)`` of the counter-clockwise curve with tangent angle ``Γ``.

        ``Γ`` is taken modulo one circuit's turning; the inverse of (3.52) by table look-up
        and two Newton steps.
        """
        g = np.mod(np.asarray(course, dtype=float), self.total_turning)
        tab_g, tab_phi = self._table
        phi = np.interp(g, tab_g, tab_phi)
        for _ in range(2):
            phi = phi - (self.tangent_angle_polar(phi) - g) / self._dtangent_polar(phi)
        return phi

    # --- the curve as a function of the (signed, rotated) unwrapped course --------------------
    def _ccw_course(self, course: ArrayLike) -> NDArray:
        g = np.asarray(course, dtype=float) - self.orientation
        return g if self.direction == 1 else -g

    def offset(self, course: ArrayLike) -> NDArray:
        """``ρ(Γ)``: offset of the point with unwrapped course ``Γ`` from the centre (3.46)."""
        rho = self.offset_polar(self.polar_angle(self._ccw_course(course)))
        if self.direction == -1:
            rho = np.conj(rho)
        return rho * np.exp(1j * self.orientation)

    def curvature(self, course: ArrayLike) -> NDArray:
        """Signed curvature ``κ(Γ)`` (positive counter-clockwise), for (3.50)."""
        return self.direction * self.curvature_polar(self.polar_angle(self._ccw_course(course)))

    def curve(self, samples: int = 512) -> tuple[NDArray, NDArray]:
        """One circuit sampled uniformly in the polar angle.

        Returns
        -------
        (offsets, tangents) : complex arrays, shape (samples,): offsets from the centre and
            unit tangents ``e^{iΓ}`` in the direction of travel.
        """
        phi = np.linspace(0.0, self.polar_period, int(samples), endpoint=False)
        rho = self.offset_polar(phi)
        tan = np.exp(1j * self.tangent_angle_polar(phi))
        if self.direction == -1:
            rho, tan = np.conj(rho), np.conj(tan)
        rot = np.exp(1j * self.orientation)
        return rho * rot, tan * rot


@dataclass(frozen=True)
class FoliumFormation:
    """Steering law to a b-petalled folium formation (3.50) with the centre terms of (3.71)/(3.77).

    Parameters
    ----------
    lobe : float
        Lobe length ``a`` (> 0).
    petals : int
        Number of lobes ``b`` (default 4, the quadrifolium).
    center : complex or array, optional
        Prescribed centre ``c0`` (3.71); an array broadcastable to ``(B, 1)`` gives one centre
        per trajectory of the batch.
    distance : float or array, optional
        Prescribed centre distance ``|c0|``, azimuth free (3.77). At most one of ``center``
        and ``distance``; with neither only the consensus term acts.
    direction : {+1, -1}
        +1 counter-clockwise, -1 clockwise.
    orientation : float
        Rotation of the figure, rad.
    gain : float
        ``K ≥ 0``.
    informed : array of bool, shape (n,), optional
        ``a_k0`` (default: all informed).
    nu_max : float
        Saturation of the course rate (3.56).

    Notes
    -----
    With ``Γ_k = γ_k + 2π l_k`` the unwrapped course, ``κ_k = κ(Γ_k)`` and the centre
    ``c_k = r_k - ρ(Γ_k)`` (3.46), whose rate is ``ċ_k = e^{iγ_k}(s_k - ν_k/κ_k)`` (3.47),

    ``ν_k = sat(κ_k [s_k + K(<e^{iγ_k}, L_k c> + a_k0 <e^{iγ_k}, c_k - c0>)]; ν_max)``  (3.71)

    or, with a prescribed distance, the last term replaced by
    ``a_k0 <c_k, e^{iγ_k}>(1 - |c0|/|c_k|)`` (3.77); ``L`` is the all-to-all Laplacian (2.9).
    (3.62) and (3.77) are printed with ``<r_k, e^{iγ_k}>``, equal to ``<c_k, e^{iγ_k}>`` on a
    circle, where ``r_k - c_k`` is normal to the course; on a folium it is not, and the
    derivative of ``(|c_k| - |c0|)²/2``, ``<c_k, e^{iγ_k}>(1 - |c0|/|c_k|)(s_k - ν_k/κ_k)``,
    needs ``<c_k, e^{iγ_k}>``.
    With ``K = 0`` this is the curvature control (3.50). Call :meth:`steering` to get the
    callable a vehicle model takes; it holds the lobe counter of one simulation.
    """

    lobe: float = 20.0
    petals: int = 4
    center: ArrayLike | None = None
    distance: ArrayLike | None = None
    direction: int = 1
    orientation: float = 0.0
    gain: float = 0.1
    informed: ArrayLike | None = None
    nu_max: float = np.pi / 2
    rose: PolarRose = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "rose", PolarRose(lobe=self.lobe, petals=self.petals, direction=self.direction,
                                                   orientation=self.orientation))
        if self.center is not None and self.distance is not None:
            raise ProblemValueError("steering", "give either a centre or a centre distance, not both")
        if self.center is not None and not np.all(np.isfinite(np.asarray(self.center, dtype=complex))):
            raise ProblemValueError("center", "must be finite")
        if self.distance is not None:
            d = np.asarray(self.distance, dtype=float)
            if not np.all(np.isfinite(d) & (d >= 0)):
                raise ProblemValueError("distance", f"must be finite and >= 0, got {self.distance}")
        if not (np.isfinite(self.gain) and self.gain >= 0):
            raise ProblemValueError("gain", f"must be finite and >= 0, got {self.gain}")
        if not self.nu_max > 0:
            raise ProblemValueError("nu_max", f"must be > 0, got {self.nu_max}")

    def centers(self, r: NDArray, course: NDArray) -> NDArray:
        """Centres ``c_k = r_k - ρ(Γ_k)`` (3.46) for unwrapped courses ``Γ_k``."""
        return np.asarray(r) - self.rose.offset(course)

    def course_rate(self, r: NDArray, e_gamma: NDArray, s: NDArray, course: NDArray) -> NDArray:
        """Course rate ``ν`` (3.71)/(3.77) given the unwrapped course, arrays of shape ``(B, n)``."""
        kappa = self.rose.curvature(course)
        c = self.centers(r, course)
        n = r.shape[-1]
        a = np.ones(n) if self.informed is None else np.asarray(self.informed, dtype=float)
        if a.shape != (n,):
            raise ProblemValueError("informed", f"must have one entry per vehicle ({n}), got shape {a.shape}")
        lc = c - c.mean(axis=-1, keepdims=True) if n > 1 else np.zeros_like(c)
        term = inner(e_gamma, lc)
        if self.center is not None:
            term = term + a * inner(e_gamma, c - np.asarray(self.center, dtype=complex))
        elif self.distance is not None:
            absc = np.abs(c)
            shrink = 1.0 - np.asarray(self.distance, dtype=float) / np.where(absc > 0, absc, np.inf)
            term = term + a * inner(c, e_gamma) * shrink
        return sat(kappa * (s + self.gain * term), self.nu_max)

    def steering(self, initial_lobe: ArrayLike = 0) -> LobeCountingSteering:
        """A fresh steering callable ``(r, e_gamma, s) -> ν`` with its own lobe counter.

        Parameters
        ----------
        initial_lobe : int or array of int
            Lobe counter ``l_k`` at the first evaluation (which of the points of the curve with
            the initial course each vehicle is taken to be on).
        """
        return LobeCountingSteering(self, initial_lobe)


class LobeCountingSteering:
    """The lobe counter of (3.50) for one simulation, as a steering callable.

    Holds the unwrapped course ``Γ_k = γ_k + 2π l_k`` of the last evaluation and, at each call,
    advances it by the wrapped change of the course, ``Γ ← Γ + wrap(γ - Γ)``; the counter ``l_k``
    increases by one when ``γ_k`` passes 2π, as the text describes. This is the one stateful
    object of the formation laws: use one per simulation (the integrator evaluates it on
    consecutive, nearby states, RK4 stages included). A call with a new batch shape starts over.

    Parameters
    ----------
    law : FoliumFormation
        The law evaluated with the unwrapped course.
    initial_lobe : int or array of int
        Counter at the first evaluation.
    """

    def __init__(self, law: FoliumFormation, initial_lobe: ArrayLike = 0) -> None:
        self.law = law
        self.initial_lobe = np.asarray(initial_lobe, dtype=int)
        self._course: NDArray | None = None

    def reset(self) -> None:
        """Forget the counter (the next call starts from ``initial_lobe``)."""
        self._course = None

    @property
    def course(self) -> NDArray | None:
        """Unwrapped course ``Γ`` of the last evaluation (None before the first)."""
        return None if self._course is None else self._course.copy()

    @property
    def lobes(self) -> NDArray | None:
        """Lobe counters ``l_k`` modulo one circuit (None before the first evaluation)."""
        if self._course is None:
            return None
        return np.floor(self._course / (2 * np.pi)).astype(int) % self.law.rose.lobes_per_circuit

    def unwrap(self, e_gamma: NDArray) -> NDArray:
        """Advance and return the unwrapped course for course directions ``e^{iγ}``."""
        gamma = np.angle(e_gamma)
        if self._course is None or self._course.shape != gamma.shape:
            self._course = np.mod(gamma, 2 * np.pi) + 2 * np.pi * np.broadcast_to(self.initial_lobe, gamma.shape)
        else:
            self._course = self._course + _wrap(gamma - self._course)
        return self._course

    def __call__(self, r: NDArray, e_gamma: NDArray, s: NDArray) -> NDArray:
        """Course rate ``ν`` for positions, course directions and speeds of shape ``(B, n)``."""
        return self.law.course_rate(r, e_gamma, s, self.unwrap(e_gamma))

    def centers(self, r: NDArray, e_gamma: NDArray) -> NDArray:
        """Centres (3.46) of states next to the last evaluated one, without advancing the counter."""
        gamma = np.angle(e_gamma)
        if self._course is None or self._course.shape != gamma.shape:
            course = np.mod(gamma, 2 * np.pi) + 2 * np.pi * np.broadcast_to(self.initial_lobe, gamma.shape)
        else:
            course = self._course + _wrap(gamma - self._course)
        return self.law.centers(r, course)
