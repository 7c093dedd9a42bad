"""The follower's wing as a lifting line in the leader's wake, and its pressure sensors (6.2)–(6.8).

The follower is a thin, flat, rectangular wing of span 1 (lengths are in follower wingspans)
and aspect ratio ``A``, so chord ``c = 1/A``, flying at cruise speed ``Q∞ = 1``. Its origin
``O`` is at the leading edge on the centre line; ``b1`` points aft, ``b2`` spanwise, ``b3`` up.

* ``D`` equal horseshoe vortices are bound along the quarter-chord line ``x = c/4``; their
  trailing legs run from the element edges to ``x = +∞``. The no-penetration condition (6.3)
  is imposed at the ``D`` collocation points at the element centres on the three-quarter-chord
  line ``x = 3c/4``: the linear system (6.5) ``A Γ = −(sin α − V_z) 1 − w_L``.
* ``A`` depends only on the follower's geometry (``A``, ``D``). :class:`LiftingLine` builds
  and LU-factors it once (``scipy.linalg.lu_factor``); the circulation for ``M`` leader
  positions is one batched upwash evaluation and one ``lu_solve`` on a (D, M) right-hand side.
* Five pressure sensors sit at equally spaced span stations on the 3/4-chord line, the centres
  of five equal span strips, ``y_s = −0.4, −0.2, 0, 0.2, 0.4``. The local section circulation
  ``Γ(y_s)`` is the lifting-line distribution interpolated linearly between the element
  centres (and to zero at the tips), and the flat-plate chordwise loading (6.6) gives
  ``ΔC_p(3c/4, y_s) = −4 Γ(y_s)/(π Q∞ c) · (c/x − 1)^{1/2} = −4 Γ(y_s)/(√3 π c)``.
  The sixth output is the sign of ``z_L`` (6.8).

Everything in ``ΔC_p`` is linear in the solution, so with the sensor matrix
``H = K A⁻¹`` (``K`` the 5 × D interpolation-and-loading matrix, computed once by a transposed
back-substitution) the measurement map is affine in the leader's upwash and linear in ``Γ_L``::

    ΔC_p(y_L, z_L, Γ_L) = c₀(V_z) + Γ_L · p(y_L, z_L),   p = −H u(y_L, z_L),

with ``u`` the upwash (6.1) per unit ``Γ_L`` at the collocation points. ``p = ∂ΔC_p/∂Γ_L``.

Sign of ``V_z``. (6.4)–(6.5) print ``+V_z`` next to ``Q∞ sin α``. ``V_z`` is the follower's
velocity along ``b3`` (the same ``V_z`` as in the kinematics (6.9), where ``ż_L = −V_z``), and
in the wing's frame the air then moves at ``−V_z`` along ``b3``; the no-penetration condition
is ``w_hs + w_L + Q∞ sin α − V_z = 0``. This module uses that sign: a climbing follower sees a
smaller effective angle of attack. ``V_z`` here is a fraction of ``Q∞`` (see
:func:`trajopt.vehicles.follower.command_to_cruise_units`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemTypeError, ProblemValueError, check_budget
from trajopt.flows.wake import (
    LeaderWake,
    as_leader_positions,
    real_number,
    real_vectors,
)

__all__ = [
    "C17_SPAN_M",
    "C17_ASPECT_RATIO",
    "C17_CRUISE_SPEED",
    "DEFAULT_N_VORTICES",
    "N_PRESSURE_SENSORS",
    "STATE_NAMES",
    "LiftingLine",
    "PressureModelConstants",
    "horseshoe_upwash",
    "equal_strip_stations",
    "station_interpolation_matrix",
    "as_states",
    "pressure_coefficients_xp",
    "casadi_namespace",
    "casadi_pressure_function",
]

#: C-17 wingspan b, m (§6.2 of the dissertation: "b = 51.75 meters").
C17_SPAN_M = 51.75
#: C-17 aspect ratio (§6.2: "R = 7.586").
C17_ASPECT_RATIO = 7.586
#: C-17 cruise speed Q∞, m/s (§6.2: "Q∞ = 230.556 m/s").
C17_CRUISE_SPEED = 230.556
#: Number of horseshoe vortices D (§6.2: "D = 40 horseshoe vortices").
#: D × D arrays the wing builds and keeps (influence matrix, its LU factors, a work copy)
_MATRIX_COPIES = 3
DEFAULT_N_VORTICES = 40
#: Number of ΔC_p sensors on the 3/4-chord line (6.7).
N_PRESSURE_SENSORS = 5
#: Names of the state Ω = (y_L, z_L, Γ_L) of (6.9), in order.
STATE_NAMES = ("y_L", "z_L", "Gamma_L")

_FOUR_PI = 4.0 * np.pi
_TWO_PI = 2.0 * np.pi


# ---------------------------------------------------------------------------- geometry
def horseshoe_upwash(x: NDArray, y: NDArray, x_bound: float, y_a: NDArray, y_b: NDArray) -> NDArray:
    """Upwash at points of the wing plane ``z = 0`` from unit horseshoe vortices (Biot–Savart).

    Parameters
    ----------
    x, y : ndarray (broadcastable)
        Points in the wing plane, wingspans; ``x`` must differ from ``x_bound`` and ``y`` from
        the leg positions ``y_a``, ``y_b``.
    x_bound : float
        Chordwise position of the bound segments, wingspans.
    y_a, y_b : ndarray (broadcastable)
        Spanwise ends of the bound segments, ``y_a < y_b``.

    Returns
    -------
    ndarray
        ``b3`` velocity per unit circulation (cruise speeds) of the horseshoe
        ``(+∞, y_a) → (x_bound, y_a) → (x_bound, y_b) → (+∞, y_b)``, whose positive circulation
        gives lift along ``b3`` with the free stream along ``b1``.

    Notes
    -----
    In the plane of the vortex every induced velocity is normal to it. With
    ``dx = x − x_bound``, ``r_a = |(dx, y − y_a)|``, ``r_b = |(dx, y − y_b)|``:

    * bound segment: ``−[(y − y_a)/r_a − (y − y_b)/r_b] / (4π dx)``;
    * trailing leg from ``y_b`` to ``+∞``: ``+[1 + dx/r_b] / (4π (y − y_b))``;
    * trailing leg from ``+∞`` to ``y_a``: ``−[1 + dx/r_a] / (4π (y − y_a))``.
    """
    dx = x - x_bound
    sa = y - y_a
    sb = y - y_b
    ra = np.hypot(dx, sa)
    rb = np.hypot(dx, sb)
    bound = -(sa / ra - sb / rb) / dx
    legs = (1.0 + dx / rb) / sb - (1.0 + dx / ra) / sa
    return (bound + legs) / _FOUR_PI


def equal_strip_stations(n: int = N_PRESSURE_SENSORS) -> NDArray:
    """Centres of ``n`` equal span strips of the unit span, ``(k + ½)/n − ½`` (wingspans)."""
    return (np.arange(n) + 0.5) / n - 0.5


def station_interpolation_matrix(stations: NDArray, centres: NDArray) -> NDArray:
    """Matrix ``P`` (S, D) with ``Γ(y_s) = P Γ``: linear between element centres, zero at the tips ``±½``."""
    nodes = np.concatenate(([-0.5], centres, [0.5]))
    eye = np.vstack([np.zeros(centres.size), np.eye(centres.size), np.zeros(centres.size)])
    return np.stack([np.interp(stations, nodes, eye[:, j]) for j in range(centres.size)], axis=1)


def as_states(omega: ArrayLike, field: str = "omega") -> NDArray:
    """Check and return states ``Ω = (y_L, z_L, Γ_L)`` as a float array of shape (*S, 3)."""
    return real_vectors(omega, field, STATE_NAMES)


def _readonly(a: NDArray) -> NDArray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


# ---------------------------------------------------------------------------- the model
@dataclass(frozen=True, eq=False)
class LiftingLine:
    """Follower wing: a lifting line of ``D`` horseshoe vortices in the leader's wake (6.2)–(6.8).

    Parameters
    ----------
    aspect_ratio : float
        Aspect ratio ``A`` of the flat rectangular wing (> 1); chord ``c = 1/A`` wingspans.
        Default: the C-17's 7.586.
    n_vortices : int
        Number ``D`` of horseshoe vortices (>= 2). Default 40.
    alpha : float
        Geometric angle of attack, rad (|α| < π/2). It adds the constant ``c₀`` to every
        ``ΔC_p`` and changes no derivative with respect to ``Ω``. Default 0.
    wake : LeaderWake
        The leader's wake model (span in follower wingspans, vortex core).
    stations : tuple of float, optional
        Span stations of the ΔC_p sensors on the 3/4-chord line, wingspans, strictly inside
        ``(−½, ½)``. Default: :func:`equal_strip_stations` (five).

    Notes
    -----
    Frozen: the influence matrix, its LU factors and the sensor matrix are computed on
    construction and shared by every evaluation. Units throughout: wingspans, cruise speeds,
    circulation in wingspans × cruise speed, ``ΔC_p`` dimensionless.
    """

    aspect_ratio: float = C17_ASPECT_RATIO
    n_vortices: int = DEFAULT_N_VORTICES
    alpha: float = 0.0
    wake: LeaderWake = field(default_factory=LeaderWake)
    stations: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "aspect_ratio", real_number(self.aspect_ratio, "aspect_ratio", low=1.0, low_open=True))
        d = self.n_vortices
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)):
            raise ProblemTypeError("n_vortices", f"expected an integer, got {type(d).__name__}")
        if d < 2:
            raise ProblemValueError("n_vortices", f"must be >= 2, got {d}")
        check_budget("n_vortices", d * d, item_bytes=_MATRIX_COPIES * 8, what="influence-matrix entries (n_vortices²)")
        object.__setattr__(self, "n_vortices", int(d))
        a = real_number(self.alpha, "alpha")
        if abs(a) >= 0.5 * np.pi:
            raise ProblemValueError("alpha", f"must satisfy |alpha| < pi/2 rad, got {self.alpha!r}")
        object.__setattr__(self, "alpha", a)
        if not isinstance(self.wake, LeaderWake):
            raise ProblemTypeError("wake", f"expected a LeaderWake, got {type(self.wake).__name__}")
        st = equal_strip_stations() if self.stations is None else np.asarray(self.stations, dtype=float)
        if st.ndim != 1 or st.size < 1 or not np.all(np.isfinite(st)) or np.any(np.abs(st) >= 0.5):
            raise ProblemValueError("stations", f"expected finite span stations strictly inside (-0.5, 0.5), got {self.stations!r}")
        object.__setattr__(self, "stations", tuple(float(v) for v in st))
        self._build()

    def _build(self) -> None:
        import scipy.linalg  # here, not at import: a problem that builds no wing does not load scipy

        d = self.n_vortices
        edges = np.linspace(-0.5, 0.5, d + 1)
        centres = 0.5 * (edges[:-1] + edges[1:])
        amat = horseshoe_upwash(
            self.collocation_x, centres[:, None], self.bound_x, edges[None, :-1], edges[None, 1:]
        )
        lu = scipy.linalg.lu_factor(amat)
        st = np.asarray(self.stations)
        k = self.pressure_scale * station_interpolation_matrix(st, centres)
        h = scipy.linalg.lu_solve(lu, k.T, trans=1).T  # H = K A⁻¹, by Aᵀ X = Kᵀ
        for name, value in (
            ("edges", edges), ("collocation_y", centres), ("influence_matrix", amat),
            ("station_matrix", k), ("sensor_matrix", h), ("free_stream_response", h.sum(axis=1)),
        ):
            object.__setattr__(self, name, _readonly(value))
        object.__setattr__(self, "_lu", lu)

    # ------------------------------------------------------------------ geometry
    @property
    def chord(self) -> float:
        """Chord ``c = 1/A``, wingspans."""
        return 1.0 / self.aspect_ratio

    @property
    def bound_x(self) -> float:
        """Chordwise position of the bound vortices, the quarter chord ``c/4`` (wingspans from the leading edge)."""
        return 0.25 * self.chord

    @property
    def collocation_x(self) -> float:
        """Chordwise position of the collocation points and sensors, the three-quarter chord ``3c/4``."""
        return 0.75 * self.chord

    @property
    def n_sensors(self) -> int:
        """Number of ΔC_p sensors."""
        return len(self.stations)  # type: ignore[arg-type]

    @property
    def pressure_scale(self) -> float:
        """``ΔC_p`` per unit section circulation at ``x = 3c/4`` (6.6): ``−4 (c/x − 1)^{1/2}/(π c)``."""
        x = self.collocation_x
        return -4.0 * np.sqrt(self.chord / x - 1.0) / (np.pi * self.chord)

    # ------------------------------------------------------------------ right-hand side of (6.5)
    def _leader(self, leader_position: ArrayLike | None) -> NDArray | None:
        return None if leader_position is None else as_leader_positions(leader_position)

    def normal_wash(self, v_z: ArrayLike = 0.0) -> NDArray:
        """Free-stream part of the right-hand side of (6.5), ``−(sin α − V_z)``, per collocation point.

        ``V_z``: follower velocity along ``b3`` as a fraction of ``Q∞`` (scalar or (*S)).
        """
        return -(np.sin(self.alpha) - np.asarray(v_z, dtype=float))

    def unit_upwash(self, leader_position: ArrayLike) -> NDArray:
        """Upwash (6.1) per unit ``Γ_L`` at the collocation points, shape (*S, D), cruise speeds.

        Raises
        ------
        ProblemValueError
            ``leader_position``: a wake vortex passes through a collocation point (potential
            vortices), where (6.1) is singular.
        """
        return self.wake.upwash(
            self.collocation_y, leader_position, 1.0, where="a collocation point of the follower's lifting line"
        )

    def circulation(
        self, leader_position: ArrayLike | None = None, gamma_l: ArrayLike = 0.0, *, v_z: ArrayLike = 0.0
    ) -> NDArray:
        """Horseshoe circulations solving (6.5), shape (*S, D) (or (D,) without a leader).

        Parameters
        ----------
        leader_position : array_like, shape (*S, 2), optional
            Leader positions ``(y_L, z_L)``, wingspans; None: no leader.
        gamma_l : array_like, shape (*S) or scalar
            Wake circulation, wingspans × cruise speed.
        v_z : array_like, shape (*S) or scalar
            Follower velocity along ``b3``, fraction of ``Q∞``.

        Returns
        -------
        ndarray
            ``Γ_k``, wingspans × cruise speed.

        Notes
        -----
        One batched upwash evaluation and one ``lu_solve`` with the (D, M) right-hand side
        ``−(sin α − V_z) 1 − w_L`` of (6.5), ``M`` the number of leader positions.
        """
        lp = self._leader(leader_position)
        if lp is None:
            rhs = np.broadcast_to(self.normal_wash(v_z)[..., None], np.shape(v_z) + (self.n_vortices,))
        else:
            w_l = np.asarray(gamma_l, dtype=float)[..., None] * self.unit_upwash(lp)
            rhs = self.normal_wash(np.asarray(v_z, dtype=float)[..., None]) - w_l
        import scipy.linalg

        shape = rhs.shape
        sol = scipy.linalg.lu_solve(self._lu, np.reshape(rhs, (-1, self.n_vortices)).T, check_finite=False)
        return sol.T.reshape(shape)

    # ------------------------------------------------------------------ outputs
    def station_circulation(self, circulation: ArrayLike) -> NDArray:
        """Section circulation ``Γ(y_s)`` at the sensor stations, shape (..., S), from ``Γ_k`` (..., D)."""
        p = self.station_matrix / self.pressure_scale
        return np.asarray(circulation, dtype=float) @ p.T

    def pressure_from_circulation(self, circulation: ArrayLike) -> NDArray:
        """``ΔC_p`` (6.6) at the sensors on the 3/4-chord line (6.7), shape (..., S), from ``Γ_k`` (..., D)."""
        return np.asarray(circulation, dtype=float) @ self.station_matrix.T

    def pressure_coefficients(self, omega: ArrayLike, *, v_z: ArrayLike = 0.0) -> NDArray:
        """Differential pressure coefficients (6.6)–(6.7) for states ``Ω``, shape (*S, S).

        Parameters
        ----------
        omega : array_like, shape (*S, 3)
            ``(y_L, z_L, Γ_L)``: wingspans, wingspans, wingspans × cruise speed.
        v_z : array_like, shape (*S) or scalar
            Follower velocity along ``b3``, fraction of ``Q∞``.

        Returns
        -------
        ndarray
            ``ΔC_p`` at the sensor stations (dimensionless), by the LU back-substitution of (6.5).
        """
        om = as_states(omega)
        return self.pressure_from_circulation(self.circulation(om[..., :2], om[..., 2], v_z=v_z))

    def pressure_offset(self, v_z: ArrayLike = 0.0) -> NDArray:
        """``c₀``: ``ΔC_p`` without a leader, shape (*V, S) for ``V_z`` of shape (*V)."""
        return np.asarray(self.normal_wash(v_z), dtype=float)[..., None] * self.free_stream_response

    def unit_pressure(self, leader_position: ArrayLike) -> NDArray:
        """``p = ∂ΔC_p/∂Γ_L = −H u(y_L, z_L)``, shape (*S, S): the wake's ``ΔC_p`` per unit ``Γ_L``.

        ``ΔC_p(Ω) = c₀ + Γ_L p(y_L, z_L)``; the sensor matrix ``H`` replaces the back-substitution.
        """
        return -(self.unit_upwash(leader_position) @ self.sensor_matrix.T)

    def altitude_sign(self, omega: ArrayLike) -> NDArray:
        """The relative-altitude sensor ζ = sgn(z_L) (6.8), shape (*S): 1, 0 or −1."""
        return np.sign(as_states(omega)[..., 1])

    def measurements(self, omega: ArrayLike, *, v_z: ArrayLike = 0.0) -> NDArray:
        """Output ``q(Ω) = [ΔC_p1, …, ΔC_p5, ζ]`` of (6.9), shape (*S, S + 1)."""
        om = as_states(omega)
        return np.concatenate([self.pressure_coefficients(om, v_z=v_z), self.altitude_sign(om)[..., None]], axis=-1)

    def pressure_jacobian(self, omega: ArrayLike) -> NDArray:
        """Analytic Jacobian ``∂ΔC_p/∂Ω``, shape (*S, S, 3), columns ``(y_L, z_L, Γ_L)``.

        Notes
        -----
        ``ΔC_p = c₀ − Γ_L H u(y_L, z_L)`` is linear in ``Γ_L``: the ``Γ_L`` column is
        ``−H u`` and the position columns are ``−Γ_L H ∂u/∂(y_L, z_L)``, from the analytic
        derivatives of the line-vortex upwash (:meth:`LeaderWake.upwash_gradient`).
        Units: per wingspan, per wingspan, per (wingspan × cruise speed).
        """
        om = as_states(omega)
        u, du_dy, du_dz = self.wake.upwash_gradient(
            self.collocation_y, om[..., :2], where="a collocation point of the follower's lifting line"
        )
        h = self.sensor_matrix.T
        g = om[..., 2, None]
        return np.stack([-g * (du_dy @ h), -g * (du_dz @ h), -(u @ h)], axis=-1)

    def lift_coefficient(self, circulation: ArrayLike) -> NDArray:
        """Wing lift coefficient ``C_L = 2 Σ Γ_k Δy / (Q∞ S)`` (Kutta–Joukowski), shape (...), from (..., D)."""
        area = self.chord  # span 1
        return 2.0 * np.asarray(circulation, dtype=float).sum(axis=-1) / self.n_vortices / area

    def lift_slope(self) -> float:
        """``dC_L/dα`` without a leader, per rad: ``C_L`` for a unit normal wash ``sin α = 1`` of (6.5)."""
        import scipy.linalg

        sol = scipy.linalg.lu_solve(self._lu, -np.ones(self.n_vortices))
        return float(self.lift_coefficient(sol))

    def describe(self) -> dict[str, Any]:
        """The model's settings as plain values (for dataset attributes and reports)."""
        return {
            "aspect_ratio": self.aspect_ratio,
            "n_vortices": self.n_vortices,
            "alpha": self.alpha,
            "stations": list(self.stations or ()),
            "wake_span": self.wake.span,
            "wake_core_radius": self.wake.core_radius,
        }

    @cached_property
    def xp_constants(self) -> PressureModelConstants:
        """The constants :func:`pressure_coefficients_xp` needs."""
        return PressureModelConstants(
            collocation_y=_readonly(self.collocation_y[:, None]),
            sensor_matrix=self.sensor_matrix,
            free_stream_response=_readonly(self.free_stream_response[:, None]),
            sin_alpha=float(np.sin(self.alpha)),
            half_span=self.wake.half_span,
            core_radius=self.wake.core_radius,
        )


# ---------------------------------------------------------------------------- array namespace
@dataclass(frozen=True, eq=False)
class PressureModelConstants:
    """Frozen constants of the affine measurement map, for :func:`pressure_coefficients_xp`.

    Attributes
    ----------
    collocation_y : ndarray, shape (D, 1)
        Collocation points' span positions, wingspans.
    sensor_matrix : ndarray, shape (S, D)
        ``H = K A⁻¹``.
    free_stream_response : ndarray, shape (S, 1)
        ``H 1``: ``ΔC_p`` per unit normal wash.
    sin_alpha, half_span, core_radius : float
    """

    collocation_y: NDArray
    sensor_matrix: NDArray
    free_stream_response: NDArray
    sin_alpha: float
    half_span: float
    core_radius: float


def _upwash_xp(xp: Any, s: Any, z: Any, core_radius: float) -> Any:
    """``s f(s² + z²)/(2π)`` over ``xp`` (numpy or :func:`casadi_namespace`); see :func:`trajopt.flows.wake.vortex_profile`."""
    q = s * s + z * z
    if core_radius == 0.0:
        return s / (_TWO_PI * q)
    a2 = core_radius * core_radius
    positive = q > 0.0
    safe = xp.where(positive, q, 1.0)
    f = xp.where(positive, (1.0 - xp.exp(-safe / a2)) / safe, 1.0 / a2)
    return s * f / _TWO_PI


def pressure_coefficients_xp(
    xp: Any, y_l: Any, z_l: Any, gamma_l: Any, constants: PressureModelConstants, v_z: Any = 0.0
) -> Any:
    """``ΔC_p(Ω)`` written once over an array namespace (numpy or CasADi).

    Parameters
    ----------
    xp : namespace
        ``numpy``, or :func:`casadi_namespace` (needs ``where`` and ``exp`` only with a core).
    y_l, z_l, gamma_l : scalar, CasADi scalar symbol, or ndarray of shape (1, M)
        State components (wingspans, wingspans, wingspans × cruise speed).
    constants : PressureModelConstants
        :attr:`LiftingLine.xp_constants`.
    v_z : scalar or like ``y_l``
        Follower velocity along ``b3``, fraction of ``Q∞``.

    Returns
    -------
    array, shape (S, M) (numpy) or (S, 1) (CasADi)
        ``c₀ + Γ_L p = −(sin α − V_z) H 1 − Γ_L H u``, the same map as
        :meth:`LiftingLine.pressure_coefficients` (without the back-substitution: ``H = K A⁻¹``).

    Notes
    -----
    The potential-vortex form divides by the squared distance from each wake vortex to each
    collocation point; callers keep the leader clear of those points (the numpy class checks).
    """
    c = constants
    yc = c.collocation_y
    u = _upwash_xp(xp, yc - y_l - c.half_span, z_l, c.core_radius) - _upwash_xp(
        xp, yc - y_l + c.half_span, z_l, c.core_radius
    )
    return -(c.sin_alpha - v_z) * c.free_stream_response - gamma_l * (c.sensor_matrix @ u)


def casadi_namespace() -> SimpleNamespace:
    """The array namespace of the model functions over CasADi symbols (``where`` is ``if_else``)."""
    import casadi as ca

    return SimpleNamespace(
        where=ca.if_else, exp=ca.exp, sqrt=ca.sqrt, cos=ca.cos, acos=ca.acos, fmin=ca.fmin, fmax=ca.fmax
    )


def casadi_pressure_function(line: LiftingLine, name: str = "wake_pressure") -> Any:
    """CasADi function ``(Ω (3), V_z (1)) -> ΔC_p (S)`` of the lifting-line measurement map.

    Parameters
    ----------
    line : LiftingLine
    name : str
        Name of the CasADi function.

    Returns
    -------
    casadi.Function
        Built from :func:`pressure_coefficients_xp` over SX symbols; differentiable by CasADi.
    """
    import casadi as ca

    om = ca.SX.sym("omega", 3)
    vz = ca.SX.sym("v_z")
    out = pressure_coefficients_xp(casadi_namespace(), om[0], om[1], om[2], line.xp_constants, vz)
    return ca.Function(name, [om, vz], [out], ["omega", "v_z"], ["delta_cp"])
