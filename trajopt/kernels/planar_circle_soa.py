"""Lane-parallel (structure-of-arrays) twin of :func:`trajopt.kernels.planar_circle.circle_gramians`.

The same closed loop ((3.6), (3.12)–(3.13), (3.49), (3.57), (3.62), (3.71), (3.77)) and the same
empirical Gramian (2.15) as :mod:`trajopt.kernels.planar_circle`, laid out so LLVM vectorises it:
a chunk of candidates' ``2G`` perturbed trajectories are *lanes* of contiguous arrays, every
stage of RK4 is a handful of branch-free loops over the lanes, and the Rankine power law
``(ρ²/r_max²)^{−(1+μ)/2}`` (3.34) is evaluated with the vectorisable ``log2``/``exp2`` of
:mod:`trajopt.kernels.fastmath` (within 16 ulp of ``numpy.power`` on the map's range) instead of
scalar ``exp``/``log`` calls. Chunks of candidates run in parallel (numba ``prange``).

LLVM vectorises a lane loop only when it can check at run time that the arrays it touches do
not overlap, and gives up when a loop stores to too many of them: the general ``n``-vehicle
right-hand side (flow pass, then the consensus mean, then steering) keeps its flow pass scalar
for that reason; the one-vehicle Rankine case (the Fig 5.4/5.6 maps) has its own fused loop,
:func:`_rhs_single`, which stores seven arrays and vectorises (4 doubles a lane with the
AVX-512 machine's default 256-bit preference).

``tests/test_fast_kernel.py`` pins this kernel to the reference kernel of
:mod:`trajopt.kernels.planar_circle` (Gramians, statuses) on a sample of candidates.

Status handling differs from the reference only in precedence: when, in the same step, one
trajectory of a candidate stalls and another becomes non-finite, this kernel reports
non-finite (the reference reports whichever of its trajectories came last). Either way the
candidate is frozen at that step, like the reference.
"""

from __future__ import annotations

import math

import numpy as np

from trajopt.kernels.fastmath import pow_core
from trajopt.kernels.planar_circle_split import circle_gramians_split, ground_velocity
from trajopt.kernels.planar_circle import (
    FLOW_RANKINE, MODE_CENTER, MODE_DISTANCE, STATUS_NONFINITE, STATUS_OK, STATUS_STALLED, kernel_inputs,
)
from trajopt.jit import load_numba, njit

__all__ = ["circle_gramians_soa", "balanced_chunk", "DEFAULT_CHUNK"]

#: candidates per lane block: 64 × 2G = 384 lanes for G = 3 (work arrays ~100 kB, in L2). Measured on
#: the Fig 5.6 map against chunk = 16 / 48 / 96 / 128 in one process: 64 was fastest (16 is 1.5× slower,
#: paying the per-stage call overhead; 96–128 are within noise of 64).
DEFAULT_CHUNK = 64
#: floating-point contraction (FMA) only: NaN/inf semantics stay IEEE, so the non-finite checks hold.
FASTMATH = {"contract"}


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _rhs_single(L, q0, q1, q2, q3, q4, io, iio, c0x, c0y, dl, mode, gain, inf_k, u_max, nu_max,
                x, y, hx, hy, dx, dy, dhx, dhy, fu, fv, sp, zb, pw, mb, eb, sb):
    """:func:`_rhs` for one vehicle in the Rankine flow: flow and steering fused in one lane loop."""
    for l in range(L):
        xx = x[l]
        yy = y[l]
        zq = (xx * xx + yy * yy) * q4[l]
        zb[l] = zq if zq > 1.0 else 1.0
    pow_core(zb, q2, pw, mb, eb, sb, L)
    sc = sb.view(np.float64)
    for l in range(L):
        xx = x[l]
        yy = y[l]
        rho2 = xx * xx + yy * yy
        out = rho2 > q0[l]
        pl = pw[l] * sc[l]
        ml = q3[l] / rho2
        g = q1[l] * (pl if out else 1.0)
        m = ml if out else 0.0
        gm = g * m
        u_ = -g * yy
        v_ = g * xx
        ux = gm * xx * yy
        uy = -g * (1.0 - m * yy * yy)
        vx_ = g * (1.0 - m * xx * xx)
        vy_ = -ux
        hxx = hx[l]
        hyy = hy[l]
        wx, wy, s, e1, e2 = ground_velocity(hxx, hyy, u_, v_)
        fu[l] = u_
        fv[l] = v_
        sp[l] = s
        dx[l] = wx
        dy[l] = wy
        ccx = xx - e2 * io[l]
        ccy = yy + e1 * io[l]
        term = 0.0
        if mode == MODE_CENTER:
            term = inf_k * (e1 * (ccx - c0x[l]) + e2 * (ccy - c0y[l]))
        elif mode == MODE_DISTANCE:
            absc = math.sqrt(ccx * ccx + ccy * ccy)
            ok = absc > 0.0
            ratio = dl[l] / (absc if ok else 1.0)
            term = inf_k * (xx * e1 + yy * e2) * (1.0 - ratio) if ok else 0.0
        nu = (s + gain * term) * iio[l]
        nu = nu_max if nu > nu_max else (-nu_max if nu < -nu_max else nu)
        den = s - (e1 * (s * e1 - hxx) + e2 * (s * e2 - hyy))
        small = abs(den) < 1e-12
        den = (-1e-12 if den < 0 else 1e-12) if small else den
        u = (s * nu - (-e2 * (ux * wx + uy * wy) + e1 * (vx_ * wx + vy_ * wy))) / den
        u = u_max if u > u_max else (-u_max if u < -u_max else u)
        dhx[l] = -u * hyy
        dhy[l] = u * hxx


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _rhs(flow_id, L, n, q0, q1, q2, q3, q4, io, iio, c0x, c0y, dl, mode, gain, informed, u_max, nu_max,
         x, y, hx, hy, dx, dy, dhx, dhy, fu, fv, sp, ex, ey, cx, cy, fdx, fdy, zb, pw, mb, eb, sb, mcx, mcy):
    """Closed-loop derivatives of all lanes; arrays are flat ``(n·L)`` with vehicle ``k`` at ``k·L``.

    Writes the state derivative to ``dx, dy, dhx, dhy`` and the flow at the vehicles (the
    outputs (5.3)) to ``fu, fv``.
    """
    if n == 1 and flow_id == FLOW_RANKINE:
        _rhs_single(L, q0, q1, q2, q3, q4, io, iio, c0x, c0y, dl, mode, gain, informed[0], u_max, nu_max,
                    x, y, hx, hy, dx, dy, dhx, dhy, fu, fv, sp, zb, pw, mb, eb, sb)
        return
    for l in range(L):
        mcx[l] = 0.0
        mcy[l] = 0.0
    for k in range(n):
        o = k * L
        if flow_id == FLOW_RANKINE:
            for l in range(L):
                xx = x[o + l]
                yy = y[o + l]
                zq = (xx * xx + yy * yy) * q4[l]
                zb[l] = zq if zq > 1.0 else 1.0
            pow_core(zb, q2, pw, mb, eb, sb, L)
            sc = sb.view(np.float64)
            for l in range(L):
                xx = x[o + l]
                yy = y[o + l]
                rho2 = xx * xx + yy * yy
                out = rho2 > q0[l]
                pl = pw[l] * sc[l]  # loads outside the select, so the loop if-converts
                ml = q3[l] / rho2
                g = q1[l] * (pl if out else 1.0)
                m = ml if out else 0.0
                gm = g * m
                # the flow and its Jacobian first (ex, ey, cx hold ux, uy, vx until the loop below):
                # two loops that each store few arrays vectorise where one fused loop did not
                fu[o + l] = -g * yy
                fv[o + l] = g * xx
                ex[o + l] = gm * xx * yy
                ey[o + l] = -g * (1.0 - m * yy * yy)
                cx[o + l] = g * (1.0 - m * xx * xx)
        else:  # uniform flow (q0, q1): no Jacobian
            for l in range(L):
                fu[o + l] = q0[l]
                fv[o + l] = q1[l]
                ex[o + l] = 0.0
                ey[o + l] = 0.0
                cx[o + l] = 0.0
        for l in range(L):
            xx = x[o + l]
            yy = y[o + l]
            u_ = fu[o + l]
            v_ = fv[o + l]
            ux = ex[o + l]
            uy = ey[o + l]
            vx_ = cx[o + l]
            vy_ = -ux
            wx, wy, s, e1, e2 = ground_velocity(hx[o + l], hy[o + l], u_, v_)
            fdx[o + l] = ux * wx + uy * wy
            fdy[o + l] = vx_ * wx + vy_ * wy
            ex[o + l] = e1
            ey[o + l] = e2
            sp[o + l] = s
            cx[o + l] = xx - e2 * io[l]
            cy[o + l] = yy + e1 * io[l]
            dx[o + l] = wx
            dy[o + l] = wy
        for l in range(L):
            mcx[l] += cx[o + l]
            mcy[l] += cy[o + l]
    inv_n = 1.0 / n
    consensus = 1.0 if n > 1 else 0.0
    for k in range(n):
        o = k * L
        inf_k = informed[k]
        for l in range(L):
            e1 = ex[o + l]
            e2 = ey[o + l]
            ccx = cx[o + l]
            ccy = cy[o + l]
            s = sp[o + l]
            term = consensus * (e1 * (ccx - mcx[l] * inv_n) + e2 * (ccy - mcy[l] * inv_n))
            if mode == MODE_CENTER:
                term += inf_k * (e1 * (ccx - c0x[l]) + e2 * (ccy - c0y[l]))
            elif mode == MODE_DISTANCE:
                absc = math.sqrt(ccx * ccx + ccy * ccy)
                ok = absc > 0.0
                term += inf_k * (x[o + l] * e1 + y[o + l] * e2) * (1.0 - dl[l] / (absc if ok else 1.0)) if ok else 0.0
            nu = (s + gain * term) * iio[l]
            nu = nu_max if nu > nu_max else (-nu_max if nu < -nu_max else nu)
            hxx = hx[o + l]
            hyy = hy[o + l]
            den = s - (e1 * (s * e1 - hxx) + e2 * (s * e2 - hyy))
            small = abs(den) < 1e-12
            den = (-1e-12 if den < 0 else 1e-12) if small else den
            u = (s * nu - (-e2 * fdx[o + l] + e1 * fdy[o + l])) / den
            u = u_max if u > u_max else (-u_max if u < -u_max else u)
            dhx[o + l] = -u * hyy
            dhy[o + l] = u * hxx


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _run_chunk(b0, chunk, flow_id, theta, eps, x0, y0, hx0, hy0, radius, direction, mode, c0x, c0y, dist,
               gain, informed, u_max, nu_max, dt, nsteps, stall_speed, stall_steps, W, status):
    """Integrate candidates ``b0 .. b0 + chunk − 1`` as lanes; accumulate their Gramians into ``W``."""
    B, G = theta.shape
    n = x0.shape[1]
    J = 2 * G
    if True:
        nbk = min(B, b0 + chunk) - b0
        L = nbk * J
        NL = n * L
        q0 = np.empty(L); q1 = np.empty(L); q2 = np.empty(L); q3 = np.empty(L); q4 = np.empty(L)
        io = np.empty(L); iio = np.empty(L); cxl = np.empty(L); cyl = np.empty(L); dl = np.empty(L)
        X = np.empty(NL); Y = np.empty(NL); HX = np.empty(NL); HY = np.empty(NL)
        p = np.empty(G)
        for cb in range(nbk):
            b = b0 + cb
            for j in range(J):
                lane = cb * J + j
                for q in range(G):
                    p[q] = theta[b, q]
                i = j // 2
                p[i] += eps[b, i] if j % 2 == 0 else -eps[b, i]
                if flow_id == FLOW_RANKINE:  # r_max², v_max/r_max, -(1+mu)/2, 1+mu, 1/r_max²
                    q0[lane] = p[0] * p[0]
                    q1[lane] = p[1] / p[0]
                    q2[lane] = -0.5 * (1.0 + p[2])
                    q3[lane] = 1.0 + p[2]
                    q4[lane] = 1.0 / (p[0] * p[0])
                else:
                    q0[lane] = p[0] * math.cos(p[1])
                    q1[lane] = p[0] * math.sin(p[1])
                    q2[lane] = 0.0; q3[lane] = 0.0; q4[lane] = 0.0
                io[lane] = direction * radius[b]
                iio[lane] = 1.0 / io[lane]
                cxl[lane] = c0x[b]; cyl[lane] = c0y[b]; dl[lane] = dist[b]
                for k in range(n):
                    X[k * L + lane] = x0[b, k]; Y[k * L + lane] = y0[b, k]
                    HX[k * L + lane] = hx0[b, k]; HY[k * L + lane] = hy0[b, k]
        XS = np.empty(NL); YS = np.empty(NL); HXS = np.empty(NL); HYS = np.empty(NL)
        KX = np.empty(NL); KY = np.empty(NL); KHX = np.empty(NL); KHY = np.empty(NL)
        DX = np.empty(NL); DY = np.empty(NL); DHX = np.empty(NL); DHY = np.empty(NL)
        FU = np.empty(NL); FV = np.empty(NL); fu = np.empty(NL); fv = np.empty(NL)
        SP = np.empty(NL); ex = np.empty(NL); ey = np.empty(NL); cx = np.empty(NL); cy = np.empty(NL)
        fdx = np.empty(NL); fdy = np.empty(NL)
        zb = np.empty(L); pw = np.empty(L); mb = np.empty(L, np.int64); eb = np.empty(L); sb = np.empty(L, np.int64)
        mcx = np.empty(L); mcy = np.empty(L)
        bad = np.zeros(L, np.bool_)
        slow = np.zeros(L, np.int64)
        alive = np.ones(nbk, np.bool_)
        n_alive = nbk
        half = 0.5 * dt
        c6 = dt / 6.0
        for step in range(nsteps + 1):
            wq = dt if 0 < step < nsteps else 0.5 * dt
            _rhs(flow_id, L, n, q0, q1, q2, q3, q4, io, iio, cxl, cyl, dl, mode, gain, informed, u_max, nu_max,
                 X, Y, HX, HY, DX, DY, DHX, DHY, FU, FV, SP, ex, ey, cx, cy, fdx, fdy, zb, pw, mb, eb, sb, mcx, mcy)
            for l in range(L):
                any_slow = False
                for k in range(n):
                    if SP[k * L + l] < stall_speed:
                        any_slow = True
                slow[l] = slow[l] + 1 if any_slow else 0
            if step < nsteps:
                for i in range(NL):
                    KX[i] = DX[i]; KY[i] = DY[i]; KHX[i] = DHX[i]; KHY[i] = DHY[i]
                    XS[i] = X[i] + half * DX[i]; YS[i] = Y[i] + half * DY[i]
                    HXS[i] = HX[i] + half * DHX[i]; HYS[i] = HY[i] + half * DHY[i]
                for st in range(1, 4):
                    _rhs(flow_id, L, n, q0, q1, q2, q3, q4, io, iio, cxl, cyl, dl, mode, gain, informed, u_max, nu_max,
                         XS, YS, HXS, HYS, DX, DY, DHX, DHY, fu, fv, SP, ex, ey, cx, cy, fdx, fdy, zb, pw, mb, eb, sb,
                         mcx, mcy)
                    if st < 3:
                        h = half if st == 1 else dt
                        for i in range(NL):
                            KX[i] += 2.0 * DX[i]; KY[i] += 2.0 * DY[i]
                            KHX[i] += 2.0 * DHX[i]; KHY[i] += 2.0 * DHY[i]
                            XS[i] = X[i] + h * DX[i]; YS[i] = Y[i] + h * DY[i]
                            HXS[i] = HX[i] + h * DHX[i]; HYS[i] = HY[i] + h * DHY[i]
                for i in range(NL):
                    X[i] += c6 * (KX[i] + DX[i])
                    Y[i] += c6 * (KY[i] + DY[i])
                    a = HX[i] + c6 * (KHX[i] + DHX[i])
                    b_ = HY[i] + c6 * (KHY[i] + DHY[i])
                    nrm = math.sqrt(a * a + b_ * b_)
                    inrm = 1.0 / nrm
                    HX[i] = a * inrm
                    HY[i] = b_ * inrm
                for l in range(L):
                    fin = True
                    for k in range(n):
                        i = k * L + l
                        fin = fin and math.isfinite(X[i]) and math.isfinite(Y[i]) and math.isfinite(HX[i])
                    bad[l] = not fin
            # Gramian contribution of this grid point, and freezing of failed candidates
            for cb in range(nbk):
                if not alive[cb]:
                    continue
                b = b0 + cb
                base = cb * J
                for i in range(G):
                    for q in range(i, G):
                        acc = 0.0
                        for k in range(n):
                            o = k * L + base
                            acc += ((FU[o + 2 * i] - FU[o + 2 * i + 1]) * (FU[o + 2 * q] - FU[o + 2 * q + 1])
                                    + (FV[o + 2 * i] - FV[o + 2 * i + 1]) * (FV[o + 2 * q] - FV[o + 2 * q + 1]))
                        W[b, i, q] += wq * acc
                stalled = False
                nonfinite = False
                for j in range(J):
                    if slow[base + j] >= stall_steps:
                        stalled = True
                    if step < nsteps and bad[base + j]:
                        nonfinite = True
                if nonfinite or stalled:
                    status[b] = STATUS_NONFINITE if nonfinite else STATUS_STALLED
                    alive[cb] = False
                    n_alive -= 1
            if n_alive == 0:
                break
        for cb in range(nbk):
            b = b0 + cb
            for i in range(G):
                for q in range(i, G):
                    W[b, i, q] /= 4.0 * eps[b, i] * eps[b, q]
                    W[b, q, i] = W[b, i, q]


@njit(parallel=True, cache=True, error_model="numpy")
def _circle_gramians_soa(flow_id, theta, eps, x0, y0, hx0, hy0, radius, direction, mode, c0x, c0y, dist,
                         gain, informed, u_max, nu_max, dt, nsteps, stall_speed, stall_steps, chunk):
    B, G = theta.shape
    W = np.zeros((B, G, G))
    status = np.full(B, STATUS_OK, np.int8)
    nchunks = (B + chunk - 1) // chunk
    for c in nb.prange(nchunks):
        _run_chunk(c * chunk, chunk, flow_id, theta, eps, x0, y0, hx0, hy0, radius, direction, mode, c0x, c0y, dist,
                   gain, informed, u_max, nu_max, dt, nsteps, stall_speed, stall_steps, W, status)
    return W, status


def balanced_chunk(candidates: int, threads: int) -> int:
    """Candidates per lane block for a batch: the fewest blocks of at most :data:`DEFAULT_CHUNK`, in a
    multiple of ``threads`` blocks of (nearly) equal size.

    A candidate's Gramian does not depend on its block (every lane is integrated on its own), so
    this only decides how the work is dealt to the threads: eight candidates on two threads run
    as two blocks of four instead of one block of eight on one thread.
    """
    threads = max(1, int(threads))
    blocks = max(1, math.ceil(candidates / DEFAULT_CHUNK))
    blocks = threads * math.ceil(blocks / threads)
    return max(1, math.ceil(candidates / blocks))


def circle_gramians_soa(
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
    chunk: int | None = None,
    split_kinks: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Empirical Gramians (2.15) of the flow parameters for a batch of circle formations, lane-parallel.

    Same parameters, returns and statuses as :func:`trajopt.kernels.planar_circle.circle_gramians`,
    plus ``chunk``: candidates per lane block (``chunk · 2G`` lanes; by default
    :func:`balanced_chunk`: at most :data:`DEFAULT_CHUNK`, and the blocks a multiple of the
    threads, so a small batch still runs on every thread; the split kernel's own default with
    ``split_kinks``), and ``split_kinks``: split
    every RK4 step at the ``r_max`` kink of (3.34) and the saturations of (3.62)/(3.77) with
    :func:`trajopt.kernels.planar_circle_split.circle_gramians_split` (one vehicle, Rankine flow
    only; fourth order through those points instead of first/second), with that kernel's
    defaults: the corrected time quadrature and, for circles tighter than ``dt / TURN_STEP``,
    smaller steps (``dt`` is then the largest step).

    Returns
    -------
    (W, status) : Gramians of shape (B, G, G) and status codes (B,) (0 ok, 1 non-finite,
        3 stalled).

    Notes
    -----
    The Rankine power law (3.34) uses :func:`trajopt.kernels.fastmath.pow_core` (F.1)–(F.2),
    within 16 ulp of ``numpy.power`` for ``ρ/r_max ≤ 100`` and ``μ ≤ 1``; everything else is the
    same arithmetic as the reference kernel up to operation order.
    """
    if chunk is not None and int(chunk) < 1:
        raise ValueError(f"chunk must be a positive number of candidates, got {chunk}")
    if split_kinks:
        return circle_gramians_split(
            flow_model, theta, eps, r0, heading0, radius, center=center, distance=distance, direction=direction,
            gain=gain, informed=informed, u_max=u_max, nu_max=nu_max, dt=dt, nsteps=nsteps, stall_speed=stall_speed,
            stall_time=stall_time, **({} if chunk is None else {"chunk": int(chunk)}))
    if chunk is None:
        chunk = balanced_chunk(np.atleast_2d(np.asarray(r0)).shape[0], load_numba().get_num_threads())
    return _circle_gramians_soa(*kernel_inputs(
        flow_model, theta, eps, r0, heading0, radius, center=center, distance=distance, direction=direction,
        gain=gain, informed=informed, u_max=u_max, nu_max=nu_max, dt=dt, nsteps=nsteps, stall_speed=stall_speed,
        stall_time=stall_time), int(chunk))
