"""Time-varying flows (§8.2.1): vortices whose centre translates at a constant velocity.

Known answers: ``f(z + c t, t) = g(z)``; ``c = 0`` is the steady vortex at every time; the time
derivative and the rate along a path against central differences; the Gramian of the
translation velocity seen from fixed points inside the Rankine core, whose closed form is
``ω² T³/3`` per component (``ω = v_max/r_max``). The closed loop uses the time: the vehicles'
dynamics, their measurements and the validation all evaluate the flow at the current time.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.errors import ProblemValueError
from trajopt.flows import HollandVortex, RankineVortex, TranslatingHolland, TranslatingRankine
from trajopt.observability.gramian import empirical_observability_gramian, trapezoid_weights

Z = np.array([3.0 + 4.0j, 41.0 - 7.0j, -18.0 + 22.0j, 0.5 - 60.0j])


@pytest.mark.parametrize(("moving", "steady"), [
    (TranslatingRankine(r_max=26.0, v_max=0.7, mu=0.6, c_x=0.08, c_y=-0.03), RankineVortex(26.0, 0.7, 0.6)),
    (TranslatingHolland(r_max=33.0, v_max=2.1, b=1.7, c_x=-0.4, c_y=0.25), HollandVortex(33.0, 2.1, 1.7)),
])
def test_the_flow_is_the_steady_vortex_carried_along(moving, steady):
    for t in (0.0, 12.5, 140.0):
        centre = complex(moving.c_x, moving.c_y) * t
        np.testing.assert_allclose(moving.velocity(Z + centre, t=t), steady.velocity(Z), rtol=1e-13, atol=1e-15)
        fx, fy = moving.jacobian(Z + centre, t=t)
        gx, gy = steady.jacobian(Z)
        np.testing.assert_allclose(fx, gx, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(fy, gy, rtol=1e-12, atol=1e-15)
    assert moving.velocity(Z, t=0.0) == pytest.approx(steady.velocity(Z))
    assert not np.allclose(moving.velocity(Z, t=50.0), steady.velocity(Z))


def test_no_translation_is_the_steady_vortex_at_every_time():
    moving, steady = TranslatingRankine(r_max=26.0, v_max=0.7, mu=0.6), RankineVortex(26.0, 0.7, 0.6)
    for t in (0.0, 77.0):
        np.testing.assert_array_equal(moving.velocity(Z, t=t), steady.velocity(Z))


def test_time_derivative_and_rate_along_a_path_are_the_derivatives():
    flow = TranslatingHolland(r_max=33.0, v_max=2.1, b=1.7, c_x=-0.4, c_y=0.25)
    t, h = 21.0, 1e-4
    numeric = (flow.velocity(Z, t=t + h) - flow.velocity(Z, t=t - h)) / (2 * h)
    np.testing.assert_allclose(flow.time_derivative(Z, t=t), numeric, rtol=1e-6)
    w = np.array([0.3 - 0.9j, -1.1 + 0.2j, 0.0 + 1.0j, 0.7 + 0.7j])  # vehicle velocities
    along = (flow.velocity(Z + w * h, t=t + h) - flow.velocity(Z - w * h, t=t - h)) / (2 * h)
    np.testing.assert_allclose(flow.rate(Z, w, t=t), along, rtol=1e-6)
    # a steady flow's rate is its directional derivative alone
    steady = HollandVortex(33.0, 2.1, 1.7)
    np.testing.assert_array_equal(steady.rate(Z, w), steady.directional_derivative(Z, w))


def test_gramian_of_the_translation_seen_from_inside_the_core_has_its_closed_form():
    """Inside the core ``f = i ω (z − c t)``: ``∂f/∂c_x = −i ω t``, ``∂f/∂c_y = ω t``, so the
    Gramian of (c_x, c_y) seen from a fixed point is ``ω² ∫ t² dt · I``, for any ε (linear)."""
    r_max, v_max = 40.0, 1.6  # ω = 0.04
    omega = v_max / r_max
    flow = TranslatingRankine(r_max=r_max, v_max=v_max, mu=0.5, c_x=0.03, c_y=-0.02)
    t = np.linspace(0.0, 100.0, 1001)
    z0 = np.array([2.0 + 1.0j, -3.0 + 0.5j])  # stays within r_max of the centre, which moves 3.6

    def observe(points):
        full = np.broadcast_to(flow.params, (len(points), 5)).copy()
        full[:, 3:] = points
        return np.stack([flow.velocity(np.broadcast_to(z0, (len(points), 2)), full, t=tk) for tk in t], axis=1)

    w = empirical_observability_gramian(observe, flow.params[3:], np.array([0.011, 0.017]), t)
    expected = z0.size * omega**2 * float(trapezoid_weights(t) @ t**2)
    np.testing.assert_allclose(w, expected * np.eye(2), rtol=1e-10, atol=1e-12 * expected)
    assert expected == pytest.approx(z0.size * omega**2 * 100.0**3 / 3, rel=1e-5)


def test_the_closed_loop_flies_and_measures_the_flow_at_the_current_time():
    from trajopt.control import CircleFormation
    from trajopt.vehicles import PlanarParticles

    flow = TranslatingRankine(r_max=30.0, v_max=0.6, mu=0.8, c_x=0.2, c_y=0.1)
    model = PlanarParticles(flow, CircleFormation(radius=10.0, distance=30.0))
    r = np.array([[25.0 + 20.0j]])
    th = np.array([[0.4]])
    t = 60.0
    drift, _ = model.rhs(t, (r, th))
    np.testing.assert_allclose(drift, np.exp(1j * th) + flow.velocity(r, t=t), rtol=1e-14)
    np.testing.assert_allclose(model.output(t, (r, th)), flow.velocity(r, t=t), rtol=1e-14)
    assert abs(flow.velocity(r, t=t) - flow.velocity(r, t=0.0)).max() > 0.05  # the time matters here


def test_a_translating_flow_in_formation_selection(tmp_path):
    """With no translation the vortex's own block of the Gramian is the steady vortex's; the
    drift's parameters are observed too, and the chosen circle passes its closed-loop validation."""
    import trajopt
    from trajopt.problems.formation.problem import Decision, FormationSelection, Observability, Simulation

    common = dict(decision=Decision(center_distance=28.0, radius=10.0),
                  simulation=Simulation(engine="numpy"))
    moving = FormationSelection(flow=TranslatingRankine(), observability=Observability(
        horizon=60.0, observed=("r_max", "v_max", "mu", "c_x", "c_y")), **common)
    steady = FormationSelection(flow=RankineVortex(), observability=Observability(horizon=60.0), **common)
    wm, sm = moving.gramians(np.array([20.0, 28.0]), np.array([10.0, 10.0]))
    ws, ss = steady.gramians(np.array([20.0, 28.0]), np.array([10.0, 10.0]), engine="numpy")
    np.testing.assert_allclose(wm[:, :3, :3], ws, rtol=1e-12)
    assert (sm == 0).all() and (ss == 0).all()
    result = trajopt.run(moving.__class__(flow=TranslatingRankine(c_x=0.05), observability=moving.observability,
                                          decision=Decision(center_distance=28.0, radius=10.0),
                                          simulation=Simulation(engine="numpy")))
    assert result.success and result.validation.verdict.passed


def test_refusals():
    with pytest.raises(ProblemValueError, match="^c_x: must be finite"):
        TranslatingRankine(c_x=float("nan"))
    from trajopt.problems.formation.problem import Formation, FormationSelection

    with pytest.raises(ProblemValueError, match="^formation.family: the translating_holland flow depends on time"):
        FormationSelection(flow=TranslatingHolland(), formation=Formation(family="spirograph"))


def test_the_steering_law_holds_its_circle_in_a_drifting_vortex():
    """(3.62) with the exact rate of the flow met, ``ḟ = Df·ż + ∂f/∂t``, keeps the circle's centre at
    its prescribed distance to round-off (it drifts by 0.07 if ``∂f/∂t`` is left out)."""
    from trajopt.problems.formation.problem import Decision, FormationSelection, Observability, Simulation
    from trajopt.problems.formation.validate import fly_formation
    from trajopt.vehicles import course_speed

    p = FormationSelection(flow=TranslatingRankine(c_x=0.15, c_y=-0.1), decision=Decision(center_distance=50.0, radius=10.0),
                           observability=Observability(horizon=150.0, observed=("c_x",)), simulation=Simulation(engine="numpy"))
    sim, steer, _ = fly_formation(p, 50.0, 10.0, store_every=1)
    r, th = sim.states
    flow = p.flow.build()
    e, _ = course_speed(th, np.stack([flow.velocity(r[k], None, sim.t[k]) for k in range(len(sim.t))]))
    err = np.abs(np.abs(steer.centers(r, e)) - 50.0)
    assert err.max() < 1e-7
