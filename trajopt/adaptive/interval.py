"""One measurement interval of an adaptive mission (Table 1, steps 1–3) as one compiled loop.

Between two optimisations a mission repeats, once per measurement: fly the fleet for
``measure_every`` in the true flow, steered (3.77) with the current estimate; measure the flow
with noise at every vehicle (4.32); update the grid filter (2.22)–(2.25) and take its MAP
estimate (2.23), which steers the next step. Each step is a few tens of microseconds of
arithmetic, so when the loop runs in Python the calls between the compiled pieces cost more
than the pieces. :func:`run_interval` runs the whole loop in compiled code, calling the compiled
functions the general interfaces call — :func:`~trajopt.kernels.planar_circle.fly_headings`
(:func:`~trajopt.kernels.planar_circle.fly_circle`), :func:`~trajopt.flows.rankine.rankine_velocity_at`
(:meth:`~trajopt.flows.RankineVortex.velocity`), the Rankine likelihood's statistics and quadratic
(:meth:`~trajopt.estimation.RankineLikelihood.accumulate`) and the filter's normalisation — in the
same order on the same numbers, so it gives the missions of one step at a time bit for bit
(``tests/test_adaptive_speed.py``). One change of order that keeps the numbers: the copy of the
log-masses, the likelihood's quadratic and the normalisation's search for the largest value are
one pass over the grid (:func:`~trajopt.estimation.linear_kernels.subtract_quadratic_max`)
instead of three.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajopt.errors import ProblemValueError
from trajopt.estimation import GridFilter, RankineLikelihood
from trajopt.estimation.linear_kernels import subtract_quadratic, subtract_quadratic_max
from trajopt.estimation.posterior_kernels import log_normalise_mode_after_max, log_normalise_mode_dense
from trajopt.estimation.rankine_likelihood import rankine_statistics
from trajopt.flows.rankine import rankine_velocity_at
from trajopt.kernels.planar_circle import FLOW_RANKINE, MODE_DISTANCE, fly_headings
from trajopt.jit import njit

__all__ = ["IntervalSteps", "run_interval", "OK", "NONFINITE_STATE", "NONFINITE_MEASUREMENT", "NAN_LIKELIHOOD",
           "INF_LIKELIHOOD", "IMPOSSIBLE"]

#: how the loop ended: all steps done; a vehicle state became non-finite; a measurement was NaN
#: or infinite; the log-likelihood was NaN, +inf, or -inf everywhere. A step that fails is not
#: assimilated: the posterior is left as it was after the step before.
OK, NONFINITE_STATE, NONFINITE_MEASUREMENT, NAN_LIKELIHOOD, INF_LIKELIHOOD, IMPOSSIBLE = 0, 1, 2, 3, 4, 5


@dataclass(frozen=True)
class IntervalSteps:
    """What :func:`run_interval` did: ``done`` steps (of those asked), and each step's record.

    ``x, y, heading`` are the vehicles after each step (done, n); ``marginals`` the filter's 1-D
    marginals after each update (done, sum of axis lengths) and ``modes`` their flat mode indices
    (done,). ``status`` is :data:`OK` or the reason the loop stopped at step ``done``; ``nans``
    counts the NaN cells of a :data:`NAN_LIKELIHOOD` stop.
    """

    done: int
    status: int
    nans: int
    x: np.ndarray
    y: np.ndarray
    heading: np.ndarray
    marginals: np.ndarray
    modes: np.ndarray
    estimate: np.ndarray


@njit(cache=True, nogil=True)
def _steps(count, truth, estimate, x, y, heading, radius, distance, gain, informed, u_max, nu_max, dt, nsteps,
           noise, half_wr, half_wi, radii, mu_nodes, table, v_nodes, axis_r, axis_v, axis_mu,
           logp, scratch, prob, marg, marg_scratch, shape, active, sparse,
           xs, ys, hs, marg_rows, modes, a_buf, b_buf):  # pragma: no cover - compiled
    """The loop of :func:`run_interval`; returns ``(done, status, nans, updates)``."""
    n = x.size
    n_r, n_v, n_mu = shape[0], shape[1], shape[2]
    z = np.empty(n, dtype=np.complex128)
    meas = np.empty(n, dtype=np.complex128)
    updates = 0
    for k in range(count):
        X, Y, TH = fly_headings(FLOW_RANKINE, truth, estimate, x, y, heading, radius, 1.0, MODE_DISTANCE, 0.0, 0.0,
                                distance, gain, informed, u_max, nu_max, dt, nsteps)
        for i in range(n):
            if not (np.isfinite(X[i]) and np.isfinite(Y[i]) and np.isfinite(TH[i])):
                return k, NONFINITE_STATE, 0, updates
        x, y, heading = X, Y, TH
        for i in range(n):
            xs[k, i] = X[i]
            ys[k, i] = Y[i]
            hs[k, i] = TH[i]
            z[i] = complex(X[i], Y[i])
            meas[i] = rankine_velocity_at(X[i], Y[i], truth[0], truth[1], truth[2]) + noise[k, i]
            if not (np.isfinite(meas[i].real) and np.isfinite(meas[i].imag)):
                return k, NONFINITE_MEASUREMENT, 0, updates
        c = rankine_statistics(z, meas, half_wr, half_wi, radii, mu_nodes, table, a_buf, b_buf)
        if sparse:  # the copy, the quadratic and the normalisation's first pass in one pass over the grid
            top, nans = subtract_quadratic_max(logp.reshape((n_r, n_v, n_mu)), scratch.reshape((n_r, n_v, n_mu)),
                                               v_nodes, a_buf, b_buf, c)
            top, nans, mode = log_normalise_mode_after_max(scratch, top, nans, prob, shape, marg_scratch, active)
        else:
            scratch[:] = logp
            subtract_quadratic(scratch.reshape((n_r, n_v, n_mu)), v_nodes, a_buf, b_buf, c)
            top, nans, mode = log_normalise_mode_dense(scratch, prob, shape, marg_scratch)
        if nans > 0:
            return k, NAN_LIKELIHOOD, nans, updates
        if top == np.inf:
            return k, INF_LIKELIHOOD, 0, updates
        if top == -np.inf:
            return k, IMPOSSIBLE, 0, updates
        logp, scratch = scratch, logp
        marg, marg_scratch = marg_scratch, marg
        updates += 1
        marg_rows[k, :] = marg
        modes[k] = mode
        estimate = np.array([axis_r[mode // (n_v * n_mu)], axis_v[(mode // n_mu) % n_v], axis_mu[mode % n_mu]])
    return count, OK, 0, updates


def run_interval(filt: GridFilter, likelihood: RankineLikelihood, truth: np.ndarray, estimate: np.ndarray,
                 r: np.ndarray, heading: np.ndarray, noise: np.ndarray, *, radius: float, distance: float, gain: float,
                 u_max: float, nu_max: float, dt: float, nsteps: int) -> IntervalSteps:
    """``len(noise)`` measurement steps of a mission, the filter updated in place.

    Parameters
    ----------
    filt : GridFilter
        The mission's filter on a ``(r_max, v_max, mu)`` grid; updated by every step done.
    likelihood : RankineLikelihood
        The measurement likelihood (4.32) on the filter's grid.
    truth : ndarray, shape (3,)
        The true vortex ``(r_max, v_max, mu)`` the vehicles fly in and measure.
    estimate : ndarray, shape (3,)
        The estimate that steers the first step; each later step is steered with the MAP
        estimate (2.23) after the step before.
    r, heading : ndarray, shape (n,)
        Complex positions and headings θ at the start.
    noise : ndarray of complex, shape (count, n)
        The measurement noise of each step at each vehicle.
    radius, distance, gain, u_max, nu_max : float
        The circle (3.77) about a centre ``distance`` from the vortex, its steering gain, the
        turn-rate bound and the bound of the steered phase rate.
    dt : float
        RK4 step; ``nsteps`` steps between two measurements.

    Returns
    -------
    IntervalSteps
        The steps done, with their record; ``status`` says why the loop stopped early, if it did.

    Raises
    ------
    ProblemValueError
        ``likelihood`` if it is not on the filter's own three-axis grid.

    Notes
    -----
    Table 1, steps 1–3, with (3.77), (4.32), (2.22)–(2.25) and (2.23).
    """
    grid = filt.grid
    if likelihood.grid is not grid or grid.ndim != 3:
        raise ProblemValueError("likelihood", "must be on the filter's own (r_max, v_max, mu) grid")
    count, n = noise.shape
    half_wr, half_wi, radii, mu_nodes, table, v_nodes = likelihood.compiled_terms(n)
    logp, scratch, prob, marg, marg_scratch, shape, active = filt.kernel_buffers()
    xs, ys, hs = np.empty((count, n)), np.empty((count, n)), np.empty((count, n))
    rows, modes = np.empty((count, marg.size)), np.empty(count, dtype=np.int64)
    a_buf, b_buf = np.empty(table.shape), np.empty(table.shape)
    r = np.asarray(r, dtype=complex)
    done, status, nans, updates = _steps(
        count, np.asarray(truth, dtype=float), np.asarray(estimate, dtype=float), np.ascontiguousarray(r.real),
        np.ascontiguousarray(r.imag), np.ascontiguousarray(heading, dtype=float), float(radius), float(distance),
        float(gain), np.ones(n), float(u_max), float(nu_max), float(dt), int(nsteps),
        np.ascontiguousarray(noise, dtype=np.complex128), half_wr, half_wi, radii, mu_nodes, table, v_nodes,
        *(np.ascontiguousarray(a, dtype=float) for a in grid.axes), logp, scratch, prob, marg, marg_scratch, shape,
        active, filt.sparse, xs, ys, hs, rows, modes, a_buf, b_buf)
    filt.kernel_committed(updates, modes[updates - 1] if updates else -1)
    last = np.array([a[i] for a, i in zip(grid.axes, filt.map_index())]) if updates else np.asarray(estimate)
    return IntervalSteps(done=int(done), status=int(status), nans=int(nans), x=xs[:done], y=ys[:done],
                         heading=hs[:done], marginals=rows[:updates], modes=modes[:updates], estimate=last)
