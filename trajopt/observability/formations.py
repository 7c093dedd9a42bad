"""Observability of candidate circle formations: one batched Gramian call for many candidates.

For every candidate formation ``b`` (centre or centre distance, radius, initial positions),
the 2G perturbed closed loops of the flow parameters are simulated and the empirical Gramian
(2.15) of the flow measured at the vehicles (5.3) is accumulated. Two engines compute the same
thing: ``"fused"`` (the compiled lane-parallel kernel of :mod:`trajopt.kernels.planar_circle_soa`,
for the flows it knows; ``"fused_reference"`` is the per-candidate kernel of
:mod:`trajopt.kernels.planar_circle` it is tested against) and ``"numpy"`` (the batched :class:`~trajopt.vehicles.PlanarParticles` model with
:class:`~trajopt.observability.gramian.GramianAccumulator`, for any flow).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.control.circle import CircleFormation
from trajopt.control.feasibility import theorem1
from trajopt.errors import ProblemValueError
from trajopt.flows.base import Flow
from trajopt.flows.rankine import RankineVortex
from trajopt.flows.uniform import UniformFlow
from trajopt.observability.gramian import GramianAccumulator, perturbation_batch
from trajopt.kernels.any_flow import any_flow_gramians, compiled_flow
from trajopt.kernels.planar_circle import FLOW_IDS, circle_gramians, kernel_inputs
from trajopt.kernels.planar_circle_soa import circle_gramians_soa
from trajopt.simulate import integrate
from trajopt.vehicles.planar import PlanarParticles, heading_for_course
from trajopt.vehicles.rotating import RotatingParticles

#: engines of :func:`formation_gramians`
ENGINES = ("fused", "fused_split", "fused_reference", "numpy")

__all__ = ["ENGINES", "start_on_circle", "formation_gramians", "fused_flow_model", "spirograph_gramians",
           "feasible_perturbations"]


def fused_flow_model(flow: Flow) -> str | None:
    """Name of the kernel's native model for ``flow``, or None if the kernel cannot evaluate it."""
    if type(flow) is RankineVortex:
        return "rankine"
    if type(flow) is UniformFlow:
        return "uniform"
    return None


def start_on_circle(flow: Flow, center: ArrayLike, radius: ArrayLike, n: int, direction: int = 1,
                    theta: ArrayLike | None = None) -> tuple[NDArray, NDArray, NDArray]:
    """Initial states on the circle: ``n`` vehicles evenly spaced, the first at ``c0 + radius``.

    Returns
    -------
    (r0, heading0, feasible) : complex positions (B, n), flow-relative headings (B, n) that put
        the inertial velocity along the circle's tangent, and whether the flow allows that
        course at every start point.
    """
    c = np.atleast_1d(np.asarray(center, dtype=complex))[:, None]
    rad = np.broadcast_to(np.atleast_1d(np.asarray(radius, dtype=float)), c.shape[:1])[:, None]
    phi = 2 * np.pi * np.arange(n) / n
    r0 = c + rad * np.exp(1j * phi)[None, :]
    gamma = phi[None, :] + direction * np.pi / 2
    f = flow.velocity(r0, theta)
    th0, _, feas = heading_for_course(gamma, f)
    return r0, th0, feas.all(axis=1)


def feasible_perturbations(flow: Flow, theta: ArrayLike, eps: ArrayLike, center: ArrayLike, radius: ArrayLike,
                           direction: int = 1, halvings: int = 6, samples: int = 96) -> tuple[NDArray, NDArray]:
    """Per-candidate perturbations (2.15) that keep every perturbed flow feasible on the circle (Theorem 1).

    For each candidate circle ``c0 + a e^{iφ}`` the perturbations ``eps`` are halved until each of
    the ``2G`` perturbed parameter vectors ``θ ± ε_i e_i`` lets a unit-speed vehicle follow the
    circle's tangent at every one of ``samples`` points (3.35), at most ``halvings`` times.

    Parameters
    ----------
    flow : Flow
    theta, eps : array_like, shape (G,)
        Nominal parameters and the perturbations to start from.
    center : array_like of complex, shape (B,)
    radius : array_like, shape (B,) or scalar
    direction : {+1, -1}
        Counter-clockwise or clockwise travel.

    Returns
    -------
    (eps, inside) : ndarray (B, G) and ndarray of bool (B,)
        The perturbations of each candidate, and whether every perturbed flow is feasible with them.
        A candidate none of whose halvings is feasible (a circle the nominal flow already does
        not allow, say) keeps ``eps`` and has ``inside = False``.
    """
    theta = np.asarray(theta, dtype=float)
    eps = np.asarray(eps, dtype=float)
    g = theta.size
    c = np.atleast_1d(np.asarray(center, dtype=complex))
    b = c.size
    a = np.broadcast_to(np.asarray(radius, dtype=float), (b,))
    phi = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    z = c[:, None] + a[:, None] * np.exp(1j * phi)[None, :]  # (B, S)
    tangent = direction * 1j * np.exp(1j * phi)
    scales = 0.5 ** np.arange(halvings + 1)  # (K,)
    signs = np.concatenate([np.eye(g), -np.eye(g)])  # (2G, G)
    pert = theta + scales[:, None, None] * signs[None] * eps  # (K, 2G, G)
    th = np.broadcast_to(pert[:, None], (scales.size, b, 2 * g, g))
    zz = np.broadcast_to(z[None, :, None, :], (scales.size, b, 2 * g, samples))
    ok = theorem1(tangent, flow.velocity(zz, th)).all(axis=(-1, -2))  # (K, B)
    first = np.argmax(ok, axis=0)
    inside = ok[first, np.arange(b)]
    k = np.where(inside, first, 0)
    return scales[k][:, None] * eps[None, :], inside


def formation_gramians(
    flow: Flow,
    theta: ArrayLike,
    eps: ArrayLike,
    r0: ArrayLike,
    heading0: ArrayLike,
    radius: ArrayLike,
    *,
    center: ArrayLike | None = None,
    distance: ArrayLike | None = None,
    direction: int = 1,
    gain: float = 0.1,
    informed: ArrayLike | None = None,
    u_max: float = np.pi / 2,
    nu_max: float = np.pi / 2,
    horizon: float = 150.0,
    dt: float = 0.1,
    stall_time: float = np.inf,
    engine: str = "fused",
    heading: str = "unit",
) -> tuple[NDArray, NDArray]:
    """Gramians (2.15) of the flow parameters for a batch of candidate circle formations.

    Parameters
    ----------
    flow : Flow
        Flow model (its parameter vector is perturbed; the controller uses the same, perturbed
        flow — the known-flow Gramian of §5.2).
    theta, eps : array_like, shape (G,) or (B, G)
        Nominal parameters and perturbation sizes.
    r0, heading0 : array_like, shape (B, n)
        Initial positions (complex) and flow-relative headings.
    radius : array_like, shape (B,) or scalar
    center, distance : array_like, optional
        Prescribed centre (3.71) or centre distance (3.77) per candidate.
    horizon, dt : float
        Horizon T and RK4 step.
    engine : {"fused", "fused_split", "fused_reference", "numpy"}
        ``"fused"``: the lane-parallel kernel of :mod:`trajopt.kernels.planar_circle_soa`;
        ``"fused_split"``: the same with every RK4 step split at the ``r_max`` kink of (3.34)
        and the saturation switches (:mod:`trajopt.kernels.planar_circle_split`) for one
        vehicle in a Rankine vortex, fourth order through them (``"fused"`` otherwise; a
        different discretisation from the CasADi and numpy models, by up to ~0.01 in log10 ξ);
        ``"fused_reference"``: the per-candidate kernel of :mod:`trajopt.kernels.planar_circle`
        it is tested against; ``"numpy"``: the batched model (any flow). For another flow the
        fused engines run the any-flow kernel (:mod:`trajopt.kernels.any_flow`) when its class
        gives a compiled ``scalar_velocity``, else the numpy engine.
    heading : {"unit", "angle"}
        How the numpy engine carries the heading: as a unit vector renormalised after each RK4
        step, as the compiled kernels do (the engines then agree to round-off: W to 1e-15, ξ to
        1e-11 on the Holland map), or as the angle (the CasADi closed loop's discretisation;
        the two differ at fourth order in the step, up to 2e-6 of W on the tightest circles).

    Returns
    -------
    (W, status) : (B, G, G) Gramians and per-candidate status codes
        (:class:`trajopt.simulate.TrajectoryStatus` values; non-zero means the Gramian is invalid).
    """
    r0 = np.atleast_2d(np.asarray(r0, dtype=complex))
    b = r0.shape[0]
    g = len(flow.param_names)
    th = np.broadcast_to(np.asarray(theta, dtype=float), (b, g)).copy()
    ep = np.broadcast_to(np.asarray(eps, dtype=float), (b, g)).copy()
    nsteps = round(horizon / dt)
    if nsteps < 1 or abs(nsteps * dt - horizon) > 1e-9 * max(1.0, horizon):
        raise ProblemValueError("dt", f"must divide the horizon {horizon} into whole steps, got {dt}")
    radius = np.broadcast_to(np.asarray(radius, dtype=float), (b,)).copy()
    model = fused_flow_model(flow)
    fused = {"fused": circle_gramians_soa, "fused_split": circle_gramians_soa, "fused_reference": circle_gramians}
    if engine in fused and model is not None and FLOW_IDS.get(model) is not None:
        split = {"split_kinks": True} if engine == "fused_split" and model == "rankine" and r0.shape[1] == 1 else {}
        return fused[engine](
            model, th, ep, r0, heading0, radius, center=center, distance=distance, direction=direction,
            gain=gain, informed=informed, u_max=u_max, nu_max=nu_max, dt=dt, nsteps=nsteps,
            stall_time=stall_time, **split,
        )
    if engine not in ENGINES:
        raise ProblemValueError("engine", f"must be one of {', '.join(map(repr, ENGINES))}, got {engine!r}")
    if engine in fused and model is None:
        kernel, _ = compiled_flow(flow)  # a flow with a scalar velocity: compiled once per class
        if kernel is not None:
            return any_flow_gramians(kernel, kernel_inputs(
                None, th, ep, r0, heading0, radius, center=center, distance=distance, direction=direction,
                gain=gain, informed=informed, u_max=u_max, nu_max=nu_max, dt=dt, nsteps=nsteps,
                stall_speed=1e-3, stall_time=stall_time))
    pts, ep = perturbation_batch(th, ep)
    m = b * g * 2
    rep = lambda a: np.repeat(np.asarray(a), 2 * g, axis=0)  # noqa: E731 - candidate → its 2G runs
    steer = CircleFormation(
        radius=rep(radius)[:, None],
        center=None if center is None else rep(np.broadcast_to(np.asarray(center, dtype=complex), (b,)))[:, None],
        distance=None if distance is None else rep(np.broadcast_to(np.asarray(distance, dtype=float), (b,)))[:, None],
        direction=direction, gain=gain, informed=informed, nu_max=nu_max,
    )
    # the heading as a unit vector, as the compiled kernels carry it: the same discretisation, so the
    # engines agree to round-off (tests/test_any_flow_kernel.py), not to the step's fourth order
    model_ = PlanarParticles(flow, steer, u_max=u_max, theta_true=pts.reshape(m, g), heading_state=heading)
    t = np.linspace(0.0, nsteps * dt, nsteps + 1)
    acc = GramianAccumulator(model_.output, ep, t)
    h0 = rep(np.asarray(heading0, dtype=float).reshape(b, -1))
    h0 = np.exp(1j * h0) if heading == "unit" else h0
    sim = integrate(model_.rhs, (rep(r0), h0), horizon, dt, on_step=acc.on_step, monitor=model_.monitor,
                    stall_time=stall_time, project=model_.project)
    status = sim.status.reshape(b, 2 * g).max(axis=1)
    return acc.gramian, status


def spirograph_gramians(
    flow: Flow,
    theta: ArrayLike,
    eps: ArrayLike,
    omega: float,
    radius: ArrayLike,
    n: int,
    *,
    center: ArrayLike | None = None,
    distance: ArrayLike | None = None,
    direction: int = 1,
    gain: float = 0.1,
    u_max: float = np.pi / 2,
    nu_max: float = np.pi / 2,
    horizon: float = 150.0,
    dt: float = 0.1,
) -> tuple[NDArray, NDArray]:
    """Gramians (2.15) for spirograph formations: circles in a frame rotating at ``omega`` (§3.3.3).

    The vehicles start evenly spaced on the circle of the rotating frame (centre ``center``, or
    at distance ``distance`` on the positive imaginary axis), their rotating-frame course along
    it under the nominal flow (the same initial state for every perturbation), and are steered by :class:`~trajopt.control.CircleFormation` on rotating-frame quantities
    through :class:`~trajopt.vehicles.RotatingParticles`. Batched over candidates of one ``omega``.

    Returns
    -------
    (W, status) : (B, G, G) Gramians and per-candidate status codes.
    """
    g = len(flow.param_names)
    radius = np.atleast_1d(np.asarray(radius, dtype=float))
    b = radius.size
    if center is None:
        c0 = 1j * np.broadcast_to(np.asarray(distance if distance is not None else 0.0, dtype=float), (b,))
    else:
        c0 = np.broadcast_to(np.asarray(center, dtype=complex), (b,))
    th = np.broadcast_to(np.asarray(theta, dtype=float), (b, g))
    pts, ep = perturbation_batch(th, np.broadcast_to(np.asarray(eps, dtype=float), (b, g)))
    rep = lambda a: np.repeat(np.asarray(a), 2 * g, axis=0)  # noqa: E731 - candidate → its 2G runs
    phi = 2 * np.pi * np.arange(n) / n
    r_tilde = rep(c0)[:, None] + rep(radius)[:, None] * np.exp(1j * phi)[None, :]
    gamma_tilde = np.broadcast_to(phi[None, :] + direction * np.pi / 2, r_tilde.shape)
    law = dict(center=rep(c0)[:, None]) if distance is None or center is not None else dict(distance=rep(np.abs(c0))[:, None])
    steer = CircleFormation(radius=rep(radius)[:, None], direction=direction, gain=gain, nu_max=nu_max, **law)
    model = RotatingParticles(flow, steer, omega=float(omega), u_max=u_max, theta_true=pts.reshape(-1, g))
    # the initial state is the same for every perturbation: headings from the nominal flow
    nominal = RotatingParticles(flow, steer, omega=float(omega), u_max=u_max, theta_true=rep(th))
    r0, h0 = nominal.initial_state(r_tilde, gamma_tilde)
    nsteps = round(horizon / dt)
    t = np.linspace(0.0, nsteps * dt, nsteps + 1)
    acc = GramianAccumulator(model.output, ep, t)
    sim = integrate(model.rhs, (r0, h0), horizon, dt, on_step=acc.on_step, monitor=model.monitor)
    return acc.gramian, sim.status.reshape(b, 2 * g).max(axis=1)
