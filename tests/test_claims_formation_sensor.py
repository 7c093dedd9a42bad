"""Reproduction records of formation selection (Figs 5.4, 5.6) and sensor placement (Figs 7.3–7.9).

The shipped files' claims hold; each claim fails on a plausible wrong map or summary (a minimum
at the first local minimum, a finite ξ inside the core, subsets in the wrong order, an optimum
on a large circle, a metric peaking off the nose, a crossover at the wrong speed, a loop outside
its bound); and the record is kept apart from the design verdict (the E-optimal slot design fails
its closed loop while the prototype's claims hold).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import xarray as xr

from trajopt.problems import load_problem
from trajopt.problems.formation.claims import reproduction_claims as formation_claims
from trajopt.problems.sensor.claims import reproduction_claims as sensor_claims


@pytest.fixture(scope="module")
def fig54():
    import trajopt

    return trajopt.run(load_problem("rankine_circle_center"))


def _holds(claims) -> list[bool]:
    return [c.holds for c in claims]


# --- formation selection --------------------------------------------------------------------

def test_fig_5_4_claims_hold_on_the_shipped_map(fig54):
    claims = fig54.validation.reproduction
    assert [c.figure for c in claims] == ["5.4"] * 3 and all(_holds(claims)), [c.to_dict() for c in claims]
    assert claims[0].measured == {"largest_infinite": 20.0, "smallest_finite": 21.0}
    assert claims[1].measured == pytest.approx(28.0 / 30.0)


def _fig54_like(xi: np.ndarray, best: float):
    p = load_problem("rankine_circle_center")
    d = np.arange(0.0, 81.0)
    ds = xr.Dataset({"unobservability_index": (("center_distance", "radius"), xi[:, None])},
                    coords={"center_distance": d, "radius": [10.0]})
    return SimpleNamespace(problem=p, map=ds, x={"center_distance": best, "radius": 10.0})


def _fig54_xi() -> np.ndarray:
    d = np.arange(0.0, 81.0)
    return np.where(d <= 20.0, np.inf, 100.0 + (d - 28.0) ** 2)


def test_fig_5_4_claims_fail_on_plausible_wrong_maps():
    assert all(_holds(formation_claims(_fig54_like(_fig54_xi(), 28.0))))
    finite_inside = _fig54_xi()
    finite_inside[15] = 300.0
    assert _holds(formation_claims(_fig54_like(finite_inside, 28.0))) == [False, True, True]
    assert _holds(formation_claims(_fig54_like(_fig54_xi(), 25.0))) == [True, False, True]  # the first local minimum
    dip = _fig54_xi()
    dip[60] = dip[59] * 0.99
    assert _holds(formation_claims(_fig54_like(dip, 28.0))) == [True, True, False]


def _fig56_like(best: tuple[float, float], swap: bool = False, finite_inside: bool = False):
    from trajopt.problems.formation.problem import pattern_subset

    p = load_problem("rankine_circle_map")
    d, a = np.arange(0.0, 81.0, 2.0), np.arange(1.0, 41.0, 3.0)
    dd, aa = np.meshgrid(d, a, indexing="ij")
    sub = pattern_subset(dd, aa, 30.0)
    level = {"inside": np.inf, "crossing": 1e2, "enclosing": 1e3, "outside": 1e6}
    if swap:
        level["crossing"], level["enclosing"] = level["enclosing"], level["crossing"]
    xi = np.vectorize(level.get)(sub).astype(float)
    if finite_inside:
        xi[(dd == 10.0) & (aa == 19.0)] = 50.0  # d + a = 29: just inside the core
    ds = xr.Dataset({"unobservability_index": (("center_distance", "radius"), xi)},
                    coords={"center_distance": d, "radius": a})
    return SimpleNamespace(problem=p, map=ds, x={"center_distance": best[0], "radius": best[1]})


def test_fig_5_6_claims_fail_on_plausible_wrong_maps():
    assert all(_holds(formation_claims(_fig56_like((28.0, 9.0)))))
    assert _holds(formation_claims(_fig56_like((28.0, 9.0), finite_inside=True))) == [False, True, True]
    assert _holds(formation_claims(_fig56_like((28.0, 9.0), swap=True))) == [True, False, True]
    assert _holds(formation_claims(_fig56_like((28.0, 20.0)))) == [True, True, False]  # a large circle
    assert _holds(formation_claims(_fig56_like((50.0, 9.0)))) == [True, True, False]  # centred far out


def test_fig_5_6_claims_hold_on_the_shipped_map():
    import trajopt

    claims = trajopt.run(load_problem("rankine_circle_map")).validation.reproduction
    assert [c.figure for c in claims] == ["5.6"] * 3 and all(_holds(claims)), [c.to_dict() for c in claims]


def test_no_record_outside_the_figures_setting(fig54):
    other = SimpleNamespace(problem=load_problem("holland_circle_map"), map=fig54.map, x=fig54.x)
    assert formation_claims(other) == ()
    fleet = SimpleNamespace(problem=load_problem("rankine_circle_center", ["vehicles.n=3"]), map=fig54.map, x=fig54.x)
    assert formation_claims(fleet) == ()


# --- sensor placement -----------------------------------------------------------------------

def _summary(**change) -> dict:
    s = {"envelope": {"diag_0": {"max_deviation_deg": 0.0}, "diag_1": {"max_deviation_deg": 4.0},
                      "unobservability_index": {"max_deviation_deg": 0.0}, "trace": {"max_deviation_deg": 0.0},
                      "log_det": {"max_deviation_deg": 0.0}, "trace_inverse": {"max_deviation_deg": 1.0}},
         "montecarlo": {"heuristic_beats": 0.9999, "design_beats": 1.0, "n_random": 10000},
         "modalities": {"prototype": {"one_shot": {"flow": {"entropy": 8.1}, "pressure": {"entropy": 7.7},
                                                   "fused": {"entropy": 7.6}}, "crossover_U_0.5nat": 0.296}},
         "rheotaxis_prototype": {"final_alpha_deg": 0.2, "alpha_des_deg": 0.0, "bound_deg": 4.8}}
    for path, value in change.items():
        *head, last = path.split("__")
        node = s
        for k in head:
            node = node[k]
        node[last] = value
    return s


def test_sensor_claims_hold_on_the_right_summary_and_fail_on_plausible_wrong_ones():
    assert all(_holds(sensor_claims(_summary(), 0.5))) and len(sensor_claims(_summary(), 0.5)) == 6
    wrong = {"envelope__diag_0__max_deviation_deg": 1.0, "envelope__diag_1__max_deviation_deg": 6.0,
             "montecarlo__heuristic_beats": 0.9995,
             "modalities__prototype__one_shot__fused__entropy": 7.8,
             "modalities__prototype__crossover_U_0.5nat": 0.4,
             "rheotaxis_prototype__final_alpha_deg": 5.0}
    for i, (path, value) in enumerate(wrong.items()):
        got = _holds(sensor_claims(_summary(**{path: value}), 0.5))
        assert got == [j != i for j in range(6)], path
    assert not sensor_claims(_summary(**{"modalities__prototype__crossover_U_0.5nat": None}), 0.5)[4].holds
    # the crossover is held on both sides, and the bound on |alpha - alpha_des|, not on alpha
    assert not sensor_claims(_summary(**{"modalities__prototype__crossover_U_0.5nat": 0.2}), 0.5)[4].holds
    assert not sensor_claims(_summary(**{"rheotaxis_prototype__final_alpha_deg": -5.0}), 0.5)[5].holds
    assert sensor_claims({}, 0.5) == ()


def test_single_sensor_claims_hold_on_the_shipped_file():
    import trajopt

    claims = trajopt.run(load_problem("single_sensor_metrics")).validation.reproduction
    assert [c.figure for c in claims] == ["7.3–7.4"] * 2 and all(_holds(claims)), [c.to_dict() for c in claims]


def test_prototype_claims_hold_while_the_design_verdict_fails():
    """The two verdicts apart: the E-optimal slot design loses its closed loop, the prototype's Figs 7.7–7.9 hold."""
    import trajopt

    result = trajopt.run(load_problem("prototype_slots", ['objective.metric="sigma_min"']))
    assert not result.validation.verdict.passed
    claims = result.validation.reproduction
    assert [c.figure for c in claims] == ["7.7", "7.8", "7.9"] and all(_holds(claims)), [c.to_dict() for c in claims]
    # Fig 7.9 is measured on the prototype's array, not on the design's
    from trajopt.problems.sensor.validate import _PROTOTYPE, _rheotaxis

    _, proto, _ = _rheotaxis(result.problem, _PROTOTYPE)
    assert claims[2].measured["bound"] == proto["bound_deg"] != result.validation.summary["rheotaxis"]["bound_deg"]
