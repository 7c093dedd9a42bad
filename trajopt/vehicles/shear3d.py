"""Three-dimensional self-propelled particle in a separable shear flow, §4.1: (4.2)–(4.15).

The vehicle state is ``(r, θ, z1, z2)``: complex horizontal position, flow-relative heading,
altitude and climb rate; the flow-relative speed ``v`` is constant (4.5). The total horizontal
velocity ``s e^{iγ} = v e^{iθ} + f`` (4.6)–(4.7) is what the formation laws steer; the
mappings (4.10)–(4.14) turn a course rate ``ν`` and a speed rate ``ξ`` into the turn rate
``u1`` and the desired climb rate ``z2^d``.

The flow is any :class:`trajopt.flows.LogShearFlow` (4.3)–(4.4): ``f = f_vert(z1) f_hor(r)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.rankine import RankineVortex, rankine_components
from trajopt.flows.shear import LogShearFlow
from trajopt.geometry import inner

__all__ = ["FlowSample", "flow_and_derivatives", "sample_flow", "climb_saturation", "total_velocity", "course_rate",
           "turn_rate_from_course_rate", "speed_rate_coefficients", "desired_climb_rate", "ShearParticles"]


@dataclass(frozen=True)
class FlowSample:
    """The flow and its derivatives at the vehicles, all complex arrays of the vehicles' shape.

    Attributes
    ----------
    f : ndarray
        Flow ``f(r, z1)`` (4.3).
    d_gamma : ndarray
        Horizontal directional derivative along the course, ``(∂f/∂r) e^{iγ}``.
    f_z : ndarray
        Altitude derivative ``∂f/∂z1``.
    """

    f: NDArray
    d_gamma: NDArray
    f_z: NDArray


def flow_and_derivatives(flow: LogShearFlow, r: NDArray, z1: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """``(f, ∂f/∂x, ∂f/∂y, ∂f/∂z1)`` of (4.3)–(4.4) at the flow's nominal parameters, in one pass.

    The horizontal part is evaluated once (by :func:`rankine_components` for a Rankine vortex,
    else by the flow's ``velocity`` and ``jacobian``) and scaled by the profile (4.4) and its
    derivative ``W_ref / (z1 ln(h_ref/h0))``.
    """
    hor = flow.horizontal
    if type(hor) is RankineVortex:
        u, v, ux, uy, vx, vy = rankine_components(r.real, r.imag, hor.r_max, hor.v_max, hor.mu)
        fh, fhx, fhy = u + 1j * v, ux + 1j * vx, uy + 1j * vy
    else:
        fh = hor.velocity(r)
        fhx, fhy = hor.jacobian(r)
    lg = np.log(flow.h_ref / flow.h0)
    vert = flow.w_ref * np.log(z1 / flow.h0) / lg
    return vert * fh, vert * fhx, vert * fhy, (flow.w_ref / (z1 * lg)) * fh


def sample_flow(flow: LogShearFlow, r: ArrayLike, z1: ArrayLike, e_gamma: ArrayLike,
                theta: ArrayLike | None = None) -> FlowSample:
    """Evaluate the flow (4.3), its directional derivative along ``e^{iγ}`` and ``∂f/∂z1``.

    Parameters
    ----------
    flow : LogShearFlow
        Separable shear flow.
    r : array_like of complex
        Horizontal positions (m).
    z1 : array_like
        Altitudes (m), > ``h0``.
    e_gamma : array_like of complex
        Unit course directions ``e^{iγ}``.
    theta : array_like, optional
        Flow parameter vector (default: the flow's own), as in :meth:`LogShearFlow.velocity`.
    """
    r = np.asarray(r, dtype=complex)
    e = np.asarray(e_gamma, dtype=complex)
    if theta is None:
        f, fx, fy, fz = flow_and_derivatives(flow, r, np.asarray(z1, dtype=float))
        return FlowSample(f=f, d_gamma=fx * e.real + fy * e.imag, f_z=fz)
    f = flow.velocity(r, theta, altitude=z1)
    fx, fy = flow.jacobian(r, theta, altitude=z1)
    return FlowSample(f=f, d_gamma=fx * e.real + fy * e.imag, f_z=flow.altitude_derivative(r, theta, altitude=z1))


def climb_saturation(u2: ArrayLike, z2: ArrayLike, z2_max: float) -> NDArray:
    """Vertical acceleration with the climb-rate limit (4.2).

    Parameters
    ----------
    u2 : array_like
        Commanded vertical acceleration (m/s²).
    z2 : array_like
        Climb rate (m/s).
    z2_max : float
        Climb-rate limit (m/s), > 0.

    Notes
    -----
    (4.2) sets ``u2 = 0`` outside ``|z2| ≤ z2_max``; at the limit only the acceleration that
    would carry ``z2`` further out is removed, so that a trajectory started inside the limit
    stays inside it and one started outside can come back.
    """
    u2 = np.asarray(u2, dtype=float)
    z2 = np.asarray(z2, dtype=float)
    out = ((z2 >= z2_max) & (u2 > 0)) | ((z2 <= -z2_max) & (u2 < 0))
    return np.where(out, 0.0, u2)


def total_velocity(v: ArrayLike, theta: ArrayLike, f: ArrayLike) -> tuple[NDArray, NDArray]:
    """Total horizontal speed and course ``s e^{iγ} = v e^{iθ} + f`` (4.6)–(4.7).

    Returns
    -------
    (s, e_gamma) : speed (m/s) and unit course direction (complex)
    """
    w = np.asarray(v) * np.exp(1j * np.asarray(theta)) + np.asarray(f)
    s = np.abs(w)
    return s, w / np.where(s > 0, s, 1.0)


def course_rate(u1: ArrayLike, s: ArrayLike, e_gamma: ArrayLike, z2: ArrayLike, fs: FlowSample) -> NDArray:
    """Course rate ``γ̇ = ν`` produced by the turn rate ``u1`` (4.10).

    ``ν = (1 − s⁻¹<f, e^{iγ}>) u1 + <(∂f/∂r) e^{iγ}, i e^{iγ}> + s⁻¹ <∂f/∂z1, i e^{iγ}> z2``.
    """
    e = np.asarray(e_gamma)
    s = np.asarray(s)
    return (1.0 - inner(fs.f, e) / s) * u1 + inner(fs.d_gamma, 1j * e) + inner(fs.f_z, 1j * e) * z2 / s


def turn_rate_from_course_rate(nu: ArrayLike, s: ArrayLike, e_gamma: ArrayLike, z2: ArrayLike,
                               fs: FlowSample) -> NDArray:
    """Flow-relative turn rate ``u1`` giving the course rate ``ν`` (4.11), the inverse of (4.10).

    ``u1 = (ν − <(∂f/∂r) e^{iγ}, i e^{iγ}> − s⁻¹ <∂f/∂z1, i e^{iγ}> z2) / (1 − s⁻¹<f, e^{iγ}>)``;
    well defined in a moderate flow (``|f| < v``), where the denominator is positive.
    """
    e = np.asarray(e_gamma)
    s = np.asarray(s)
    num = np.asarray(nu) - inner(fs.d_gamma, 1j * e) - inner(fs.f_z, 1j * e) * z2 / s
    return num / (1.0 - inner(fs.f, e) / s)


def speed_rate_coefficients(nu: ArrayLike, s: ArrayLike, e_gamma: ArrayLike,
                            fs: FlowSample) -> tuple[NDArray, NDArray]:
    """``A`` and ``B`` of the speed rate ``ṡ = ξ = A + B z2`` (4.12).

    Returns
    -------
    (A, B) : arrays
        ``A = s <(∂f/∂r)e^{iγ}, e^{iγ}> + <f, ie^{iγ}> (ν − <(∂f/∂r)e^{iγ}, ie^{iγ}>)/(1 − s⁻¹<f, e^{iγ}>)``,
        ``B = <∂f/∂z1, e^{iγ}> − <f, ie^{iγ}> <∂f/∂z1, ie^{iγ}> / (s − <f, e^{iγ}>)``.
    """
    e = np.asarray(e_gamma)
    s = np.asarray(s)
    ie = 1j * e
    f_par = inner(fs.f, e)
    f_perp = inner(fs.f, ie)
    a = s * inner(fs.d_gamma, e) + f_perp * (np.asarray(nu) - inner(fs.d_gamma, ie)) / (1.0 - f_par / s)
    b = inner(fs.f_z, e) - f_perp * inner(fs.f_z, ie) / (s - f_par)
    return a, b


def desired_climb_rate(xi: ArrayLike, a: ArrayLike, b: ArrayLike, z2_max: float = np.inf) -> NDArray:
    """Desired climb rate ``z2^d = B⁻¹ (ξ − A)`` (4.14), clipped to ``±z2_max``.

    Where ``B = 0`` (the speed does not depend on the altitude, Theorem 5's exclusion) the
    desired climb rate is 0.
    """
    b = np.asarray(b, dtype=float)
    ok = np.abs(b) > 1e-12
    zd = np.where(ok, (np.asarray(xi) - np.asarray(a)) / np.where(ok, b, 1.0), 0.0)
    return np.clip(zd, -z2_max, z2_max)


@dataclass(frozen=True)
class ShearParticles:
    """Vehicle model (4.5) with the climb-rate limit (4.2).

    Parameters
    ----------
    flow : LogShearFlow
        The (true) flow (4.3)–(4.4).
    speed : float or array, shape (n,)
        Flow-relative speeds ``v_0,k`` (m/s), > 0.
    climb_rate_max : float
        ``z2_max`` (m/s), > 0.
    turn_rate_max : float
        ``u1_max`` (rad/s), > 0; ``inf`` disables the turn-rate limit.

    Notes
    -----
    ``ṙ = v e^{iθ} + f``, ``θ̇ = u1``, ``ż1 = z2``, ``ż2 = u2`` (4.5), with ``|u1| ≤ u1_max`` and
    ``u2`` limited by :func:`climb_saturation` (4.2). ``vertical_wind`` (m/s) adds to ``ż1``.
    """

    flow: LogShearFlow
    speed: ArrayLike = 25.7
    climb_rate_max: float = 5.0
    turn_rate_max: float = 0.5

    def __post_init__(self) -> None:
        if np.any(~(np.asarray(self.speed, dtype=float) > 0)):
            raise ProblemValueError("speed", f"flow-relative speeds must be > 0, got {self.speed}")
        if not self.climb_rate_max > 0:
            raise ProblemValueError("climb_rate_max", f"must be > 0, got {self.climb_rate_max}")
        if not self.turn_rate_max > 0:
            raise ProblemValueError("turn_rate_max", f"must be > 0, got {self.turn_rate_max}")

    def check_altitudes(self, z1: ArrayLike, field: str = "altitude") -> None:
        """Raise :class:`ProblemValueError` naming ``field`` unless every altitude is above ``h0``."""
        z = np.asarray(z1, dtype=float)
        if np.any(~(z > self.flow.h0)):
            raise ProblemValueError(field, f"must be above the roughness height h0 = {self.flow.h0} m "
                                           f"(the log profile (4.4) is undefined there); got min {np.min(z)}")

    def rhs(self, r: NDArray, theta: NDArray, z1: NDArray, z2: NDArray, u1: ArrayLike, u2: ArrayLike,
            vertical_wind: ArrayLike = 0.0, speed: ArrayLike | None = None,
            flow_at: NDArray | None = None) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """Time derivative of ``(r, θ, z1, z2)`` under (4.5) with the limits applied.

        ``speed`` overrides the constant flow-relative speed (the airspeed of (4.1));
        ``flow_at`` is the flow at ``(r, z1)`` when the caller has it already.
        """
        f = self.flow.velocity(r, altitude=z1) if flow_at is None else flow_at
        v = np.asarray(self.speed if speed is None else speed)
        rdot = v * np.exp(1j * theta) + f
        thdot = np.clip(u1, -self.turn_rate_max, self.turn_rate_max)
        return rdot, thdot, z2 + vertical_wind, climb_saturation(u2, z2, self.climb_rate_max)
