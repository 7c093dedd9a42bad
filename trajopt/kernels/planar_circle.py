"""Fused kernel: planar particles (3.12) under circle steering, with the Gramian (2.15) accumulated.

One call integrates, for every candidate formation ``b``, the ``2G`` perturbed closed loops
``Ω_b ± ε_i e_i`` of ``n`` vehicles with fixed-step RK4 and accumulates the empirical
observability Gramian of the flow parameters from the flow measured at every vehicle (5.3).
Candidates run in parallel (numba ``prange``); nothing but the ``G × G`` sums is stored.

The kernel is the compiled twin of :class:`trajopt.vehicles.PlanarParticles` with
:class:`trajopt.control.CircleFormation` (same equations: (3.6), (3.12)–(3.13), (3.49), (3.57),
(3.62), (3.71), (3.77)); the heading is carried as a unit vector ``h = e^{iθ}`` with
``ḣ = i u h`` (renormalised after every step), which keeps the inner loop free of
trigonometric functions. ``tests/test_formation_selection.py`` checks the kernel's Gramians against
the numpy engine's; ``tests/test_model_copies.py`` pins its compiled Rankine flow (``_flow``) against
:func:`trajopt.flows.rankine.rankine_components` and its closed loop (``fly_circle``) against
:class:`~trajopt.vehicles.PlanarParticles`.
"""

from __future__ import annotations

import math

import numpy as np

from trajopt.simulate import TrajectoryStatus
from trajopt.jit import njit

__all__ = ["FLOW_IDS", "circle_gramians", "fly_circle", "STATUS_OK", "STATUS_NONFINITE", "STATUS_STALLED"]

#: Flow models the kernel evaluates natively (ids read by the compiled code as constants).
FLOW_RANKINE, FLOW_UNIFORM = 0, 1
FLOW_IDS = {"rankine": FLOW_RANKINE, "uniform": FLOW_UNIFORM}
#: :class:`trajopt.simulate.TrajectoryStatus` values as plain module constants numba can read.
STATUS_OK = int(TrajectoryStatus.OK)
STATUS_NONFINITE = int(TrajectoryStatus.NONFINITE)
STATUS_STALLED = int(TrajectoryStatus.STALLED)
MODE_FREE, MODE_CENTER, MODE_DISTANCE = 0, 1, 2


@njit(cache=True, error_model="numpy")
def _prepare(flow_id, P, Q):
    """Per-trajectory constants of the flow, so the inner loop does no parameter arithmetic."""
    for j in range(P.shape[0]):
        if flow_id == FLOW_RANKINE:  # r_max², v_max/r_max, -(1+mu)/2, 1+mu, 1/r_max²
            r_max, v_max, mu = P[j, 0], P[j, 1], P[j, 2]
            Q[j, 0] = r_max * r_max
            Q[j, 1] = v_max / r_max
            Q[j, 2] = -0.5 * (1.0 + mu)
            Q[j, 3] = 1.0 + mu
            Q[j, 4] = 1.0 / (r_max * r_max)
        else:  # uniform: (u, v)
            Q[j, 0] = P[j, 0] * math.cos(P[j, 1])
            Q[j, 1] = P[j, 0] * math.sin(P[j, 1])


@njit(cache=True, inline="always", error_model="numpy")
def _flow(flow_id, x, y, Q, j):
    """Flow (u, v) and Jacobian (u_x, u_y, v_x, v_y) at (x, y) for the constants ``Q[j]``."""
    if flow_id == FLOW_RANKINE:  # (3.34): the compiled copy of trajopt.flows.rankine.rankine_components
        rho2 = x * x + y * y
        g = Q[j, 1]
        m = 0.0
        if rho2 > Q[j, 0]:
            g = g * math.exp(Q[j, 2] * math.log(rho2 * Q[j, 4]))
            m = Q[j, 3] / rho2
        gm = g * m
        return -g * y, g * x, gm * x * y, -g * (1.0 - m * y * y), g * (1.0 - m * x * x), -gm * x * y
    return Q[j, 0], Q[j, 1], 0.0, 0.0, 0.0, 0.0


@njit(cache=True, inline="always", error_model="numpy")
def _derivs(flow_id, P, j, Pd, jd, same, x, y, hx, hy, n, inv_omega0, mode, c0x, c0y, dist, gain, informed,
            u_max, nu_max, D, stage, fu, fv, cx, cy, ex, ey, sp):
    """Closed-loop derivatives of trajectory ``j``'s n vehicles into ``D[stage]``.

    The controller steers with the flow of constants ``P[j]``; the vehicles move in the flow of
    ``Pd[jd]`` (the same flow when ``same``), whose values at the vehicles go to ``fu, fv``.
    Whole arrays and indices are passed (no views) so the loop does no reference counting.
    """
    mcx = 0.0
    mcy = 0.0
    for k in range(n):
        u_, v_, ux, uy, vx_, vy_ = _flow(flow_id, x[k], y[k], P, j)
        if same:
            fu[k] = u_
            fv[k] = v_
        else:
            tu, tv, _a, _b, _c, _d = _flow(flow_id, x[k], y[k], Pd, jd)
            fu[k] = tu
            fv[k] = tv
        wx = hx[k] + u_
        wy = hy[k] + v_
        course_and_centre(k, wx, wy, x, y, hx, hy, inv_omega0, ex, ey, sp, cx, cy)
        mcx += cx[k]
        mcy += cy[k]
        # flow rate along the motion, Df·ṙ, parked in the heading slots until u is known
        fdx = ux * wx + uy * wy
        fdy = vx_ * wx + vy_ * wy
        D[stage, 2, k] = fdx
        D[stage, 3, k] = fdy
        D[stage, 0, k] = hx[k] + fu[k]
        D[stage, 1, k] = hy[k] + fv[k]
    steer_turn_rates(n, mcx, mcy, x, y, hx, hy, inv_omega0, mode, c0x, c0y, dist, gain, informed, u_max, nu_max,
                     D, stage, cx, cy, ex, ey, sp)


@njit(cache=True, inline="always", error_model="numpy")
def course_and_centre(k, wx, wy, x, y, hx, hy, inv_omega0, ex, ey, sp, cx, cy):
    """Vehicle ``k``'s course direction ``ex, ey`` and speed ``sp`` from its velocity ``(wx, wy)`` in
    the controller's flow (the heading where the speed is 0), and its circle centre (3.49)
    ``cx, cy``."""
    s = math.sqrt(wx * wx + wy * wy)
    if s > 0.0:
        inv_s = 1.0 / s
        ex[k] = wx * inv_s
        ey[k] = wy * inv_s
    else:
        ex[k] = hx[k]
        ey[k] = hy[k]
    sp[k] = s
    cx[k] = x[k] - ey[k] * inv_omega0
    cy[k] = y[k] + ex[k] * inv_omega0


@njit(cache=True, inline="always", error_model="numpy")
def steer_turn_rates(n, mcx, mcy, x, y, hx, hy, inv_omega0, mode, c0x, c0y, dist, gain, informed, u_max, nu_max,
                     D, stage, cx, cy, ex, ey, sp):
    """The circle steering law's turn rates ((3.62)/(3.71)/(3.77) through (3.6), saturated (3.13))
    into ``D[stage, 2:4]``, from the vehicles' course directions ``ex, ey``, speeds ``sp``, centres
    ``cx, cy`` (their sum ``mcx, mcy``) and the flow's rate along the motion parked in ``D[stage, 2:4]``."""
    mcx *= 1.0 / n
    mcy *= 1.0 / n
    for k in range(n):
        e1 = ex[k]
        e2 = ey[k]
        term = 0.0
        if n > 1:
            term = e1 * (cx[k] - mcx) + e2 * (cy[k] - mcy)
        if mode == MODE_CENTER:
            term += informed[k] * (e1 * (cx[k] - c0x) + e2 * (cy[k] - c0y))
        elif mode == MODE_DISTANCE:
            absc = math.sqrt(cx[k] * cx[k] + cy[k] * cy[k])
            if absc > 0.0:
                term += informed[k] * (x[k] * e1 + y[k] * e2) * (1.0 - dist / absc)
        nu = (sp[k] + gain * term) / inv_omega0
        if nu > nu_max:
            nu = nu_max
        elif nu < -nu_max:
            nu = -nu_max
        # the controller's flow at the vehicle: its course direction times speed minus heading
        den = sp[k] - (e1 * (sp[k] * e1 - hx[k]) + e2 * (sp[k] * e2 - hy[k]))
        if abs(den) < 1e-12:
            den = -1e-12 if den < 0 else 1e-12
        u = (sp[k] * nu - (-e2 * D[stage, 2, k] + e1 * D[stage, 3, k])) / den
        if u > u_max:
            u = u_max
        elif u < -u_max:
            u = -u_max
        D[stage, 2, k] = -u * hy[k]
        D[stage, 3, k] = u * hx[k]


@njit(cache=True, inline="always", error_model="numpy")
def perturbed_parameters(theta, eps, b, P):
    """Rows ``2i`` and ``2i + 1`` of ``P``: candidate ``b``'s parameters with ``± eps[b, i]`` on entry ``i``."""
    G = theta.shape[1]
    for i in range(G):
        for q in range(G):
            P[2 * i, q] = theta[b, q]
            P[2 * i + 1, q] = theta[b, q]
        P[2 * i, i] += eps[b, i]
        P[2 * i + 1, i] -= eps[b, i]


@njit(cache=True, inline="always", error_model="numpy")
def rk4_update(X, Y, HX, HY, j, x1, y1, hx1, hy1, D, dt, n):
    """Trajectory ``j``'s RK4 step from ``(x1, y1, hx1, hy1)`` with the stage derivatives ``D``
    (the heading renormalised); False when a value is not finite."""
    c6 = dt / 6.0
    finite = True
    for k in range(n):
        X[j, k] = x1[k] + c6 * (D[0, 0, k] + 2.0 * D[1, 0, k] + 2.0 * D[2, 0, k] + D[3, 0, k])
        Y[j, k] = y1[k] + c6 * (D[0, 1, k] + 2.0 * D[1, 1, k] + 2.0 * D[2, 1, k] + D[3, 1, k])
        a = hx1[k] + c6 * (D[0, 2, k] + 2.0 * D[1, 2, k] + 2.0 * D[2, 2, k] + D[3, 2, k])
        c = hy1[k] + c6 * (D[0, 3, k] + 2.0 * D[1, 3, k] + 2.0 * D[2, 3, k] + D[3, 3, k])
        nrm = math.sqrt(a * a + c * c)
        HX[j, k] = a / nrm
        HY[j, k] = c / nrm
        if not (math.isfinite(X[j, k]) and math.isfinite(Y[j, k]) and math.isfinite(nrm)):
            finite = False
    return finite


@njit(cache=True, inline="always", error_model="numpy")
def accumulate_gramian(W, b, F, wq, G, n):
    """Add the outputs' ``±`` differences at one time, weighted ``wq``, to the upper triangle of ``W[b]`` (2.15)."""
    for i in range(G):
        for q in range(i, G):
            acc = 0.0
            for m in range(2 * n):
                acc += (F[2 * i, m] - F[2 * i + 1, m]) * (F[2 * q, m] - F[2 * q + 1, m])
            W[b, i, q] += wq * acc


@njit(cache=True, inline="always", error_model="numpy")
def finish_gramian(W, b, eps, G):
    """Divide ``W[b]`` by ``4 ε_i ε_j`` (2.15) and mirror its upper triangle."""
    for i in range(G):
        for q in range(i, G):
            W[b, i, q] /= 4.0 * eps[b, i] * eps[b, q]
            W[b, q, i] = W[b, i, q]


@njit(parallel=True, cache=True, error_model="numpy")
def _circle_gramians(flow_id, theta, eps, x0, y0, hx0, hy0, radius, direction, mode, c0x, c0y, dist,
                     gain, informed, u_max, nu_max, dt, nsteps, stall_speed, stall_steps):
    B, G = theta.shape
    n = x0.shape[1]
    J = 2 * G
    W = np.zeros((B, G, G))
    status = np.full(B, STATUS_OK, np.int8)
    for b in nb.prange(B):
        inv_omega0 = direction * radius[b]
        P = np.empty((J, G))
        perturbed_parameters(theta, eps, b, P)
        Q = np.empty((J, 5))
        _prepare(flow_id, P, Q)
        X = np.empty((J, n)); Y = np.empty((J, n)); HX = np.empty((J, n)); HY = np.empty((J, n))
        for j in range(J):
            for k in range(n):
                X[j, k] = x0[b, k]; Y[j, k] = y0[b, k]; HX[j, k] = hx0[b, k]; HY[j, k] = hy0[b, k]
        F = np.empty((J, 2 * n))
        # work arrays (allocated once per candidate; passed whole, never sliced)
        D = np.empty((4, 4, n))
        x1 = np.empty(n); y1 = np.empty(n); hx1 = np.empty(n); hy1 = np.empty(n)
        xs = np.empty(n); ys = np.empty(n); hxs = np.empty(n); hys = np.empty(n)
        fu = np.empty(n); fv = np.empty(n); cx = np.empty(n); cy = np.empty(n)
        ex = np.empty(n); ey = np.empty(n); sp = np.empty(n)
        slow = np.zeros(J, np.int64)
        failed = False
        for step in range(nsteps + 1):
            wq = dt if 0 < step < nsteps else 0.5 * dt
            for j in range(J):
                for k in range(n):
                    x1[k] = X[j, k]; y1[k] = Y[j, k]; hx1[k] = HX[j, k]; hy1[k] = HY[j, k]
                _derivs(flow_id, Q, j, Q, j, True, x1, y1, hx1, hy1, n, inv_omega0, mode, c0x[b], c0y[b], dist[b],
                        gain, informed, u_max, nu_max, D, 0, fu, fv, cx, cy, ex, ey, sp)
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
                    _derivs(flow_id, Q, j, Q, j, True, xs, ys, hxs, hys, n, inv_omega0, mode, c0x[b], c0y[b], dist[b],
                            gain, informed, u_max, nu_max, D, st, fu, fv, cx, cy, ex, ey, sp)
                if not rk4_update(X, Y, HX, HY, j, x1, y1, hx1, hy1, D, dt, n):
                    status[b] = STATUS_NONFINITE
                    failed = True
            accumulate_gramian(W, b, F, wq, G, n)  # this grid point's contribution
            if failed:
                break
        finish_gramian(W, b, eps, G)
    return W, status


@njit(cache=True, error_model="numpy")
def _fly(flow_id, theta_true, theta_ctrl, x, y, hx, hy, radius, direction, mode, c0x, c0y, dist, gain, informed,
         u_max, nu_max, dt, nsteps):
    """Integrate one fleet for ``nsteps`` RK4 steps: moved by the true flow, steered with another."""
    n = x.shape[0]
    Pd = np.empty((1, theta_true.shape[0])); Pd[0, :] = theta_true
    Pc = np.empty((1, theta_ctrl.shape[0])); Pc[0, :] = theta_ctrl
    Qd = np.empty((1, 5)); Qc = np.empty((1, 5))
    _prepare(flow_id, Pd, Qd)
    _prepare(flow_id, Pc, Qc)
    inv_omega0 = direction * radius
    D = np.empty((4, 4, n))
    xs = np.empty(n); ys = np.empty(n); hxs = np.empty(n); hys = np.empty(n)
    fu = np.empty(n); fv = np.empty(n); cx = np.empty(n); cy = np.empty(n)
    ex = np.empty(n); ey = np.empty(n); sp = np.empty(n)
    X = x.copy(); Y = y.copy(); HX = hx.copy(); HY = hy.copy()
    for step in range(nsteps):
        _derivs(flow_id, Qc, 0, Qd, 0, False, X, Y, HX, HY, n, inv_omega0, mode, c0x, c0y, dist, gain, informed,
                u_max, nu_max, D, 0, fu, fv, cx, cy, ex, ey, sp)
        for st in range(1, 4):
            h = 0.5 * dt if st < 3 else dt
            for k in range(n):
                xs[k] = X[k] + h * D[st - 1, 0, k]; ys[k] = Y[k] + h * D[st - 1, 1, k]
                hxs[k] = HX[k] + h * D[st - 1, 2, k]; hys[k] = HY[k] + h * D[st - 1, 3, k]
            _derivs(flow_id, Qc, 0, Qd, 0, False, xs, ys, hxs, hys, n, inv_omega0, mode, c0x, c0y, dist, gain,
                    informed, u_max, nu_max, D, st, fu, fv, cx, cy, ex, ey, sp)
        c6 = dt / 6.0
        for k in range(n):
            X[k] += c6 * (D[0, 0, k] + 2.0 * D[1, 0, k] + 2.0 * D[2, 0, k] + D[3, 0, k])
            Y[k] += c6 * (D[0, 1, k] + 2.0 * D[1, 1, k] + 2.0 * D[2, 1, k] + D[3, 1, k])
            a = HX[k] + c6 * (D[0, 2, k] + 2.0 * D[1, 2, k] + 2.0 * D[2, 2, k] + D[3, 2, k])
            c = HY[k] + c6 * (D[0, 3, k] + 2.0 * D[1, 3, k] + 2.0 * D[2, 3, k] + D[3, 3, k])
            nrm = math.sqrt(a * a + c * c)
            HX[k] = a / nrm
            HY[k] = c / nrm
    return X, Y, HX, HY


@njit(cache=True, error_model="numpy")
def fly_headings(flow_id, theta_true, theta_ctrl, x, y, heading, radius, direction, mode, c0x, c0y, dist, gain,
                 informed, u_max, nu_max, dt, nsteps):
    """:func:`_fly` from headings θ, not unit vectors: ``h = (cos θ, sin θ)`` in, ``θ = atan2(h_y, h_x)`` out.

    Compiled, so :func:`fly_circle` and compiled loops that fly a fleet between measurements
    (:mod:`trajopt.adaptive.interval`) convert the headings with the same functions.
    """
    n = heading.shape[0]
    hx = np.empty(n)
    hy = np.empty(n)
    for k in range(n):
        hx[k] = math.cos(heading[k])
        hy[k] = math.sin(heading[k])
    X, Y, HX, HY = _fly(flow_id, theta_true, theta_ctrl, x, y, hx, hy, radius, direction, mode, c0x, c0y, dist,
                        gain, informed, u_max, nu_max, dt, nsteps)
    th = np.empty(n)
    for k in range(n):
        th[k] = math.atan2(HY[k], HX[k])
    return X, Y, th


def fly_circle(flow_model: str, theta_true: np.ndarray, theta_control: np.ndarray, r: np.ndarray,
               heading: np.ndarray, radius: float, *, center: complex | None = None, distance: float | None = None,
               direction: int = 1, gain: float = 0.1, informed: np.ndarray | None = None,
               u_max: float = np.pi / 2, nu_max: float = np.pi / 2, dt: float = 0.1, nsteps: int = 10
               ) -> tuple[np.ndarray, np.ndarray]:
    """Fly one fleet under circle steering: moved by the flow ``theta_true``, steered with ``theta_control``.

    The compiled twin of :class:`trajopt.vehicles.PlanarParticles` with ``control_flow`` set
    (the adaptive mission's closed loop: the controller uses the estimated flow (Table 1, step 2)).

    Returns
    -------
    (r, heading) : complex positions (n,) and headings θ (n,) after ``nsteps`` RK4 steps.
    """
    r = np.asarray(r, dtype=complex).ravel()
    heading = _plain(np.asarray(heading, dtype=float).ravel())
    n = r.size
    if center is not None:
        mode, c0x, c0y, dist = MODE_CENTER, float(np.real(center)), float(np.imag(center)), 0.0
    elif distance is not None:
        mode, c0x, c0y, dist = MODE_DISTANCE, 0.0, 0.0, float(distance)
    else:
        mode, c0x, c0y, dist = MODE_FREE, 0.0, 0.0, 0.0
    inf = np.ones(n) if informed is None else np.asarray(informed, dtype=float)
    X, Y, th = fly_headings(FLOW_IDS[flow_model], _plain(theta_true), _plain(theta_control), _plain(r.real),
                            _plain(r.imag), _plain(heading), float(radius), float(direction), mode, c0x, c0y,
                            dist, float(gain), inf, float(u_max), float(nu_max), float(dt), int(nsteps))
    return X + 1j * Y, th


def _plain(a) -> np.ndarray:
    """``a`` as a C-contiguous, writable float array: numba compiles a kernel once per argument
    type, and a read-only view (``np.broadcast_to`` of an array already of the right shape) is a
    type of its own, which would compile the whole kernel again."""
    return np.require(a, dtype=float if not np.iscomplexobj(a) else complex, requirements=("C", "W", "A"))


def kernel_inputs(flow_model, theta, eps, r0, heading0, radius, *, center, distance, direction, gain, informed,
                  u_max, nu_max, dt, nsteps, stall_speed, stall_time) -> tuple:
    """The compiled Gramian kernels' positional arguments, contiguous and typed, from the
    ``circle_gramians`` keywords (shared by this kernel and the lane-parallel one)."""
    theta = _plain(theta)
    b, g = theta.shape
    eps = _plain(np.broadcast_to(eps, (b, g)))
    r0 = np.asarray(r0, dtype=complex).reshape(b, -1)
    n = r0.shape[1]
    h0 = np.exp(1j * np.asarray(heading0, dtype=float).reshape(b, n))
    radius = _plain(np.broadcast_to(radius, (b,)))
    if center is not None:
        mode = MODE_CENTER
        c = np.broadcast_to(np.asarray(center, dtype=complex), (b,))
        c0x, c0y, dist = _plain(c.real), _plain(c.imag), np.zeros(b)
    elif distance is not None:
        mode = MODE_DISTANCE
        c0x, c0y = np.zeros(b), np.zeros(b)
        dist = _plain(np.broadcast_to(distance, (b,)))
    else:
        mode, c0x, c0y, dist = MODE_FREE, np.zeros(b), np.zeros(b), np.zeros(b)
    inf = np.ones(n) if informed is None else _plain(informed)
    stall_steps = np.iinfo(np.int64).max if not np.isfinite(stall_time) else max(1, int(round(stall_time / dt)))
    return (-1 if flow_model is None else FLOW_IDS[flow_model], theta, eps,
            _plain(r0.real), _plain(r0.imag), _plain(h0.real), _plain(h0.imag),
            radius, float(direction), mode, c0x, c0y, dist, float(gain), inf,
            float(u_max), float(nu_max), float(dt), int(nsteps), float(stall_speed), stall_steps)


def circle_gramians(
    flow_model: str,
    theta: np.ndarray,
    eps: np.ndarray,
    r0: np.ndarray,
    heading0: np.ndarray,
    radius: np.ndarray,
    *,
    center: np.ndarray | None = None,
    distance: np.ndarray | None = None,
    direction: int = 1,
    gain: float = 0.1,
    informed: np.ndarray | None = None,
    u_max: float = np.pi / 2,
    nu_max: float = np.pi / 2,
    dt: float = 0.1,
    nsteps: int = 1500,
    stall_speed: float = 1e-3,
    stall_time: float = np.inf,
) -> tuple[np.ndarray, np.ndarray]:
    """Empirical Gramians (2.15) of the flow parameters for a batch of circle formations.

    Parameters
    ----------
    flow_model : {"rankine", "uniform"}
        Flow evaluated natively by the kernel.
    theta, eps : ndarray, shape (B, G)
        Nominal flow parameters and perturbation sizes per candidate.
    r0 : complex ndarray, shape (B, n)
        Initial positions. ``heading0`` (B, n): initial flow-relative headings θ (rad).
    radius : ndarray, shape (B,)
        Circle radius per candidate.
    center : complex ndarray (B,), optional
        Prescribed centres (3.71); or ``distance`` (B,) for (3.77); neither: consensus only.
    dt, nsteps : float, int
        RK4 step and number of steps (horizon ``dt · nsteps``).

    Returns
    -------
    (W, status) : Gramians of shape (B, G, G) and status codes (B,) (0 ok, 1 non-finite,
        3 stalled: a vehicle slower than ``stall_speed`` for ``stall_time``).
    """
    return _circle_gramians(*kernel_inputs(
        flow_model, theta, eps, r0, heading0, radius, center=center, distance=distance, direction=direction,
        gain=gain, informed=informed, u_max=u_max, nu_max=nu_max, dt=dt, nsteps=nsteps, stall_speed=stall_speed,
        stall_time=stall_time))
