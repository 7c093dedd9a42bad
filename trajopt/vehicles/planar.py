"""Planar self-propelled particle in a (possibly strong) flow, inertial frame (3.2), (3.12).

Each particle moves at unit speed relative to the flow with heading ``θ``; its inertial
velocity is ``e^{iθ} + f(r)``. A steering law designs the rate ``ν`` of the inertial course
``γ`` (3.5); the mapping (3.6) converts it to the turn rate ``u``, which saturates at
``u_max`` (3.12)–(3.13). The mapping is singular in strong flow (Lemma 1); the saturation
carries the particle through the singular headings at ``±u_max``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.base import Flow
from trajopt.geometry import inner, sat
from trajopt.simulate import TrajectoryStatus

__all__ = ["PlanarParticles", "controller_flow", "flow_at", "course_speed", "heading_for_course", "turn_rate_from_course_rate"]

Steering = Callable[[NDArray, NDArray, NDArray], NDArray]


def flow_at(flow: Flow, r: NDArray, theta: NDArray | None, t: float) -> NDArray:
    """``flow.velocity(r, theta)``, at time ``t`` for a time-varying flow (§8.2.1)."""
    return flow.velocity(r, theta, t) if flow.time_varying else flow.velocity(r, theta)


def course_speed(theta: ArrayLike, f: ArrayLike) -> tuple[NDArray, NDArray]:
    """Inertial course direction and speed (3.3)–(3.4).

    Returns
    -------
    (e_gamma, s) : complex unit vector ``e^{iγ}`` and speed ``s = |e^{iθ} + f|``.
    """
    v = np.exp(1j * np.asarray(theta)) + f
    s = np.abs(v)
    with np.errstate(invalid="ignore", divide="ignore"):
        e = np.where(s > 0, v / np.where(s > 0, s, 1.0), np.exp(1j * np.asarray(theta)))
    return e, s


def heading_for_course(gamma: ArrayLike, f: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    """Flow-relative heading that gives inertial course ``γ`` in flow ``f``.

    Solves ``s e^{iγ} = e^{iθ} + f`` with ``s = <e^{iγ}, f> + sqrt(1 - <i e^{iγ}, f>^2)``
    (the forward root, as in (3.32) with unit speed).

    Returns
    -------
    (theta, s, feasible) : heading, speed along the course, and whether the course can be held
        (``|<i e^{iγ}, f>| ≤ 1`` and ``s > 0``); where infeasible, ``theta`` points as close to
        the course as the flow allows.
    """
    e = np.exp(1j * np.asarray(gamma, dtype=float))
    f = np.asarray(f, dtype=complex)
    normal = inner(1j * e, f)
    along = inner(e, f)
    root = np.sqrt(np.clip(1.0 - np.minimum(np.abs(normal), 2.0) ** 2, 0.0, None))  # 0 where |normal| >= 1, no overflow
    s = along + root
    feasible = (np.abs(normal) <= 1.0) & (s > 0)
    theta = np.angle(s * e - f)
    return theta, s, feasible


def turn_rate_from_course_rate(nu: ArrayLike, e_gamma: ArrayLike, s: ArrayLike, f: ArrayLike,
                               f_dot: ArrayLike) -> NDArray:
    """Mapping (3.6) from the course rate ``ν`` to the heading rate ``u``.

    Notes
    -----
    Differentiating ``s e^{iγ} = e^{iθ} + f`` and projecting on ``i e^{iγ}`` gives
    ``s ν = u (s - <e^{iγ}, f>) + <i e^{iγ}, ḟ>`` with ``ḟ = Df · ṙ``, hence
    ``u = (s ν - <i e^{iγ}, ḟ>) / (s - <e^{iγ}, f>)`` (3.6). The denominator equals
    ``cos(θ - γ)`` and vanishes at the singular headings of Lemma 1; there it is replaced by a
    signed 1e-12 so that the saturation (3.12) takes over.
    """
    den = s - inner(e_gamma, f)
    den = np.where(np.abs(den) < 1e-12, np.where(den < 0, -1e-12, 1e-12), den)
    return (s * nu - inner(1j * np.asarray(e_gamma), f_dot)) / den


def controller_flow(flow: Flow, theta_true: NDArray | None, control_flow: Flow | None,
                    theta_control: NDArray | None) -> tuple[Flow, NDArray | None]:
    """The flow and parameters a controller steers with: the true ones unless others are given."""
    if control_flow is None:
        return flow, theta_true if theta_control is None else theta_control
    return control_flow, theta_control


@dataclass(frozen=True)
class PlanarParticles:
    """Closed-loop ensemble of planar particles (3.12) steered through mapping (3.6).

    Parameters
    ----------
    flow : Flow
        True flow, driving the motion and the measurements.
    steering : callable ``(r, e_gamma, s) -> nu``
        Course-rate law on arrays of shape ``(B, n)`` (see :mod:`trajopt.control`).
    u_max : float
        Turn-rate bound (3.13), rad per unit time.
    theta_true : array_like, shape (G,) or (B, G), optional
        Parameters of the true flow per trajectory (default: the flow's own).
    control_flow : Flow, optional
        Flow the controller believes in (default: ``flow``); the controller evaluates it at the
        particles' positions with ``theta_control``.
    theta_control : array_like, shape (G',) or (B, G'), optional
        Parameters of the controller's flow (default: ``theta_true`` when the controller's
        flow is the true one, else that flow's own).
    stall_speed : float
        Inertial speed below which a particle makes no progress (monitor).
    heading_state : {"angle", "unit"}
        How the heading is carried: the angle θ (``θ̇ = u``), or the unit vector ``h = e^{iθ}``
        (``ḣ = i u h``, renormalised after each step by :meth:`project`), as the compiled kernels
        carry it. The two are the same equations and differ by the discretisation only (fourth
        order in the step: up to 2e-6 of the Gramian on the tightest circles of a map).

    Notes
    -----
    State: ``(r, θ)`` (or ``(r, h)``), complex positions and real headings (complex unit
    vectors), each of shape ``(B, n)``.
    """

    flow: Flow
    steering: Steering
    u_max: float = np.pi / 2
    theta_true: NDArray | None = None
    control_flow: Flow | None = None
    theta_control: NDArray | None = None
    stall_speed: float = 1e-3
    heading_state: str = "angle"
    _ctrl: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.u_max) and self.u_max > 0):
            raise ProblemValueError("u_max", f"must be > 0, got {self.u_max}")
        if self.heading_state not in ("angle", "unit"):
            raise ProblemValueError("heading_state", f"must be 'angle' or 'unit', got {self.heading_state!r}")
        object.__setattr__(self, "_ctrl", controller_flow(self.flow, self.theta_true, self.control_flow,
                                                          self.theta_control))

    def rhs(self, t: float, state: tuple[NDArray, NDArray]) -> tuple[NDArray, NDArray]:
        """Right-hand side of (3.12) with the steering law mapped through (3.6)."""
        r, theta = state
        heading = theta if self.heading_state == "unit" else np.exp(1j * theta)
        f = flow_at(self.flow, r, self.theta_true, t)
        ctrl_flow, ctrl_theta = self._ctrl
        fc = f if (ctrl_flow is self.flow and ctrl_theta is self.theta_true) else flow_at(ctrl_flow, r, ctrl_theta, t)
        v_c = heading + fc
        s_c = np.abs(v_c)
        e_c = v_c / np.where(s_c > 0, s_c, 1.0)
        nu = self.steering(r, e_c, s_c)
        # the rate of the flow the vehicle meets: Df·ż, plus ∂f/∂t for a time-varying flow
        fc_dot = (ctrl_flow.rate(r, v_c, ctrl_theta, t) if ctrl_flow.time_varying
                  else ctrl_flow.directional_derivative(r, v_c, ctrl_theta))
        u = turn_rate_from_course_rate(nu, e_c, s_c, fc, fc_dot)
        if self.heading_state == "unit":
            return heading + f, 1j * sat(u, self.u_max) * heading
        return heading + f, sat(u, self.u_max)

    def project(self, state: tuple[NDArray, NDArray]) -> tuple[NDArray, NDArray]:
        """The state with a unit-vector heading renormalised (``heading_state = "unit"``; else as it is)."""
        if self.heading_state != "unit":
            return state
        r, h = state
        return r, h / np.abs(h)

    def output(self, t: float, state: tuple[NDArray, NDArray]) -> NDArray:
        """Flow measured at every particle (5.3), complex, shape ``(B, n)``."""
        return flow_at(self.flow, state[0], self.theta_true, t)

    def monitor(self, t: float, state: tuple[NDArray, NDArray]) -> tuple[NDArray, NDArray]:
        """Status codes (left the flow's domain) and the no-progress flag per trajectory."""
        r, theta = state
        inside = self.flow.contains(r).reshape(r.shape[0], -1).all(axis=1)
        codes = np.where(inside, 0, int(TrajectoryStatus.LEFT_DOMAIN))
        f = flow_at(self.flow, r, self.theta_true, t)
        heading = theta if self.heading_state == "unit" else np.exp(1j * theta)
        speed = np.abs(heading + f).reshape(r.shape[0], -1)
        stalled = (speed < self.stall_speed).any(axis=1)
        return codes, stalled
