"""Every back-end of a protocol against the protocol's standard instances (trajopt.solvers.testing).

The methods come from ``trajopt.solvers.METHODS``: a back-end added there for a protocol is
held to that protocol's instances here without a new test. The known answers are checked first
against brute force over the instances' own closed forms, independently of any back-end; then
the checker itself is shown to fail on results with a dropped factor, a wrong decision or a
wrong status.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from trajopt.solvers import (
    METHODS,
    GridProblem,
    GuidanceProblem,
    LevelSetProblem,
    Status,
    SubsetProblem,
)
from trajopt.solvers.testing import (
    INSTANCES,
    AxisSubsetInstance,
    FrameSubsetInstance,
    InstanceMismatch,
    PairSubsetInstance,
    QuadraticGridInstance,
    cases,
    check,
    methods_for,
    run,
)

#: Options some back-ends get here: uneven chunks for the parallel search, on threads (the process
#: backends cost seconds to start and are exercised in tests/test_formation_selection.py).
OPTIONS = {"parallel": {"n_jobs": 2, "chunks": 7, "backend": "threading"}}

#: (method, instance) pairs that fail for a reported back-end defect; strict, so a fix shows up.
KNOWN_DEFECTS: dict[tuple[str, str], str] = {}


def _id(case) -> str:
    method, instance = case
    return f"{method}-{instance.name}"


CASES = list(cases())


# ---------------------------------------------------------------------- the matrix
@pytest.mark.parametrize("case", CASES, ids=[_id(c) for c in CASES])
def test_method_passes_instance(case):
    method, instance = case
    reason = KNOWN_DEFECTS.get((method, instance.name))
    if reason:
        pytest.xfail(reason)  # runs up to here only; strictness is checked below
    check(method, instance, **OPTIONS.get(method, {}))


@pytest.mark.parametrize("key", sorted(KNOWN_DEFECTS), ids=["-".join(k) for k in sorted(KNOWN_DEFECTS)])
def test_known_defects_still_fail(key):
    """A reported defect that has been fixed must be taken off :data:`KNOWN_DEFECTS`."""
    method, name = key
    instance = next(i for i in itertools.chain(*INSTANCES.values()) if i.name == name)
    with pytest.raises(InstanceMismatch):
        check(method, instance, **OPTIONS.get(method, {}))


def test_every_protocol_has_methods_and_failure_instances():
    for protocol, instances in INSTANCES.items():
        assert methods_for(protocol), f"no method in METHODS serves {protocol.__name__}"
        assert all(isinstance(i, protocol) for i in instances)
        assert len({i.name for i in instances}) == len(instances)
    served = {m for m, table in METHODS.items() if any(p in INSTANCES for p, _ in table)}
    assert served == {m for m, _ in CASES}


# ---------------------------------------------------------------------- the known answers, by brute force
@pytest.mark.parametrize("inst", [i for i in INSTANCES[GridProblem] if not i.all_flagged], ids=lambda i: i.name)
def test_grid_answers_by_brute_force(inst: QuadraticGridInstance):
    grid = inst.decision_grid()
    mesh = dict(zip(grid, (a.ravel() for a in np.meshgrid(*grid.values(), indexing="ij"))))
    values, status = inst.evaluate(mesh)
    f = values[inst.metric]
    score = np.where((status == 0) & np.isfinite(f), f if inst.sense == "min" else -f, np.inf)
    order = np.argsort(score)
    i, runner_up = order[0], order[1]
    assert score[runner_up] > score[i]  # a unique best grid point
    assert {k: mesh[k][i] for k in mesh} == pytest.approx(inst.grid_x, abs=1e-12)
    assert f[i] == pytest.approx(inst.grid_objective, rel=1e-12)
    box = {k: np.array([v]) for k, v in inst.box_x.items()}
    assert inst.bowl(box)[0] == pytest.approx(inst.box_objective, rel=1e-12)
    better = (lambda a, b: a < b) if inst.sense == "min" else (lambda a, b: a > b)
    assert better(inst.box_objective, inst.grid_objective)
    for k, v in inst.box_x.items():  # the box optimum is off the grid by more than its tolerance
        if grid[k].size > 1:
            assert np.min(np.abs(grid[k] - v)) > 10 * inst.x_tol
    # the flagged region would win if the status were ignored
    if inst.flagged_below is not None:
        raw = np.where(np.isfinite(f), f if inst.sense == "min" else -f, np.inf)
        assert status[np.argmin(raw)] != 0


def _axis_value(metric: str, eig: np.ndarray) -> float:
    """A metric from the eigenvalues of one Gramian, by its textbook formula."""
    if eig.min() <= 0:
        return {"log_det": -math.inf, "sigma_min": 0.0, "trace": float(eig.sum())}.get(metric, math.inf)
    return {"log_det": float(np.log(eig).sum()), "sigma_min": float(eig.min()), "trace": float(eig.sum()),
            "trace_inverse": float((1 / eig).sum()), "condition_number": float(eig.max() / eig.min()),
            "unobservability_index": float(1 / eig.min())}[metric]


_MAXIMISED = {"log_det", "sigma_min", "trace"}


def _axis_objective(inst: AxisSubsetInstance, subset) -> float:
    d = inst.totals(subset) / inst.sigma**2
    per_point = [_axis_value(inst.metric, c * d) for c in inst.point_scales]
    if inst.aggregate == "sum":
        return float(sum(per_point))
    return float(min(per_point) if inst.metric in _MAXIMISED else max(per_point))


def _pair_objective(inst: PairSubsetInstance, ports, flow=()) -> float:
    """Trace adds over groups; the other metrics are used here on the port group alone (S2)."""
    m = np.asarray(inst.m_diag) / inst.sigma**2
    value = _axis_value(inst.metric, inst.spread(ports) * m)
    if inst.flow is not None:
        value += float(inst.flow.totals(flow).sum()) / inst.sigma**2
    return value


def _best(scores: dict, metric: str):
    ranked = sorted(scores.items(), key=lambda kv: -kv[1] if metric in _MAXIMISED else kv[1])
    return ranked[0], ranked[1]


@pytest.mark.parametrize("inst", [i for i in INSTANCES[SubsetProblem] if isinstance(i, AxisSubsetInstance)
                                  and i.expect_status is None], ids=lambda i: i.name)
def test_axis_subset_answers_by_brute_force(inst: AxisSubsetInstance):
    n = len(inst.labels)
    scores = {s: _axis_objective(inst, s) for s in itertools.combinations(range(n), inst.n_select)}
    (best, value), (_, second) = _best(scores, inst.metric)
    assert value != second  # unique
    assert tuple(inst.labels[i] for i in best) == inst.expected_x["flow_deg"]
    assert value == pytest.approx(inst.expected_objective, rel=1e-12)
    # the instance's Gramians have the eigenvalues of (S1): c_k d_p / σ²
    w = inst.design().gramian_of_indices([np.array(best)])
    for k, c in enumerate(inst.point_scales):
        want = np.sort(c * inst.totals(best) / inst.sigma**2)
        np.testing.assert_allclose(np.linalg.eigvalsh(w[k]), want, rtol=1e-12, atol=1e-9)
        if inst.rotate:
            assert np.abs(w[k] - np.diag(np.diag(w[k]))).max() > 1e-3 * np.abs(w[k]).max()  # dense


@pytest.mark.parametrize("inst", [i for i in INSTANCES[SubsetProblem] if isinstance(i, PairSubsetInstance)],
                         ids=lambda i: i.name)
def test_pair_subset_answers_by_brute_force(inst: PairSubsetInstance):
    n = len(inst.positions)
    port_sets = list(itertools.combinations(range(n), inst.n_pairs_select))
    flow_sets = (list(itertools.combinations(range(len(inst.flow.labels)), inst.flow.n_select))
                 if inst.flow is not None else [()])
    scores = {(p, f): _pair_objective(inst, p, f) for p in port_sets for f in flow_sets}
    ((ports, flow), value), (_, second) = _best(scores, inst.metric)
    assert value != second
    assert tuple(inst.positions[i] for i in ports) == inst.expected_x["pressure_deg"]
    if inst.flow is not None:
        assert tuple(inst.flow.labels[i] for i in flow) == inst.expected_x["flow_deg"]
    assert value == pytest.approx(inst.expected_objective, rel=1e-12)
    # the instance's pressure Gramian is s(S) M of (S2)
    d = inst.design()
    w = d.groups[-1].gramian_of_indices(np.array(ports))[0]
    np.testing.assert_allclose(w, inst.spread(ports) * inst.m_matrix(), rtol=1e-12)


@pytest.mark.parametrize("inst", [i for i in INSTANCES[SubsetProblem] if isinstance(i, FrameSubsetInstance)],
                         ids=lambda i: i.name)
def test_frame_answer_by_brute_force_and_trap(inst: FrameSubsetInstance):
    n = len(inst.angles)
    scores = {s: inst.sigma_min(s) for s in itertools.combinations(range(n), inst.n_select)}
    (best, value), (_, second) = _best(scores, "sigma_min")
    assert value > second * (1 + 1e-3)
    assert tuple(inst.angles[i] for i in best) == inst.expected_x["flow_deg"]
    assert value == pytest.approx(inst.expected_objective, rel=1e-12)
    w = inst.design().gramian_of_indices([np.array(best)])[0]
    np.testing.assert_allclose(w, np.eye(2) * 6.0 / inst.sigma**2, atol=1e-9)  # the tight frame
    # the decoy: the strongest single sensor is not in the best configuration
    assert int(np.argmax(inst.weight)) not in best


@pytest.mark.parametrize("inst", [i for i in INSTANCES[GuidanceProblem] if i.expect_status is None],
                         ids=lambda i: i.name)
def test_plan_answers_satisfy_optimality(inst):
    """(P1) makes the transcribed J stationary, keeps the bounds inactive and stays on the map."""
    h = inst.horizon / inst.intervals
    for kappa in inst.weights:
        r = inst.path(kappa)
        u = -np.diff(r, axis=0) / h
        assert np.abs(u).max() < 0.9 * inst.u_max
        assert np.abs(r).max() < 0.9 * inst.extent
        # J as a function of the free nodes, stationary at (P1): central differences ~ 0
        base = inst.objective(kappa)

        def j_of(nodes, kappa=kappa):
            return _plan_objective(inst, nodes, kappa)

        assert j_of(r) == pytest.approx(base, rel=1e-13)
        eps = 1e-6
        for k in (1, inst.intervals // 2, inst.intervals - 1):
            for c in (0, 1):
                plus, minus = r.copy(), r.copy()
                plus[k, c] += eps
                minus[k, c] -= eps
                assert abs(j_of(plus) - j_of(minus)) / (2 * eps) < 1e-6 * max(1.0, base)
                assert j_of(plus) > base and j_of(minus) > base  # a minimum (convex J)
    straight = inst.path(0.0)
    r0, r1 = inst.endpoints()
    np.testing.assert_allclose(straight, r0 + np.outer(np.linspace(0, 1, inst.intervals + 1), r1 - r0))


def _plan_objective(inst, r: np.ndarray, kappa: float) -> float:
    h = inst.horizon / inst.intervals
    w = np.full(inst.intervals + 1, h)
    w[[0, -1]] *= 0.5
    dr = np.diff(r, axis=0)
    energy = float(np.einsum("ki,ij,kj->", dr, np.asarray(inst.R), dr)) / h
    return kappa * float(w @ inst.exact_cost(r)) + energy


def test_failure_instances_fail_for_the_stated_reason():
    unreachable = next(i for i in INSTANCES[GuidanceProblem] if i.expect_status is not None)
    r0, r1 = unreachable.endpoints()
    assert np.abs(r1 - r0).max() / unreachable.horizon > unreachable.u_max
    walled = next(i for i in INSTANCES[LevelSetProblem] if i.wall_around_start is not None)
    field = walled.cost_to_go()
    assert not field.is_valid_at(walled.endpoints()[0])
    deficient = next(i for i in INSTANCES[SubsetProblem] if getattr(i, "expect_status", None))
    assert set(deficient.axis) == {0} and deficient.n_params == 2


# ---------------------------------------------------------------------- the checker can fail
def _corrupted(result, **changes):
    return dataclasses.replace(result, **changes)


def test_checker_rejects_wrong_grid_results():
    inst = INSTANCES[GridProblem][0]
    good = run("grid", inst)
    assert inst.problems(good) == []
    assert inst.problems(_corrupted(good, objective=good.objective / 3.7))  # dropped scale
    assert inst.problems(_corrupted(good, x={**good.x, "a": 0.6}))  # second-best grid value
    assert inst.problems(_corrupted(good, x={**good.x, "h": 0.4}))  # fixed decision lost
    assert inst.problems(_corrupted(good, status=Status.ITERATION_LIMIT))
    cont = run("ipopt", inst)
    assert inst.problems(cont) == []
    assert inst.problems(_corrupted(cont, x=dict(inst.grid_x)))  # a box optimiser that never left the grid
    failed = run("grid", INSTANCES[GridProblem][-1])
    assert INSTANCES[GridProblem][-1].problems(failed) == []
    assert INSTANCES[GridProblem][-1].problems(_corrupted(failed, status=Status.OPTIMAL))
    assert INSTANCES[GridProblem][-1].problems(_corrupted(failed, message=""))


def test_checker_rejects_wrong_subset_results():
    inst = next(i for i in INSTANCES[SubsetProblem] if i.name == "axes_log_det")
    good = run("grid", inst)
    assert inst.problems(good) == []
    sigma_dropped = math.log(110.0)  # the objective with σ = 1
    assert inst.problems(_corrupted(good, objective=sigma_dropped))
    assert inst.problems(_corrupted(good, x={"flow_deg": (10.0, 20.0, 30.0, 50.0)}))
    assert inst.problems(_corrupted(good, stats={**good.stats, "bound": good.objective - 0.1}))  # bound below max
    assert inst.problems(_corrupted(good, stats={**good.stats, "certified_gap": 0.5}))  # optimal with a gap
    trap = next(i for i in INSTANCES[SubsetProblem] if isinstance(i, FrameSubsetInstance))
    local = run("greedy", trap)  # a heuristic's local optimum is accepted only as "feasible"
    assert local.status is Status.FEASIBLE and trap.problems(local) == []
    assert trap.problems(_corrupted(local, status=Status.OPTIMAL))
    assert trap.problems(_corrupted(local, objective=local.objective * 0.37**2))  # σ² dropped
    assert trap.problems(_corrupted(local, stats={**local.stats, "bound": 0.9 * trap.expected_objective}))


def test_checker_rejects_wrong_plans_and_fields():
    plan = next(i for i in INSTANCES[GuidanceProblem] if i.expect_status is None)
    good = run("ipopt", plan)
    assert plan.problems(good) == []
    transposed = dataclasses.replace(plan, R=((0.8, 0.4), (0.4, 2.5)))  # the answer for R swapped
    assert transposed.problems(good)
    level = next(i for i in INSTANCES[LevelSetProblem] if i.wall_around_start is None)
    res = run("levelset", level)
    assert level.problems(res) == []
    assert level.problems(_corrupted(res, objective=res.objective / level.cost))  # unit cost assumed
    assert level.problems(_corrupted(res, x={"y_L": level.start[0], "z_L": level.start[1]}))
