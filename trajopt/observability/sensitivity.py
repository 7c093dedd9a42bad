"""Output sensitivities by CasADi automatic differentiation, for the local Gramian (2.17).

:func:`forward_sensitivities` integrates ``ẋ = f(x, θ)`` with the same fixed-step RK4 as
:mod:`trajopt.simulate` and propagates the exact derivative of the discrete solution,
``S_{k+1} = ∂Φ/∂x S_k + ∂Φ/∂θ``, with the step map ``Φ`` differentiated by CasADi. The output
sensitivities ``∂β_k/∂θ`` then give the ε→0 limit of the empirical Gramian (2.15)–(2.17) through
:func:`trajopt.observability.gramian.sensitivity_gramian`.

:func:`circle_rankine_rhs` is the single-vehicle closed loop of Chapter 5 (planar particle
(3.12), mapping (3.6), distance law (3.62), Rankine vortex (3.34)) written in CasADi symbols, the
AD reference for the fused and numpy Gramian engines.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.rankine import rankine_components

__all__ = ["forward_sensitivities", "rk4_ensemble", "circle_rankine_rhs", "circle_rankine_output", "CasadiNamespace"]


def _rk4(f, x, p, dt):
    k1 = f(x, p)
    k2 = f(x + dt / 2 * k1, p)
    k3 = f(x + dt / 2 * k2, p)
    k4 = f(x + dt * k3, p)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def forward_sensitivities(
    rhs: Callable[[ca.SX, ca.SX], ca.SX],
    output: Callable[[ca.SX, ca.SX], ca.SX],
    x0: ArrayLike,
    theta: ArrayLike,
    t_final: float,
    dt: float,
) -> tuple[NDArray, NDArray]:
    """Outputs and their parameter sensitivities along an RK4 trajectory.

    Parameters
    ----------
    rhs : callable ``(x, θ) -> ẋ`` on CasADi SX column vectors.
    output : callable ``(x, θ) -> β`` on CasADi SX.
    x0 : array_like, shape (N,)
    theta : array_like, shape (G,)
    t_final, dt : float

    Returns
    -------
    (y, S) : outputs of shape (K, P) and sensitivities ``∂β/∂θ`` of shape (K, P, G) on the grid
        ``0, dt, ..., t_final``.
    """
    x0 = np.asarray(x0, dtype=float).ravel()
    theta = np.asarray(theta, dtype=float).ravel()
    n, g = x0.size, theta.size
    x = ca.SX.sym("x", n)
    p = ca.SX.sym("p", g)
    step = _rk4(rhs, x, p, dt)
    out = output(x, p)
    fn = ca.Function("sens", [x, p], [step, ca.jacobian(step, x), ca.jacobian(step, p), out,
                                      ca.jacobian(out, x), ca.jacobian(out, p)])
    k = round(t_final / dt) + 1
    xs = x0.copy()
    sx = np.zeros((n, g))
    ys, ss = [], []
    for i in range(k):
        nxt, jx, jp, y, ox, op = (np.asarray(v) for v in fn(xs, theta))
        ys.append(y.ravel())
        ss.append(ox @ sx + op)
        if i < k - 1:
            sx = jx @ sx + jp
            xs = nxt.ravel()
    return np.array(ys), np.array(ss)


def rk4_ensemble(
    rhs: Callable[[ca.SX, ca.SX], ca.SX],
    output: Callable[[ca.SX, ca.SX], ca.SX],
    x0: ArrayLike,
    theta: ArrayLike,
    t_final: float,
    dt: float,
) -> tuple[NDArray, NDArray]:
    """States and outputs of an ensemble of RK4 trajectories, evaluated by CasADi's virtual machine.

    The same fixed-step RK4 as :mod:`trajopt.simulate`, written once in CasADi symbols and
    evaluated for every member by ``mapaccum`` over the steps and ``map`` over the members: an
    engine independent of both the numpy model and the compiled kernel, used to re-check their
    trajectories and Gramians.

    Parameters
    ----------
    rhs, output : callables ``(x, θ) -> ẋ`` and ``(x, θ) -> β`` on CasADi SX column vectors.
    x0 : array_like, shape (M, N)
        Initial states.
    theta : array_like, shape (M, G)
        Parameters of each member.
    t_final, dt : float
        Horizon and step (``dt`` must divide ``t_final``).

    Returns
    -------
    (x, y) : states of shape (M, K, N) and outputs of shape (M, K, P) on ``0, dt, ..., t_final``.
    """
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    theta = np.atleast_2d(np.asarray(theta, dtype=float))
    m, n = x0.shape
    g = theta.shape[1]
    k = round(t_final / dt)
    if k < 1 or abs(k * dt - t_final) > 1e-9 * max(1.0, t_final):
        raise ProblemValueError("dt", f"must divide t_final = {t_final} into whole steps, got {dt}")
    x = ca.SX.sym("x", n)
    p = ca.SX.sym("p", g)
    step = ca.Function("step", [x, p], [_rk4(rhs, x, p, dt)])
    trajectory = step.mapaccum("trajectory", k)          # (N, 1), (G, k) -> (N, k)
    out = ca.Function("out", [x, p], [output(x, p)])
    states = np.empty((m, k + 1, n))
    for i in range(m):  # one trajectory per call keeps the VM's working set small
        xs = np.asarray(trajectory(x0[i], np.repeat(theta[i][:, None], k, axis=1)))
        states[i, 0] = x0[i]
        states[i, 1:] = xs.T
    flat = states.reshape(-1, n).T
    reps = np.repeat(theta, k + 1, axis=0).T
    y = np.asarray(out.map(flat.shape[1])(flat, reps)).T.reshape(m, k + 1, -1)
    return states, y


def _inner(ax, ay, bx, by):
    return ax * bx + ay * by


class CasadiNamespace:
    """The array namespace of the shared model functions over CasADi symbols.

    :func:`trajopt.flows.rankine.rankine_components` needs ``where`` (CasADi's ``if_else``)
    and ``sqrt``.
    """

    sqrt = staticmethod(ca.sqrt)

    @staticmethod
    def where(condition: ca.SX, a: ca.SX | float, b: ca.SX | float) -> ca.SX:
        return ca.if_else(condition, a, b)


def _rankine(x: ca.SX, y: ca.SX, p: ca.SX) -> tuple[ca.SX, ...]:
    """Rankine flow (3.34) and its Jacobian at ``(x, y)``: the library's profile over CasADi."""
    return rankine_components(x, y, p[0], p[1], p[2], xp=CasadiNamespace)


def circle_rankine_rhs(radius: float, distance: float, *, direction: int = 1, gain: float = 0.1,
                       u_max: float = np.pi / 2, nu_max: float = np.pi / 2) -> Callable[[ca.SX, ca.SX], ca.SX]:
    """Closed-loop right-hand side in state ``(x, y, θ)`` and parameters ``(r_max, v_max, μ)``.

    Same equations as :class:`trajopt.vehicles.PlanarParticles` with
    :class:`trajopt.control.CircleFormation` (``distance`` law (3.62)) for one vehicle.
    """
    w0 = direction / radius

    def rhs(s, p):
        x, y, th = s[0], s[1], s[2]
        hx, hy = ca.cos(th), ca.sin(th)
        u, v, ux, uy, vx, vy = _rankine(x, y, p)
        wx, wy = hx + u, hy + v
        sp = ca.sqrt(wx * wx + wy * wy)
        ex, ey = wx / sp, wy / sp
        cx, cy = x - ey / w0, y + ex / w0
        absc = ca.sqrt(cx * cx + cy * cy)
        term = _inner(x, y, ex, ey) * (1 - distance / absc)
        nu = ca.fmin(ca.fmax(w0 * (sp + gain * term), -nu_max), nu_max)
        fdx, fdy = ux * wx + uy * wy, vx * wx + vy * wy
        den = sp - _inner(ex, ey, u, v)
        turn = (sp * nu - (-ey * fdx + ex * fdy)) / den
        turn = ca.fmin(ca.fmax(turn, -u_max), u_max)
        return ca.vertcat(wx, wy, turn)

    return rhs


def circle_rankine_output(s: ca.SX, p: ca.SX) -> ca.SX:
    """Flow measured at the vehicle (5.3), as (u, v)."""
    u, v, *_ = _rankine(s[0], s[1], p)
    return ca.vertcat(u, v)
