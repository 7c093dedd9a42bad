"""Claims of §5.4 about the adaptive missions (Table 1), tested on the missions' outcomes.

Figs 5.12–5.13 (strong vortex, χ = (|c0|, radius), candidates restricted to those feasible
under the *estimated* flow) and Fig 5.9 (moderate vortex, radius 10). Whether a chosen circle
can be flown in the *true* flow is decided here by flying it: five vehicles start on the circle
and are steered by (3.77) with the true flow; the circle is held if every vehicle keeps moving
and the centres of curvature stay on the prescribed centre. That instrument is checked against
Theorem 1 in the default run; the Monte Carlo tests are slow.
"""

from functools import lru_cache

import joblib
import numpy as np
import pytest

from trajopt.problems import load_problem
from trajopt.adaptive.mission import run_mission
from trajopt.control.feasibility import circle_feasibility_map
from trajopt.flows import RankineVortex
from trajopt.observability.formations import start_on_circle
from trajopt.kernels.planar_circle import fly_circle

R_MAX = 30.0
#: targets.md, Chapter 5, Figs 5.12–5.13 and 5.9 (the reference ran 400 missions each).
FIG_5_13 = {
    "infeasible_under_truth_below": 0.05,  # "< 5 % of iterations infeasible under the true flow"
    "center_over_r_max": 1.0,              # "mean centre tends to r_max" ...
    "center_tolerance": 0.1,               # ... within Fig 5.8's band (±0.1 r_max)
    "at_origin_chi": (0.0, R_MAX),         # "many iterations choose χ = (0, r_max)":
    "at_origin_fraction_at_least": 0.1,    # 'many' read as ≥ 10 % of iterations in that one cell
}
FIG_5_9 = {"first_to_last_spread_ratio_at_least": 2.0}  # "the standard deviation decreases"
MISSIONS = 20          # per study: ~1.5 % standard error on a 5 % fraction of 180 iterations
HELD = {"horizon": 150.0, "centre_drift_over_radius": 0.1, "stall_speed": 0.005, "vehicles": 5}


def circle_is_held(flow: RankineVortex, distance: float, radius: float) -> bool:
    """Fly the circle (|c0| = distance, on the imaginary axis) in ``flow`` for one T_opt.

    Held: every vehicle's ground speed stays above ``stall_speed`` and every centre of
    curvature ``r + i·radius·e^{iγ}`` stays within ``0.1 radius`` of the prescribed centre.
    """
    h = HELD
    r0, h0, _ = start_on_circle(flow, 1j * distance, radius, h["vehicles"])
    r, th = r0[0], h0[0]
    for _ in range(int(h["horizon"])):
        r, th = fly_circle("rankine", flow.params, flow.params, r, th, radius, distance=distance, gain=0.1,
                           u_max=np.pi / 2, nu_max=np.pi / 2, dt=0.1, nsteps=10)
        w = np.exp(1j * th) + flow.velocity(r)
        speed = np.abs(w)
        if not (np.all(np.isfinite(speed)) and speed.min() >= h["stall_speed"]):
            return False
        centres = r + 1j * radius * w / speed
        if np.abs(centres - 1j * distance).max() > h["centre_drift_over_radius"] * radius:
            return False
    return True


@lru_cache(maxsize=None)
def _held_in_strong_truth(distance: float, radius: float) -> bool:
    return circle_is_held(RankineVortex(R_MAX, 1.2, 0.8), distance, radius)


@pytest.mark.parametrize("distance, radius", [
    (22.0, 22.0), (0.0, 30.0), (60.0, 10.0), (20.0, 40.0),   # Theorem 1 feasible with margin
    (30.0, 10.0), (32.0, 22.0), (72.0, 38.0), (48.0, 34.0),  # crossing the strong annulus against the flow
])
def test_flying_a_circle_agrees_with_theorem_1_in_the_strong_vortex(distance, radius):
    """The instrument the Fig 5.13 test uses, against Theorem 1 (3.35) on clear-cut circles
    (the verdict unchanged with v_max scaled by 0.95 or 1.05). (72, 38) stalls on the circle without leaving
    it; (30, 10) and (32, 22) are swept off it."""
    flow = RankineVortex(R_MAX, 1.2, 0.8)
    theorem = bool(circle_feasibility_map(flow, radius, [0.0], [distance]).values[0, 0])
    assert circle_is_held(flow, distance, radius) == theorem


def _missions(name: str, n: int, overrides: tuple[str, ...] = ()) -> list:
    mission = load_problem(f"problems/{name}.toml", list(overrides)).mission()
    rows = joblib.Parallel(n_jobs=2)(joblib.delayed(run_mission)(mission, seed) for seed in range(n))
    return [r.summary() for r in rows]


@pytest.fixture(scope="module")
def strong():
    return _missions("adaptive_strong", MISSIONS)


@pytest.fixture(scope="module")
def strong_file_moderate_vortex():
    """The strong-flow file (same candidates, prior, feasibility filter and seeds) with the
    moderate vortex's v_max of Figs 5.8–5.11: only the flow's strength differs."""
    return _missions("adaptive_strong", MISSIONS, ("flow.v_max=0.6",))


def _chi(rows) -> np.ndarray:
    """(missions, iterations, 2): (|c0|, radius) / r_max."""
    return np.stack([r.chi for r in rows]) / R_MAX


@pytest.mark.slow
def test_fig_5_13_few_iterations_infeasible_under_the_true_flow(strong):
    chi = np.concatenate([r.chi for r in strong])
    infeasible = np.array([not _held_in_strong_truth(float(d), float(a)) for d, a in chi])
    assert infeasible.mean() < FIG_5_13["infeasible_under_truth_below"], infeasible.mean()


@pytest.mark.slow
def test_fig_5_13_radii_larger_than_in_moderate_flow(strong, strong_file_moderate_vortex):
    """Mean radius over missions and iterations (after the first, chosen from the random
    initial estimate): strong flow's above the moderate vortex's by more than 3 standard errors,
    everything else the same (against ``adaptive_montecarlo.toml`` instead, the claim also held
    with the strong file flown at v_max = 0.6: its other settings, not the flow, made the radii
    larger)."""
    s, m = _chi(strong)[:, 1:, 1], _chi(strong_file_moderate_vortex)[:, 1:, 1]
    se = np.hypot(s.mean(axis=1).std(ddof=1), m.mean(axis=1).std(ddof=1)) / np.sqrt(MISSIONS)
    assert s.mean() - m.mean() > max(3 * se, 0.0) and s.mean() > m.mean(), (s.mean(), m.mean())


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured with the round-off check of the shipped file (20 missions): every "
                                       "mission settles at χ = (4, 28), mean |c0|/r_max 0.13; without the check it "
                                       "settled at (28, 30) or (22, 22) as round-off decided")
def test_fig_5_13_mean_centre_tends_to_r_max(strong):
    last = _chi(strong)[:, -1, 0]
    assert abs(last.mean() - FIG_5_13["center_over_r_max"]) <= FIG_5_13["center_tolerance"], last.mean()


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured on the shipped model (20 missions, 180 iterations): no iteration "
                                       "chooses χ = (0, r_max), whose ξ is ∞ (a circle concentric with the vortex "
                                       "sees one flow speed); the reference's histogram has many there")
def test_fig_5_13_many_iterations_choose_the_circle_of_radius_r_max_about_the_origin(strong):
    chi = np.concatenate([r.chi for r in strong])
    at = np.all(chi == np.array(FIG_5_13["at_origin_chi"]), axis=1)
    assert at.mean() >= FIG_5_13["at_origin_fraction_at_least"], at.mean()


@pytest.mark.slow
def test_fig_5_13_iterations_settle_next_to_the_circle_of_radius_r_max_about_the_origin(strong):
    """What does hold of that claim: after the first optimisation every mission settles on the
    candidate next to (0, r_max) — |c0| two nodes (0.13 r_max) off the centre, radius one node
    (0.93 r_max) short (measured: 160 of 180 iterations at (4, 28), every mission's last)."""
    chi = _chi(strong)
    assert np.all(chi[:, -1, 0] <= 0.15) and np.all(np.abs(chi[:, -1, 1] - 1.0) <= 0.1), chi[:, -1]
    near = (chi[:, 1:, 0] <= 0.15) & (np.abs(chi[:, 1:, 1] - 1.0) <= 0.1)
    assert near.mean() >= 0.8, near.mean()


def test_a_circle_concentric_with_the_vortex_is_unobservable():
    """Why no iteration can choose (0, r_max): the steady score of the concentric circle is ξ = ∞
    under the truth (every vehicle sees the same flow speed whatever the parameters), its
    neighbour (4, 28) has a finite ξ."""
    m = load_problem("problems/adaptive_strong.toml").mission()
    from trajopt.adaptive.mission import score_candidates

    est = np.array(m.truth.params, dtype=float)
    r = np.zeros((1, m.fleet.n), dtype=complex)
    xi = score_candidates(m, est, r, np.zeros((1, m.fleet.n)), np.array([0.0, 4.0]), np.array([30.0, 28.0]))
    assert np.isinf(xi[0]) and np.isfinite(xi[1])


@pytest.mark.slow
def test_fig_5_9_spread_of_the_centre_shrinks_with_iteration():
    """Fig 5.9 (radius 10, random initial positions and estimates): the standard deviation of
    |c0|*/r_max over missions decreases with iteration — never rising above the previous
    iteration's by more than its sampling error, and at the end at most half the first."""
    chi = _chi(_missions("adaptive_moderate", MISSIONS))[..., 0]
    std = chi.std(axis=0, ddof=1)
    slack = 2.0 / np.sqrt(2 * (MISSIONS - 1))  # relative standard error of a sample std, ×2
    assert np.all(std[1:] <= std[:-1] * (1 + slack) + 1e-12), std
    assert std[0] >= FIG_5_9["first_to_last_spread_ratio_at_least"] * std[-1], std


def _xi_under_round_off(name: str, distance: float, radius: float, perturbed: int = 6) -> np.ndarray:
    """The steady score (5.5) of one candidate under the true estimate, its start headings moved by
    at most 2 ulp (``perturbed`` patterns, seeded) — the size of a change of libm or of operation order."""
    from trajopt.observability.formations import formation_gramians
    from trajopt.observability.gramian import metric

    m = load_problem(f"problems/{name}.toml").mission()
    est = np.array(m.truth.params, dtype=float)
    flow = RankineVortex(*est)
    r0, h0, _ = start_on_circle(flow, np.array([1j * distance]), np.array([radius]), m.fleet.n)
    steps = np.random.default_rng(0).integers(-2, 3, (perturbed, h0.shape[1]))
    steps[0] = 0
    h = h0 + steps * np.spacing(np.abs(h0))
    w, status = formation_gramians(flow, est, m.scoring.perturbation * np.abs(est), np.repeat(r0, perturbed, axis=0),
                                   h, np.full(perturbed, radius), distance=np.full(perturbed, distance),
                                   gain=m.steering.gain, u_max=m.fleet.u_max, nu_max=m.steering.nu_max,
                                   horizon=m.scoring.gramian_horizon, dt=m.dt)
    assert np.all(status == 0)
    return metric(w, m.scoring.metric)


def test_strong_vortex_steady_scores_are_decided_by_round_off():
    """Why Fig 5.13's settling point is not a reproducible number (docs/studies/adaptive_sampling.md, "Fig 5.13").

    In the strong vortex (v_max = 1.2 above the vehicles' unit speed) the perturbed closed loops of
    the two circles the missions settle on, χ = (22, 22) and (28, 30), are so sensitive that moving
    the start headings by 2 ulp moves ξ by more than 10 %: which of the two wins is decided by
    round-off. In the moderate vortex the Fig 5.8 optimum's ξ does not move by 1e-6.
    """
    for distance, radius in ((22.0, 22.0), (28.0, 30.0)):
        xi = _xi_under_round_off("adaptive_strong", distance, radius)
        assert xi.max() > 1.1 * xi.min(), (distance, radius, xi)
    xi = _xi_under_round_off("adaptive_moderate", 28.0, 10.0)
    assert xi.max() < (1 + 1e-6) * xi.min(), xi


def _strong_mission_under_round_off(check: bool, ulps: int):
    """χ* of the strong-vortex mission (seed 1) with every steady start heading of the scoring moved
    by ``ulps`` ulp (alternately up and down by vehicle), ``observability.roundoff_check = check``."""
    import trajopt.adaptive.mission as am

    mission = load_problem("problems/adaptive_strong.toml", [f"observability.roundoff_check={str(check).lower()}"]).mission()
    placed = am.start_on_circle

    def moved(*args, **kwargs):
        r0, h0, rest = placed(*args, **kwargs)
        sign = np.where(np.arange(h0.shape[-1]) % 2 == 0, 1.0, -1.0)
        return r0, h0 + sign * ulps * np.spacing(np.abs(h0)), rest

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(am, "start_on_circle", moved)
        return am.run_mission(mission, 1, shared_scores=False).chi


def test_the_round_off_check_makes_the_strong_vortex_decision_reproducible():
    """Fig 5.13's mission (issue: its outcome decided by round-off). Without the check, moving
    the scoring's start headings by 2 ulp changes the formations the mission chooses; with
    ``observability.roundoff_check`` (the shipped ``adaptive_strong.toml``) the candidates whose
    score moves by more than 1e-6 under a 4-ulp move are unusable, and the chosen formations are
    the same at 0, +2 and −3 ulp."""
    assert load_problem("adaptive_strong").mission().scoring.roundoff_check
    plain = [_strong_mission_under_round_off(False, k) for k in (0, 2)]
    assert not np.array_equal(plain[0], plain[1])
    checked = [_strong_mission_under_round_off(True, k) for k in (0, 2, -3)]
    for chi in checked[1:]:
        np.testing.assert_array_equal(chi, checked[0])


def test_roundoff_stable_compares_relative_change():
    """The check's two pieces: the heading move is ±4 ulp by vehicle; agreement is relative, both
    infinite agree, a NaN never does."""
    from trajopt.adaptive.mission import ROUNDOFF_RTOL, roundoff_moved, roundoff_stable

    h = np.array([[0.3, -2.0, 1.0e-3]])
    np.testing.assert_array_equal(roundoff_moved(h) - h, np.array([[4, -4, 4]]) * np.spacing(np.abs(h)))
    a = np.array([1.0, 1.0, 1e-3, np.inf, np.nan, 2.0])
    b = a * np.array([1 + 0.5 * ROUNDOFF_RTOL, 1 + 2 * ROUNDOFF_RTOL, 1 - 0.5 * ROUNDOFF_RTOL, 1.0, 1.0, 1.0])
    b[5] = np.inf
    assert roundoff_stable(a, b).tolist() == [True, False, True, True, False, False]
