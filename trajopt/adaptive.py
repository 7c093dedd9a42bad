"""Observability-based adaptive sampling (Table 1, §5.3): estimate the flow, re-optimise the formation.

A fleet of planar vehicles (3.12) flies in a Rankine vortex whose parameters ``Ω`` it does not
know. A grid-based recursive Bayesian filter (2.22)–(2.25) with the complex Gaussian likelihood
(4.32) assimilates the noisy flow measured at every vehicle; the controller (3.77) steers with the
current MAP estimate ``Ω̂(t)`` (2.23). Every ``T_opt`` the formation ``χ* = argmin ξ(χ; Ω̂, T_opt)``
(5.5) is recomputed from the vehicles' current states (the transient to each candidate formation
counts in its Gramian, as §5.3 says). In strong flow only candidates feasible under ``Ω̂``
(Theorem 1) are considered.

Two departures from the plain algorithm are options, both off by default:

* ``scoring="steady"`` scores each candidate by the Gramian of vehicles already on it (as in
  Fig 5.4) instead of the transient from the current states; ``"steady+transient"`` adds the
  two Gramians.
* ``hysteresis=h`` keeps the current formation unless a candidate improves ξ by more than a
  fraction ``h``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from trajopt.errors import ProblemValueError
from trajopt.estimation import GaussianLikelihood, Grid, GridFilter, GridHistory
from trajopt.feasibility import theorem1
from trajopt.flows.rankine import RankineVortex
from trajopt.formations import formation_gramians, start_on_circle
from trajopt.gramian import metric
from trajopt.kernels.planar_circle import fly_circle

__all__ = ["MissionSettings", "MissionResult", "run_mission", "circle_feasible", "search_formation"]

PARAMS = ("r_max", "v_max", "mu")


@dataclass(frozen=True)
class MissionSettings:
    """Everything one adaptive mission needs (see :mod:`problems.adaptive.problem` for the study).

    Attributes
    ----------
    truth : tuple of float
        True ``(r_max, v_max, μ)``.
    prior_bounds : tuple of (float, float)
        Bounds of the uniform prior per parameter, split into ``prior_cells`` equal cells
        (see :meth:`grid`).
    center_distances, radii : ndarray
        Candidate grids of ``|c0|`` and radius (a single radius fixes it, as in Fig 5.8).
    """

    truth: tuple[float, float, float] = (30.0, 0.6, 0.8)
    prior_bounds: tuple[tuple[float, float], ...] = ((0.0, 100.0), (0.0, 1.0), (0.0, 1.0))
    prior_cells: tuple[int, int, int] = (50, 25, 25)
    n: int = 5
    center_distances: NDArray = field(default_factory=lambda: np.linspace(0.0, 80.0, 81))
    radii: NDArray = field(default_factory=lambda: np.array([10.0]))
    t_opt: float = 150.0
    t_final: float = 1350.0
    dt: float = 0.1
    measure_every: float = 1.0
    noise: float = 0.05
    gain: float = 0.1
    u_max: float = np.pi / 2
    nu_max: float = np.pi / 2
    perturbation: float = 0.2
    metric: str = "unobservability_index"
    scoring: str = "transient"
    hysteresis: float = 0.0
    feasibility: bool = False
    search: str = "refine"
    stride: int = 4
    init_box: float = 60.0
    store_every: float = 5.0

    def __post_init__(self) -> None:
        if self.n < 1:
            raise ProblemValueError("vehicles.n", f"must be >= 1, got {self.n}")
        fields = {"t_opt": "observability.horizon", "t_final": "mission.duration", "dt": "simulation.dt",
                  "measure_every": "estimator.measure_every", "noise": "estimator.noise"}
        for name, where in fields.items():
            if not getattr(self, name) > 0:
                raise ProblemValueError(where, f"must be > 0, got {getattr(self, name)}")
        k = self.t_final / self.t_opt
        if abs(k - round(k)) > 1e-9 or round(k) < 1:
            raise ProblemValueError("mission.duration", f"must be a whole number (>= 1) of horizons T_opt = {self.t_opt}")
        m = self.t_opt / self.measure_every
        s = self.measure_every / self.dt
        if abs(m - round(m)) > 1e-9 or abs(s - round(s)) > 1e-9:
            raise ProblemValueError("estimator.measure_every", "must divide the horizon T_opt and be a multiple of simulation.dt")
        if self.scoring not in ("transient", "steady", "steady+transient"):
            raise ProblemValueError("mission.scoring", f"must be transient, steady or steady+transient, got {self.scoring!r}")
        if not 0 <= self.hysteresis < 1:
            raise ProblemValueError("mission.hysteresis", f"must be in [0, 1), got {self.hysteresis}")
        if self.search not in ("grid", "refine"):
            raise ProblemValueError("mission.search", f"must be grid or refine, got {self.search!r}")
        if self.stride < 1:
            raise ProblemValueError("mission.stride", f"must be >= 1, got {self.stride}")
        for (lo, hi), name in zip(self.prior_bounds, PARAMS):
            if not lo < hi:
                raise ProblemValueError(f"estimator.bounds.{name}", f"need lower < upper, got ({lo}, {hi})")

    @property
    def iterations(self) -> int:
        return round(self.t_final / self.t_opt)

    def grid(self) -> Grid:
        """Filter grid: ``cells`` equal cells per bound, nodes at ``lo + h, lo + 2h, ..., hi``.

        The lower bound itself is not a node (``r_max = 0`` is a singular vortex), so with the
        default bounds round parameter values such as (30, 0.6, 0.8) are nodes.
        """
        axes = {}
        for (lo, hi), c, name in zip(self.prior_bounds, self.prior_cells, PARAMS):
            axes[name] = np.linspace(lo, hi, c + 1)[1:]
        return Grid(axes)


@dataclass(frozen=True)
class MissionResult:
    """Outcome of :func:`run_mission`.

    Attributes
    ----------
    chi : ndarray, shape (I, 2)
        ``(|c0|, radius)`` chosen at each iteration.
    xi_maps : list of ndarray
        Metric over the evaluated candidates of each iteration, shape (len(d), len(radii)) with
        NaN where not evaluated (refined search) and inf where unobservable or excluded.
    feasible_estimated, feasible_true : ndarray of bool, shape (I,)
        Whether each chosen formation is feasible under the estimate (always, when the
        constraint is on) and under the true flow (Theorem 1).
    estimates : ndarray, shape (I + 1, 3)
        MAP estimate at each optimisation and at the end.
    history : xarray.Dataset
        Posterior marginals and estimates over time.
    trajectory : ndarray, complex, shape (K, n)
        Vehicle positions every ``store_every`` time units.
    times : ndarray
        Times of ``trajectory``.
    final_map, final_error : dict
        Final MAP estimate and its error against the truth, by parameter.
    evaluations : int
        Candidate Gramians computed.
    """

    chi: NDArray
    xi_maps: list
    feasible_estimated: NDArray
    feasible_true: NDArray
    estimates: NDArray
    history: object
    trajectory: NDArray
    times: NDArray
    final_map: dict
    final_error: dict
    evaluations: int
    settings: MissionSettings


def circle_feasible(flow: RankineVortex, theta: NDArray, center_distance: NDArray, radius: NDArray,
                    direction: int = 1, samples: int = 96) -> NDArray[np.bool_]:
    """Theorem 1 (3.35) on whole circles ``(|c0|, radius)`` (centres on the imaginary axis).

    Returns
    -------
    ndarray of bool, shape of the broadcast candidates.
    """
    d, a = np.broadcast_arrays(np.asarray(center_distance, float), np.asarray(radius, float))
    phi = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    z = 1j * d[..., None] + a[..., None] * np.exp(1j * phi)
    tangent = direction * 1j * np.exp(1j * phi) * np.ones_like(z)
    f = flow.velocity(z, theta)
    return np.all(theorem1(tangent, f), axis=-1)


def _score(settings: MissionSettings, est: NDArray, r: NDArray, th: NDArray, d: NDArray, a: NDArray) -> NDArray:
    """Metric of every candidate ``(d[i], a[i])`` under the estimate, from the current states."""
    flow = RankineVortex(*est)
    eps = settings.perturbation * np.maximum(np.abs(est), 1e-6)
    b = d.size
    kw = dict(distance=d, gain=settings.gain, u_max=settings.u_max, nu_max=settings.nu_max,
              horizon=settings.t_opt, dt=settings.dt)
    total = np.zeros((b, 3, 3))
    bad = np.zeros(b, dtype=bool)
    if settings.scoring in ("transient", "steady+transient"):
        w, st = formation_gramians(flow, est, eps, np.repeat(r, b, axis=0), np.repeat(th, b, axis=0), a, **kw)
        total += w
        bad |= st != 0
    if settings.scoring in ("steady", "steady+transient"):
        r0, h0, _ = start_on_circle(flow, 1j * d, a, settings.n)
        w, st = formation_gramians(flow, est, eps, r0, h0, a, **kw)
        total += w
        bad |= st != 0
    val = metric(total, settings.metric)
    return np.where(bad, np.inf, val)


def search_formation(settings: MissionSettings, est: NDArray, r: NDArray, th: NDArray,
                     allowed: NDArray | None = None, search: str | None = None,
                     cache: dict | None = None) -> tuple[tuple[int, int], NDArray, int]:
    """``argmin`` of the metric over the candidate grid (5.5).

    ``search="grid"`` scores every candidate; ``"refine"`` scores every ``stride``-th candidate
    along each axis, then repeatedly the nodes at half the previous step within one previous
    step of the incumbent, down to a step of one node (a coarse map plus pattern search).
    ``allowed`` (bool, grid-shaped) excludes candidates (infeasible under the estimate).

    ``cache`` (a dict kept across calls) memoises scores that do not depend on the vehicles'
    states — the ``"steady"`` scoring is a function of the estimate and the candidate only — so
    a mission whose estimate has settled re-scores nothing.

    Returns
    -------
    (index, values, evaluations) : grid index of the best candidate, the grid of values (NaN
        where not evaluated, inf where unusable or excluded), and the number of Gramians computed.
    """
    use_cache = cache is not None and settings.scoring == "steady"
    key0 = tuple(float(v) for v in est)
    computed = 0
    dgrid, agrid = settings.center_distances, settings.radii
    shape = (dgrid.size, agrid.size)
    values = np.full(shape, np.nan)
    allowed = np.ones(shape, dtype=bool) if allowed is None else allowed
    search = search or settings.search

    def evaluate(mask: NDArray) -> None:
        nonlocal computed
        todo = mask & np.isnan(values)
        values[todo & ~allowed] = np.inf
        idx = np.nonzero(todo & allowed)
        if use_cache:
            hit = np.array([(key0, i, j) in cache for i, j in zip(*idx)], dtype=bool)
            for i, j in zip(idx[0][hit], idx[1][hit]):
                values[i, j] = cache[(key0, i, j)]
            idx = (idx[0][~hit], idx[1][~hit])
        if idx[0].size:
            values[idx] = _score(settings, est, r, th, dgrid[idx[0]], agrid[idx[1]])
            computed += idx[0].size
            if use_cache:
                for i, j in zip(*idx):
                    cache[(key0, i, j)] = values[i, j]

    if search == "grid":
        evaluate(np.ones(shape, dtype=bool))
    else:
        s = settings.stride
        coarse = np.zeros(shape, dtype=bool)
        coarse[::s, ::s] = True
        coarse[-1, ::s] = True
        coarse[::s, -1] = True
        coarse[-1, -1] = True
        evaluate(coarse)
        # pattern search: halve the step around the incumbent until it is one node
        while s > 1:
            best = np.unravel_index(np.argmin(np.where(np.isnan(values), np.inf, values)), shape)
            h = s
            s = max(1, s // 2)
            window = np.zeros(shape, dtype=bool)
            rows = np.arange(max(0, best[0] - h), min(shape[0], best[0] + h + 1))
            cols = np.arange(max(0, best[1] - h), min(shape[1], best[1] + h + 1))
            rows = rows[(rows - best[0]) % s == 0]
            cols = cols[(cols - best[1]) % s == 0]
            window[np.ix_(rows, cols)] = True
            evaluate(window)
    filled = np.where(np.isnan(values), np.inf, values)
    best = np.unravel_index(np.argmin(filled), shape)
    return (int(best[0]), int(best[1])), values, computed


def _rankine_predict(params, z):
    """Flow (3.34) at the vehicles ``z`` for every grid cell, shape ``(n,) + grid shape``.

    The Rankine profile is ``v_max`` times a function of ``(|z|, r_max, μ)``: the power law is
    evaluated on the ``(r_max, μ)`` sub-grid only and scaled by ``v_max`` by broadcasting.
    """
    r_max, v_max, mu = params
    nd = np.ndim(r_max)
    zz = np.asarray(z, dtype=complex).reshape((-1,) + (1,) * nd)
    rho = np.abs(zz)
    outside = rho > r_max
    ratio = np.where(outside, rho / r_max, 1.0)
    shape_fn = np.where(outside, ratio ** (-1.0 - mu), 1.0) / r_max
    return (1j * zz) * shape_fn * v_max


def run_mission(settings: MissionSettings, seed: int) -> MissionResult:
    """Run one adaptive sampling mission (Table 1).

    Parameters
    ----------
    settings : MissionSettings
    seed : int
        Seeds the initial positions and headings, the initial estimate and the measurement noise.
    """
    rng = np.random.default_rng(seed)
    truth = RankineVortex(*settings.truth)
    grid = settings.grid()
    filt = GridFilter(grid)
    lik = GaussianLikelihood(_rankine_predict, settings.noise)
    history = GridHistory(grid)
    lo = np.array([b[0] for b in settings.prior_bounds])
    hi = np.array([b[1] for b in settings.prior_bounds])
    # Table 1 input: a random initial estimate within the prior's support (a grid node)
    est = np.array([rng.choice(axis) for axis in grid.axes])
    r = (rng.uniform(-settings.init_box, settings.init_box, settings.n)
         + 1j * rng.uniform(-settings.init_box, settings.init_box, settings.n))[None, :]
    th = rng.uniform(-np.pi, np.pi, settings.n)[None, :]
    chis, maps, feas_est, feas_true, ests = [], [], [], [], [est.copy()]
    evaluations = 0
    current = None
    score_cache: dict = {}
    steps_per_meas = round(settings.measure_every / settings.dt)
    meas_per_iter = round(settings.t_opt / settings.measure_every)
    store_stride = max(1, round(settings.store_every / settings.measure_every))
    traj, times = [r[0].copy()], [0.0]
    t = 0.0
    history.record(filt, t)
    dgrid, agrid = settings.center_distances, settings.radii
    for it in range(settings.iterations):
        allowed = None
        if settings.feasibility:
            dd, aa = np.meshgrid(dgrid, agrid, indexing="ij")
            allowed = circle_feasible(RankineVortex(*est), est, dd, aa)
            if not allowed.any():
                allowed = None  # nothing feasible under the estimate: fall back to all candidates
        best, values, n_eval = search_formation(settings, est, r, th, allowed, cache=score_cache)
        evaluations += n_eval
        if current is not None and settings.hysteresis > 0:
            cur = values[current]
            if np.isnan(cur):
                cur = _score(settings, est, r, th, dgrid[[current[0]]], agrid[[current[1]]])[0]
                evaluations += 1
            if np.isfinite(cur) and not values[best] < (1 - settings.hysteresis) * cur:
                best = current
        current = best
        d, a = float(dgrid[best[0]]), float(agrid[best[1]])
        chis.append((d, a))
        maps.append(values)
        feas_est.append(bool(circle_feasible(RankineVortex(*est), est, d, a)))
        feas_true.append(bool(circle_feasible(truth, truth.params, d, a)))
        for k in range(meas_per_iter):
            r1, th1 = fly_circle("rankine", truth.params, est, r[0], th[0], a, distance=d, gain=settings.gain,
                                 u_max=settings.u_max, nu_max=settings.nu_max, dt=settings.dt, nsteps=steps_per_meas)
            if not (np.all(np.isfinite(r1)) and np.all(np.isfinite(th1))):
                raise FloatingPointError(f"mission seed {seed}: non-finite vehicle state at t = {t:g}")
            r, th = r1[None, :], th1[None, :]
            t += settings.measure_every
            noise = settings.noise * (rng.standard_normal(settings.n) + 1j * rng.standard_normal(settings.n))
            meas = truth.velocity(r[0]) + noise
            filt.update(lik, meas, z=r[0])
            m = filt.map_estimate()
            est = np.clip(np.array([m[p] for p in PARAMS]), lo, hi)
            history.record(filt, t)
            if (k + 1) % store_stride == 0:
                traj.append(r[0].copy())
                times.append(t)
        ests.append(est.copy())
    final = {p: float(v) for p, v in zip(PARAMS, est)}
    err = {p: float(v - tv) for (p, v), tv in zip(final.items(), settings.truth)}
    return MissionResult(
        chi=np.array(chis), xi_maps=maps, feasible_estimated=np.array(feas_est), feasible_true=np.array(feas_true),
        estimates=np.array(ests), history=history.to_dataset(), trajectory=np.array(traj), times=np.array(times),
        final_map=final, final_error=err, evaluations=evaluations, settings=settings,
    )
