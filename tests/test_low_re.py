"""Station-holding at low Reynolds number (Fig 7.12): the street's compiled Routh step against the
reference, the reduced model (7.32)–(7.33) against the library's flow, the handover, the particle
filter on its own model, the loop obeying (7.30)/(7.17), bad fields named, and convergence
of the shipped file from 21 starts with model error (the renewal and the compiled likelihood are
tested in test_low_re_renewal.py)."""

import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.problems.lateral_line_loop.validate import validate
from trajopt.solvers import solve
from trajopt.errors import ProblemValueError
from trajopt.estimation.particle import ParticleFilter
from trajopt.flows.foil import FoilVortexFlow, JoukowskiFoil, KarmanStreet, routh_velocity
from trajopt.flows.moving_street import MovingStreet, street_dw, street_routh_velocity
from trajopt.lateral_line import LateralLine
from trajopt.lateral_line.single_vortex import PARTICLE_NAMES, LineGeometry, SingleVortexModel

FLOW = (84.9, 105.6, 130.7, 161.0, -84.9, -105.6, -130.7, -161.0)
PRESSURE = (156.3, 170.7, -156.3, -170.7)
SHORT = ["seeds.n=2", "loop.duration=12.0", "validation.transient=6.0"]


def _model(foil=None, **kw) -> SingleVortexModel:
    line = LateralLine(foil=foil or JoukowskiFoil(), flow_angles_deg=FLOW, pressure_angles_deg=PRESSURE,
                       measurement="normal_sq")
    return SingleVortexModel(LineGeometry(line), **kw)


# ---------------------------------------------------------------------- the street (7.7)–(7.10)
def test_street_potential_and_routh_rule_equal_the_reference():
    foil = JoukowskiFoil(xi0=-1.45)
    z = np.array([-20 + 2.9j, -12 - 3j, 3 + 6j, 8 - 4.5j])
    g = np.array([-2.3, 2.3, -1.0, 2.0])
    np.testing.assert_allclose(street_routh_velocity(foil, 0.2, 0.05, z, g), routh_velocity(foil, 0.2, 0.05, z, g),
                               rtol=1e-12, atol=1e-14)
    pts = np.array([-9 + 1j, 0 + 4j, 3 - 3.5j])
    ref = FoilVortexFlow(foil=foil, U=0.2, alpha=0.05, vortices=tuple(z), gammas=tuple(g)).velocity(pts)
    xi = foil.to_xi(pts)
    got = np.conj(street_dw(foil, 0.2, 0.05, xi, foil.to_xi(z), g) / foil.dz_dxi(xi))
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-14)


def test_moving_street_held_still_is_the_karman_street():
    ks = KarmanStreet(foil=JoukowskiFoil(xi0=-1.45), x_obs=-30.0, d=5.87)
    ref = ks.simulate(5.0, 0.02)[-1]
    ms = MovingStreet(ks, substep=0.02)
    for _ in range(50):
        ms.advance(0.1)
    assert ms.positions.size == ref.positions.size > 0
    np.testing.assert_allclose(np.sort_complex(ms.positions), np.sort_complex(ref.positions), atol=1e-9)
    np.testing.assert_allclose(ms.velocity_at(ks.foil.to_xi(np.array([-3 + 4j]))), ks.flow(ref).velocity(np.array([-3 + 4j])),
                               rtol=1e-10)


def test_one_vortex_per_cycle_halves_the_shedding_rate():
    ks = KarmanStreet(x_obs=-300.0, d=5.87, x_end=100.0)  # far upstream: no vortex reaches the foil in 4 s
    counts = []
    for n in (1, 2):
        ms = MovingStreet(ks, substep=0.05, vortices_per_cycle=n)
        ms.advance(4.0)
        counts.append(ms.positions.size)
    # ω = St U/d = 0.75 Hz: 4 s shed 3 (n = 1) or 6 (n = 2) vortices, the first at t = 0
    assert counts == [int(np.ceil(4.0 * 0.7496)), int(np.ceil(8.0 * 0.7496))]


# ---------------------------------------------------------------------- the reduced model (7.32)–(7.33)
def test_single_vortex_measurements_and_speed_equal_the_library_flow():
    m = _model(U=0.2)
    line = m.geometry.line
    tips, nrm, _ = line.flow_geometry()
    p = np.array([[1.0, 5.87, -12.0, -1.17], [-2.0, 5.0, -9.0, 1.4]])
    beta = m.measure(p)
    for k in range(2):
        zv = complex(p[k, 2], p[k, 0] - np.sign(p[k, 3]) * p[k, 1] / 2)  # (7.32): clockwise on the upper row
        assert m.vortex_position(*p[k]) == pytest.approx(zv)
        flow = FoilVortexFlow(foil=line.foil, U=0.2, vortices=(zv,), gammas=(p[k, 3],))
        np.testing.assert_allclose(beta[k, :8], np.real(np.conj(nrm) * flow.velocity(tips)), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(beta[k, 8:], line.measurements(flow, flow.params)[8:], rtol=1e-12, atol=1e-14)
        ref = 100 * routh_velocity(line.foil, 0.2, 0.0, np.array([zv]), np.array([p[k, 3]])).real[0]
        assert m.x_velocity(p[k:k + 1])[0] == pytest.approx(max(ref, 10.0), rel=1e-12)


def test_handover_and_obstacle_motion():
    m = _model(U=0.2, vortices_per_cycle=2, strouhal=0.22)
    xc = m.geometry.centre_x()
    gap = 5.87 / (2 * 0.22)  # d/(n St)
    p = np.array([[1.0, 5.87, xc + 0.5 * gap - 0.01, -1.17], [1.0, 5.87, xc - 2.0, 1.17]])
    v = m.x_velocity(p - np.array([0.2, 0.0, 0.0, 0.0]))  # the speed where (7.16) has moved the row
    out = m.propagate(p.copy(), 0.1, np.random.default_rng(0), u=2.0)
    assert out[:, 0] == pytest.approx([0.8, 0.8])  # ẏ_obs = −u_1 (7.16)
    assert out[0, 2] == pytest.approx(p[0, 2] + 0.1 * v[0] - gap) and out[0, 3] == 1.17  # handed over, sign flipped
    assert out[1, 2] == pytest.approx(p[1, 2] + 0.1 * v[1]) and out[1, 3] == 1.17
    far = m.nearest(np.array([[0.0, 5.87, xc - 2.2 * gap, 1.17]]))  # two spacings upstream: the nearest is two on
    assert far[0, 2] == pytest.approx(xc - 0.2 * gap) and far[0, 3] == 1.17
    known = _model(U=0.2, vortices_per_cycle=2, frequency=0.75)
    assert known.spacing(np.array([3.0, 9.0])) == pytest.approx([20.0 / 1.5, 20.0 / 1.5])


@pytest.mark.parametrize("y_true", [0.0, 3.0])
def test_particle_filter_finds_the_obstacle_from_its_own_model(y_true):
    """With the reduced model as the truth (no street), 500 particles recover (y_obs, d) in 20 s."""
    m = _model(U=0.2, vortices_per_cycle=2)
    rng = np.random.default_rng(0)
    truth = m.nearest(np.array([[y_true, 5.87, -25.0, -1.17]]))
    n = 500
    x = m.nearest(np.column_stack([rng.uniform(-10, 10, n), rng.uniform(2, 10, n), rng.uniform(-20, 3, n),
                                   rng.choice([-1.0, 1.0], n) * rng.uniform(0.9, 1.45, n)]))
    pf = ParticleFilter(x, PARTICLE_NAMES, rng=1, propagate=m.propagate,
                        process_std={"y_obs": 0.0, "d": 0.0, "x_v": 0.5, "gamma": 0.0},
                        jitter={"y_obs": 0.1, "d": 0.05, "x_v": 0.3, "gamma": 0.05}, bounds={"d": (1.0, 12.0)})
    sig = np.r_[np.full(8, 0.03), np.full(6, 0.08)]
    est = []
    for _ in range(200):
        beta = m.measure(truth)[0] + rng.normal(0.0, 1.0, 14) * sig
        e = pf.update(lambda p, b: m.log_likelihood(p, b, sig), beta)
        est.append((e.mean["y_obs"], e.mean["d"]))
        m.propagate(truth, 0.1, rng, u=0.0)
        pf.motion_update(0.1, u=0.0)
    y, d = np.median(np.array(est)[100:], axis=0)
    assert abs(y - y_true) < 1.0 and abs(d - 5.87) < 1.0


# ---------------------------------------------------------------------- the closed loop
@pytest.fixture(scope="module")
def short_run():
    return solve(load_problem("station_holding_low_re", overrides=SHORT), "simulate")


def test_loop_obeys_the_law_and_the_street_moves_with_the_foil(short_run):
    p = short_run.problem
    for tr in short_run.details["traces"]:
        L = tr.loop
        np.testing.assert_allclose(L.command, p.loop.gain * (L.estimate["y_obs"] - p.loop.target), rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.diff(np.r_[L.q, L.final_q]), -L.command * L.dt, rtol=0, atol=1e-9)  # (7.17)
        assert tr.n_vortices.min() >= 1  # the street reaches the foil and keeps coming
    assert len(short_run.details["traces"]) == 3


def test_result_holds_the_fields_and_the_bias_follows_from_the_traces(short_run):
    ex = short_run.to_dict()["extra"] if "extra" in short_run.to_dict() else short_run.extra
    for key in ("final_state", "final_estimate", "truth", "settling_time", "steady_state_error", "diameter_bias"):
        assert key in ex
    p = short_run.problem
    d_med = [np.median(t.loop.estimate["d"][t.loop.t >= p.validation.transient]) for t in short_run.details["traces"]]
    assert short_run.extra["diameter_bias"] == pytest.approx(np.mean(d_med) - p.truth.d, rel=1e-12)
    v = validate(short_run)
    assert {c.name for c in v.verdict.checks} == {"within_ultimate_bound", "final_within_bound", "steady_state_error",
                                                   "filter_error", "diameter_estimate", "seeded_runs"}
    assert not v.passed and "seeded_runs" in {c.name for c in v.verdict.failed}  # 2 seeded runs are not 20
    # the text's over-estimate is the reproduction record's claim, measured on the same bias
    over = [c for c in v.reproduction if "over-estimated" in c.claim]
    assert len(over) == 1 and over[0].figure == "7.12" and over[0].measured == pytest.approx(v.summary["diameter_bias"])
    assert over[0].tolerance.startswith(f"in [{p.validation.bias_min:g}, ")


def test_over_estimate_claim_fails_on_a_wrong_diameter_bias(short_run):
    """Fed a run whose median d̂ is the truth (no bias) or 6 cm above it (beyond the deflected
    street's width), the over-estimate claim does not hold; the old check (bias >= 0) passed both."""
    import dataclasses

    def shifted(to):
        traces = []
        for t in short_run.details["traces"]:
            est = dict(t.loop.estimate, d=np.full_like(t.loop.estimate["d"], short_run.problem.truth.d + to))
            traces.append(dataclasses.replace(t, loop=dataclasses.replace(t.loop, estimate=est)))
        return dataclasses.replace(short_run, details={**short_run.details, "traces": traces})

    for to in (0.0, 6.0):
        over = [c for c in validate(shifted(to)).reproduction if "over-estimated" in c.claim][0]
        assert over.measured == pytest.approx(to) and not over.holds, to
    assert [c for c in validate(shifted(2.0)).reproduction if "over-estimated" in c.claim][0].holds


@pytest.mark.parametrize("override, field", [
    ("street.vortices_per_cycle=3", "street.vortices_per_cycle"),
    ("street.circulation=-1.0", "street.circulation"),
    ("particles.n=5", "particles.n"),
    ("particles.gamma=[2.0, 1.0]", "particles.gamma"),
    ("particles.jitter=[0.1, 0.1]", "particles.jitter"),
    ("seeds.q0_range=[-20.0, 5.0]", "seeds.q0_range"),
    ("flow.x_obs=-9.0", "flow.x_obs"),
    ("street.known_frequency=-1.0", "street.known_frequency"),
])
def test_bad_fields_are_named(override, field):
    with pytest.raises(ProblemValueError) as exc:
        load_problem("station_holding_low_re", overrides=[override])
    assert exc.value.field == field


def test_station_holding_holds_from_21_starts_with_model_error():
    """Fig 7.12 from the nominal start and 20 seeded ones, with model error: every run's mean
    |y_obs| after 10 s at most 2 cm (measured worst 1.71 cm), the worst run's 90th percentile of
    the filter's error at most 5 cm (measured 4.69 cm), every median d̂ within 1.5 cm of [d, w]
    with w the street's deflected width at the array (measured d̂ − d from −0.19 to +3.96 cm,
    w = 9.44 cm), and the diameter over-estimated on average (measured +2.45 cm), as the text reports.
    The whole file (21 runs of 20 s) takes about 5 s, so it runs by default: a vortex process noise
    100× too small (the m/s → cm conversion dropped) fails its filter error (measured 6.7 cm > 5 cm)."""
    r = solve(load_problem("station_holding_low_re"), "simulate")
    p = r.problem
    assert p.truth.xi0 != p.foil.xi0 and p.truth.U != p.flow.U and p.truth.x_obs != p.flow.x_obs
    v = validate(r)
    assert v.passed, v.verdict.reasons()
    assert v.summary["diameter_bias"] > 0
    assert all(c.holds for c in v.reproduction) and len(v.reproduction) == 2
    assert len(v.summary["steady_state_error"]) == 21
