"""Planar self-propelled particle described in a frame rotating at rate Ω, §3.1.2.

A frame ``B`` rotates about the inertial origin with orientation ``α(t) = Ω t + α0``. A point
with inertial complex position ``r`` has rotating-frame coordinates ``r̃ = r e^{-iα}``. The
particle itself obeys the inertial model (3.12): unit speed relative to the flow, heading
``θ``, turn rate ``u`` saturated at ``u_max``. A steering law designed in the rotating frame
prescribes the rate ``ν̃`` of the rotating-frame course ``γ̃`` (3.28), (3.30); this module maps
it to the inertial turn rate ``u`` and integrates the inertial state. A circle in ``B`` (the
law :class:`trajopt.control.CircleFormation` applied to rotating-frame quantities) is a
spirograph in the inertial frame (§3.3.3).

Formulation
-----------
Differentiating ``r̃ = r e^{-iα}`` with ``ṙ = e^{iθ} + f`` gives the transport equation (3.38)

    ``dr̃/dt = e^{i(θ-α)} + f̃,     f̃ = f e^{-iα} - iΩ r̃``                  (3.40), (3.41)

where ``f̃`` is the flow seen in the rotating frame (the frame's own motion ``iΩr̃`` removed).
This is the inertial model (3.2) again, with heading ``θ' = θ - α`` (so ``dθ'/dt = u - Ω``) and
flow ``f̃``. Writing ``s̃ e^{iγ̃} = e^{iθ'} + f̃`` (3.24)–(3.25), differentiating and projecting
on ``i e^{iγ̃}`` gives, exactly as for (3.6),

    ``s̃ ν̃ = (u - Ω)(s̃ - <e^{iγ̃}, f̃>) + <i e^{iγ̃}, df̃/dt>``

so that

    ``u = Ω + (s̃ ν̃ - <i e^{iγ̃}, df̃/dt>) / (s̃ - <e^{iγ̃}, f̃>)``,
    ``df̃/dt = e^{-iα} (ḟ - iΩ f) - iΩ dr̃/dt``,  ``ḟ = Df(r)·ṙ``.

This is the mapping (3.29) from ``ν̃`` to ``u``. The printed coefficients ``m1..m3, w1..w3`` of
(3.29) are not consistent with the model: (3.23) appends the flow to the position equation of
(3.19) without propagating it into the frame terms (the rate of ``h̃`` misses ``Ω<ie^{iθ̃}, f e^{-iα}>``),
and with zero flow the printed (3.29) does not reduce to (3.20) (``w3`` carries ``h̃^{-2}``
where (3.20) has ``h̃^{-1}``). The formula above is derived from the kinematics (3.14), (3.38)–(3.41)
and is checked against finite differences of simulated trajectories in the tests; with zero
flow it reduces exactly to (3.20):

    ``u = (ũ h̃ + 2Ω h̃ - Ω² <r̃, i e^{iθ̃}>) / (h̃ - Ω <r̃, i e^{iθ̃}>)``

(``f̃ = -iΩr̃`` then, ``<e^{iθ̃}, f̃> = Ω<r̃, ie^{iθ̃}>`` and ``<ie^{iθ̃}, df̃/dt> = -Ω h̃``).
The speed along a rotating-frame course is (3.32) ``s̃ = <e^{iγ̃}, f̃> + sqrt(1 - <ie^{iγ̃}, f̃>²)``
(the flow-relative speed is 1 in this formulation; (3.32) with ``h̃`` is the same root).

The mapping is singular where ``s̃ = <e^{iγ̃}, f̃>`` (the rotating-frame analogue of Lemma 1;
with zero flow, Lemma 2); the saturation of ``u`` carries the particle through, as in (3.12).
For flows symmetric about the origin (the Rankine vortex) ``f̃(r̃) = f(r̃) - iΩr̃`` is
time-invariant in ``B``, which Theorem 2 assumes; the model itself holds for any flow.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.base import Flow
from trajopt.geometry import inner, sat
from trajopt.vehicles.planar import PlanarParticles, controller_flow, heading_for_course, turn_rate_from_course_rate

__all__ = [
    "RotatingParticles",
    "RotatingKinematics",
    "to_rotating",
    "to_inertial",
    "rotating_flow",
    "rotating_flow_rate",
    "rotating_course_speed",
    "rotating_turn_rate",
    "rotating_rates_no_flow",
    "turn_rate_no_flow",
    "rotating_speed_no_flow",
]

Steering = Callable[[NDArray, NDArray, NDArray], NDArray]


def to_rotating(r: ArrayLike, alpha: ArrayLike) -> NDArray:
    """Rotating-frame coordinates ``r̃ = r e^{-iα}`` of inertial positions ``r``.

    Parameters
    ----------
    r : array_like of complex
        Inertial positions.
    alpha : array_like of float
        Frame orientation ``α = Ω t + α0``, broadcast against ``r`` (for stored states of
        shape ``(K, B, n)`` pass ``alpha[:, None, None]``).
    """
    return np.asarray(r) * np.exp(-1j * np.asarray(alpha))


def to_inertial(r_tilde: ArrayLike, alpha: ArrayLike) -> NDArray:
    """Inertial positions ``r = r̃ e^{iα}`` of rotating-frame coordinates ``r̃``."""
    return np.asarray(r_tilde) * np.exp(1j * np.asarray(alpha))


def rotating_flow(f: ArrayLike, r_tilde: ArrayLike, alpha: ArrayLike, omega: float) -> NDArray:
    """Flow seen in the rotating frame (3.40): ``f̃ = f e^{-iα} - iΩ r̃``.

    Parameters
    ----------
    f : array_like of complex
        Inertial flow at the point.
    r_tilde : array_like of complex
        Rotating-frame position of the point.
    alpha : array_like of float
        Frame orientation.
    omega : float
        Frame rate Ω (rad per unit time, positive counter-clockwise).
    """
    return np.asarray(f) * np.exp(-1j * np.asarray(alpha)) - 1j * omega * np.asarray(r_tilde)


def rotating_flow_rate(f: ArrayLike, f_dot: ArrayLike, r_tilde_dot: ArrayLike, alpha: ArrayLike,
                       omega: float) -> NDArray:
    """Rate of change of ``f̃`` along a trajectory: ``e^{-iα}(ḟ - iΩ f) - iΩ dr̃/dt``.

    Parameters
    ----------
    f, f_dot : array_like of complex
        Inertial flow at the particle and its rate ``ḟ = Df(r)·ṙ`` along the inertial velocity.
    r_tilde_dot : array_like of complex
        Rotating-frame velocity ``dr̃/dt``.
    alpha, omega : float or array
        Frame orientation and rate.
    """
    rot = np.exp(-1j * np.asarray(alpha))
    return (np.asarray(f_dot) - 1j * omega * np.asarray(f)) * rot - 1j * omega * np.asarray(r_tilde_dot)


def rotating_course_speed(gamma_tilde: ArrayLike, f_tilde: ArrayLike, h: ArrayLike = 1.0) -> tuple[NDArray, NDArray, NDArray]:
    """Speed (3.32) and heading that hold rotating-frame course ``γ̃`` in flow ``f̃``.

    Parameters
    ----------
    gamma_tilde : array_like of float
        Desired rotating-frame course.
    f_tilde : array_like of complex
        Rotating-frame flow (3.40).
    h : float or array
        Speed of the self-propelled part (1 with ``f̃`` of (3.40); (3.32) is written with ``h̃``).

    Returns
    -------
    (theta_rel, s_tilde, feasible) : heading relative to the frame ``θ - α``, the speed
        ``s̃ = <e^{iγ̃}, f̃> + sqrt(h² - <ie^{iγ̃}, f̃>²)`` (3.32), and whether the course can be
        held (Theorem 2 pointwise).
    """
    h = np.asarray(h, dtype=float)
    if np.any(~(h > 0)):
        raise ProblemValueError("h", "must be > 0")
    theta, s, feasible = heading_for_course(gamma_tilde, np.asarray(f_tilde) / h)
    return theta, s * h, feasible


def rotating_turn_rate(nu_tilde: ArrayLike, e_gamma_tilde: ArrayLike, s_tilde: ArrayLike, f_tilde: ArrayLike,
                       f_tilde_dot: ArrayLike, omega: float) -> NDArray:
    """Inertial turn rate ``u`` from the rotating-frame course rate ``ν̃`` (the exact (3.29)).

    ``u = Ω + (s̃ ν̃ - <i e^{iγ̃}, df̃/dt>) / (s̃ - <e^{iγ̃}, f̃>)``; see the module notes for the
    derivation. Unsaturated; the denominator is guarded as in (3.6).
    """
    return omega + turn_rate_from_course_rate(nu_tilde, e_gamma_tilde, s_tilde, f_tilde, f_tilde_dot)


def turn_rate_no_flow(u_tilde: ArrayLike, h_tilde: ArrayLike, r_tilde: ArrayLike, e_theta_tilde: ArrayLike,
                      omega: float) -> NDArray:
    """Mapping (3.20) without flow: ``u = (ũ h̃ + 2Ωh̃ - Ω²<r̃, ie^{iθ̃}>) / (h̃ - Ω<r̃, ie^{iθ̃}>)``.

    Singular where ``h̃ = Ω<r̃, ie^{iθ̃}>`` (Lemma 2); the denominator is guarded with a signed
    1e-12.
    """
    h = np.asarray(h_tilde, dtype=float)
    q = inner(r_tilde, 1j * np.asarray(e_theta_tilde))
    den = h - omega * q
    den = np.where(np.abs(den) < 1e-12, np.where(den < 0, -1e-12, 1e-12), den)
    return (np.asarray(u_tilde) * h + 2 * omega * h - omega**2 * q) / den


def rotating_rates_no_flow(u: ArrayLike, h_tilde: ArrayLike, r_tilde: ArrayLike, e_theta_tilde: ArrayLike,
                           omega: float) -> tuple[NDArray, NDArray]:
    """Rates of the rotating-frame speed and heading without flow (3.19).

    Returns
    -------
    (h_dot, theta_dot) : ``dh̃/dt = (Ω² - uΩ)<r̃, e^{iθ̃}>`` and
        ``dθ̃/dt = u - 2Ω + h̃⁻¹(Ω² - uΩ)<r̃, ie^{iθ̃}> = ũ``.
    """
    u = np.asarray(u, dtype=float)
    e = np.asarray(e_theta_tilde)
    k = omega**2 - u * omega
    return k * inner(r_tilde, e), u - 2 * omega + k * inner(r_tilde, 1j * e) / np.asarray(h_tilde)


def rotating_speed_no_flow(r_tilde: ArrayLike, e_theta_tilde: ArrayLike, omega: float) -> NDArray:
    """Speed relative to the rotating frame of a unit-speed particle without flow (3.37).

    ``h̃ = Ω<r̃, ie^{iθ̃}> + sqrt(1 - Ω²<r̃, e^{iθ̃}>²)``; NaN where the root is complex (the
    direction cannot be held, Lemma 3).
    """
    e = np.asarray(e_theta_tilde)
    d = 1.0 - omega**2 * inner(r_tilde, e) ** 2
    root = np.sqrt(np.where(d >= 0, d, np.nan))
    return omega * inner(r_tilde, 1j * e) + root


@dataclass(frozen=True)
class RotatingKinematics:
    """Rotating-frame description of an ensemble state (all arrays of the state's shape).

    Attributes
    ----------
    alpha : float
        Frame orientation ``Ω t + α0``.
    r_tilde : ndarray of complex
        Rotating-frame positions ``r̃``.
    f_tilde : ndarray of complex
        Rotating-frame flow ``f̃`` (3.40) (true flow).
    velocity : ndarray of complex
        Rotating-frame velocity ``s̃ e^{iγ̃}`` (3.41).
    e_gamma : ndarray of complex
        ``e^{iγ̃}``.
    s : ndarray
        ``s̃``.
    theta_rel : ndarray
        Heading relative to the frame, ``θ - α``.
    h : ndarray
        Speed of ``h̃ e^{iθ̃} = e^{i(θ-α)} - iΩr̃``, the rotating-frame velocity without the flow (3.15).
    e_theta : ndarray of complex
        ``e^{iθ̃}``.
    """

    alpha: float
    r_tilde: NDArray
    f_tilde: NDArray
    velocity: NDArray
    e_gamma: NDArray
    s: NDArray
    theta_rel: NDArray
    h: NDArray
    e_theta: NDArray


def _unit(v: NDArray) -> tuple[NDArray, NDArray]:
    s = np.abs(v)
    return v / np.where(s > 0, s, 1.0), s


@dataclass(frozen=True)
class RotatingParticles:
    """Closed-loop ensemble steered in a frame rotating at rate Ω (§3.1.2, §3.3.3).

    Parameters
    ----------
    flow : Flow
        True (inertial) flow, driving the motion and the measurements.
    steering : callable ``(r_tilde, e_gamma_tilde, s_tilde) -> nu_tilde``
        Course-rate law on rotating-frame quantities, arrays of shape ``(B, n)``; e.g.
        :class:`trajopt.control.CircleFormation` with a centre fixed in the rotating frame.
    omega : float
        Frame rate Ω (rad per unit time, positive counter-clockwise). ``omega = 0`` gives the
        inertial model (3.12) with mapping (3.6).
    alpha0 : float
        Frame orientation at ``t = 0``.
    u_max : float
        Inertial turn-rate bound (3.13), rad per unit time.
    theta_true, control_flow, theta_control, stall_speed
        As in :class:`trajopt.vehicles.PlanarParticles`.

    Notes
    -----
    State: ``(r, θ)``, the inertial complex positions and headings, each of shape ``(B, n)``
    (the same state as :class:`~trajopt.vehicles.PlanarParticles`, so Gramians and estimators
    apply unchanged). At every evaluation the controller forms ``r̃ = r e^{-iα}``, the
    rotating-frame flow ``f̃`` (3.40) of the flow it believes in, the rotating-frame velocity
    ``s̃ e^{iγ̃} = e^{i(θ-α)} + f̃`` (3.41), asks the law for ``ν̃`` and applies
    ``u = sat(Ω + (s̃ν̃ - <ie^{iγ̃}, df̃/dt>)/(s̃ - <e^{iγ̃}, f̃>); u_max)`` (the module notes
    derive it; it is the consistent form of (3.29)). Unsaturated, the rotating-frame course
    obeys ``dγ̃/dt = ν̃`` (3.30).

    The frame orientation is ``α = Ω t + α0`` with ``t`` the integrator's clock, which starts at
    0 in every :func:`~trajopt.simulate.integrate` call: to continue a run from its final state
    use ``dataclasses.replace(model, alpha0=float(model.alpha(t_end)))``.
    """

    flow: Flow
    steering: Steering
    omega: float = 0.0
    alpha0: float = 0.0
    u_max: float = np.pi / 2
    theta_true: NDArray | None = None
    control_flow: Flow | None = None
    theta_control: NDArray | None = None
    stall_speed: float = 1e-3
    _ctrl: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not np.isfinite(self.omega):
            raise ProblemValueError("omega", f"must be finite, got {self.omega}")
        if not np.isfinite(self.alpha0):
            raise ProblemValueError("alpha0", f"must be finite, got {self.alpha0}")
        if not (np.isfinite(self.u_max) and self.u_max > 0):
            raise ProblemValueError("u_max", f"must be > 0, got {self.u_max}")
        if not self.stall_speed >= 0:
            raise ProblemValueError("stall_speed", f"must be >= 0, got {self.stall_speed}")
        object.__setattr__(self, "_ctrl", controller_flow(self.flow, self.theta_true, self.control_flow,
                                                          self.theta_control))

    def alpha(self, t: ArrayLike) -> NDArray:
        """Frame orientation ``α(t) = Ω t + α0``."""
        return self.omega * np.asarray(t, dtype=float) + self.alpha0

    def to_rotating(self, t: ArrayLike, r: ArrayLike) -> NDArray:
        """Rotating-frame positions at time(s) ``t`` (``t`` broadcast against ``r``)."""
        return to_rotating(r, self.alpha(t))

    def to_inertial(self, t: ArrayLike, r_tilde: ArrayLike) -> NDArray:
        """Inertial positions of rotating-frame positions at time(s) ``t``."""
        return to_inertial(r_tilde, self.alpha(t))

    def kinematics(self, t: float, state: tuple[NDArray, NDArray]) -> RotatingKinematics:
        """Rotating-frame quantities of a state at time ``t`` under the true flow."""
        r, theta = state
        a = float(self.alpha(t))
        rt = to_rotating(r, a)
        ft = rotating_flow(self.flow.velocity(r, self.theta_true), rt, a, self.omega)
        theta_rel = np.asarray(theta) - a
        vt = np.exp(1j * theta_rel) + ft
        e, s = _unit(vt)
        hv = np.exp(1j * theta_rel) - 1j * self.omega * rt
        e_th, h = _unit(hv)
        return RotatingKinematics(alpha=a, r_tilde=rt, f_tilde=ft, velocity=vt, e_gamma=e, s=s,
                                  theta_rel=theta_rel, h=h, e_theta=e_th)

    def initial_state(self, r_tilde: ArrayLike, gamma_tilde: ArrayLike, t: float = 0.0) -> tuple[NDArray, NDArray]:
        """Inertial state ``(r, θ)`` whose rotating-frame position and course are given.

        The heading is the forward root of (3.41)/(3.32); where the course cannot be held
        (Theorem 2 fails pointwise) the heading points as close to it as the flow allows.
        """
        a = float(self.alpha(t))
        rt = np.asarray(r_tilde, dtype=complex)
        r = to_inertial(rt, a)
        ft = rotating_flow(self.flow.velocity(r, self.theta_true), rt, a, self.omega)
        theta_rel, _, _ = heading_for_course(gamma_tilde, ft)
        return r, theta_rel + a

    def rhs(self, t: float, state: tuple[NDArray, NDArray]) -> tuple[NDArray, NDArray]:
        """Right-hand side of (3.12) with the rotating-frame law mapped to ``u`` (exact (3.29))."""
        r, theta = state
        heading = np.exp(1j * theta)
        f = self.flow.velocity(r, self.theta_true)
        ctrl_flow, ctrl_theta = self._ctrl
        same = ctrl_flow is self.flow and ctrl_theta is self.theta_true
        fc = f if same else ctrl_flow.velocity(r, ctrl_theta)
        a = self.omega * t + self.alpha0
        rot = np.exp(-1j * a)
        rt = r * rot
        v_c = heading + fc
        ft = fc * rot - 1j * self.omega * rt
        vt = v_c * rot - 1j * self.omega * rt
        et, st = _unit(vt)
        nu = self.steering(rt, et, st)
        fc_dot = ctrl_flow.directional_derivative(r, v_c, ctrl_theta)
        ft_dot = (fc_dot - 1j * self.omega * fc) * rot - 1j * self.omega * vt
        u = rotating_turn_rate(nu, et, st, ft, ft_dot, self.omega)
        return heading + f, sat(u, self.u_max)

    # the state is the inertial (r, θ) of PlanarParticles: measurements and monitoring are the same
    heading_state: ClassVar[str] = "angle"
    output = PlanarParticles.output
    monitor = PlanarParticles.monitor
