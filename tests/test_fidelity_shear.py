"""Fidelity tests of the Chapter 4 closed loops that the known-answer tests let through.

* The direction-dependent splay law (4.29) flown clockwise as well as counter-clockwise: every
  other splay test runs ``direction = +1`` only, so a law that used ``|ω0|`` where the signed
  rotation rate belongs would pass them.
* The Fig 4.6 loop with the grid Bayes filter in it steers on the filter's estimate, and on the
  very estimate it records: a loop that steered on the truth (or on a stale estimate) while
  recording the filter's MAP would pass the Fig 4.6 reproduction, whose filter converges near
  the truth anyway.

Each test states why its tolerance is what it is; none compares with numbers taken from the
code's own output.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from trajopt.control.splay import PhasePotential, SplaySteering, phase_spacing_error
from trajopt.estimation import GridFilter
from trajopt.flows.rankine import RankineVortex
from trajopt.flows.shear import LogShearFlow
from trajopt.problems import load_problem
from trajopt.shear.estimation import SHEAR_PARAMETERS, ShearFlowEstimator
from trajopt.shear.loop import ShearStart, ShearTrace, fly_shear
from trajopt.simulate import rk4_step


# ---------------------------------------------------------------------- splay law, both directions
# Floquet analysis of (4.15) + (4.29) about the splay circle, in units |ω0|⁻¹ = s0 = 1 with
# K̂_γ = 1, w = 1, n = 6, three informed vehicles (monodromy matrix over one orbit of period 2π
# by central differences of the flow map; the same for either direction, by the mirror symmetry
# of the law): one multiplier is 1 (the formation's rotation along its own circle), the largest
# of the others has modulus 0.568. Near the splay state every relative-phase and centre error
# therefore shrinks by at least a factor 0.568 per orbit; after 20 orbits that is 0.568²⁰ =
# 1.2e-5, so from a start error of at most 2π(n−1)/n = 5.2 rad the linear estimate of the
# final phase-gap error is 6e-5 rad. The tolerance 1e-3 rad leaves a factor 15 for the nonlinear
# transient of the first orbits; a law that does not reach the splay state (or reaches the
# synchronised one) ends O(1) rad away.
IDEAL_ORBITS = 20
IDEAL_STEPS_PER_ORBIT = 100  # RK4 at ω dt = 0.063: local error ~ (ω dt)⁵ / 120 ≈ 8e-9 per step
IDEAL_TOL = 1e-3


def _fly_ideal(direction: int, seed: int = 0):
    """(4.15) at the common speed s = 1 under (4.29) of the given direction, RK4.

    Returns the law and the states ``(r, γ)`` at the start, one orbit before the end and at the end
    (the course γ is integrated, not wrapped).
    """
    n = 6
    law = SplaySteering(radius=1.0, center=0.3 - 0.2j, gain=1.0, phase=PhasePotential(n), phase_weight=1.0,
                        informed=np.arange(n) < 3, direction=direction, nu_max=np.inf)
    rng = np.random.default_rng(seed)
    r = law.center + rng.normal(0, 0.5, n) + 1j * rng.normal(0, 0.5, n)
    g = rng.uniform(0, 2 * np.pi, n)
    s = np.ones(n)

    def rhs(t, x):
        e = np.exp(1j * x[1])
        return s * e, law(x[0], e, s)

    dt = 2 * np.pi / IDEAL_STEPS_PER_ORBIT
    x = start = (r, g)
    steps = IDEAL_ORBITS * IDEAL_STEPS_PER_ORBIT
    for k in range(steps):
        if k == steps - IDEAL_STEPS_PER_ORBIT:
            before = x
        x = rk4_step(rhs, k * dt, x, dt)
    return law, start, before, x


@pytest.mark.parametrize("direction", [1, -1], ids=["counter-clockwise", "clockwise"])
def test_splay_law_reaches_the_splay_circle_in_both_directions(direction):
    """(4.15) + (4.29) reach the splay circle about c0 and circle it in the commanded sense.

    Three checks after 20 orbits (see the Floquet note above for the tolerance 1e-3):

    * phase gaps within 1e-3 rad of 2π/n (Theorem 7);
    * circle centres, computed here from the commanded sense of rotation as
      ``c_k = r_k + i·direction·|ω0|⁻¹ e^{iγ_k}`` (the centre lies to the left of the velocity
      for counter-clockwise motion, to the right for clockwise), within 1e-3 of c0: a law using
      ``|ω0|`` flies counter-clockwise circles whose centre by this formula is 2 radii away;
    * over the last orbit the course turned by ``direction · 2π`` (ν → ω0 s0 on the circle), to
      1e-2 rad: the bracket of (4.29) is then below the phase error, 1e-3.
    """
    law, start, before, (r, g) = _fly_ideal(direction)
    assert phase_spacing_error(start[1]) > 0.3  # the start is far from the splay state
    assert phase_spacing_error(g) < IDEAL_TOL
    centres = r + 1j * direction * np.exp(1j * g)  # radius 1, sense of rotation from `direction`
    assert np.max(np.abs(centres - law.center)) < IDEAL_TOL
    turned = g - before[1]
    assert np.allclose(turned, direction * 2 * np.pi, atol=1e-2)


def _mirror(veh, ctl, start):
    """The loop reflected in the x axis: y → −y, a clockwise storm and a clockwise formation.

    The reflection maps the sheared counter-clockwise Rankine vortex onto the clockwise one
    (``W_ref → −W_ref``: ``f(conj r) = conj(−f(r))``), positions to their conjugates, headings
    θ to −θ, the centre c0 (on the x axis) to itself and (4.29) with ω0 to (4.29) with −ω0.
    Altitudes, climb rates, speeds and the Aerosonde airspeed are unchanged.
    """
    fl = veh.flow
    mirror_flow = LogShearFlow(w_ref=-fl.w_ref, h0=fl.h0, h_ref=fl.h_ref, horizontal=fl.horizontal)
    steer = ctl.steering
    assert steer.center.imag == 0.0 and steer.direction == 1
    return (dataclasses.replace(veh, flow=mirror_flow),
            dataclasses.replace(ctl, steering=dataclasses.replace(steer, direction=-1)),
            ShearStart(r=np.conj(start.r), theta=-np.asarray(start.theta), z1=start.z1, z2=start.z2))


def test_fig45_loop_flown_clockwise_is_the_mirror_image_and_reaches_the_splay_state():
    """The Fig 4.5 loop (Aerosonde model (4.1), (4.22), (4.25), (4.29), sheared Rankine vortex,
    the compiled step) flown clockwise in the mirrored, clockwise storm is the mirror image of
    the counter-clockwise run, and the clockwise formation is the splay circle about c0.

    Tolerances: the reflection is an exact symmetry of the loop, so only rounding separates the
    runs; the loop contracts onto the formation, so rounding is not amplified much over the 3 h,
    and 1e-3 m of the 30 km positions (3e-8 relative), 1e-4 m of altitude, 1e-7 rad and 1e-7 m/s
    leave it six orders of magnitude; a law that lost the sign of ω0 anywhere flies the other way
    round and misses by kilometres. The splay tolerances are the file's own (``validation.phase_tol``
    0.1 rad, ``center_tol`` 1 km, Fig 4.5): the full loop does not share the ideal loop's exact
    convergence (the airspeed sags in climbs, so the speeds, and with them the phase rates, differ
    by up to ~1 m/s, Proposition 2), and the clockwise run must meet the claim the file makes for
    the counter-clockwise one.
    """
    p = load_problem("splay_aerosonde")
    veh, ctl, start = p.build_loop()
    kw = dict(t_final=p.simulation.t_final, dt=p.simulation.dt, record_every=60, aerosonde=p.aerosonde())
    ccw = fly_shear(veh, ctl, start, **kw)
    cw = fly_shear(*_mirror(veh, ctl, start), **kw)

    assert np.allclose(cw.r, np.conj(ccw.r), rtol=0, atol=1e-3)
    assert np.allclose(cw.z1, ccw.z1, rtol=0, atol=1e-4)
    assert np.allclose(np.angle(np.exp(1j * (cw.course + ccw.course))), 0.0, atol=1e-7)
    assert np.allclose(cw.speed, ccw.speed, rtol=0, atol=1e-7)

    v = p.validation
    radius, c0 = p.control.radius, p.control.center
    for tr, direction in ((ccw, 1), (cw, -1)):
        assert phase_spacing_error(tr.course[-1]) < v.phase_tol
        centres = tr.r[-1] + 1j * direction * radius * np.exp(1j * tr.course[-1])
        assert np.max(np.abs(centres - c0)) < v.center_tol
        # the last quarter orbit (~740 s at s0 = 42.7 m/s on 20.1 km): the course turned by
        # direction · s0 Δt / |ω0|⁻¹ ≈ direction · π/2, within the ~1 m/s speed spread (3 %)
        k = int(round(0.25 * 2 * np.pi * radius / p.control.speed / (tr.t[1] - tr.t[0])))
        turned = np.unwrap(tr.course[-k - 1:], axis=0)
        expected = direction * p.control.speed * (tr.t[-1] - tr.t[-k - 1]) / radius
        assert np.allclose(turned[-1] - turned[0], expected, rtol=0.1)


# ---------------------------------------------------------------------- the loop steers on its estimate
def _fig46(t_final: float, points: int = 9):
    """The Fig 4.6 problem (filter in the loop), shortened, with a coarser grid for speed."""
    p = load_problem("splay_estimated_flow", [f"simulation.t_final={t_final}", f"estimation.points={points}"])
    assert p.estimation.enabled
    return p


def _flow_of(est: dict[str, float], h_ref: float) -> LogShearFlow:
    """The control model (4.3)–(4.4) for ``Ω = (W_ref, h0, r_max, μ)``, built here from the flow
    classes (not through the estimator) so that the test does not share its mapping."""
    return LogShearFlow(w_ref=est["W_ref"], h0=est["h0"], h_ref=h_ref,
                        horizontal=RankineVortex(r_max=est["r_max"], v_max=1.0, mu=est["mu"]))


def _recorded_state(tr: ShearTrace, truth: LogShearFlow, k: int):
    """State ``(r, θ, z1, z2, v)`` at sample ``k``: the heading from the recorded ground velocity,
    ``v e^{iθ} = s e^{iγ} − f(r, z1)`` (4.6)."""
    r, z1 = tr.r[k], tr.z1[k]
    air = tr.speed[k] * np.exp(1j * tr.course[k]) - truth.velocity(r, altitude=z1)
    return r, np.angle(air), z1, tr.z2[k], tr.airspeed[k]


def _step(veh, ctl, aero, model: LogShearFlow, x, dt: float):
    """One RK4 step of the numpy laws steering on ``model``, vehicles in the truth, no gusts."""
    truth = veh.flow
    v0 = np.broadcast_to(np.asarray(veh.speed, dtype=float), np.shape(x[0]))

    def rhs(t, y):
        r, th, z1, z2, v = y
        f = truth.velocity(r, altitude=z1)
        u1, u2, _, _, _ = ctl(model, v0, r, th, z1, z2, veh.climb_rate_max, truth, f)
        dr, dth, dz1, dz2 = veh.rhs(r, th, z1, z2, u1, u2, 0.0, v, f)
        return dr, dth, dz1, dz2, aero.airspeed_rate(v, z2)

    return rk4_step(rhs, 0.0, x, dt)


# one-step tolerances: the recorded state is the compiled step's, the prediction the numpy laws'
# (held equal to 1e-9 relative over whole runs by tests/test_shear.py); after one step they agree
# to rounding (~1e-12 here). A model that is not the recorded estimate changes u1 and z2^d, hence
# θ and z2 after the 1 s step, by ~1e-4 rad and ~1e-2 m/s for the estimate errors of a 9-point grid.
STEP_TOL = {"r": 1e-6, "theta": 1e-9, "z1": 1e-9, "z2": 1e-9, "v": 1e-9}


def _miss(pred, rec) -> dict[str, float]:
    """Largest deviation of a predicted state from a recorded one, per component."""
    return {"r": float(np.max(np.abs(pred[0] - rec[0]))),
            "theta": float(np.max(np.abs(np.angle(np.exp(1j * (pred[1] - rec[1])))))),
            "z1": float(np.max(np.abs(pred[2] - rec[2]))),
            "z2": float(np.max(np.abs(pred[3] - rec[3]))),
            "v": float(np.max(np.abs(pred[4] - rec[4])))}


def test_fig46_loop_steers_on_the_estimate_it_records():
    """With the filter in the loop (Fig 4.6), every step is the one the recorded MAP estimate
    in force commands: re-running the numpy laws on ``Ω̂`` recorded at the last update at or
    before ``t`` reproduces the recorded commands ``z2^d`` (``climb_error + z2``) and the next
    recorded state; the truth, or the estimate before the latest update, does not.

    Checked at each update, the step after it and mid-interval. Tolerances: ``STEP_TOL`` (rounding;
    see its note) and 1e-9 m/s for ``z2^d``; the alternatives must miss by more than 1000 times
    the tolerance, so that the reproduction is a test of which model steers. No gusts
    (``vertical_noise = 0``), so that the state is the recorded one.
    """
    p = _fig46(1800.0)
    veh, ctl, start = p.build_loop()
    aero, dt, h_ref = p.aerosonde(), p.simulation.dt, p.flow.h_ref
    every = p.estimation.every
    tr = fly_shear(veh, ctl, start, t_final=p.simulation.t_final, dt=dt, record_every=1, aerosonde=aero,
                   estimator=p.estimation.build(h_ref), estimate_every=every, vertical_noise=0.0, seed=p.start.seed)
    truth = veh.flow
    assert np.allclose(tr.t, np.arange(tr.t.size) * dt)  # record_every = 1: sample k is step k
    assert np.allclose(tr.estimate_t, np.arange(tr.estimate_t.size) * every)
    estimates = [{q: float(tr.estimates[q][j]) for q in SHEAR_PARAMETERS} for j in range(tr.estimate_t.size)]
    per_update = int(round(every / dt))
    changed = 0
    for j in range(tr.estimate_t.size - 1):  # the last update (at t_final) steers no step
        model = _flow_of(estimates[j], h_ref)
        for k in (j * per_update, j * per_update + 1, j * per_update + per_update // 2):
            assert tr.estimate_t[j] <= tr.t[k] < tr.estimate_t[j + 1]
            x = _recorded_state(tr, truth, k)
            assert np.allclose(np.abs(tr.speed[k] * np.exp(1j * tr.course[k]) - truth.velocity(x[0], altitude=x[2])),
                               tr.airspeed[k], atol=1e-9)  # the heading reconstruction closes (4.6)
            _, _, zd, _, _ = ctl(model, np.broadcast_to(np.asarray(veh.speed, float), x[0].shape), x[0], x[1], x[2],
                                 x[3], veh.climb_rate_max, truth)
            assert np.allclose(zd - x[3], tr.climb_error[k], rtol=0, atol=1e-9), (j, k)
            rec = _recorded_state(tr, truth, k + 1)
            miss = _miss(_step(veh, ctl, aero, model, x, dt), rec)
            assert all(miss[c] < STEP_TOL[c] for c in STEP_TOL), (j, k, miss)
            on_truth = _miss(_step(veh, ctl, aero, truth, x, dt), rec)
            assert max(on_truth[c] / STEP_TOL[c] for c in STEP_TOL) > 1000, (j, k, on_truth)
        if j > 0 and estimates[j] != estimates[j - 1]:  # the new estimate steers from its own time stamp
            changed += 1
            k = j * per_update
            stale = _miss(_step(veh, ctl, aero, _flow_of(estimates[j - 1], h_ref), _recorded_state(tr, truth, k), dt),
                          _recorded_state(tr, truth, k + 1))
            assert max(stale[c] / STEP_TOL[c] for c in STEP_TOL) > 1000, (j, stale)
    assert changed >= 1  # the filter moved at least once, so the stale-estimate check ran


@dataclasses.dataclass(frozen=True)
class _PointPriorEstimator(ShearFlowEstimator):
    """A grid filter started on a point prior: all its mass on one grid node, so that no
    measurement can move the MAP estimate (the likelihood (4.32) multiplies zero elsewhere)."""

    node: tuple[int, int, int, int] = (0, 0, 0, 0)

    def filter(self) -> GridFilter:
        grid = super().filter().grid
        log_prior = np.full(grid.shape, -np.inf)
        log_prior[self.node] = 0.0
        return GridFilter(grid, log_prior=log_prior)


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "numpy"])
def test_fig46_loop_on_a_wrong_estimate_flies_differently(compiled):
    """A Fig 4.6 loop whose filter is pinned on the truth flies the truth-model loop; pinned on a
    wrong estimate (W_ref 30 % high, the rest true) it flies a different one.

    The grid has two nodes per axis, the truth and 1.3 times it; a point prior on a node fixes
    the MAP there whatever the measurements (the loop runs the real filter update and records
    the pinned estimate). Tolerances: pinned on the truth, the loop steers on a flow equal to the
    truth but built by the estimator, a separate code path (``model is not truth``): it must agree
    with the truth-model loop to rounding (1e-6 m, 1e-9 m/s). Pinned on the wrong W_ref, the
    mappings (4.11) and (4.14) give other turn and climb rates from the first step (the climb
    demand is clipped at ±z2_max at the start, so the turn rate shows first): the positions must
    be more than 1 cm apart after the first record interval (10 s) and the altitudes more than
    10 m apart somewhere in the 15 min, both four orders of magnitude above rounding. No gusts,
    so that the loops with and without a filter draw the same (no) noise. Both integration
    paths, since each takes its own model argument.
    """
    p = _fig46(900.0)
    veh, ctl, start = p.build_loop()
    truth = p.flow.truth()
    base = p.estimation.build(p.flow.h_ref)
    bounds = {q: (truth[q], 1.3 * truth[q]) for q in SHEAR_PARAMETERS}
    kw = dict(t_final=p.simulation.t_final, dt=p.simulation.dt, record_every=10, aerosonde=p.aerosonde(),
              estimate_every=p.estimation.every, vertical_noise=0.0, seed=p.start.seed, compiled=compiled)
    on_truth = fly_shear(veh, ctl, start, **kw)
    runs = {}
    for name, node in (("right", (0, 0, 0, 0)), ("wrong", (1, 0, 0, 0))):
        est = _PointPriorEstimator(bounds, points=2, sigma=base.sigma, h_ref=base.h_ref, node=node)
        runs[name] = tr = fly_shear(veh, ctl, start, estimator=est, **kw)
        pinned = {q: bounds[q][i] for q, i in zip(SHEAR_PARAMETERS, node)}
        for q in SHEAR_PARAMETERS:  # the loop reports the pinned estimate at every update
            assert tr.estimate_t.size > 3 and np.allclose(tr.estimates[q], pinned[q], rtol=1e-12), q

    right, wrong = runs["right"], runs["wrong"]
    assert np.allclose(right.r, on_truth.r, rtol=0, atol=1e-6)
    assert np.allclose(right.z1, on_truth.z1, rtol=0, atol=1e-6)
    assert np.allclose(right.climb_error, on_truth.climb_error, rtol=0, atol=1e-9)

    assert np.array_equal(wrong.r[0], on_truth.r[0])  # the same start
    assert np.max(np.abs(wrong.r[1] - on_truth.r[1])) > 1e-2  # apart within the first record interval
    assert np.max(np.abs(wrong.z1 - on_truth.z1)) > 10.0
