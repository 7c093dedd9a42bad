"""Observability metrics of a Gramian (§2.3.2), each defined once as a :class:`Metric`.

A :class:`Metric` knows its name, whether smaller or larger is better (``sense``), how to
evaluate it on a batch of Gramians, its *utility* (the metric signed so that larger is
better), whether that utility is concave in the Gramian, its supergradient and its convex
(cvxpy) form, how it scales when the Gramian is scaled, and the units its gaps are quoted in.
:func:`parse_metric` turns a name — one of :data:`METRICS` or ``diag_<i>`` — into one.

Adding a metric means adding one entry to :data:`METRICS` (and, if concave, its supergradient
and cvxpy form); the Gramian library and every subset back-end read it from there.

Examples
--------
>>> import numpy as np
>>> m = parse_metric("unobservability_index")
>>> m.sense, float(m.value(np.diag([4.0, 0.5])))
('min', 2.0)
>>> parse_metric("diag_2", n_params=3).index
2
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemTypeError, ProblemValueError

__all__ = [
    "DEFAULT_RTOL",
    "Metric",
    "METRICS",
    "parse_metric",
    "accepted_metric_names",
    "unobservability_index",
    "condition_number",
]

#: Relative tolerance below which σ_min counts as zero: ξ = ∞ when σ_min ≤ rtol · σ_max.
DEFAULT_RTOL = 1e-10

#: How a utility is concave in the Gramian, which decides the cuts and relaxations it admits:
#: ``"linear"`` (one exact constraint), ``"eigen"`` (λ_min: ``vᵀWv`` over unit directions ``v``,
#: valid at every Gramian), ``"smooth"`` (tangent planes where ``W ≻ 0``), ``None`` (not concave).
Form = Literal["linear", "eigen", "smooth"] | None


# ---------------------------------------------------------------------- spectral helpers
def _sym(w: NDArray) -> NDArray:
    return 0.5 * (w + np.swapaxes(w, -1, -2))


def _finite_eigh(w: NDArray, vectors: bool) -> NDArray | tuple[NDArray, NDArray]:
    """``eigvalsh`` (or ``eigh``) of the symmetric part of ``w``, NaN for a matrix with a non-finite entry.

    A Gramian of a diverged simulation (an entry overflowed to inf, or NaN) has no spectrum; its
    metrics are NaN, so the candidate is non-finite rather than a LinAlgError for the whole batch.
    """
    ws = _sym(w)
    bad = ~np.isfinite(ws).all(axis=(-1, -2))
    if bad.any():
        ws = np.where(bad[..., None, None], np.eye(ws.shape[-1]), ws)
    if vectors:
        lam, vec = np.linalg.eigh(ws)
        return np.where(bad[..., None], np.nan, lam), np.where(bad[..., None, None], np.nan, vec)
    return np.where(bad[..., None], np.nan, np.linalg.eigvalsh(ws))


def _svals(w: NDArray) -> NDArray:
    """Singular values of symmetric PSD matrices: ``|eigenvalues|`` (eigvalsh is faster and exact);
    NaN for a matrix with a non-finite entry."""
    return np.abs(_finite_eigh(w, vectors=False))


def _rank_deficient(s: NDArray, rtol: float) -> NDArray:
    """Where the smallest of the (last-axis) values ``s`` is zero to ``rtol`` (or W = 0)."""
    smax = s.max(axis=-1)
    return (s.min(axis=-1) <= rtol * smax) | (smax == 0)


def unobservability_index(w: ArrayLike, rtol: float = DEFAULT_RTOL) -> NDArray:
    """Unobservability index ξ = 1/σ_min (2.20); ∞ where σ_min ≤ rtol·σ_max (or W = 0).

    Parameters
    ----------
    w : array_like, shape (..., G, G)
        Symmetric PSD Gramians.
    rtol : float
        Rank tolerance relative to σ_max.

    Returns
    -------
    ndarray, shape (...)
    """
    s = _svals(np.asarray(w, dtype=float))
    zero = _rank_deficient(s, rtol)
    with np.errstate(divide="ignore"):
        return np.where(zero, np.inf, 1.0 / np.where(zero, 1.0, s.min(axis=-1)))


def condition_number(w: ArrayLike, rtol: float = DEFAULT_RTOL) -> NDArray:
    """Estimation condition number λ = σ_max/σ_min (2.21); ∞ where σ_min is zero to ``rtol``.

    Parameters
    ----------
    w : array_like, shape (..., G, G)
    rtol : float

    Returns
    -------
    ndarray, shape (...)
    """
    s = _svals(np.asarray(w, dtype=float))
    zero = _rank_deficient(s, rtol)
    return np.where(zero, np.inf, s.max(axis=-1) / np.where(zero, 1.0, s.min(axis=-1)))


def _trace(w: NDArray, rtol: float) -> NDArray:
    return np.trace(w, axis1=-2, axis2=-1)


def _log_det(w: NDArray, rtol: float) -> NDArray:
    s = _svals(w)
    with np.errstate(divide="ignore"):
        val = np.log(np.where(s > 0, s, 1.0)).sum(axis=-1)
    return np.where(np.isnan(s).any(axis=-1), np.nan, np.where(_rank_deficient(s, rtol), -np.inf, val))


def _trace_inverse(w: NDArray, rtol: float) -> NDArray:
    s = _svals(w)
    val = np.where(_rank_deficient(s, rtol), np.inf, (1.0 / np.where(s > 0, s, 1.0)).sum(axis=-1))
    return np.where(np.isnan(s).any(axis=-1), np.nan, val)


def _sigma_min(w: NDArray, rtol: float) -> NDArray:
    return _svals(w).min(axis=-1)


def _sigma_max(w: NDArray, rtol: float) -> NDArray:
    return _svals(w).max(axis=-1)


# ---------------------------------------------------------------------- supergradients of the utilities
def _positive_definite(lam: NDArray, rtol: float) -> NDArray:
    """Where eigenvalues ``lam`` (ascending, last axis) make ``W ≻ 0`` to ``rtol``."""
    return (lam[..., 0] > rtol * np.maximum(lam[..., -1], 0.0)) & (lam[..., 0] > 0)


def _spectral(w: NDArray, rtol: float, power: float) -> NDArray:
    """``Σ_k λ_k^power v_k v_kᵀ`` where ``W ≻ 0``, NaN elsewhere."""
    lam, vec = _finite_eigh(w, vectors=True)
    pd = _positive_definite(lam, rtol)
    lam = np.where(pd[..., None], lam, 1.0)
    out = np.einsum("...ik,...k,...jk->...ij", vec, lam**power, vec)
    return np.where(pd[..., None, None], out, np.nan)


def _bottom(w: NDArray, rtol: float) -> tuple[NDArray, NDArray, NDArray]:
    """Smallest eigenvalue, ``v vᵀ`` of its eigenvector, and where ``W ≻ 0`` to ``rtol``."""
    lam, vec = _finite_eigh(w, vectors=True)
    v = vec[..., :, 0]
    return lam[..., 0], v[..., :, None] * v[..., None, :], _positive_definite(lam, rtol)


def _grad_identity(w: NDArray, rtol: float) -> NDArray:
    return np.broadcast_to(np.eye(w.shape[-1]), w.shape).copy()


def _grad_log_det(w: NDArray, rtol: float) -> NDArray:
    return _spectral(w, rtol, -1.0)  # ∂ log det W = W⁻¹


def _grad_neg_trace_inverse(w: NDArray, rtol: float) -> NDArray:
    return _spectral(w, rtol, -2.0)  # ∂(−tr W⁻¹) = W⁻²


def _grad_sigma_min(w: NDArray, rtol: float) -> NDArray:
    return _bottom(w, rtol)[1]  # v vᵀ: a supergradient of λ_min at every W


def _grad_neg_xi(w: NDArray, rtol: float) -> NDArray:
    lam, outer, pd = _bottom(w, rtol)  # ∂(−1/λ_min) = v vᵀ/λ_min²
    out = outer / np.where(pd, lam, 1.0)[..., None, None] ** 2
    return np.where(pd[..., None, None], out, np.nan)


def _xi_from_sigma_min(u: float) -> float:
    """An upper bound on ``−ξ`` from an upper bound ``u`` on λ_min (``−ξ ≤ 0`` always)."""
    return -1.0 / u if u > 0 else 0.0


# ---------------------------------------------------------------------- the type
@dataclass(frozen=True)
class Metric:
    """One observability metric of a Gramian and what the solvers need to know about it.

    Parameters
    ----------
    name : str
        The name a problem file uses (``"log_det"``, ``"diag_1"``, ...).
    sense : {"min", "max"}
        Whether smaller or larger values are better.
    units : str
        How gaps in this metric are quoted (``"nats of log det"``, ``"ξ"``, ...).
    equation : str
        Where it is defined in the reference (e.g. ``"(2.20)"``), for documentation.
    evaluate : callable ``(W, rtol) -> values``
        Batched over the leading axes of ``W`` (..., G, G).
    degree : int
        Homogeneity of the value: ``value(c W) = c^degree · value(W)`` for ``c > 0``.
    log_scale : bool
        ``value(c W) = value(W) + G log c`` instead (log det).
    form : {"linear", "eigen", "smooth", None}
        How the utility is concave in ``W`` (``None``: not concave, so no relaxation).
    gradient : callable ``(W, rtol) -> ∂u/∂W``, optional
        A supergradient of the utility, NaN where it has none (singular ``W`` for the smooth ones).
    convex : callable ``(cvxpy, W_expr) -> expression``, optional
        The utility as a concave cvxpy expression of a symmetric matrix expression.
    surrogate : str, optional
        A metric whose utility has the same maximiser when the per-point utilities are
        aggregated by a minimum (or there is one point): ξ = 1/λ_min → ``sigma_min``.
    from_surrogate : callable, optional
        Maps an upper bound on the surrogate's utility to one on this metric's utility.
    index : int, optional
        The parameter of a ``diag_<i>`` metric.
    """

    name: str
    sense: Literal["min", "max"]
    units: str
    equation: str
    evaluate: Callable[[NDArray, float], NDArray] = field(repr=False)
    degree: int = 1
    log_scale: bool = False
    form: Form = None
    gradient: Callable[[NDArray, float], NDArray] | None = field(default=None, repr=False)
    convex: Callable[[Any, Any], Any] | None = field(default=None, repr=False)
    surrogate: str | None = None
    from_surrogate: Callable[[float], float] | None = field(default=None, repr=False)
    index: int | None = None

    def __str__(self) -> str:
        return self.name

    @property
    def relaxable(self) -> bool:
        """Whether the utility is concave in the Gramian (relaxations, certificates, MILP cuts)."""
        return self.form is not None

    def _check_size(self, w: NDArray) -> None:
        if self.index is not None and not self.index < w.shape[-1]:
            raise ProblemValueError("metric", f"{self.name!r} needs at least {self.index + 1} parameters; "
                                              f"the Gramian has {w.shape[-1]}")

    def value(self, w: ArrayLike, rtol: float = DEFAULT_RTOL) -> NDArray:
        """The metric of Gramians ``w`` (..., G, G), shape (...).

        Metrics that need ``σ_min > 0`` are ``±inf`` where ``σ_min ≤ rtol · σ_max``
        (ξ = ∞, log det = −∞, ...).
        """
        w = np.asarray(w, dtype=float)
        self._check_size(w)
        return self.evaluate(w, rtol)

    def signed(self, v: ArrayLike) -> NDArray:
        """Metric values turned into utilities (or back): ``v`` for ``max``, ``−v`` for ``min``."""
        v = np.asarray(v, dtype=float)
        return v if self.sense == "max" else -v

    def utility(self, w: ArrayLike, rtol: float = DEFAULT_RTOL) -> NDArray:
        """The metric signed so that larger is better, shape (...)."""
        return self.signed(self.value(w, rtol))

    def supergradient(self, w: ArrayLike, rtol: float = DEFAULT_RTOL) -> NDArray:
        """``∂u/∂W`` of the utility at ``w`` (..., G, G); NaN where it has none.

        Notes
        -----
        ``log det``: ``W⁻¹``; ``λ_min``: ``v vᵀ`` (bottom eigenvector); ``−ξ = −1/λ_min``:
        ``v vᵀ/λ_min²``; ``−tr W⁻¹``: ``W⁻²``; trace: ``I``; ``W_ii``: ``e_i e_iᵀ``. For a
        concave utility the tangent plane ``u(W') ≤ u(W) + ⟨∂u, W' − W⟩`` holds for every W'.
        """
        if self.gradient is None:
            raise ProblemValueError("metric", f"{self.name!r} is not concave in the Gramian: no supergradient")
        w = np.asarray(w, dtype=float)
        self._check_size(w)
        return self.gradient(w, rtol)

    def convex_utility(self, w: Any) -> Any:
        """The utility as a concave cvxpy expression of the symmetric matrix expression ``w``."""
        if self.convex is None:
            raise ProblemValueError("metric", f"{self.name!r} is not concave in the Gramian: no convex form")
        import cvxpy as cp

        return self.convex(cp, w)

    def scaling(self, factor: float, n_params: int) -> tuple[float, float]:
        """``(a, b)`` with ``utility(factor · W) = a · utility(W) + b`` (``factor > 0``)."""
        if self.log_scale:
            return 1.0, n_params * float(np.log(factor))
        return float(factor) ** self.degree, 0.0

    def relaxed(self, aggregate: str) -> Metric:
        """The metric a relaxation optimises under ``aggregate``: this one, or for ``"worst"`` /
        ``"nominal"`` its :attr:`surrogate` (same maximiser, a better-conditioned model)."""
        if self.surrogate is not None and aggregate != "sum":
            return parse_metric(self.surrogate)
        return self

    def utility_bound(self, bound: float, on: Metric) -> float:
        """An upper bound on this metric's utility from an upper bound on ``on``'s utility
        (``on`` is this metric or its :attr:`surrogate`)."""
        if on.name == self.name:
            return float(bound)
        if on.name != self.surrogate or self.from_surrogate is None:
            raise ProblemValueError("metric", f"a bound on {on.name!r} does not bound {self.name!r}")
        return float(self.from_surrogate(bound))


# ---------------------------------------------------------------------- the metrics
def _metric_table(*metrics: Metric) -> dict[str, Metric]:
    return {m.name: m for m in metrics}


#: Every metric with a fixed name; ``diag_<i>`` (:func:`parse_metric`) adds one per parameter.
METRICS: dict[str, Metric] = _metric_table(
    Metric("unobservability_index", "min", "ξ", "(2.20)", lambda w, rtol: unobservability_index(w, rtol),
           degree=-1, form="smooth", gradient=_grad_neg_xi,
           convex=lambda cp, w: -cp.inv_pos(cp.lambda_min(w)),
           surrogate="sigma_min", from_surrogate=_xi_from_sigma_min),
    Metric("condition_number", "min", "condition number", "(2.21)", lambda w, rtol: condition_number(w, rtol),
           degree=0),
    Metric("trace", "max", "trace", "§2.3.2", _trace, form="linear", gradient=_grad_identity,
           convex=lambda cp, w: cp.trace(w)),
    Metric("log_det", "max", "nats of log det", "§2.3.2 (D-optimal)", _log_det, degree=0, log_scale=True,
           form="smooth", gradient=_grad_log_det, convex=lambda cp, w: cp.log_det(w)),
    Metric("trace_inverse", "min", "trace of the inverse", "§2.3.2 (A-optimal)", _trace_inverse, degree=-1,
           form="smooth", gradient=_grad_neg_trace_inverse, convex=lambda cp, w: -cp.tr_inv(w)),
    Metric("sigma_min", "max", "λ_min", "§2.3.2 (E-optimal)", _sigma_min, form="eigen", gradient=_grad_sigma_min,
           convex=lambda cp, w: cp.lambda_min(w)),
    Metric("sigma_max", "max", "λ_max", "§2.3.2", _sigma_max),
)

_DIAG_PREFIX = "diag_"


def accepted_metric_names() -> str:
    """The accepted metric names, for error messages."""
    return ", ".join(METRICS) + f", {_DIAG_PREFIX}<i>"


@functools.lru_cache(maxsize=None)
def _diagonal(i: int) -> Metric:
    """``diag_<i>``: the i-th diagonal element of W, the observability of parameter i (Chapter 7)."""

    def evaluate(w: NDArray, rtol: float) -> NDArray:
        return w[..., i, i]

    def gradient(w: NDArray, rtol: float) -> NDArray:
        out = np.zeros_like(w)
        out[..., i, i] = 1.0
        return out

    return Metric(f"{_DIAG_PREFIX}{i}", "max", f"W[{i},{i}]", "Chapter 7", evaluate, form="linear",
                  gradient=gradient, convex=lambda cp, w: w[i, i], index=i)


def _diag_index(name: str) -> int:
    digits = name[len(_DIAG_PREFIX):]
    if not digits.isdigit():
        raise ProblemValueError("metric", f"unknown metric {name!r}; accepted: {accepted_metric_names()}")
    return int(digits)


def parse_metric(name: str | Metric, n_params: int | None = None) -> Metric:
    """The :class:`Metric` of a name.

    Parameters
    ----------
    name : str or Metric
        A name of :data:`METRICS`, or ``diag_<i>`` (``i`` = 0, 1, ...). A Metric is checked
        against ``n_params`` and returned.
    n_params : int, optional
        Number of parameters of the Gramians it will score: ``diag_<i>`` needs ``i < n_params``.

    Returns
    -------
    Metric

    Raises
    ------
    ProblemValueError
        Field ``"metric"``: an unknown name (with the accepted ones) or a diagonal index out of range.
    ProblemTypeError
        Field ``"metric"``: not a string.
    """
    if isinstance(name, Metric):
        m = name
    elif not isinstance(name, str):
        raise ProblemTypeError("metric", f"expected a metric name (string), got {name!r}")
    elif name in METRICS:
        m = METRICS[name]
    elif name.startswith(_DIAG_PREFIX):
        m = _diagonal(_diag_index(name))
    else:
        raise ProblemValueError("metric", f"unknown metric {name!r}; accepted: {accepted_metric_names()}")
    if m.index is not None and n_params is not None and not m.index < n_params:
        raise ProblemValueError("metric", f"diag index must be in [0, {n_params - 1}] for {n_params} parameters, "
                                          f"got {m.name!r}")
    return m
