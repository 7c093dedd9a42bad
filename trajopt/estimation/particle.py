"""Particle filter (2.26)–(2.27) with log weights and ESS-triggered resampling.

Particles are the rows of an ``(N, G)`` array, one column per named parameter. Each step is
a motion update (a user-supplied vectorised propagation, then optional process noise, then
the parameter constraints) followed by a measurement update (log-weights plus the
log-likelihood, normalised with log-sum-exp; resampling when the effective sample size drops
below a fraction of N, then optional jitter for static parameters, then the constraints).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from trajopt.errors import ProblemTypeError, ProblemValueError, check_options
from trajopt.checks import as_rng, choice, fraction, per_axis, positive_float
from trajopt.estimation.likelihood import MISSING, Likelihood, Observation, collect_observations
from trajopt.estimation.resampling import effective_sample_size, get_scheme, normalise_log_weights

__all__ = ["ParticleFilter", "ParticleEstimate"]

Propagate = Callable[..., np.ndarray]


@dataclass(frozen=True)
class ParticleEstimate:
    """Estimate after one measurement update (computed before any resampling).

    Attributes
    ----------
    mean : dict of str to float
        Weighted mean per parameter.
    covariance : ndarray, shape (G, G)
        Weighted covariance, in the order of the filter's names.
    map : dict of str to float
        The particle of largest posterior weight (the MAP particle).
    ess : float
        Effective sample size ``1 / sum w**2`` before resampling.
    resampled : bool
        Whether this update resampled.
    """

    mean: dict[str, float]
    covariance: np.ndarray
    map: dict[str, float]
    ess: float
    resampled: bool


class ParticleFilter:
    """Sequential importance resampling filter over named parameters.

    Parameters
    ----------
    particles : array_like, shape (N, G)
        Initial particles (e.g. draws from the prior), parameter units.
    names : sequence of str
        Parameter names, one per column.
    rng : numpy.random.Generator or int
        Random generator or seed (required: the same seed gives the same run).
    log_weights : array_like, shape (N,), optional
        Initial log-weights (default: equal).
    propagate : callable ``propagate(particles, dt, rng, **inputs) -> (N, G)``, optional
        Vectorised motion model; ``None`` for static parameters. It may modify and return
        its argument. Keyword inputs are passed only when given to :meth:`motion_update`.
    process_std : float, sequence or mapping by name, optional
        Standard deviation of zero-mean Gaussian noise added to each parameter in every
        motion update, parameter units per step (2.26).
    jitter : float, sequence or mapping by name, optional
        Standard deviation of Gaussian noise added to each parameter after a resampling
        (roughening, so that static parameters do not collapse onto a few values).
    bounds : mapping of name to (lower, upper), optional
        Constraints on parameters (``-inf`` / ``inf`` for an open side), enforced after
        every propagation, process noise and jitter.
    constraint : {"reflect", "clip"}
        ``"reflect"`` mirrors a violating value back into the bounds (folding repeatedly
        when both sides are finite); ``"clip"`` moves it onto the bound.
    resample : {"systematic", "stratified", "multinomial", "residual"}
        Resampling scheme.
    ess_threshold : float in [0, 1]
        Resample when the effective sample size falls below ``ess_threshold * N``
        (1 resamples every update, 0 never).

    Notes
    -----
    The weighted particle approximation (2.26) and weight recursion (2.27), in log weights.
    """

    def __init__(
        self,
        particles: object,
        names: Sequence[str],
        *,
        rng: np.random.Generator | int,
        log_weights: object | None = None,
        propagate: Propagate | None = None,
        process_std: object | None = None,
        jitter: object | None = None,
        bounds: Mapping[str, Sequence[float]] | None = None,
        constraint: str = "reflect",
        resample: str = "systematic",
        ess_threshold: float = 0.5,
    ) -> None:
        x = np.array(particles, dtype=np.float64)
        if x.ndim != 2 or x.shape[0] < 1 or x.shape[1] < 1:
            raise ProblemValueError("particles", f"expected an (N, G) array with N, G >= 1, got shape {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ProblemValueError("particles", "every particle value must be finite")
        names = tuple(names)
        if len(names) != x.shape[1] or len(set(names)) != len(names) or not all(isinstance(n, str) for n in names):
            raise ProblemValueError("names", f"expected {x.shape[1]} distinct names, got {names}")
        self.names: tuple[str, ...] = names
        self.rng = as_rng(rng)
        self._x = np.ascontiguousarray(x)
        n = x.shape[0]
        if log_weights is None:
            self._logw = np.full(n, -np.log(n))
            self._w = np.full(n, 1.0 / n)
        else:
            lw = np.array(log_weights, dtype=np.float64)
            if lw.shape != (n,):
                raise ProblemValueError("log_weights", f"expected shape ({n},), got {lw.shape}")
            self._w, self._logw = normalise_log_weights(lw)
        if propagate is not None and not callable(propagate):
            raise ProblemTypeError("propagate", "expected a callable propagate(particles, dt, rng) -> particles")
        self.propagate = propagate
        self.process_std = self._stds(process_std, "process_std")
        self.jitter = self._stds(jitter, "jitter")
        self.constraint = choice(constraint, "constraint", ("reflect", "clip"))
        self._lo, self._hi = self._bounds(bounds)
        self.resample_scheme = resample
        self._resample = get_scheme(resample)
        self.ess_threshold = fraction(ess_threshold, "ess_threshold")
        self.history: list[ParticleEstimate] = []
        self._enforce(self._x)

    @classmethod
    def uniform(
        cls,
        bounds: Mapping[str, Sequence[float]],
        n: int,
        *,
        rng: np.random.Generator | int,
        **options: Any,
    ) -> ParticleFilter:
        """Particles drawn uniformly within ``{name: (lower, upper)}`` (the uniform prior).

        Parameters
        ----------
        bounds : mapping of str to (float, float)
            Prior bounds per parameter; also fixes the names and their order.
        n : int
            Number of particles.
        rng : numpy.random.Generator or int
            Draws the particles; the filter then keeps it.
        **options
            The constructor's keyword options, except that its ``bounds`` (the parameter
            constraints) is spelled ``constraints`` here; the prior bounds are not imposed
            as constraints unless given again.
        """
        if not isinstance(bounds, Mapping) or not bounds:
            raise ProblemTypeError("bounds", "expected a non-empty mapping from name to (lower, upper)")
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ProblemValueError("n", f"must be a positive integer, got {n!r}")
        gen = as_rng(rng)
        lo, hi = [], []
        for name, b in bounds.items():
            a, c = (float(v) for v in b)
            if not (np.isfinite(a) and np.isfinite(c) and a < c):
                raise ProblemValueError(f"bounds.{name}", f"expected finite lower < upper, got {b!r}")
            lo.append(a)
            hi.append(c)
        x = gen.uniform(np.array(lo), np.array(hi), size=(n, len(lo)))
        check_options(
            "ParticleFilter.uniform",
            options,
            (
                "log_weights",
                "propagate",
                "process_std",
                "jitter",
                "constraints",
                "constraint",
                "resample",
                "ess_threshold",
            ),
        )
        constraints = options.pop("constraints", None)
        return cls(x, list(bounds), rng=gen, bounds=constraints, **options)

    # ------------------------------------------------------------------ options
    def _stds(self, value: object, field: str) -> np.ndarray:
        s = per_axis(value, self.names, field)
        if not np.all(np.isfinite(s)) or np.any(s < 0):
            raise ProblemValueError(field, "every standard deviation must be finite and >= 0")
        return s

    def _bounds(self, bounds: Mapping[str, Sequence[float]] | None) -> tuple[np.ndarray, np.ndarray]:
        g = len(self.names)
        lo = np.full(g, -np.inf)
        hi = np.full(g, np.inf)
        if bounds is None:
            return lo, hi
        if not isinstance(bounds, Mapping):
            raise ProblemTypeError("bounds", "expected a mapping from name to (lower, upper)")
        for name, b in bounds.items():
            if name not in self.names:
                raise ProblemValueError("bounds", f"unknown parameter {name!r}; accepted: {', '.join(self.names)}")
            try:
                a, c = (float(v) for v in b)
            except (TypeError, ValueError) as exc:
                raise ProblemTypeError(f"bounds.{name}", f"expected (lower, upper), got {b!r}") from exc
            if np.isnan(a) or np.isnan(c) or not a < c:
                raise ProblemValueError(f"bounds.{name}", f"expected lower < upper (inf allowed), got {b!r}")
            i = self.names.index(name)
            lo[i], hi[i] = a, c
        return lo, hi

    def _enforce(self, x: np.ndarray) -> None:
        """Apply the constraints to ``x`` in place."""
        for i in range(x.shape[1]):
            a, b = self._lo[i], self._hi[i]
            if a == -np.inf and b == np.inf:
                continue
            col = x[:, i]
            if self.constraint == "clip":
                np.clip(col, a, b, out=col)
            elif np.isfinite(a) and np.isfinite(b):
                width = b - a
                y = np.mod(col - a, 2.0 * width)
                col[:] = a + np.where(y > width, 2.0 * width - y, y)
            elif np.isfinite(a):
                np.copyto(col, 2.0 * a - col, where=col < a)
            else:
                np.copyto(col, 2.0 * b - col, where=col > b)

    # ------------------------------------------------------------------ state
    @property
    def particles(self) -> np.ndarray:
        """Particles, shape (N, G) (read-only view)."""
        v = self._x.view()
        v.setflags(write=False)
        return v

    @property
    def weights(self) -> np.ndarray:
        """Normalised weights, shape (N,) (read-only view)."""
        v = self._w.view()
        v.setflags(write=False)
        return v

    @property
    def log_weights(self) -> np.ndarray:
        """Normalised log-weights, shape (N,) (read-only view)."""
        v = self._logw.view()
        v.setflags(write=False)
        return v

    @property
    def n(self) -> int:
        """Number of particles N."""
        return self._x.shape[0]

    @property
    def ess(self) -> float:
        """Current effective sample size."""
        return effective_sample_size(self._w)

    @property
    def ess_history(self) -> np.ndarray:
        """Effective sample size at every measurement update (before resampling), shape (T,)."""
        return np.array([e.ess for e in self.history])

    # ------------------------------------------------------------------ steps
    def motion_update(self, dt: float = 1.0, /, *, propagate: Propagate | None = None, **inputs: Any) -> ParticleFilter:
        """Propagate every particle one step.

        Parameters
        ----------
        dt : float
            Time step (> 0), passed to ``propagate``.
        propagate : callable, optional
            Overrides the filter's motion model for this step.
        **inputs
            Keyword inputs of ``propagate`` (e.g. the control ``u``).

        Returns
        -------
        ParticleFilter
            ``self``.
        """
        dt = positive_float(dt, "dt")
        f = self.propagate if propagate is None else propagate
        if f is not None:
            new = f(self._x, dt, self.rng, **inputs) if inputs else f(self._x, dt, self.rng)
            new = np.asarray(new, dtype=np.float64)
            if new.shape != self._x.shape:
                raise ProblemValueError("propagate", f"returned shape {new.shape}, expected {self._x.shape}")
            if new is not self._x:
                np.copyto(self._x, new)
        elif inputs:
            raise ProblemValueError("inputs", "inputs given but the filter has no propagate function")
        self._noise(self.process_std)
        self._enforce(self._x)
        if not np.all(np.isfinite(self._x)):
            raise ProblemValueError("propagate", "produced non-finite particle values")
        return self

    def _noise(self, std: np.ndarray) -> None:
        if np.any(std > 0):
            self._x += self.rng.standard_normal(self._x.shape) * std

    def _loglik(self, likelihood: object, measurement: object, inputs: dict[str, Any]) -> np.ndarray:
        n = self.n
        if isinstance(likelihood, (Likelihood, Observation)) or (
            isinstance(likelihood, Sequence) and likelihood and all(isinstance(o, Observation) for o in likelihood)
        ):
            obs = collect_observations(likelihood, measurement, inputs)
            cols = tuple(self._x[:, i] for i in range(self._x.shape[1]))
            out = np.zeros(n)
            for o in obs:
                o.accumulate(out, cols)
            return out
        if callable(likelihood):
            if measurement is MISSING:
                raise ProblemValueError("measurement", "a log-likelihood function needs a measurement")
            ll = np.asarray(likelihood(self._x, measurement, **inputs), dtype=np.float64)
            if ll.shape != (n,):
                raise ProblemValueError("loglik", f"returned shape {ll.shape}, expected ({n},)")
            return ll
        raise ProblemTypeError(
            "likelihood",
            f"expected a callable loglik(particles, measurement) or a Likelihood, got {type(likelihood).__name__}",
        )

    def update(
        self,
        likelihood: Likelihood | Observation | Sequence[Observation] | Callable[..., np.ndarray],
        measurement: object = MISSING,
        /,
        **inputs: Any,
    ) -> ParticleEstimate:
        """Measurement update: reweight (2.27), estimate, and resample if the ESS is low.

        Parameters
        ----------
        likelihood : callable, Likelihood, Observation or sequence of Observation
            ``loglik(particles (N, G), measurement, **inputs) -> (N,)``, or a likelihood
            object of :mod:`trajopt.estimation.likelihood` (its ``predict`` then receives
            the G particle columns, each of shape (N,)).
        measurement : array_like
            The measurement.
        **inputs
            Keyword inputs of the log-likelihood.

        Returns
        -------
        ParticleEstimate
            Weighted mean, covariance and MAP particle of the updated weights (before
            resampling), the ESS, and whether it resampled; also appended to ``history``.
        """
        ll = self._loglik(likelihood, measurement, inputs)
        if np.any(np.isnan(ll)):
            raise ProblemValueError(
                "loglik", f"NaN log-likelihood for {int(np.count_nonzero(np.isnan(ll)))} particle(s)"
            )
        w, logw = normalise_log_weights(self._logw + ll)
        self._w, self._logw = w, logw
        est = self._estimate(resampled=False)
        if est.ess < self.ess_threshold * self.n:
            self.resample_now()
            est = ParticleEstimate(est.mean, est.covariance, est.map, est.ess, True)
        self.history.append(est)
        return est

    def resample_now(self) -> None:
        """Resample with the filter's scheme (weights become equal), then jitter and constrain."""
        idx = self._resample(self._w, self.rng)
        self._x = np.ascontiguousarray(self._x[idx])
        n = self.n
        self._w = np.full(n, 1.0 / n)
        self._logw = np.full(n, -np.log(n))
        if np.any(self.jitter > 0):
            self._noise(self.jitter)
            self._enforce(self._x)

    def _estimate(self, *, resampled: bool) -> ParticleEstimate:
        w = self._w
        mu = w @ self._x
        d = self._x - mu
        cov = (d * w[:, None]).T @ d
        best = self._x[int(np.argmax(w))]
        return ParticleEstimate(
            mean={n: float(v) for n, v in zip(self.names, mu)},
            covariance=cov,
            map={n: float(v) for n, v in zip(self.names, best)},
            ess=effective_sample_size(w),
            resampled=resampled,
        )

    def estimate(self) -> ParticleEstimate:
        """Weighted mean, covariance and MAP particle of the current particle set."""
        return self._estimate(resampled=False)

    def credible_interval(self, name: str, level: float = 0.9) -> tuple[float, float]:
        """Equal-tailed weighted-quantile interval of one parameter.

        The weighted empirical CDF is interpolated linearly between the sorted particle
        values, each particle's weight centred on its value.
        """
        if name not in self.names:
            raise ProblemValueError("name", f"unknown parameter {name!r}; accepted: {', '.join(self.names)}")
        lv = fraction(level, "level", low_open=True, high_open=True)
        x = self._x[:, self.names.index(name)]
        order = np.argsort(x)
        xs, ws = x[order], self._w[order]
        c = np.cumsum(ws) - 0.5 * ws
        lo, hi = np.interp([0.5 * (1 - lv), 0.5 * (1 + lv)], c, xs)
        return float(lo), float(hi)
