"""Station-holding at low Reynolds number (§7.4.2, Fig 7.12): a particle filter on the reduced
single-vortex model (7.33) closing the law (7.30) on a simulated Karman street (7.17).

Every step of length ``dt``:

1. the true lateral line measures the street's flow (7.8): normal flow components (7.12) and
   pressure differences (7.13)–(7.14), plus white noise of std ``σ``;
2. the particle filter reweights its particles ``(y_obs, d, x_v, Γ_v)`` by the Gaussian
   likelihood (7.24)–(7.26) of the reduced model and resamples when the effective sample size is
   low; its weighted mean gives ``ŷ_obs`` and ``d̂``;
3. the law (7.30) gives ``u_1 = K_s (ŷ_obs − target)`` (cm/s) and the foil moves: in its frame
   the obstacle and every vortex shift by ``−u_1 dt`` (7.17), and the street sheds and advects
   for ``dt`` (Routh's rule (7.9)–(7.10));
4. the particles move by (7.33) with the same ``u_1`` (:meth:`SingleVortexModel.propagate`),
   plus the filter's process noise on ``x_v``.

The truth and the filter's model are separate objects (foil, sensors, speed, obstacle), so the
loop runs with model error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.lateral_line.estimation_loop import LoopTrace
from trajopt.lateral_line.station_holding import station_holding_velocity
from trajopt.errors import ProblemValueError
from trajopt.estimation.particle import ParticleFilter
from trajopt.flows.moving_street import MovingStreet
from trajopt.lateral_line.single_vortex import LineGeometry, SingleVortexModel

__all__ = ["LowReSnapshot", "LowReTrace", "run_low_re_loop"]


@dataclass(frozen=True)
class LowReSnapshot:
    """The street and the particles at one time (Fig 7.12a)."""

    t: float
    vortices: NDArray
    gammas: NDArray
    particles: NDArray
    weights: NDArray
    y_obs: float


@dataclass(frozen=True)
class LowReTrace:
    """The loop: a :class:`LoopTrace` over ``(y_obs, d)`` plus the filter's ESS and snapshots."""

    loop: LoopTrace
    ess: NDArray
    resampled: NDArray
    n_vortices: NDArray
    snapshots: tuple


def run_low_re_loop(
    street: MovingStreet,
    truth: LineGeometry,
    model: SingleVortexModel,
    pf: ParticleFilter,
    *,
    gain: float,
    steps: int,
    dt: float,
    measurement_std: ArrayLike,
    rng: np.random.Generator,
    target: float = 0.0,
    snapshot_times: tuple[float, ...] = (),
) -> LowReTrace:
    """Run the loop of the module notes.

    Parameters
    ----------
    street : MovingStreet
        The truth, already warmed up; advanced in place.
    truth : LineGeometry
        The true lateral line (its foil is the street's).
    model : SingleVortexModel
        The filter's model; ``pf.propagate`` should be ``model.propagate``.
    pf : ParticleFilter
        Over :data:`~trajopt.lateral_line.single_vortex.PARTICLE_NAMES`; updated in place.
    gain : float
        ``K_s``, 1/s.
    steps : int
    dt : float
        s.
    measurement_std : array_like, shape (M,)
        Noise std of the truth's measurements and of the filter's likelihood.
    rng : numpy.random.Generator
        The truth's measurement noise.
    target : float
        Station ``y_obs``, cm.
    snapshot_times : tuple of float
        Times (s) at which the street and the particles are kept.
    """
    if int(steps) < 1:
        raise ProblemValueError("steps", f"must be >= 1, got {steps}")
    if not (np.isfinite(dt) and dt > 0):
        raise ProblemValueError("dt", f"must be > 0 s, got {dt}")
    n = int(steps)
    std = np.broadcast_to(np.asarray(measurement_std, dtype=float), (truth.size,))
    iy, idd = pf.names.index("y_obs"), pf.names.index("d")
    qs, cmd, ess, res, nv = np.empty(n), np.empty(n), np.empty(n), np.zeros(n, dtype=bool), np.empty(n, dtype=int)
    est, sd = np.empty((n, 2)), np.empty((n, 2))
    snaps, pending = [], sorted(snapshot_times)

    def loglik(x, beta):
        return model.log_likelihood(x, beta, std)

    for k in range(n):
        beta = truth.from_flow(street.velocity_at(truth.xi)) + rng.normal(0.0, 1.0, std.shape) * std
        e = pf.update(loglik, beta)
        mu = e.mean
        est[k] = mu["y_obs"], mu["d"]
        sd[k] = np.sqrt(max(e.covariance[iy, iy], 0.0)), np.sqrt(max(e.covariance[idd, idd], 0.0))
        ess[k], res[k] = e.ess, e.resampled
        qs[k], nv[k] = street.y_obs, street.positions.size
        if pending and k * dt >= pending[0] - 1e-9:
            pending.pop(0)
            snaps.append(LowReSnapshot(k * dt, street.positions.copy(), street.gammas.copy(), pf.particles.copy(),
                                       pf.weights.copy(), street.y_obs))
        u = station_holding_velocity(est[k, 0] - target, gain)  # (7.30), cm/s
        cmd[k] = u
        street.shift(u * dt)  # (7.17): the foil moves u dt toward the obstacle's side
        street.advance(dt)
        pf.motion_update(dt, u=u)
    trace = LoopTrace(t=dt * np.arange(n), q=qs, estimate={"y_obs": est[:, 0], "d": est[:, 1]},
                      std={"y_obs": sd[:, 0], "d": sd[:, 1]}, command=cmd, marginals={}, final_q=float(street.y_obs),
                      axis="y_obs", dt=float(dt))
    return LowReTrace(trace, ess, res, nv, tuple(snaps))
