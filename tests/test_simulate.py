"""The batched fixed-step integrator: convergence order and per-trajectory status flags."""

import numpy as np
import pytest

from trajopt.errors import ProblemValueError
from trajopt.simulate import TrajectoryStatus, integrate, time_grid


def oscillator(t, x):
    (z,) = x
    return (1j * z,)  # z' = i z, exact solution z0 e^{it}


def test_rk4_is_fourth_order_on_a_smooth_problem():
    errs = []
    for dt in (0.2, 0.1, 0.05):
        sim = integrate(oscillator, (np.array([1.0 + 0j]),), 10.0, dt)
        errs.append(abs(sim.final[0][0] - np.exp(10j)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.8)


def test_euler_is_first_order():
    errs = [abs(integrate(oscillator, (np.array([1.0 + 0j]),), 1.0, dt, method="euler").final[0][0] - np.exp(1j))
            for dt in (0.01, 0.005)]
    assert np.log2(errs[0] / errs[1]) == pytest.approx(1.0, abs=0.1)


def test_nonfinite_trajectory_is_flagged_and_frozen():
    def rhs(t, x):
        (y,) = x
        d = np.ones_like(y)
        d[1] = np.where(t > 0.5, np.nan, 1.0)
        return (d,)

    sim = integrate(rhs, (np.zeros(3),), 1.0, 0.1)
    assert list(sim.status) == [0, TrajectoryStatus.NONFINITE, 0]
    assert np.isfinite(sim.final[0]).all()
    assert sim.final[0][0] == pytest.approx(1.0)
    assert sim.flagged_at[1] == pytest.approx(0.6)


def test_monitor_flags_domain_exit_and_stall():
    def rhs(t, x):
        (y,) = x
        return (np.array([1.0, 0.0, 1.0]),)

    def monitor(t, x):
        (y,) = x
        codes = np.where(y > 0.55, int(TrajectoryStatus.LEFT_DOMAIN), 0)
        stalled = np.array([False, True, False])
        return codes, stalled

    sim = integrate(rhs, (np.zeros(3),), 1.0, 0.1, monitor=monitor, stall_time=0.3)
    assert sim.status[0] == TrajectoryStatus.LEFT_DOMAIN
    assert sim.status[1] == TrajectoryStatus.STALLED
    assert sim.status[2] == TrajectoryStatus.LEFT_DOMAIN
    assert sim.final[0][0] <= 0.55 + 1e-12


def test_time_grid_rejects_steps_that_do_not_divide_the_horizon():
    with pytest.raises(ProblemValueError, match="dt"):
        time_grid(1.0, 0.3)
    assert len(time_grid(150.0, 0.1)) == 1501
