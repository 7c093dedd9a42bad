"""Reproduction record of the Fig 6.3a–b plan run (``rhc_kappa_sweep``): V_y at its bound, and a
larger κ bending the path toward observable regions. The shipped plans hold both; a plan off its
bound, bends out of order, or a mean log ξ that does not fall with κ do not."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from trajopt.problems import load_problem
from trajopt.problems.wake_guidance.validate import VY_BOUND_SLACK, _plan_claims


def _run(bends=(0.0, 0.9, 1.5, 1.6), vy=(1.0, 1.0, 1.0, 1.0), kappas=(0.0, 0.1, 0.3, 0.8)):
    n = 11
    y = np.linspace(1.7, -1.7, n)
    straight = np.stack([y, np.full(n, -1.7)], axis=1)
    plans = []
    for b, v in zip(bends, vy):
        pos = straight.copy()
        pos[:, 1] += b * np.sin(np.linspace(0.0, np.pi, n))
        ctl = np.stack([np.full(n - 1, -0.7), np.zeros(n - 1)], axis=1)
        ctl[3, 0] *= v
        plans.append(SimpleNamespace(positions=pos, controls=ctl))
    return SimpleNamespace(kappas=list(kappas), plans=plans), straight


def _holds(run, straight, means=(18.6, 15.6, 13.5, 13.4)):
    rows = [{"mean_cost_along_path": m} for m in means]
    return [c.holds for c in _plan_claims(run, rows, straight, 0.7)]


def test_plan_claims_hold_and_fail_on_plausible_wrong_plans():
    assert _holds(*_run()) == [True, True]
    assert _holds(*_run(vy=(1.0, 1.0, 1.0 - 2 * VY_BOUND_SLACK, 1.0))) == [False, True]
    assert _holds(*_run(bends=(0.0, 1.5, 0.9, 1.6))) == [True, False]
    assert _holds(*_run(), means=(18.6, 13.5, 15.6, 13.4)) == [True, False]
    # the order is kappa's, not the list's
    run, straight = _run(bends=(0.0, 1.5, 0.9, 1.6), kappas=(0.0, 0.3, 0.1, 0.8))
    assert _holds(run, straight, means=(18.6, 13.5, 15.6, 13.4)) == [True, True]


def test_the_shipped_fig_6_3_plans_reproduce_both_claims():
    import trajopt

    claims = trajopt.run(load_problem("rhc_kappa_sweep")).validation.reproduction
    assert [c.figure for c in claims] == ["6.3b", "6.3a"] and all(c.holds for c in claims), [c.to_dict() for c in claims]
