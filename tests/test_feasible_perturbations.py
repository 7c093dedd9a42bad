"""Gramian perturbations kept inside the feasible set of the candidate circle (Theorem 1, (3.35)).

A unit-speed vehicle can follow every tangent of a circle in a uniform flow of speed ψ iff ψ < 1,
so the halvings that a uniform flow needs have a closed form; a vortex slower than the vehicle
everywhere needs none, and its map is the one scored without the limit.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.errors import ProblemValueError
from trajopt.flows import RankineVortex, UniformFlow
from trajopt.observability.formations import feasible_perturbations
from trajopt.problems import load_problem


@pytest.mark.parametrize("psi, halvings", [(0.7, 0), (0.9, 1), (0.99, 5), (-0.9, 1)])
def test_a_uniform_flow_is_halved_until_the_fastest_perturbed_flow_is_slower_than_the_vehicle(psi, halvings):
    """``|ψ| + 0.2|ψ|/2^k < 1``: the smallest such ``k`` (for ψ < 0 the binding flow is ψ − ε)."""
    flow = UniformFlow(psi=psi, heading=0.3)
    eps = np.array([0.2 * abs(psi), 0.05])
    got, inside = feasible_perturbations(flow, flow.params, eps, np.array([10j, -5.0 + 2j]), np.array([8.0, 3.0]))
    assert inside.all()
    np.testing.assert_allclose(got, np.broadcast_to(eps / 2**halvings, (2, 2)), rtol=0)
    a = abs(psi)
    assert a + 0.2 * a / 2**halvings < 1 and (halvings == 0 or a + 0.2 * a / 2 ** (halvings - 1) >= 1)


def test_a_circle_the_nominal_flow_forbids_keeps_its_perturbations_and_says_so():
    flow = UniformFlow(psi=1.1)
    eps = np.array([0.22, 0.2])
    got, inside = feasible_perturbations(flow, flow.params, eps, np.array([0j]), 5.0)
    assert not inside[0]
    np.testing.assert_array_equal(got[0], eps)


def test_each_candidate_gets_its_own_halvings():
    """In a strong vortex a circle through r_max needs smaller perturbations than one far outside."""
    flow = RankineVortex(30.0, 0.9, 0.8)
    eps = 0.2 * flow.params
    got, inside = feasible_perturbations(flow, flow.params, eps, 1j * np.array([28.0, 75.0]), 10.0)
    assert inside.all()
    np.testing.assert_allclose(got[0], eps / 2)  # v_max 1.08 is too fast at r_max, 0.99 is not
    np.testing.assert_allclose(got[1], eps)  # |f| <= 0.9 (45/30)^-0.8 · 1.2 < 1 on the far circle


def test_the_limit_leaves_a_map_whose_perturbed_flows_were_feasible_unchanged():
    sub = ["decision.center_distance={start=10.0, stop=70.0, num=7}"]
    base = load_problem("rankine_circle_center", sub)
    limited = load_problem("rankine_circle_center", [*sub, 'observability.perturbation_limit="feasible"'])
    d = np.linspace(10.0, 70.0, 7)
    w0, s0 = base.gramians(d, np.full(7, 10.0))
    w1, s1 = limited.gramians(d, np.full(7, 10.0))
    np.testing.assert_array_equal(w0, w1)
    np.testing.assert_array_equal(s0, s1)


def test_a_strong_vortex_design_validates_with_the_limit_and_not_without():
    """v_max = 1.0: the 20 % perturbation flies v_max = 1.2 > the vehicle's speed, where the loop is
    step-sensitive and the recomputed objective disagrees; inside the feasible set it agrees."""
    import trajopt

    sub = ["flow.v_max=1.0", "decision.center_distance={start=0.0, stop=80.0, num=41}"]
    without = trajopt.run(load_problem("rankine_circle_center", [*sub, 'observability.perturbation_limit="none"']))
    assert not without.validation.passed
    with_limit = trajopt.run(load_problem("rankine_circle_center", [*sub, 'observability.perturbation_limit="feasible"']))
    assert with_limit.validation.passed, with_limit.validation.verdict.reasons()


def test_the_verdict_recomputes_a_halved_candidate_with_its_halved_perturbations():
    """(28, 10) at v_max = 0.9 is scored with half the perturbations; the independent engine must use them too."""
    import trajopt

    sub = ["flow.v_max=0.9", "decision.center_distance=28.0", "decision.radius=10.0",
           'observability.perturbation_limit="feasible"']
    result = trajopt.run(load_problem("rankine_circle_center", sub))
    assert result.validation.passed, result.validation.verdict.reasons()
    flow = RankineVortex(30.0, 0.9, 0.8)
    got, _ = feasible_perturbations(flow, flow.params, 0.2 * flow.params, np.array([28j]), 10.0)
    np.testing.assert_allclose(got[0], 0.1 * flow.params)


def test_the_limit_is_for_circles():
    with pytest.raises(ProblemValueError, match="^observability.perturbation_limit:"):
        load_problem("rankine_circle_center", ['formation.family="spirograph"',
                                               'observability.perturbation_limit="feasible"'])


def test_a_circle_the_flow_does_not_allow_is_flagged_infeasible():
    """At v_max = 1.2 the flow outruns a unit-speed vehicle on the ring 25 <= r < 36, so the circle
    of radius 10 centred 30 from the vortex cannot be held (no halving helps) and is not used; the one
    centred at 10 stays inside r <= 20, where the flow is slower than 0.8, and is scored."""
    from trajopt.simulate import TrajectoryStatus

    d, a = np.array([30.0, 10.0]), np.array([10.0, 10.0])
    _, status = load_problem("rankine_circle_center", ["flow.v_max=1.2"]).gramians(d, a)
    assert status.tolist() == [int(TrajectoryStatus.INFEASIBLE), 0]
    _, unlimited = load_problem("rankine_circle_center", ["flow.v_max=1.2", 'observability.perturbation_limit="none"']).gramians(d, a)
    assert unlimited[0] != TrajectoryStatus.INFEASIBLE


def test_the_tour_sweep_validates_where_the_vortex_outruns_the_vehicle(tmp_path):
    """README tour, step 4: the strong-vortex variants validate with the file's feasible limit."""
    import trajopt

    ds = trajopt.sweep("rankine_circle_center", grid={"flow.v_max": [1.0, 1.3]}, n_jobs=1, out=tmp_path / "s.nc")
    assert (ds.status.values == "optimal").all(), ds.message.values
    assert (ds.passed.values == 1).all()
    assert (ds.check_objective_recomputed.values < 1e-4).all()
