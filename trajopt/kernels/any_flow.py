"""Compiled circle-formation Gramians for any flow that gives a scalar velocity function.

The kernels of :mod:`trajopt.kernels.planar_circle` know the Rankine and uniform flows. A flow
class that also defines

    @staticmethod
    def scalar_velocity(x, y, t, p):   # -> (u, v); p: the parameter vector, t: time
        ...

written with scalar arithmetic and :mod:`math` (what numba compiles), and optionally
``scalar_jacobian(x, y, t, p) -> (u_x, u_y, v_x, v_y)``, is scored here by the same closed loop
(planar particles (3.12) under circle steering (3.62)/(3.71)/(3.77), RK4, the Gramian (2.15) of
the flow measured at the vehicles (5.3)) compiled once per flow class. Without
``scalar_jacobian`` the Jacobian is the central difference :class:`~trajopt.flows.base.Flow`
takes (step ``1e-5·max(1, |z|)``); a time-varying flow's ``∂f/∂t`` is its central difference in
time (step ``1e-5·max(1, |t|)``), so the steering law uses ``ḟ = Df·ż + ∂f/∂t`` as the numpy
engine does.

:func:`compiled_flow` says whether a flow has such a path and, when it does not, why (no
``scalar_velocity``, or numba could not compile it). :func:`compiled_flight` gives the same
class's flight of one fleet moved by the flow at one parameter vector and steered with it at
another (the adaptive mission's closed loop, Table 1 step 2), the twin of
:func:`~trajopt.kernels.planar_circle.fly_circle`.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any

import numpy as np

from trajopt.kernels.planar_circle import (MODE_DISTANCE, STATUS_NONFINITE, STATUS_OK, STATUS_STALLED,
                                           accumulate_gramian, course_and_centre, finish_gramian, perturbed_parameters,
                                           rk4_update, steer_turn_rates)

__all__ = ["compiled_flow", "compiled_flight", "any_flow_gramians"]

_KERNELS: dict[type, Any] = {}
_FLIGHTS: dict[type, Any] = {}
_REASONS: dict[type, str] = {}
_LOCK = threading.Lock()


def _build(cls: type) -> tuple[Any, Any]:
    """The compiled Gramian kernel and flight of flow class ``cls`` (numba closes over its scalar functions)."""
    import numba as nb

    velocity = nb.njit(cache=False, error_model="numpy")(cls.scalar_velocity)
    own_jacobian = getattr(cls, "scalar_jacobian", None)
    jacobian_fn = nb.njit(cache=False, error_model="numpy")(own_jacobian) if own_jacobian is not None else None
    time_varying = bool(getattr(cls, "time_varying", False))

    if jacobian_fn is not None:
        @nb.njit(inline="always", error_model="numpy")
        def jac(x, y, t, p):
            return jacobian_fn(x, y, t, p)
    else:
        @nb.njit(inline="always", error_model="numpy")
        def jac(x, y, t, p):
            h = 1e-5 * max(1.0, math.hypot(x, y))
            u1, v1 = velocity(x + h, y, t, p)
            u0, v0 = velocity(x - h, y, t, p)
            u3, v3 = velocity(x, y + h, t, p)
            u2, v2 = velocity(x, y - h, t, p)
            return (u1 - u0) / (2 * h), (u3 - u2) / (2 * h), (v1 - v0) / (2 * h), (v3 - v2) / (2 * h)

    @nb.njit(inline="always", error_model="numpy")
    def rate_t(x, y, t, p):
        if not time_varying:
            return 0.0, 0.0
        h = 1e-5 * max(1.0, abs(t))
        u1, v1 = velocity(x, y, t + h, p)
        u0, v0 = velocity(x, y, t - h, p)
        return (u1 - u0) / (2 * h), (v1 - v0) / (2 * h)

    @nb.njit(error_model="numpy")
    def derivs(p, t, x, y, hx, hy, n, inv_omega0, mode, c0x, c0y, dist, gain, informed, u_max, nu_max,
               D, stage, fu, fv, cx, cy, ex, ey, sp):
        mcx = 0.0
        mcy = 0.0
        for k in range(n):
            u_, v_ = velocity(x[k], y[k], t, p)
            ux, uy, vx_, vy_ = jac(x[k], y[k], t, p)
            ut, vt = rate_t(x[k], y[k], t, p)
            fu[k] = u_
            fv[k] = v_
            wx = hx[k] + u_
            wy = hy[k] + v_
            # planar_circle.course_and_centre written out: called from this per-class closure it
            # costs 30 % of the map (user_flow_map 12.4 s against 9.3 s in the same run)
            s = math.sqrt(wx * wx + wy * wy)
            if s > 0.0:
                ex[k] = wx / s
                ey[k] = wy / s
            else:
                ex[k] = hx[k]
                ey[k] = hy[k]
            sp[k] = s
            cx[k] = x[k] - ey[k] * inv_omega0
            cy[k] = y[k] + ex[k] * inv_omega0
            mcx += cx[k]
            mcy += cy[k]
            D[stage, 2, k] = ux * wx + uy * wy + ut  # ḟ = Df·ż + ∂f/∂t, parked until u is known
            D[stage, 3, k] = vx_ * wx + vy_ * wy + vt
            D[stage, 0, k] = wx
            D[stage, 1, k] = wy
        steer_turn_rates(n, mcx, mcy, x, y, hx, hy, inv_omega0, mode, c0x, c0y, dist, gain, informed, u_max,
                         nu_max, D, stage, cx, cy, ex, ey, sp)

    @nb.njit(error_model="numpy")
    def derivs_steered(pc, pd, t, x, y, hx, hy, n, inv_omega0, mode, c0x, c0y, dist, gain, informed, u_max, nu_max,
                       D, stage, cx, cy, ex, ey, sp):
        """:func:`derivs` with the controller steering by the flow at ``pc``, the vehicles moved by it at ``pd``."""
        mcx = 0.0
        mcy = 0.0
        for k in range(n):
            u_, v_ = velocity(x[k], y[k], t, pc)
            ux, uy, vx_, vy_ = jac(x[k], y[k], t, pc)
            ut, vt = rate_t(x[k], y[k], t, pc)
            du, dv = velocity(x[k], y[k], t, pd)
            wx = hx[k] + u_
            wy = hy[k] + v_
            course_and_centre(k, wx, wy, x, y, hx, hy, inv_omega0, ex, ey, sp, cx, cy)
            mcx += cx[k]
            mcy += cy[k]
            D[stage, 2, k] = ux * wx + uy * wy + ut  # the controller's ḟ along its belief of the motion
            D[stage, 3, k] = vx_ * wx + vy_ * wy + vt
            D[stage, 0, k] = hx[k] + du  # the motion in the true flow
            D[stage, 1, k] = hy[k] + dv
        steer_turn_rates(n, mcx, mcy, x, y, hx, hy, inv_omega0, mode, c0x, c0y, dist, gain, informed, u_max,
                         nu_max, D, stage, cx, cy, ex, ey, sp)

    @nb.njit(error_model="numpy")
    def fly(theta_true, theta_ctrl, x, y, heading, radius, direction, mode, c0x, c0y, dist, gain, informed, u_max,
            nu_max, dt, nsteps):
        n = x.shape[0]
        inv_omega0 = direction * radius
        X = np.empty((1, n)); Y = np.empty((1, n)); HX = np.empty((1, n)); HY = np.empty((1, n))
        for k in range(n):
            X[0, k] = x[k]; Y[0, k] = y[k]; HX[0, k] = math.cos(heading[k]); HY[0, k] = math.sin(heading[k])
        D = np.empty((4, 4, n))
        x1 = np.empty(n); y1 = np.empty(n); hx1 = np.empty(n); hy1 = np.empty(n)
        xs = np.empty(n); ys = np.empty(n); hxs = np.empty(n); hys = np.empty(n)
        cx = np.empty(n); cy = np.empty(n); ex = np.empty(n); ey = np.empty(n); sp = np.empty(n)
        for step in range(nsteps):
            t = step * dt
            for k in range(n):
                x1[k] = X[0, k]; y1[k] = Y[0, k]; hx1[k] = HX[0, k]; hy1[k] = HY[0, k]
            derivs_steered(theta_ctrl, theta_true, t, x1, y1, hx1, hy1, n, inv_omega0, mode, c0x, c0y, dist, gain,
                           informed, u_max, nu_max, D, 0, cx, cy, ex, ey, sp)
            for st in range(1, 4):
                h = 0.5 * dt if st < 3 else dt
                for k in range(n):
                    xs[k] = x1[k] + h * D[st - 1, 0, k]; ys[k] = y1[k] + h * D[st - 1, 1, k]
                    hxs[k] = hx1[k] + h * D[st - 1, 2, k]; hys[k] = hy1[k] + h * D[st - 1, 3, k]
                derivs_steered(theta_ctrl, theta_true, t + h, xs, ys, hxs, hys, n, inv_omega0, mode, c0x, c0y, dist,
                               gain, informed, u_max, nu_max, D, st, cx, cy, ex, ey, sp)
            if not rk4_update(X, Y, HX, HY, 0, x1, y1, hx1, hy1, D, dt, n):
                break
        th = np.empty(n)
        for k in range(n):
            th[k] = math.atan2(HY[0, k], HX[0, k])
        return X[0], Y[0], th

    @nb.njit(parallel=True, error_model="numpy")
    def gramians(theta, eps, x0, y0, hx0, hy0, radius, direction, mode, c0x, c0y, dist, gain, informed,
                 u_max, nu_max, dt, nsteps, stall_speed, stall_steps):
        B, G = theta.shape
        n = x0.shape[1]
        J = 2 * G
        W = np.zeros((B, G, G))
        status = np.full(B, STATUS_OK, np.int8)
        for b in nb.prange(B):
            inv_omega0 = direction * radius[b]
            P = np.empty((J, G))
            perturbed_parameters(theta, eps, b, P)
            X = np.empty((J, n)); Y = np.empty((J, n)); HX = np.empty((J, n)); HY = np.empty((J, n))
            for j in range(J):
                for k in range(n):
                    X[j, k] = x0[b, k]; Y[j, k] = y0[b, k]; HX[j, k] = hx0[b, k]; HY[j, k] = hy0[b, k]
            F = np.empty((J, 2 * n))
            D = np.empty((4, 4, n))
            x1 = np.empty(n); y1 = np.empty(n); hx1 = np.empty(n); hy1 = np.empty(n)
            xs = np.empty(n); ys = np.empty(n); hxs = np.empty(n); hys = np.empty(n)
            fu = np.empty(n); fv = np.empty(n); cx = np.empty(n); cy = np.empty(n)
            ex = np.empty(n); ey = np.empty(n); sp = np.empty(n)
            slow = np.zeros(J, np.int64)
            failed = False
            for step in range(nsteps + 1):
                t = step * dt
                wq = dt if 0 < step < nsteps else 0.5 * dt
                for j in range(J):
                    p = P[j]
                    for k in range(n):
                        x1[k] = X[j, k]; y1[k] = Y[j, k]; hx1[k] = HX[j, k]; hy1[k] = HY[j, k]
                    derivs(p, t, x1, y1, hx1, hy1, n, inv_omega0, mode, c0x[b], c0y[b], dist[b], gain, informed,
                           u_max, nu_max, D, 0, fu, fv, cx, cy, ex, ey, sp)
                    any_slow = False
                    for k in range(n):
                        F[j, k] = fu[k]
                        F[j, n + k] = fv[k]
                        if sp[k] < stall_speed:
                            any_slow = True
                    slow[j] = slow[j] + 1 if any_slow else 0
                    if slow[j] >= stall_steps:
                        status[b] = STATUS_STALLED
                        failed = True
                    if step == nsteps:
                        continue
                    for st in range(1, 4):
                        h = 0.5 * dt if st < 3 else dt
                        for k in range(n):
                            xs[k] = x1[k] + h * D[st - 1, 0, k]; ys[k] = y1[k] + h * D[st - 1, 1, k]
                            hxs[k] = hx1[k] + h * D[st - 1, 2, k]; hys[k] = hy1[k] + h * D[st - 1, 3, k]
                        derivs(p, t + h, xs, ys, hxs, hys, n, inv_omega0, mode, c0x[b], c0y[b], dist[b], gain,
                               informed, u_max, nu_max, D, st, fu, fv, cx, cy, ex, ey, sp)
                    if not rk4_update(X, Y, HX, HY, j, x1, y1, hx1, hy1, D, dt, n):
                        status[b] = STATUS_NONFINITE
                        failed = True
                accumulate_gramian(W, b, F, wq, G, n)
                if failed:
                    break
            finish_gramian(W, b, eps, G)
        return W, status

    return gramians, fly


def compiled_flow(flow: Any) -> tuple[Callable[..., Any] | None, str]:
    """The compiled kernel for ``flow``'s class, or None and the reason there is none.

    Compiling happens once per class and process (a few seconds); a class whose
    ``scalar_velocity`` numba cannot compile is remembered with numba's first line of error.
    """
    cls = type(flow)
    if getattr(cls, "scalar_velocity", None) is None:
        return None, f"{cls.__qualname__} defines no scalar_velocity(x, y, t, p)"
    with _LOCK:
        if cls in _KERNELS:
            return _KERNELS[cls], ""
        if cls in _REASONS:
            return None, _REASONS[cls]
        kernel, flight = _build(cls)
        try:  # compile now, on a tiny case, so a flow numba cannot type is found before the solve
            theta = np.asarray(flow.params, dtype=float)[None]
            one = np.ones((1, 1))
            kernel(theta, np.maximum(np.abs(theta) * 0.1, 0.1), 30.0 * one, 0.0 * one, one, 0.0 * one, np.ones(1),
                   1.0, MODE_DISTANCE, np.zeros(1), np.zeros(1), np.full(1, 30.0), 0.1, np.ones(1), math.pi / 2,
                   math.pi / 2, 0.1, 1, 1e-3, np.iinfo(np.int64).max)
        except Exception as exc:  # numba's typing errors: the flow stays on the numpy engine
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            _REASONS[cls] = f"numba could not compile {cls.__qualname__}.scalar_velocity: {first}"
            return None, _REASONS[cls]
        _KERNELS[cls] = kernel
        _FLIGHTS[cls] = flight
        return kernel, ""


def compiled_flight(flow: Any) -> Callable[..., Any] | None:
    """The compiled flight of ``flow``'s class, or None when the class has no compiled path.

    ``fly(theta_true, theta_ctrl, x, y, heading, radius, direction, mode, c0x, c0y, dist, gain,
    informed, u_max, nu_max, dt, nsteps) -> (x, y, heading)``: ``nsteps`` RK4 steps of the fleet
    (3.12) moved by the flow at ``theta_true`` and steered (3.62)/(3.71)/(3.77) through (3.6) with
    the flow at ``theta_ctrl``, headings θ in and out (integrated as unit vectors, as the Gramian
    kernel does). A steady flow's flight (time starts at 0 in every call).
    """
    kernel, _ = compiled_flow(flow)
    return None if kernel is None else _FLIGHTS[type(flow)]


def any_flow_gramians(kernel: Callable[..., Any], inputs: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Run ``kernel`` on the arguments :func:`trajopt.kernels.planar_circle.kernel_inputs` made
    (without its leading flow id)."""
    return kernel(*inputs[1:])
