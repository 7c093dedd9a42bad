"""Lane-parallel Gramian kernel with RK4 steps split at the closed loop's non-smooth points.

The one-vehicle Rankine closed loop of :mod:`trajopt.kernels.planar_circle_soa` ((3.6), (3.12),
(3.34), (3.62)/(3.77), Gramian (2.15)) is only piecewise smooth:

* the Rankine profile (3.34) has a kink at ``|r| = r_max``: the speed is continuous, its radial
  derivative jumps, and the turn rate ``u`` — which contains the flow's rate of change along the
  motion, ``Df · ṙ`` — jumps there;
* the saturations ``sat(·; ν_max)`` of (3.62)/(3.77) and ``sat(·; u_max)`` of the turn rate have
  kinks where their argument meets the bound.

A fixed RK4 step that straddles one of these points is only first/second order accurate. Here
each step is first taken with every switch frozen at its state at the start of the step (the
*branches* of the start are continued smoothly past the switch: the inner solid-body rotation,
the outer power law, the saturated or unsaturated turn rates). A lane whose switches differ at
the end of the step, or whose position passes ``r_max`` inside the step (checked on the cubic
Hermite interpolant of the positions), is *resolved*: on the Hermite interpolant of the frozen
step the first switching time ``θ`` (fraction of the remaining step) is located — for
``|r|² − r_max²`` by bisection on the interpolated positions, for the saturations by Illinois
(modified regula falsi) iterations on the switching function evaluated at interpolated states —
then the lane takes an RK4 step of ``θ h`` on the old branch, flips the switch, and continues over
``(1 − θ) h`` on the new one (up to :data:`MAX_SEGMENTS` switches a step). Every piece of the step
is smooth, so the step keeps RK4's fourth order. Resolved lanes are gathered into a compact block
and the same lane loops run over it, so the common (switch-free) step stays vectorised.

Only the one-vehicle Rankine loop (the Fig 5.4/5.6 maps) is handled here;
:func:`trajopt.kernels.planar_circle_soa.circle_gramians_soa` dispatches to it with
``split_kinks=True``. ``tests/test_kernel_kinks.py`` checks it against step-refined references on
circles that graze ``r_max`` and measures its order of convergence through ``r_max`` crossings.

Time quadrature of (2.15). With fourth-order trajectories the plain trapezoidal rule on the step
grid (``quadrature="trapezoid"``) is what is left second order: its error is
``h²/12 [f′(T) − f′(0)]`` for a smooth integrand ``f = ΔF_iᵀΔF_j`` plus, at each kink of ``f``, a
term ``J h² (θ(1 − θ)/2 − 1/12)`` (``J`` the jump of ``f′`` at fraction ``θ`` of its step). The
output (5.3), the flow (3.34) at the vehicle, is ``C¹`` in time through the saturation switches
(the position is) but its rate ``Df · ṙ`` jumps where a trajectory crosses ``r_max``, by
``± (v_max/r_max)(1 + μ)/|r|² (r · ṙ) (y, −x)``. ``quadrature="corrected"`` (the default)
subtracts both terms — the end terms from the outputs' rates at ``t = 0`` and ``T``, the kink terms
from every resolved ``r_max`` crossing (its time, its jump, the other trajectories' outputs
interpolated linearly across the step) — which leaves ``O(h³)`` per kink and ``O(h⁴)`` elsewhere.

Per-candidate steps. RK4's error on a circle of radius ``a`` grows like ``(h/a)⁴``: with
``turn_step`` a candidate's step is at most ``turn_step · |a|`` (the time its nominal circle
turns the heading by ``turn_step`` radians at unit airspeed), and at most ``dt``; candidates of one
step count share lane blocks, and the blocks are dealt to the threads by their work
(:func:`schedule`), so tight circles get small steps without slowing the rest of the map.
``tests/test_map_speed.py`` measures the quadratures' orders (corrected: 3.4–4 on a smooth
circle, one crossing and one grazing r_max; plain: 2) and pins mixed-step batches to single
candidates run at their own steps.

Measured on the Fig 5.6 map (81 × 40, T = 150; ``trajopt bench rankine_map``, 2-core AVX2 machine,
load average 2.2–2.7): at a largest step of 0.5 with :data:`TURN_STEP`, 0.61 s wall / 1.22 CPU-s,
max error 0.0014 in log10 ξ against dt = 0.025; in the same run this kernel at dt = 0.1 with the
plain rule and one step for all took 2.73 s / 5.42 CPU-s (0.0031), the unsplit lanes 2.41 s /
4.71 CPU-s (0.0103).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from trajopt.kernels.fastmath import pow_core
from trajopt.kernels.planar_circle import MODE_CENTER, MODE_DISTANCE, STATUS_NONFINITE, STATUS_STALLED, kernel_inputs
from trajopt.jit import load_numba, njit

__all__ = ["circle_gramians_split", "candidate_steps", "schedule", "MAX_SEGMENTS", "EVENT_KINDS", "QUADRATURES",
           "TURN_STEP"]

#: switches resolved within one step at most; a further switch in the same step is stepped over.
MAX_SEGMENTS = 3
#: samples of the interpolated ``|r|² − r_max²`` per step when looking for a crossing.
R_SAMPLES = 8
#: bisection iterations on the interpolated crossing (fraction resolved to 2⁻⁴⁰ of the step).
R_BISECT = 40
#: Illinois iterations on a saturation switching function.
SAT_ITERS = 8
#: event counters returned by :func:`split_gramians`: r_max crossings, ν saturation, u saturation.
EVENT_KINDS = ("r_max", "nu_max", "u_max")
FASTMATH = {"contract"}
#: time quadratures of (2.15): the trapezoidal rule on the step grid, or the same corrected at the
#: ends of the horizon and at every r_max crossing (see :func:`circle_gramians_split`).
QUADRATURES = ("corrected", "trapezoid")
#: default largest heading change per step, radians (~31 steps a lap of the nominal circle). On the
#: Fig 5.6 map at dt = 0.5 (corrected quadrature) it gives the radius-1 circles a step of 0.2 and
#: radius 2 one of 0.4: worst error 0.0014 in log10 ξ against dt = 0.025, where one step of 0.5 for
#: every candidate leaves 0.044 (radius 1) — the other radii are within 0.0013 at 0.5.
TURN_STEP = 0.2


@njit(cache=True, inline="always", error_model="numpy", fastmath=FASTMATH)
def ground_velocity(hxx, hyy, u_, v_):
    """Inertial velocity ``w = e^{iθ} + f`` (3.6) of a unit-speed vehicle with heading ``(hxx, hyy)``
    in flow ``(u_, v_)``: returns ``(wx, wy, s, e1, e2)``, its speed ``s = |w|`` and course
    ``e^{iγ} = w/s`` (the heading where ``s = 0``)."""
    wx = hxx + u_
    wy = hyy + v_
    s = math.sqrt(wx * wx + wy * wy)
    pos = s > 0.0
    inv_s = 1.0 / (s if pos else 1.0)
    e1 = wx * inv_s if pos else hxx
    e2 = wy * inv_s if pos else hyy
    return wx, wy, s, e1, e2


@njit(cache=True, inline="always", error_model="numpy", fastmath=FASTMATH)
def _loop(xx, yy, hxx, hyy, out, q1l, pl, q3l, io, iio, c0x, c0y, dl, mode, gain, inf_k, u_max, nu_max,
          natural, fnu, fuu):
    """Closed-loop right-hand side of one lane on given branches.

    ``out`` selects the Rankine branch (3.34) (power law outside ``r_max``; ``pl`` is
    ``(|r|²/r_max²)^{−(1+μ)/2}``); ``fnu``/``fuu`` select the saturation branches of ν (3.62)/(3.77)
    and of the turn rate ``u`` (−1, 0, +1: lower bound, unsaturated, upper bound) unless
    ``natural``, in which case they are chosen from the state.

    Returns ``(ẋ, ẏ, ḣx, ḣy, u_flow, v_flow, s, ν_raw, u_raw, fnu, fuu)``.
    """
    rho2 = xx * xx + yy * yy
    g = q1l * (pl if out else 1.0)
    m = q3l / rho2 if out else 0.0
    gm = g * m
    u_ = -g * yy
    v_ = g * xx
    ux = gm * xx * yy
    uy = -g * (1.0 - m * yy * yy)
    vx_ = g * (1.0 - m * xx * xx)
    vy_ = -ux
    wx, wy, s, e1, e2 = ground_velocity(hxx, hyy, u_, v_)
    ccx = xx - e2 * io
    ccy = yy + e1 * io
    term = 0.0
    if mode == MODE_CENTER:
        term = inf_k * (e1 * (ccx - c0x) + e2 * (ccy - c0y))
    elif mode == MODE_DISTANCE:
        absc = math.sqrt(ccx * ccx + ccy * ccy)
        ok = absc > 0.0
        ratio = dl / (absc if ok else 1.0)
        term = inf_k * (xx * e1 + yy * e2) * (1.0 - ratio) if ok else 0.0
    nu_raw = (s + gain * term) * iio
    if natural:
        fnu = 1.0 if nu_raw > nu_max else (-1.0 if nu_raw < -nu_max else 0.0)
    nu = nu_raw if fnu == 0.0 else fnu * nu_max
    den = s - (e1 * (s * e1 - hxx) + e2 * (s * e2 - hyy))
    small = abs(den) < 1e-12
    den = (-1e-12 if den < 0 else 1e-12) if small else den
    u_raw = (s * nu - (-e2 * (ux * wx + uy * wy) + e1 * (vx_ * wx + vy_ * wy))) / den
    if natural:
        fuu = 1.0 if u_raw > u_max else (-1.0 if u_raw < -u_max else 0.0)
    u = u_raw if fuu == 0.0 else fuu * u_max
    return wx, wy, -u * hyy, u * hxx, u_, v_, s, nu_raw, u_raw, fnu, fuu


@njit(cache=True, inline="always", error_model="numpy", fastmath=FASTMATH)
def _rate_jump(xx, yy, vx, vy, q1l, q3l, now_out):
    """Jump ``(Df_new − Df_old) ṙ`` of the output's rate of change where a trajectory crosses
    ``|r| = r_max`` at ``r = (xx, yy)`` with velocity ``ṙ = (vx, vy)``.

    On the circle ``|r| = r_max`` both branches of (3.34) have ``g = v_max/r_max``; the outer one
    adds ``g m (y², x y; −x², −x y)``-type terms, ``m = (1+μ)/|r|²``, so the jump is
    ``± g m (r · ṙ) (y, −x)`` (``+`` going out, ``−`` going in).
    """
    c = q1l * q3l / (xx * xx + yy * yy) * (xx * vx + yy * vy)
    c = c if now_out else -c
    return c * yy, -c * xx


@njit(cache=True, inline="always", error_model="numpy", fastmath=FASTMATH)
def _output_rate(xx, yy, vx, vy, out, q1l, q2l, q3l, q4l):
    """Rate of change ``Df(r) ṙ`` of the output (5.3), the flow (3.34) at the vehicle, on the
    branch ``out`` (scalar power: called at the ends of the horizon only)."""
    rho2 = xx * xx + yy * yy
    if not out:
        return -q1l * vy, q1l * vx
    g = q1l * (rho2 * q4l) ** q2l
    m = q3l / rho2
    ux = g * m * xx * yy
    uy = -g * (1.0 - m * yy * yy)
    vx_ = g * (1.0 - m * xx * xx)
    return ux * vx + uy * vy, vx_ * vx - ux * vy


@njit(cache=True, inline="always")
def _sat_side(v, bound):
    """Saturation branch of ``v`` against ``±bound``: −1, 0 or +1."""
    return 1.0 if v > bound else (-1.0 if v < -bound else 0.0)


#: compact work space of :func:`_resolve` (lanes that switch within the current step).
Compact = namedtuple("Compact", "trem hpart active theta skind lo hi flo fhi level newb "
                                "Se De Oe Sp Si Di Oi Dt Ka St Wf Wi En Et Ej")


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _eval_stage(K, P, mode, gain, inf_k, u_max, nu_max, S, B, D, Wf, Wi):
    """State derivatives ``D`` (rows ẋ, ẏ, ḣx, ḣy) of lanes ``< K`` at states ``S`` (rows x, y, hx, hy)
    on the frozen branches ``B`` (rows: 1 outside r_max else 0; ν branch; u branch).

    ``P`` rows: r_max², v_max/r_max, −(1+μ)/2, 1+μ, 1/r_max², ω₀⁻¹, ω₀, c0x, c0y, |c0|.
    """
    x, y, hx, hy = S[0], S[1], S[2], S[3]
    zb, pw, eb = Wf[0], Wf[1], Wf[2]
    mb, sb = Wi[0], Wi[1]
    q1, q2, q3, q4, io, iio, c0x, c0y, dl = P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9]
    br, bnu, bu = B[0], B[1], B[2]
    dx, dy, dhx, dhy = D[0], D[1], D[2], D[3]
    for l in range(K):
        xx = x[l]
        yy = y[l]
        zq = (xx * xx + yy * yy) * q4[l]
        zb[l] = zq if zq > 1e-3 else 1e-3  # the outer branch continued a little inside r_max
    pow_core(zb, q2, pw, mb, eb, sb, K)
    sc = sb.view(np.float64)
    for l in range(K):
        pl = pw[l] * sc[l]
        r = _loop(x[l], y[l], hx[l], hy[l], br[l] > 0.5, q1[l], pl, q3[l], io[l], iio[l], c0x[l], c0y[l], dl[l],
                  mode, gain, inf_k, u_max, nu_max, False, bnu[l], bu[l])
        dx[l] = r[0]
        dy[l] = r[1]
        dhx[l] = r[2]
        dhy[l] = r[3]


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _eval_full(K, natural, P, mode, gain, inf_k, u_max, nu_max, S, B, D, O, Wf, Wi):
    """:func:`_eval_stage` plus ``O`` (rows: raw ν, raw u, the switching values of the saturations);
    with ``natural`` the branches are chosen from the state and written to ``B``.

    The flow at the vehicle (the output (5.3)) is ``(ẋ − hx, ẏ − hy)`` and the speed ``|ṙ|``;
    they are not stored, which keeps the lane loop's stores few enough to vectorise.
    """
    x, y, hx, hy = S[0], S[1], S[2], S[3]
    zb, pw, eb = Wf[0], Wf[1], Wf[2]
    mb, sb = Wi[0], Wi[1]
    q0, q1, q2, q3, q4, io, iio, c0x, c0y, dl = P[0], P[1], P[2], P[3], P[4], P[5], P[6], P[7], P[8], P[9]
    br, bnu, bu = B[0], B[1], B[2]
    dx, dy, dhx, dhy = D[0], D[1], D[2], D[3]
    pnu, pu = O[0], O[1]
    for l in range(K):
        xx = x[l]
        yy = y[l]
        rho2 = xx * xx + yy * yy
        if natural:
            br[l] = 1.0 if rho2 > q0[l] else 0.0
        zq = rho2 * q4[l]
        zb[l] = zq if zq > 1e-3 else 1e-3
    pow_core(zb, q2, pw, mb, eb, sb, K)
    sc = sb.view(np.float64)
    for l in range(K):
        pl = pw[l] * sc[l]
        r = _loop(x[l], y[l], hx[l], hy[l], br[l] > 0.5, q1[l], pl, q3[l], io[l], iio[l], c0x[l], c0y[l], dl[l],
                  mode, gain, inf_k, u_max, nu_max, natural, bnu[l], bu[l])
        dx[l] = r[0]
        dy[l] = r[1]
        dhx[l] = r[2]
        dhy[l] = r[3]
        pnu[l] = r[7]
        pu[l] = r[8]
    if natural:
        for l in range(K):
            bnu[l] = _sat_side(pnu[l], nu_max)
            bu[l] = _sat_side(pu[l], u_max)


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _rk4(K, h, P, mode, gain, inf_k, u_max, nu_max, S0, D0, B, S1, Dt, Ka, St, Wf, Wi):
    """One classical RK4 step of per-lane length ``h`` from ``S0`` (first stage ``D0`` given) to ``S1``,
    every stage on the frozen branches ``B``; the heading is renormalised after the step."""
    for c in range(4):
        a, d0, st, ka = S0[c], D0[c], St[c], Ka[c]
        for l in range(K):
            st[l] = a[l] + 0.5 * h[l] * d0[l]
            ka[l] = d0[l]
    for stage in range(3):
        _eval_stage(K, P, mode, gain, inf_k, u_max, nu_max, St, B, Dt, Wf, Wi)
        if stage < 2:
            f = 0.5 if stage == 0 else 1.0
            for c in range(4):
                a, dt_, st, ka = S0[c], Dt[c], St[c], Ka[c]
                for l in range(K):
                    ka[l] += 2.0 * dt_[l]
                    st[l] = a[l] + f * h[l] * dt_[l]
    for c in range(4):
        a, dt_, ka, s1 = S0[c], Dt[c], Ka[c], S1[c]
        for l in range(K):
            s1[l] = a[l] + h[l] / 6.0 * (ka[l] + dt_[l])
    hx, hy = S1[2], S1[3]
    for l in range(K):
        inrm = 1.0 / math.sqrt(hx[l] * hx[l] + hy[l] * hy[l])
        hx[l] *= inrm
        hy[l] *= inrm


@njit(cache=True, inline="always", error_model="numpy", fastmath=FASTMATH)
def _hermite(t, H, a0, d0, a1, d1):
    """Cubic Hermite interpolant at fraction ``t`` of a step of length ``H`` with end values
    ``a0, a1`` and derivatives ``d0, d1``."""
    t2 = t * t
    t3 = t2 * t
    return ((2.0 * t3 - 3.0 * t2 + 1.0) * a0 + (t3 - 2.0 * t2 + t) * H * d0
            + (3.0 * t2 - 2.0 * t3) * a1 + (t3 - t2) * H * d1)


@njit(cache=True, inline="always", error_model="numpy", fastmath=FASTMATH)
def _phi_r(t, H, x0, y0, vx0, vy0, x1, y1, vx1, vy1, q0):
    """Switching function ``|r|² − r_max²`` (3.34) on the interpolated position."""
    xx = _hermite(t, H, x0, vx0, x1, vx1)
    yy = _hermite(t, H, y0, vy0, y1, vy1)
    return xx * xx + yy * yy - q0


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _first_r_crossing(H, x0, y0, vx0, vy0, x1, y1, vx1, vy1, q0, outside, nsamp, nbis):
    """First fraction in (0, 1] at which the interpolated ``|r|² − r_max²`` leaves the side
    ``outside``; 2.0 when it does not (on ``nsamp`` samples), else refined by ``nbis`` bisections."""
    s0 = 1.0 if outside else -1.0
    lo = 0.0
    for j in range(1, nsamp + 1):
        t = j / nsamp
        if s0 * _phi_r(t, H, x0, y0, vx0, vy0, x1, y1, vx1, vy1, q0) < 0.0:
            hi = t
            for _ in range(nbis):
                mid = 0.5 * (lo + hi)
                if s0 * _phi_r(mid, H, x0, y0, vx0, vy0, x1, y1, vx1, vy1, q0) < 0.0:
                    hi = mid
                else:
                    lo = mid
            return 0.5 * (lo + hi)
        lo = t
    return 2.0


@njit(cache=True)
def _compact(L):
    """A :class:`Compact` work space for up to ``L`` lanes."""
    return Compact(np.empty(L), np.empty(L), np.zeros(L, np.bool_), np.empty(L), np.zeros(L, np.int64),
                   np.empty(L), np.empty(L), np.empty(L), np.empty(L), np.empty(L), np.empty(L),
                   np.empty((4, L)), np.empty((4, L)), np.empty((2, L)), np.empty((4, L)), np.empty((4, L)),
                   np.empty((4, L)), np.empty((2, L)), np.empty((4, L)), np.empty((4, L)), np.empty((4, L)),
                   np.empty((3, L)), np.empty((2, L), np.int64), np.zeros(L, np.int64),
                   np.empty((MAX_SEGMENTS, L)), np.empty((2 * MAX_SEGMENTS, L)))


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _resolve(K, P, mode, gain, inf_k, u_max, nu_max, dt, S, D, B, O, C, counts):
    """Integrate the compact lanes ``< K`` over one step ``dt`` from ``S`` (derivative ``D``, branches
    ``B``, raw ν and u in ``O``), split at each switch (at most :data:`MAX_SEGMENTS`).

    The final state is left in ``S``; ``counts[k]`` counts the switches of kind ``k``
    (:data:`EVENT_KINDS`) taken. ``C`` is a :class:`Compact` work space.
    """
    trem, hpart, active, theta, skind = C.trem, C.hpart, C.active, C.theta, C.skind
    lo, hi, flo, fhi, level, newb = C.lo, C.hi, C.flo, C.fhi, C.level, C.newb
    Se, De, Oe, Sp, Si, Di, Oi = C.Se, C.De, C.Oe, C.Sp, C.Si, C.Di, C.Oi
    Dt, Ka, St, Wf, Wi = C.Dt, C.Ka, C.St, C.Wf, C.Wi
    En, Et, Ej = C.En, C.Et, C.Ej
    q0 = P[0]
    for l in range(K):
        trem[l] = dt
        active[l] = True
        En[l] = 0
    for _seg in range(MAX_SEGMENTS):
        # the rest of the step on the current branches, continued past any switch
        _rk4(K, trem, P, mode, gain, inf_k, u_max, nu_max, S, D, B, Se, Dt, Ka, St, Wf, Wi)
        _eval_full(K, False, P, mode, gain, inf_k, u_max, nu_max, Se, B, De, Oe, Wf, Wi)
        any_sat = False
        for l in range(K):
            theta[l] = 2.0
            skind[l] = 0
            if not active[l]:
                continue
            theta[l] = _first_r_crossing(trem[l], S[0, l], S[1, l], D[0, l], D[1, l], Se[0, l], Se[1, l],
                                         De[0, l], De[1, l], q0[l], B[0, l] > 0.5, R_SAMPLES, R_BISECT)
            # a saturation branch that differs at the end: ν's first, else u's
            en = _sat_side(Oe[0, l], nu_max)
            eu = _sat_side(Oe[1, l], u_max)
            for k, e, bound in ((1, en, nu_max), (2, eu, u_max)):
                if skind[l] == 0 and e != B[k, l]:
                    lev = B[k, l] * bound if B[k, l] != 0.0 else e * bound  # the bound being left or met
                    skind[l] = k
                    level[l] = lev
                    newb[l] = 0.0 if B[k, l] != 0.0 else e
                    flo[l] = O[k - 1, l] - lev
                    fhi[l] = Oe[k - 1, l] - lev
                    lo[l] = 0.0
                    hi[l] = 1.0
                    any_sat = True
        if any_sat:  # Illinois iterations on the switching function at interpolated states
            for _it in range(SAT_ITERS):
                for l in range(K):
                    tm = 0.5
                    if skind[l] != 0:
                        den = fhi[l] - flo[l]
                        tm = hi[l] - fhi[l] * (hi[l] - lo[l]) / den if den != 0.0 else 0.5 * (lo[l] + hi[l])
                        a = min(lo[l], hi[l])
                        b = max(lo[l], hi[l])
                        tm = tm if a < tm < b else 0.5 * (a + b)
                    hpart[l] = tm
                    for c in range(4):
                        Si[c, l] = _hermite(tm, trem[l], S[c, l], D[c, l], Se[c, l], De[c, l])
                _eval_full(K, False, P, mode, gain, inf_k, u_max, nu_max, Si, B, Di, Oi, Wf, Wi)
                for l in range(K):
                    k = skind[l]
                    if k == 0:
                        continue
                    fm = Oi[k - 1, l] - level[l]
                    if fm * fhi[l] < 0.0:
                        lo[l] = hi[l]
                        flo[l] = fhi[l]
                    else:
                        flo[l] *= 0.5
                    hi[l] = hpart[l]
                    fhi[l] = fm
        n_active = 0
        for l in range(K):
            hpart[l] = 0.0
            if not active[l]:
                continue
            if skind[l] != 0 and hi[l] < theta[l]:
                theta[l] = hi[l]
            else:
                skind[l] = 0  # the r_max crossing (if any) comes first
            if theta[l] >= 1.0:
                for c in range(4):
                    S[c, l] = Se[c, l]
                active[l] = False
            else:
                hpart[l] = theta[l] * trem[l]
                trem[l] -= hpart[l]
                n_active += 1
        if n_active == 0:
            return
        _rk4(K, hpart, P, mode, gain, inf_k, u_max, nu_max, S, D, B, Sp, Dt, Ka, St, Wf, Wi)
        for l in range(K):
            if active[l]:
                for c in range(4):
                    S[c, l] = Sp[c, l]
                k = skind[l]
                counts[k] += 1
                if k == 0:
                    B[0, l] = 1.0 - B[0, l]
                else:
                    B[k, l] = newb[l]
        _eval_full(K, False, P, mode, gain, inf_k, u_max, nu_max, S, B, D, O, Wf, Wi)
        for l in range(K):  # r_max crossings: time in the step and the jump of the output's rate
            if active[l] and skind[l] == 0:
                e = En[l]
                Et[e, l] = dt - trem[l]
                jx, jy = _rate_jump(S[0, l], S[1, l], D[0, l], D[1, l], P[1, l], P[3, l], B[0, l] > 0.5)
                Ej[2 * e, l] = jx
                Ej[2 * e + 1, l] = jy
                En[l] = e + 1
    for l in range(K):  # a further switch in this step is stepped over on the current branches
        if not active[l]:
            trem[l] = 0.0
    _rk4(K, trem, P, mode, gain, inf_k, u_max, nu_max, S, D, B, Se, Dt, Ka, St, Wf, Wi)
    for l in range(K):
        if active[l]:
            for c in range(4):
                S[c, l] = Se[c, l]


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _end_correction(W, b, base, G, S, D, Bf, P, coef, Fr):
    """``W[b, i, q] += coef · d/dt [ΔF_i · ΔF_q]`` at the current states of candidate ``b``'s lanes
    ``base .. base + 2G − 1`` (``ΔF_i`` = output of the ``+ε_i`` trajectory minus the ``−ε_i`` one);
    ``Fr`` (2, 2G) is scratch for the lanes' output rates."""
    for j in range(2 * G):
        l = base + j
        fx, fy = _output_rate(S[0, l], S[1, l], D[0, l], D[1, l], Bf[0, l] > 0.5, P[1, l], P[2, l], P[3, l],
                              P[4, l])
        Fr[0, j] = fx
        Fr[1, j] = fy
    for i in range(G):
        for q in range(i, G):
            a, c = base + 2 * i, base + 2 * q
            acc = 0.0
            for comp in range(2):
                fi = (D[comp, a] - S[2 + comp, a]) - (D[comp, a + 1] - S[2 + comp, a + 1])
                fq = (D[comp, c] - S[2 + comp, c]) - (D[comp, c + 1] - S[2 + comp, c + 1])
                acc += (Fr[comp, 2 * i] - Fr[comp, 2 * i + 1]) * fq + fi * (Fr[comp, 2 * q] - Fr[comp, 2 * q + 1])
            W[b, i, q] += coef * acc


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _kink_correction(W, b, base, G, jl, En, Et, Ej, k, dt, FU, FV, S, D):
    """Quadrature correction (see :func:`circle_gramians_split`) for the r_max crossings of lane
    ``base + jl`` (compact lane ``k``: ``En[k]`` crossings at times ``Et[:, k]`` into the step, jumps
    ``Ej`` of its output's rate) inside the step that ends at the states ``S``, ``D``; ``FU``, ``FV``
    hold the outputs at its start."""
    i0 = jl // 2
    sg = 1.0 if jl % 2 == 0 else -1.0
    for e in range(En[k]):
        th = Et[e, k] / dt
        coef = dt * dt * (1.0 / 12.0 - 0.5 * th * (1.0 - th))
        jx, jy = Ej[2 * e, k], Ej[2 * e + 1, k]
        for q in range(G):
            a = base + 2 * q
            du0 = FU[a] - FU[a + 1]
            dv0 = FV[a] - FV[a + 1]
            du1 = (D[0, a] - S[2, a]) - (D[0, a + 1] - S[2, a + 1])
            dv1 = (D[1, a] - S[3, a]) - (D[1, a + 1] - S[3, a + 1])
            jump = sg * (jx * ((1.0 - th) * du0 + th * du1) + jy * ((1.0 - th) * dv0 + th * dv1))
            if q == i0:
                W[b, i0, i0] += 2.0 * coef * jump
            elif q > i0:
                W[b, i0, q] += coef * jump
            else:
                W[b, q, i0] += coef * jump


@njit(cache=True, error_model="numpy", fastmath=FASTMATH)
def _split_chunk(b0, nbk, theta, eps, x0, y0, hx0, hy0, radius, direction, mode, c0x, c0y, dist, gain, inf_k,
                 u_max, nu_max, dt, nsteps, stall_speed, stall_steps, corrected, W, status, counts, final):
    """Integrate candidates ``b0 .. b0 + nbk − 1`` (one vehicle each, Rankine flow) as lanes with
    split steps; accumulate their Gramians (2.15) into ``W`` (with ``corrected``, by the corrected
    trapezoidal rule of :func:`circle_gramians_split`)."""
    B_, G = theta.shape
    J = 2 * G
    L = nbk * J
    P = np.empty((10, L))
    S = np.empty((4, L))
    p = np.empty(G)
    for cb in range(nbk):
        b = b0 + cb
        for j in range(J):
            lane = cb * J + j
            for q in range(G):
                p[q] = theta[b, q]
            i = j // 2
            p[i] += eps[b, i] if j % 2 == 0 else -eps[b, i]
            P[0, lane] = p[0] * p[0]
            P[1, lane] = p[1] / p[0]
            P[2, lane] = -0.5 * (1.0 + p[2])
            P[3, lane] = 1.0 + p[2]
            P[4, lane] = 1.0 / (p[0] * p[0])
            P[5, lane] = direction * radius[b]
            P[6, lane] = 1.0 / P[5, lane]
            P[7, lane] = c0x[b]
            P[8, lane] = c0y[b]
            P[9, lane] = dist[b]
            S[0, lane] = x0[b, 0]
            S[1, lane] = y0[b, 0]
            S[2, lane] = hx0[b, 0]
            S[3, lane] = hy0[b, 0]
    S0 = np.empty((4, L)); D = np.empty((4, L)); D0 = np.empty((4, L))
    Bf = np.zeros((3, L)); B0 = np.empty((3, L)); O = np.empty((2, L)); O0 = np.empty((2, L))
    Dt = np.empty((4, L)); Ka = np.empty((4, L)); St = np.empty((4, L))
    Wf = np.empty((3, L)); Wi = np.empty((2, L), np.int64)
    hdt = np.full(L, dt)
    idx = np.empty(L, np.int64)
    FU = np.empty(L); FV = np.empty(L); ev = np.empty(L)
    Pc = np.empty((10, L)); Sc = np.empty((4, L)); Dc = np.empty((4, L)); Bc = np.empty((3, L)); Oc = np.empty((2, L))
    C = _compact(L)
    slow = np.zeros(L, np.int64)
    alive = np.ones(nbk, np.bool_)
    n_alive = nbk
    _eval_full(L, True, P, mode, gain, inf_k, u_max, nu_max, S, Bf, D, O, Wf, Wi)
    Fr = np.empty((2, J))
    if corrected:  # the rule's end terms at t = 0: + dt²/12 f'(0)
        for cb in range(nbk):
            _end_correction(W, b0 + cb, cb * J, G, S, D, Bf, P, dt * dt / 12.0, Fr)
    for step in range(nsteps + 1):
        wq = dt if 0 < step < nsteps else 0.5 * dt
        for l in range(L):  # the outputs (5.3): flow = ṙ − heading; the speed |ṙ|
            FU[l] = D[0, l] - S[2, l]
            FV[l] = D[1, l] - S[3, l]
            slow[l] = slow[l] + 1 if D[0, l] * D[0, l] + D[1, l] * D[1, l] < stall_speed * stall_speed else 0
        for cb in range(nbk):
            if not alive[cb]:
                continue
            b = b0 + cb
            base = cb * J
            for i in range(G):
                for q in range(i, G):
                    W[b, i, q] += wq * ((FU[base + 2 * i] - FU[base + 2 * i + 1]) * (FU[base + 2 * q] - FU[base + 2 * q + 1])
                                        + (FV[base + 2 * i] - FV[base + 2 * i + 1]) * (FV[base + 2 * q] - FV[base + 2 * q + 1]))
        if step == nsteps:
            for cb in range(nbk):
                if corrected and alive[cb]:  # and at t = T: − dt²/12 f'(T)
                    _end_correction(W, b0 + cb, cb * J, G, S, D, Bf, P, -dt * dt / 12.0, Fr)
                for j in range(J):
                    if alive[cb] and slow[cb * J + j] >= stall_steps:
                        status[b0 + cb] = STATUS_STALLED
            break
        S0[:, :] = S
        D0[:, :] = D
        B0[:, :] = Bf
        O0[:, :] = O
        _rk4(L, hdt, P, mode, gain, inf_k, u_max, nu_max, S0, D0, B0, S, Dt, Ka, St, Wf, Wi)
        _eval_full(L, True, P, mode, gain, inf_k, u_max, nu_max, S, Bf, D, O, Wf, Wi)
        # lanes whose branches differ at the ends, or whose position passes r_max inside the step
        for l in range(L):
            s0 = 1.0 if B0[0, l] > 0.5 else -1.0
            e = 0.0
            for t in (0.25, 0.5, 0.75):
                f = s0 * _phi_r(t, dt, S0[0, l], S0[1, l], D0[0, l], D0[1, l], S[0, l], S[1, l], D[0, l], D[1, l],
                                P[0, l])
                e = 1.0 if f < 0.0 else e
            same = Bf[0, l] == B0[0, l] and Bf[1, l] == B0[1, l] and Bf[2, l] == B0[2, l]
            ev[l] = e if same else 1.0
        K = 0
        for l in range(L):
            if ev[l] > 0.0 and alive[l // J]:
                idx[K] = l
                K += 1
        if K > 0:
            for k in range(K):
                l = idx[k]
                for c in range(10):
                    Pc[c, k] = P[c, l]
                for c in range(4):
                    Sc[c, k] = S0[c, l]
                    Dc[c, k] = D0[c, l]
                for c in range(3):
                    Bc[c, k] = B0[c, l]
                for c in range(2):
                    Oc[c, k] = O0[c, l]
            _resolve(K, Pc, mode, gain, inf_k, u_max, nu_max, dt, Sc, Dc, Bc, Oc, C, counts)
            _eval_full(K, True, Pc, mode, gain, inf_k, u_max, nu_max, Sc, Bc, Dc, Oc, C.Wf, C.Wi)
            for k in range(K):
                l = idx[k]
                for c in range(4):
                    S[c, l] = Sc[c, k]
                    D[c, l] = Dc[c, k]
                for c in range(3):
                    Bf[c, l] = Bc[c, k]
                for c in range(2):
                    O[c, l] = Oc[c, k]
            if corrected:
                for k in range(K):
                    if C.En[k] > 0:
                        l = idx[k]
                        _kink_correction(W, b0 + l // J, (l // J) * J, G, l % J, C.En, C.Et, C.Ej, k, dt, FU, FV,
                                         S, D)
        # freezing of failed candidates (as the reference kernel: after this grid point's contribution)
        for cb in range(nbk):
            if not alive[cb]:
                continue
            base = cb * J
            stalled = False
            nonfinite = False
            for j in range(J):
                if slow[base + j] >= stall_steps:
                    stalled = True
                if not (math.isfinite(S[0, base + j]) and math.isfinite(S[1, base + j]) and math.isfinite(S[2, base + j])):
                    nonfinite = True
            if nonfinite or stalled:
                status[b0 + cb] = STATUS_NONFINITE if nonfinite else STATUS_STALLED
                alive[cb] = False
                n_alive -= 1
        if n_alive == 0:
            break
    for cb in range(nbk):
        b = b0 + cb
        for j in range(J):
            for c in range(4):
                final[b, j, c] = S[c, cb * J + j]
        for i in range(G):
            for q in range(i, G):
                W[b, i, q] /= 4.0 * eps[b, i] * eps[b, q]
                W[b, q, i] = W[b, i, q]


@njit(parallel=True, cache=True, error_model="numpy")
def _split_gramians(theta, eps, x0, y0, hx0, hy0, radius, direction, mode, c0x, c0y, dist, gain, inf_k, u_max,
                    nu_max, cstart, csize, cdt, cnsteps, cstall, worker_start, worker_chunks, stall_speed, corrected):
    B_, G = theta.shape
    W = np.zeros((B_, G, G))
    status = np.zeros(B_, np.int8)
    nchunks = cstart.size
    counts = np.zeros((nchunks, 3), np.int64)
    final = np.empty((B_, 2 * G, 4))
    for w in nb.prange(worker_start.size - 1):  # each worker takes its list of chunks
        for k in range(worker_start[w], worker_start[w + 1]):
            c = worker_chunks[k]
            _split_chunk(cstart[c], csize[c], theta, eps, x0, y0, hx0, hy0, radius, direction, mode, c0x, c0y, dist,
                         gain, inf_k, u_max, nu_max, cdt[c], cnsteps[c], stall_speed, cstall[c], corrected, W, status,
                         counts[c], final)
    return W, status, counts, final


def candidate_steps(radius: np.ndarray, dt: float, nsteps: int, turn_step: float | None) -> np.ndarray:
    """Steps of each candidate over the horizon ``T = dt · nsteps``: ``nsteps``, or with ``turn_step``
    at least ``T / (turn_step · |radius|)`` so a step turns the heading by at most ``turn_step``
    radians on the nominal circle (unit airspeed: turn rate ``1/|radius|``).

    Returns
    -------
    (B,) int64
    """
    n = np.full(np.shape(radius), int(nsteps), np.int64)
    if turn_step is None:
        return n
    need = np.ceil(dt * nsteps / (turn_step * np.abs(np.asarray(radius, float))) - 1e-9)
    return np.maximum(n, np.nan_to_num(need, posinf=np.iinfo(np.int32).max).astype(np.int64))


def schedule(steps: np.ndarray, chunk: int, workers: int) -> tuple:
    """Candidates grouped into chunks of one step count, chunks dealt to workers.

    Candidates are ordered by step count (stably); each group of one step count is cut into
    ``ceil(size / chunk)`` chunks of near-equal size; the chunks, longest first, go to the worker
    with the least work so far (work = candidates × steps), so the workers finish together
    although the chunks' costs differ.

    Returns
    -------
    order : (B,) int64
        The candidates in chunk order.
    (start, size, nsteps) : three (C,) int64
        Each chunk's first position in ``order``, its number of candidates and its steps.
    (worker_start, worker_chunks) : (workers + 1,) and (C,) int64
        Worker ``w`` takes the chunks ``worker_chunks[worker_start[w]:worker_start[w + 1]]``.
    """
    order = np.argsort(steps, kind="stable")
    s = steps[order]
    start, size, nst = [], [], []
    edges = np.flatnonzero(np.diff(s)) + 1
    for g0, g1 in zip(np.r_[0, edges], np.r_[edges, s.size]):
        m = -(-(g1 - g0) // chunk)
        cuts = g0 + np.round(np.linspace(0, g1 - g0, m + 1)).astype(np.int64)
        for c0, c1 in zip(cuts[:-1], cuts[1:]):
            start.append(c0), size.append(c1 - c0), nst.append(s[g0])
    start, size, nst = (np.array(v, np.int64) for v in (start, size, nst))
    workers = max(1, min(int(workers), start.size))
    load = np.zeros(workers)
    mine = [[] for _ in range(workers)]
    for c in np.argsort(-(size * nst), kind="stable"):
        w = int(np.argmin(load))
        mine[w].append(c)
        load[w] += size[c] * nst[c]
    worker_start = np.cumsum([0] + [len(m) for m in mine]).astype(np.int64)
    worker_chunks = np.array([c for m in mine for c in m], np.int64)
    return order, (start, size, nst), (worker_start, worker_chunks)


def circle_gramians_split(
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
    chunk: int = 64,
    quadrature: str = "corrected",
    turn_step: float | None = TURN_STEP,
    details: bool = False,
) -> tuple:
    """Empirical Gramians (2.15) of one-vehicle Rankine circle formations, RK4 split at the switches.

    Same parameters, Gramians and statuses as
    :func:`trajopt.kernels.planar_circle_soa.circle_gramians_soa` (one vehicle per candidate,
    ``flow_model="rankine"`` (3.34), steering (3.62)/(3.71)/(3.77)); each RK4 step is split where the
    trajectory meets ``|r| = r_max`` or a saturation bound (see the module notes), so the
    trajectories keep RK4's fourth order through these points.

    Parameters
    ----------
    dt : float
        RK4 step, s; with ``turn_step`` the largest step (the horizon is ``T = dt · nsteps``).
    chunk : int
        Candidates per lane block at most (``chunk · 2G`` lanes).
    quadrature : {"corrected", "trapezoid"}
        Time quadrature of (2.15) on each candidate's step grid: the trapezoidal rule corrected at
        the ends of the horizon and at every ``r_max`` crossing (fourth order away from kinks,
        ``O(h³)`` per kink), or the plain trapezoidal rule (second order); see the module notes.
    turn_step : float or None
        Largest heading change per step on the nominal circle, radians: candidate ``b`` takes
        ``max(nsteps, ⌈T / (turn_step · |radius_b|)⌉)`` steps of ``T / steps`` (see
        :func:`candidate_steps`); ``None``: every candidate takes ``nsteps`` steps of ``dt``.
    details : bool
        Also return a dict with ``"events"`` (switches taken inside steps, by kind
        :data:`EVENT_KINDS`, summed over all trajectories) and ``"final_state"`` ((B, 2G, 4):
        ``x, y, cos θ, sin θ`` of each perturbed trajectory at ``t = dt · nsteps``, in the order
        ``+ε₁, −ε₁, +ε₂, …``).

    Returns
    -------
    (W, status) or (W, status, details) : Gramians (B, G, G) and status codes (B,)
        (0 ok, 1 non-finite, 3 stalled).

    Raises
    ------
    ValueError
        For another flow than ``"rankine"``, more than one vehicle, ``chunk < 1``, an unknown
        ``quadrature`` or a ``turn_step`` that is not a positive angle.
    """
    if flow_model != "rankine":
        raise ValueError(f"the split-step kernel handles flow_model='rankine' only, got {flow_model!r}")
    if int(chunk) < 1:
        raise ValueError(f"chunk must be a positive number of candidates, got {chunk}")
    if quadrature not in QUADRATURES:
        raise ValueError(f"quadrature must be one of {', '.join(map(repr, QUADRATURES))}, got {quadrature!r}")
    inputs = kernel_inputs(flow_model, theta, eps, r0, heading0, radius, center=center, distance=distance,
                           direction=direction, gain=gain, informed=informed, u_max=u_max, nu_max=nu_max, dt=dt,
                           nsteps=nsteps, stall_speed=stall_speed, stall_time=stall_time)
    (_flow, theta, eps, x0, y0, hx0, hy0, radius, direction, mode, c0x, c0y, dist, gain, informed, u_max, nu_max,
     dt, nsteps, stall_speed, stall_steps) = inputs
    if x0.shape[1] != 1:
        raise ValueError(f"the split-step kernel handles one vehicle per candidate, got {x0.shape[1]}")
    if turn_step is not None and not (np.isfinite(turn_step) and turn_step > 0):
        raise ValueError(f"turn_step must be a finite angle > 0 (radians), got {turn_step}")
    steps = candidate_steps(radius, dt, nsteps, turn_step)
    order, (cstart, csize, cnsteps), (worker_start, worker_chunks) = schedule(steps, int(chunk), load_numba().get_num_threads())
    horizon = dt * nsteps
    cdt = horizon / cnsteps
    cstall = np.array([np.iinfo(np.int64).max if not np.isfinite(stall_time) else max(1, int(round(stall_time / h)))
                       for h in cdt], np.int64)
    per = [np.ascontiguousarray(v[order]) for v in (theta, eps, x0, y0, hx0, hy0, radius, c0x, c0y, dist)]
    Wp, sp, counts, fp = _split_gramians(*per[:7], direction, mode, *per[7:], gain, float(informed[0]), u_max,
                                         nu_max, cstart, csize, cdt, cnsteps, cstall, worker_start, worker_chunks,
                                         stall_speed, quadrature == "corrected")
    W, status, final = np.empty_like(Wp), np.empty_like(sp), np.empty_like(fp)
    W[order], status[order], final[order] = Wp, sp, fp
    if details:
        return W, status, {"events": dict(zip(EVENT_KINDS, counts.sum(axis=0).tolist())), "final_state": final}
    return W, status
