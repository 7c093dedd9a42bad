"""Each copy of a physical model pinned against the reference implementation, one by one.

The Rankine vortex (3.34) is written once over an array namespace
(:func:`trajopt.flows.rankine.rankine_components`); its users are the numpy flow class, the grid
filter's prediction of the adaptive mission, the CasADi sensitivity model and — as a compiled
copy — the numba kernel of :mod:`trajopt.kernels.planar_circle`, whose closed loop is itself a
copy of :class:`trajopt.vehicles.PlanarParticles` under :class:`trajopt.control.CircleFormation`.
The grid of positions includes ``r = 0``, points inside ``r_max``, points exactly on it (on the
axes and at (0.6, 0.8)·r_max, exact in floating point) and outside.
"""

import casadi as ca
import numpy as np
import pytest

from trajopt.adaptive.mission import _vortex_prediction
from trajopt.control import CircleFormation
from trajopt.estimation import Grid
from trajopt.flows import RankineVortex
from trajopt.flows.rankine import rankine_components
from trajopt.kernels.planar_circle import FLOW_RANKINE, _flow, _prepare, fly_circle
from trajopt.observability.sensitivity import _rankine
from trajopt.simulate import integrate
from trajopt.vehicles import PlanarParticles

PARAMS = [(30.0, 0.6, 0.8), (30.0, 1.2, 0.8), (12.5, 0.9, 0.0), (50.0, 0.3, 1.7)]
RTOL, ATOL = 1e-12, 1e-15  # the copies evaluate the same expressions up to the order of operations


def positions(r_max: float) -> np.ndarray:
    """``r = 0``, inside, exactly on ``r_max`` (axes, (0.6, 0.8)·r_max) and outside, as (x, y) rows."""
    on = r_max * np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [0.6, 0.8], [-0.8, 0.6]])
    inside = np.array([[0.0, 0.0], [1e-9, 0.0], [0.1, -0.2]]) * r_max
    rng = np.random.default_rng(7)
    ring = rng.uniform(0.0, 3.0, 40) * r_max
    phi = rng.uniform(-np.pi, np.pi, 40)
    return np.vstack([inside, on, np.column_stack([ring * np.cos(phi), ring * np.sin(phi)])])


def reference(xy: np.ndarray, theta: tuple[float, float, float]) -> np.ndarray:
    """The reference model: (u, v, u_x, u_y, v_x, v_y) per row of ``xy``."""
    return np.column_stack(rankine_components(xy[:, 0], xy[:, 1], *theta))


def test_grid_covers_the_branches():
    r_max = 30.0
    rho = np.hypot(*positions(r_max).T)
    assert (rho == 0).any() and (rho == r_max).sum() >= 6 and ((rho > 0) & (rho < r_max)).any() and (rho > r_max).any()


@pytest.mark.parametrize("theta", PARAMS)
def test_reference_is_the_profile_of_3_34(theta):
    """|f| = v_max |r|/r_max inside (including the kink), v_max (|r|/r_max)^-μ outside; f ⟂ r."""
    r_max, v_max, mu = theta
    xy = positions(r_max)
    u, v = reference(xy, theta)[:, :2].T
    rho = np.hypot(*xy.T)
    speed = np.where(rho <= r_max, v_max * rho / r_max, v_max * (np.maximum(rho, r_max) / r_max) ** -mu)
    np.testing.assert_allclose(np.hypot(u, v), speed, rtol=RTOL, atol=ATOL)
    np.testing.assert_allclose(u * xy[:, 0] + v * xy[:, 1], 0.0, atol=1e-12 * max(1.0, r_max))


@pytest.mark.parametrize("theta", PARAMS)
def test_flow_class_matches_the_reference(theta):
    xy = positions(theta[0])
    want = reference(xy, theta)
    flow = RankineVortex(*theta)
    z = xy[:, 0] + 1j * xy[:, 1]
    f = flow.velocity(z)
    fx, fy = flow.jacobian(z)
    got = np.column_stack([f.real, f.imag, fx.real, fy.real, fx.imag, fy.imag])
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize("theta", PARAMS)
def test_compiled_kernel_flow_matches_the_reference(theta):
    xy = positions(theta[0])
    want = reference(xy, theta)
    q = np.empty((1, 5))
    _prepare(FLOW_RANKINE, np.array([theta]), q)
    got = np.array([_flow(FLOW_RANKINE, x, y, q, 0) for x, y in xy])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=ATOL)


@pytest.mark.parametrize("theta", PARAMS)
def test_casadi_model_matches_the_reference(theta):
    xy = positions(theta[0])
    want = reference(xy, theta)
    x, y, p = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("p", 3)
    fn = ca.Function("rankine", [x, y, p], [ca.vertcat(*_rankine(x, y, p))])
    got = np.array([np.asarray(fn(a, b, theta)).ravel() for a, b in xy])
    np.testing.assert_allclose(got, want, rtol=RTOL, atol=ATOL)


def test_grid_prediction_matches_the_reference():
    """The adaptive mission's likelihood predicts the reference flow in every grid cell."""
    grid = Grid({"r_max": [12.5, 30.0, 50.0], "v_max": [0.3, 0.6, 1.2], "mu": [0.0, 0.8, 1.7]})
    xy = positions(30.0)
    z = xy[:, 0] + 1j * xy[:, 1]
    pred = _vortex_prediction(grid.mesh, z)
    assert pred.shape == (z.size,) + grid.shape
    for i, r_max in enumerate(grid.axes[0]):
        for j, v_max in enumerate(grid.axes[1]):
            for k, mu in enumerate(grid.axes[2]):
                u, v = reference(xy, (r_max, v_max, mu))[:, :2].T
                np.testing.assert_allclose(pred[:, i, j, k], u + 1j * v, rtol=RTOL, atol=ATOL)


@pytest.mark.parametrize("theta_true, theta_control", [((30.0, 0.6, 0.8), (30.0, 0.6, 0.8)),
                                                       ((30.0, 0.6, 0.8), (40.0, 0.4, 0.5))])
def test_compiled_closed_loop_matches_the_numpy_model(theta_true, theta_control):
    """``fly_circle`` (moved by one flow, steered with another) against PlanarParticles (3.12)
    with CircleFormation (3.77): the kernel carries the heading as a unit vector, so the two
    RK4 schemes differ by the local truncation error only (dt = 0.05 over 40 time units)."""
    rng = np.random.default_rng(3)
    r0 = rng.uniform(-50, 50, 4) + 1j * rng.uniform(-50, 50, 4)
    h0 = rng.uniform(-np.pi, np.pi, 4)
    radius, distance, dt, steps = 10.0, 27.0, 0.05, 800
    r1, h1 = fly_circle("rankine", np.array(theta_true), np.array(theta_control), r0, h0, radius,
                        distance=distance, dt=dt, nsteps=steps)
    truth, control = RankineVortex(*theta_true), RankineVortex(*theta_control)
    model = PlanarParticles(truth, CircleFormation(radius=radius, distance=distance), control_flow=control)
    sim = integrate(model.rhs, (r0[None, :], h0[None, :]), dt * steps, dt)
    r2, h2 = sim.final
    np.testing.assert_allclose(r1, r2[0], atol=1e-6)
    np.testing.assert_allclose(np.angle(np.exp(1j * (h1 - h2[0]))), 0.0, atol=1e-6)
