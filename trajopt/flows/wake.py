"""The leader aircraft's wake: two infinite line vortices (6.1).

Far behind the leader (more than about two wingspans) its wake is a pair of counter-rotating
line vortices trailing from its wing tips along ``b1``. In the follower's frame
``B = (O, b1, b2, b3)`` — ``b1`` aft along the flight path, ``b2`` spanwise, ``b3`` up (the
direction in which (6.1) is the upwash) — the leader's centre of mass is at ``(y_L, z_L)``
in the ``(b2, b3)`` plane and its vortices sit at ``(y_L ± b/2, z_L)``.

Units are non-dimensional: lengths in follower wingspans, velocities in the follower's cruise
speed ``Q∞``, circulation in wingspans × cruise speed.

Sign convention. The vortex at ``y_L + b/2`` has circulation ``+Γ_L`` about ``b1`` (positive
turning ``b2`` towards ``b3``), the one at ``y_L − b/2`` has ``−Γ_L``. A unit-circulation
vortex at the origin induces ``v = −z f(r²)/(2π)``, ``w = y f(r²)/(2π)`` at ``(y, z)``, with
``f(q) = 1/q`` for potential vortices; evaluated on the ``b2`` axis this is exactly (6.1), and
a lifting leader (``Γ_L > 0``) gives downwash behind its centre and upwash outboard of its tips.

Vortex cores. With ``core_radius = 0`` (the default, the model of (6.1)) a point within
:data:`SINGULAR_DISTANCE` of a vortex line is singular, and every evaluation raises
:class:`~trajopt.errors.ProblemValueError` naming ``leader_position`` instead of returning an
infinite or NaN velocity. With ``core_radius = a > 0`` the vortices have Lamb–Oseen cores,
``f(q) = (1 − exp(−q/a²))/q``, finite everywhere (``f(0) = 1/a²``, zero velocity on the line)
and within ``exp(−(r/a)²)`` of (6.1) outside the core.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemTypeError, ProblemValueError

__all__ = [
    "SINGULAR_DISTANCE",
    "LeaderWake",
    "vortex_profile",
    "vortex_profile_derivative",
    "unit_vortex_upwash",
    "check_clear_of_vortices",
    "as_leader_positions",
    "real_vectors",
    "real_number",
]

#: Distance (wingspans) from a potential vortex line below which a point counts as on it.
SINGULAR_DISTANCE = 1e-9

_TWO_PI = 2.0 * np.pi
_SERIES_X = 1e-3  # below this q/a² the Lamb–Oseen derivative uses its Taylor series


def vortex_profile(q: NDArray, core_radius: float = 0.0) -> NDArray:
    """Radial factor ``f(q)`` of a unit line vortex, ``q = r²`` (wingspans²).

    Parameters
    ----------
    q : ndarray
        Squared distance from the vortex line (> 0 for a potential vortex).
    core_radius : float
        Lamb–Oseen core radius ``a`` (wingspans); 0 for the potential vortex of (6.1).

    Returns
    -------
    ndarray, shape of ``q``
        ``f = 1/q`` (``a = 0``) or ``f = (1 − exp(−q/a²))/q`` with ``f(0) = 1/a²``; the velocity
        of a unit vortex at offset ``(s, z)`` is ``(−z, s) f / (2π)``.
    """
    q = np.asarray(q, dtype=float)
    if core_radius == 0.0:
        return 1.0 / q
    a2 = core_radius * core_radius
    safe = np.where(q > 0.0, q, 1.0)
    return np.where(q > 0.0, -np.expm1(-safe / a2) / safe, 1.0 / a2)


def vortex_profile_derivative(q: NDArray, core_radius: float = 0.0) -> NDArray:
    """Derivative ``df/dq`` of :func:`vortex_profile` (wingspans⁻⁴).

    Notes
    -----
    ``−1/q²`` for a potential vortex. For a Lamb–Oseen core, with ``x = q/a²``,
    ``f' = (x e^{−x} − (1 − e^{−x}))/(a⁴ x²)``, evaluated by its series
    ``(−1/2 + x/3 − x²/8 + x³/30)/a⁴`` for ``x < 1e-3`` where the closed form cancels.
    """
    q = np.asarray(q, dtype=float)
    if core_radius == 0.0:
        return -1.0 / (q * q)
    a2 = core_radius * core_radius
    x = q / a2
    xs = np.where(x >= _SERIES_X, x, 1.0)
    closed = (xs * np.exp(-xs) + np.expm1(-xs)) / (xs * xs)
    series = -0.5 + x / 3.0 - x * x / 8.0 + x * x * x / 30.0
    return np.where(x >= _SERIES_X, closed, series) / (a2 * a2)


def unit_vortex_upwash(s: NDArray, z: NDArray, core_radius: float = 0.0) -> NDArray:
    """Upwash (``b3`` velocity) of a unit-circulation vortex at horizontal offset ``s``, height offset ``z``.

    Parameters
    ----------
    s, z : ndarray (broadcastable)
        ``y − y_v`` and ``z − z_v`` of the evaluation point from the vortex, wingspans.
    core_radius : float
        Lamb–Oseen core radius, wingspans (0: potential vortex).

    Returns
    -------
    ndarray
        ``s f(s² + z²) / (2π)``, cruise speeds per unit circulation; each term of (6.1) is
        ``±Γ_L`` times this.

    Raises
    ------
    ProblemValueError
        ``leader_position``: a point on a potential vortex line.
    """
    s = np.asarray(s, dtype=float)
    q = s * s + np.asarray(z, dtype=float) ** 2
    check_clear_of_vortices(q, core_radius)
    return s * vortex_profile(q, core_radius) / _TWO_PI


def real_vectors(value: ArrayLike, field: str, components: tuple[str, ...]) -> NDArray:
    """Check and return finite real vectors whose last axis holds ``components``, shape (*S, len(components)).

    Raises
    ------
    ProblemTypeError, ProblemValueError
        Naming ``field``: not real numbers, a wrong last axis, or a non-finite entry.
    """
    what = ", ".join(components)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ProblemTypeError(field, f"expected real ({what}) vectors, got {value!r}") from exc
    if arr.ndim == 0 or arr.shape[-1] != len(components):
        raise ProblemValueError(field, f"last axis must hold ({what}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ProblemValueError(field, f"every ({what}) entry must be finite")
    return arr


def real_number(value: object, field: str, *, low: float = -np.inf, low_open: bool = False) -> float:
    """Check and return a finite real number ``>= low`` (``> low`` with ``low_open``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ProblemTypeError(field, f"expected a real number, got {type(value).__name__}")
    v = float(value)
    if not (np.isfinite(v) and (v > low if low_open else v >= low)):
        bound = f" and {'>' if low_open else '>='} {low:g}" if np.isfinite(low) else ""
        raise ProblemValueError(field, f"must be finite{bound}, got {value!r}")
    return v


def as_leader_positions(leader_position: ArrayLike, field: str = "leader_position") -> NDArray:
    """Check and return leader positions ``(y_L, z_L)`` as a float array of shape (*S, 2)."""
    return real_vectors(leader_position, field, ("y_L", "z_L"))


def check_clear_of_vortices(q: NDArray, core_radius: float, where: str = "the evaluation points") -> None:
    """Raise if a squared distance ``q`` to a potential vortex line is below :data:`SINGULAR_DISTANCE`².

    Parameters
    ----------
    q : ndarray
        Squared distances of evaluation points from vortex lines, wingspans².
    core_radius : float
        A core radius > 0 makes every point admissible (nothing is checked).
    where : str
        What the points are, for the message.

    Raises
    ------
    ProblemValueError
        Field ``leader_position``: a wake vortex passes through one of the points, where the
        potential-vortex upwash (6.1) is singular.
    """
    if core_radius > 0.0:
        return
    bad = np.asarray(q) < SINGULAR_DISTANCE * SINGULAR_DISTANCE
    if np.any(bad):
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ProblemValueError(
            "leader_position",
            f"a leader wake vortex passes through {where} (within {SINGULAR_DISTANCE:g} wingspans, "
            f"first at index {idx}), where the line-vortex upwash (6.1) is singular; move the leader "
            "or give the wake a core_radius > 0",
        )


@dataclass(frozen=True)
class LeaderWake:
    """Far wake of the leader: two counter-rotating infinite line vortices (6.1).

    Parameters
    ----------
    span : float
        Leader wingspan ``b`` in follower wingspans (> 0); the vortices are ``b`` apart.
        1 for a leader of the follower's type (the C-17 pair of §6.2).
    core_radius : float
        Lamb–Oseen core radius in wingspans (>= 0). 0 (default) is the potential model (6.1),
        for which a point on a vortex line raises ``ProblemValueError("leader_position", ...)``.

    Notes
    -----
    Evaluations broadcast a leading ensemble axis of leader positions (*S, 2) against the
    evaluation points (*P): results have shape (*S, *P).
    """

    span: float = 1.0
    core_radius: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "span", real_number(self.span, "wake.span", low=0.0, low_open=True))
        object.__setattr__(self, "core_radius", real_number(self.core_radius, "wake.core_radius", low=0.0))

    @property
    def half_span(self) -> float:
        """``b/2``, wingspans."""
        return 0.5 * self.span

    def vortex_positions(self, leader_position: ArrayLike) -> NDArray:
        """Positions of the two wake vortices, shape (*S, 2, 2).

        ``[..., 0, :]`` is the ``+Γ_L`` vortex at ``(y_L + b/2, z_L)``, ``[..., 1, :]`` the
        ``−Γ_L`` vortex at ``(y_L − b/2, z_L)``; wingspans.
        """
        lp = as_leader_positions(leader_position)
        out = np.stack([lp, lp], axis=-2)
        out[..., 0, 0] += self.half_span
        out[..., 1, 0] -= self.half_span
        return out

    def velocity(
        self, y: ArrayLike, z: ArrayLike, leader_position: ArrayLike, gamma_l: ArrayLike = 1.0,
        *, where: str = "an evaluation point",
    ) -> tuple[NDArray, NDArray]:
        """Sidewash ``v`` and upwash ``w`` induced by the wake at points ``(y, z)``.

        Parameters
        ----------
        y, z : array_like, shape (*P) (broadcastable)
            Evaluation points in the ``(b2, b3)`` plane, wingspans.
        leader_position : array_like, shape (*S, 2)
            Leader positions ``(y_L, z_L)``, wingspans.
        gamma_l : array_like, shape (*S) or scalar
            Wake circulation ``Γ_L``, wingspans × cruise speed.
        where : str
            What the points are, for the error message.

        Returns
        -------
        (v, w) : ndarrays, shape (*S, *P)
            ``b2`` and ``b3`` velocity components, cruise speeds. On ``z = 0``, ``w`` is (6.1).

        Raises
        ------
        ProblemValueError
            ``leader_position``: a potential vortex passes through an evaluation point.
        """
        y = np.asarray(y, dtype=float)
        z = np.asarray(z, dtype=float)
        pshape = np.broadcast_shapes(y.shape, z.shape)
        lp = as_leader_positions(leader_position)
        sshape = lp.shape[:-1]
        lead = sshape + (1,) * len(pshape)
        gam = np.broadcast_to(np.asarray(gamma_l, dtype=float), sshape).reshape(lead)
        dz = z - lp[..., 1].reshape(lead)
        v = np.zeros(sshape + pshape)
        w = np.zeros(sshape + pshape)
        for sign in (1.0, -1.0):
            s = y - (lp[..., 0].reshape(lead) + sign * self.half_span)
            q = s * s + dz * dz
            check_clear_of_vortices(q, self.core_radius, where)
            f = sign * gam * vortex_profile(q, self.core_radius) / _TWO_PI
            v -= dz * f
            w += s * f
        return v, w

    def upwash(
        self, y: ArrayLike, leader_position: ArrayLike, gamma_l: ArrayLike = 1.0, z: ArrayLike = 0.0,
        *, where: str = "an evaluation point",
    ) -> NDArray:
        """Upwash ``w_L`` (6.1) at points ``(y, z)`` (default on the ``b2`` axis), shape (*S, *P)."""
        return self.velocity(y, z, leader_position, gamma_l, where=where)[1]

    def upwash_gradient(
        self, y: ArrayLike, leader_position: ArrayLike, z: ArrayLike = 0.0, *, where: str = "an evaluation point"
    ) -> tuple[NDArray, NDArray, NDArray]:
        """Upwash per unit ``Γ_L`` and its derivatives with respect to ``y_L`` and ``z_L``.

        Parameters
        ----------
        y, z : array_like, shape (*P)
            Evaluation points, wingspans.
        leader_position : array_like, shape (*S, 2)
        where : str
            What the points are, for the error message.

        Returns
        -------
        (u, du_dy, du_dz) : ndarrays, shape (*S, *P)
            ``u = w_L/Γ_L`` (cruise speeds per unit circulation) and its partial derivatives
            with respect to the leader position (per wingspan).

        Notes
        -----
        With ``g(s, z) = s f(s² + z²)/(2π)``: ``∂g/∂s = (f + 2 s² f')/(2π)`` and
        ``∂g/∂z = 2 s z f'/(2π)``; ``s = y − y_L ∓ b/2`` and ``z − z_L`` move opposite to the
        leader, hence the minus signs.
        """
        y = np.asarray(y, dtype=float)
        z = np.asarray(z, dtype=float)
        pshape = np.broadcast_shapes(y.shape, z.shape)
        lp = as_leader_positions(leader_position)
        lead = lp.shape[:-1] + (1,) * len(pshape)
        dz = z - lp[..., 1].reshape(lead)
        u = du_dy = du_dz = 0.0
        for sign in (1.0, -1.0):
            s = y - (lp[..., 0].reshape(lead) + sign * self.half_span)
            q = s * s + dz * dz
            check_clear_of_vortices(q, self.core_radius, where)
            f = vortex_profile(q, self.core_radius)
            fp = vortex_profile_derivative(q, self.core_radius)
            u = u + sign * s * f / _TWO_PI
            du_dy = du_dy - sign * (f + 2.0 * s * s * fp) / _TWO_PI
            du_dz = du_dz - sign * 2.0 * s * dz * fp / _TWO_PI
        shape = lp.shape[:-1] + pshape
        return tuple(np.broadcast_to(a, shape).copy() for a in (u, du_dy, du_dz))  # type: ignore[return-value]

    def describe(self) -> dict[str, Any]:
        """The wake's settings as plain values (for dataset attributes and reports)."""
        return {"span": self.span, "core_radius": self.core_radius}
