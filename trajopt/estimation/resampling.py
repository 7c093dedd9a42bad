"""Resampling schemes for the particle filter, and the effective sample size.

Every scheme draws ``n`` ancestor indices from normalised weights ``w`` such that the
expected number of offspring of particle ``i`` is ``n * w_i``. They differ in variance:
multinomial has the largest (``n w_i (1 - w_i)``), stratified and residual less, and
systematic gives every particle ``floor(n w_i)`` or ``ceil(n w_i)`` offspring.

All are vectorised: uniforms are mapped to indices with ``numpy.searchsorted`` on the
cumulative weights, whose last entry (from the last positive weight on) is clamped to
exactly 1 so that no uniform in [0, 1) falls past the end or onto a zero-weight particle.
"""

from __future__ import annotations

import numbers
from collections.abc import Callable

import numpy as np

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.checks import as_rng

__all__ = [
    "systematic",
    "stratified",
    "multinomial",
    "residual",
    "SCHEMES",
    "effective_sample_size",
    "normalise_log_weights",
]


def normalise_log_weights(log_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalised weights and log-weights from unnormalised log-weights (log-sum-exp).

    Raises
    ------
    ProblemValueError
        If every weight is zero or any is NaN.
    """
    top = float(np.max(log_w))
    if np.isnan(top):
        raise ProblemValueError("log_weights", "NaN log-weight (check the log-likelihood)")
    if top == -np.inf:
        raise ProblemValueError(
            "log_weights", "every particle has zero weight (the measurement is impossible under every particle)"
        )
    if top == np.inf:
        raise ProblemValueError("log_weights", "a log-weight is +inf")
    w = np.exp(log_w - top)
    total = float(w.sum())
    w /= total
    return w, log_w - (top + np.log(total))


def effective_sample_size(weights: np.ndarray) -> float:
    """``1 / sum w_i**2`` of normalised weights: between 1 and N."""
    w = np.asarray(weights, dtype=np.float64)
    return float(1.0 / np.dot(w, w))


def _check(weights: object, n: int | None) -> tuple[np.ndarray, int]:
    w = np.asarray(weights, dtype=np.float64)
    if w.ndim != 1 or w.size == 0:
        raise ProblemValueError("weights", f"expected a non-empty 1-D array, got shape {w.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0):
        raise ProblemValueError("weights", "weights must be finite and non-negative")
    total = float(w.sum())
    if total <= 0:
        raise ProblemValueError("weights", "weights must not all be zero")
    if n is None:
        n = w.size
    elif isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
        raise ProblemValueError("n", f"must be a positive integer, got {n!r}")
    return w / total, int(n)


_BELOW_ONE = float(np.nextafter(1.0, 0.0))


def _cdf(w: np.ndarray) -> np.ndarray:
    """Cumulative weights, clamped to exactly 1 from the last positive weight on."""
    c = np.cumsum(w)
    c[int(np.flatnonzero(w)[-1]) :] = 1.0
    return c


def _draw(cdf: np.ndarray, u: np.ndarray) -> np.ndarray:
    # side="right": u in [cdf[i-1], cdf[i]) maps to i, so a zero-weight particle is never
    # drawn; (u0 + i) / n can round up to exactly 1.0, so u is kept below 1
    return np.searchsorted(cdf, np.minimum(u, _BELOW_ONE), side="right")


def systematic(weights: object, rng: np.random.Generator | int, *, n: int | None = None) -> np.ndarray:
    """Systematic resampling: one uniform, ``n`` evenly spaced points.

    Parameters
    ----------
    weights : array_like, shape (N,)
        Non-negative weights (normalised here).
    rng : numpy.random.Generator or int
        Random generator or seed.
    n : int, optional
        Number of draws (default N).

    Returns
    -------
    ndarray of intp, shape (n,)
        Ancestor indices, non-decreasing.
    """
    w, n = _check(weights, n)
    u = (as_rng(rng).random() + np.arange(n)) / n
    return _draw(_cdf(w), u)


def stratified(weights: object, rng: np.random.Generator | int, *, n: int | None = None) -> np.ndarray:
    """Stratified resampling: one uniform in each of ``n`` equal strata of [0, 1)."""
    w, n = _check(weights, n)
    u = (as_rng(rng).random(n) + np.arange(n)) / n
    return _draw(_cdf(w), u)


def multinomial(weights: object, rng: np.random.Generator | int, *, n: int | None = None) -> np.ndarray:
    """Multinomial resampling: ``n`` independent draws (returned sorted)."""
    w, n = _check(weights, n)
    u = np.sort(as_rng(rng).random(n))
    return _draw(_cdf(w), u)


def residual(weights: object, rng: np.random.Generator | int, *, n: int | None = None) -> np.ndarray:
    """Residual resampling.

    Particle ``i`` first gets ``floor(n w_i)`` copies; the remaining
    ``R = n - sum floor(n w_i)`` draws are multinomial with probabilities proportional to
    the residuals ``n w_i - floor(n w_i)``. Returned sorted.
    """
    w, n = _check(weights, n)
    nw = n * w
    copies = np.floor(nw).astype(np.intp)
    base = np.repeat(np.arange(w.size), copies)
    r = n - int(copies.sum())
    if r <= 0:
        return base
    resid = nw - copies
    extra = _draw(_cdf(resid / resid.sum()), as_rng(rng).random(r))
    return np.sort(np.concatenate((base, extra)))


SCHEMES: dict[str, Callable[..., np.ndarray]] = {
    "systematic": systematic,
    "stratified": stratified,
    "multinomial": multinomial,
    "residual": residual,
}


def get_scheme(name: object) -> Callable[..., np.ndarray]:
    """The resampling function called ``name``."""
    if not isinstance(name, str):
        raise ProblemTypeError("resample", f"expected a scheme name, got {type(name).__name__}")
    if name not in SCHEMES:
        raise ProblemValueError("resample", f"unknown scheme {name!r}; accepted: {', '.join(SCHEMES)}")
    return SCHEMES[name]
