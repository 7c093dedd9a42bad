"""Observability Gramians and their metrics (§2.3).

* :func:`empirical_observability_gramian` — the empirical Gramian (2.15) of parameters or
  initial states from any batched simulation ``observe``.
* :class:`GramianAccumulator` — the same inner products accumulated while a batched closed
  loop is integrated (:func:`trajopt.simulate.integrate`'s ``on_step``), so outputs are never
  stored: memory O(candidates × G²).
* :func:`sensitivity_gramian` — the ε→0 local Gramian (2.17) from output sensitivities.
* :func:`metric`, :func:`metric_sense`, :data:`METRICS` — the metrics (2.20), (2.21) and the
  other scalarisations of §2.3.2, by name (each defined once in :mod:`trajopt.observability.metrics`);
  Fisher information (2.19); additivity over sensors (7.18).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.observability.metrics import DEFAULT_RTOL, METRICS, Metric, condition_number, parse_metric, unobservability_index

__all__ = [
    "perturbation_batch",
    "trapezoid_weights",
    "empirical_observability_gramian",
    "gramian_from_differences",
    "GramianAccumulator",
    "sensitivity_gramian",
    "fisher_information",
    "sum_gramians",
    "METRICS",
    "metric",
    "metric_sense",
    "metrics",
    "unobservability_index",
    "condition_number",
    "DEFAULT_RTOL",
]


def _as_real_outputs(y: NDArray) -> NDArray:
    """Complex outputs become pairs of real components on the last axis."""
    if np.iscomplexobj(y):
        return np.concatenate([y.real, y.imag], axis=-1)
    return y


def perturbation_batch(theta: ArrayLike, eps: ArrayLike) -> tuple[NDArray, NDArray]:
    """Perturbed parameter vectors ``θ ± ε_i e_i`` of (2.15).

    Parameters
    ----------
    theta : array_like, shape (G,) or (B, G)
        Nominal parameters.
    eps : array_like, shape (G,) or (B, G)
        Perturbation sizes (> 0).

    Returns
    -------
    (points, eps) : ndarray of shape (B, G, 2, G) — ``points[b, i, 0] = θ_b + ε_i e_i`` and
        ``points[b, i, 1] = θ_b − ε_i e_i`` — and the broadcast ``eps`` of shape (B, G).
    """
    th = np.atleast_2d(np.asarray(theta, dtype=float))
    ep = np.broadcast_to(np.asarray(eps, dtype=float), th.shape).copy()
    if np.any(~(ep > 0)):
        raise ProblemValueError("eps", "perturbation sizes must be > 0")
    b, g = th.shape
    eye = np.eye(g)
    pts = np.empty((b, g, 2, g))
    pts[:, :, 0, :] = th[:, None, :] + ep[:, :, None] * eye[None]
    pts[:, :, 1, :] = th[:, None, :] - ep[:, :, None] * eye[None]
    return pts, ep


def trapezoid_weights(t: ArrayLike) -> NDArray:
    """Trapezoid-rule quadrature weights on a (possibly non-uniform) time grid."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ProblemValueError("t", "must be a strictly increasing 1-D grid with at least two points")
    w = np.zeros_like(t)
    d = np.diff(t)
    w[:-1] += d / 2
    w[1:] += d / 2
    return w


def gramian_from_differences(dy: NDArray, eps: NDArray, weights: NDArray) -> NDArray:
    """Assemble (2.15) from output differences.

    Parameters
    ----------
    dy : ndarray, shape (B, G, K, P)
        ``β^{+i} − β^{−i}`` on the K quadrature nodes (real).
    eps : ndarray, shape (B, G)
    weights : ndarray, shape (K,)

    Returns
    -------
    ndarray, shape (B, G, G)
    """
    w = np.einsum("bikp,k,bjkp->bij", dy, weights, dy, optimize=True)
    w /= 4.0 * eps[:, :, None] * eps[:, None, :]
    return 0.5 * (w + np.swapaxes(w, -1, -2))


def empirical_observability_gramian(
    observe: Callable[[NDArray], NDArray],
    theta: ArrayLike,
    eps: ArrayLike,
    t: ArrayLike,
) -> NDArray:
    """Empirical observability Gramian (2.15).

    Parameters
    ----------
    observe : callable
        Maps parameter vectors, shape (M, G), to outputs on the grid ``t``: shape (M, K, P)
        (real or complex; a complex output counts as its two real components).
    theta : array_like, shape (G,) or (B, G)
        Nominal parameters (or initial states).
    eps : array_like, shape (G,) or (B, G)
        Perturbation size per parameter.
    t : array_like, shape (K,)
        Time grid of the outputs; integration by the trapezoid rule.

    Returns
    -------
    ndarray, shape (G, G) or (B, G, G)
        Symmetric positive semi-definite Gramian(s).

    Notes
    -----
    ``W(i, j) = 1/(4 ε_i ε_j) ∫_0^T (β^{+i} − β^{−i})ᵀ (β^{+j} − β^{−j}) dτ`` (2.15) with
    ``β^{±i}`` the output for ``θ ± ε_i e_i``. All 2G·B perturbed runs go to ``observe`` as one
    batch. For a linear system the result equals the linear Gramian (2.14) for any ε.
    """
    single = np.ndim(theta) == 1
    pts, ep = perturbation_batch(theta, eps)
    b, g = ep.shape
    y = np.asarray(observe(pts.reshape(-1, g)))
    if y.ndim == 2:
        y = y[..., None]
    k = len(np.asarray(t))
    if y.shape[0] != b * g * 2 or y.shape[1] != k:
        raise ProblemValueError("observe", f"must return shape ({b * g * 2}, {k}, P), got {y.shape}")
    y = _as_real_outputs(y).reshape(b, g, 2, k, -1)
    w = gramian_from_differences(y[:, :, 0] - y[:, :, 1], ep, trapezoid_weights(t))
    return w[0] if single else w


@dataclass
class GramianAccumulator:
    """Accumulate (2.15) during a batched integration, without storing outputs.

    The simulated batch must be laid out as ``(B, G, 2)`` flattened: trajectory
    ``(b, i, 0)`` uses ``θ_b + ε_i e_i`` and ``(b, i, 1)`` uses ``θ_b − ε_i e_i``, as returned by
    :func:`perturbation_batch`. Pass :meth:`on_step` as ``on_step`` to
    :func:`trajopt.simulate.integrate`.

    Parameters
    ----------
    output : callable ``(t, state) -> (B·2G, ...)``
        Output map of the simulated model (real or complex).
    eps : ndarray, shape (B, G)
    t : ndarray, shape (K,)
        The integration grid (for the trapezoid weights).
    """

    output: Callable
    eps: NDArray
    t: NDArray

    def __post_init__(self) -> None:
        self.eps = np.asarray(self.eps, dtype=float)
        b, g = self.eps.shape
        self._w = trapezoid_weights(self.t)
        self.sum = np.zeros((b, g, g))

    def on_step(self, k: int, t: float, state, active) -> None:
        """Add the contribution of grid point ``k``."""
        b, g = self.eps.shape
        y = _as_real_outputs(np.asarray(self.output(t, state))).reshape(b, g, 2, -1)
        d = y[:, :, 0] - y[:, :, 1]
        self.sum += self._w[k] * np.einsum("bip,bjp->bij", d, d)

    @property
    def gramian(self) -> NDArray:
        """The accumulated Gramians, shape (B, G, G)."""
        w = self.sum / (4.0 * self.eps[:, :, None] * self.eps[:, None, :])
        return 0.5 * (w + np.swapaxes(w, -1, -2))


def sensitivity_gramian(sensitivities: ArrayLike, t: ArrayLike | None = None, weights: ArrayLike | None = None) -> NDArray:
    """Local (ε→0) observability Gramian (2.17) from output sensitivities.

    Parameters
    ----------
    sensitivities : array_like, shape (..., K, P, G)
        ``∂β/∂Ω`` on the time grid (real; complex outputs as real pairs beforehand).
    t : array_like, shape (K,), optional
        Time grid: trapezoid weights (else ``weights`` or unit weights, a plain sum as for
        static measurements).

    Returns
    -------
    ndarray, shape (..., G, G)

    Notes
    -----
    ``W = ∫ (∂β/∂Ω)ᵀ (∂β/∂Ω) dτ``, the limit of (2.15) as ε→0 by (2.16); for static measurements
    (Chapter 7) the integral is a sum over measurements.
    """
    s = np.asarray(sensitivities, dtype=float)
    if t is not None:
        w = trapezoid_weights(t)
    elif weights is not None:
        w = np.asarray(weights, dtype=float)
    else:
        w = np.ones(s.shape[-3])
    out = np.einsum("...kpi,k,...kpj->...ij", s, w, s, optimize=True)
    return 0.5 * (out + np.swapaxes(out, -1, -2))


def fisher_information(jacobian: ArrayLike, noise_cov: ArrayLike) -> NDArray:
    """Fisher information of Gaussian measurements, the noise-weighted Gramian (2.19).

    Parameters
    ----------
    jacobian : array_like, shape (..., P, G)
        Measurement sensitivities ``∂β/∂Ω`` (``Bᵀ`` of (2.18)).
    noise_cov : array_like, shape (P, P), (P,) or scalar
        Measurement noise covariance (a vector is its diagonal, a scalar ``R0 I``).

    Returns
    -------
    ndarray, shape (..., G, G)
        ``Jᵀ R⁻¹ J``; with ``R = R0 I`` this is ``B B* / R0`` of (2.19).
    """
    j = np.asarray(jacobian, dtype=float)
    r = np.asarray(noise_cov, dtype=float)
    p = j.shape[-2]
    if r.ndim == 0:
        r = np.eye(p) * r
    elif r.ndim == 1:
        r = np.diag(r)
    if r.shape != (p, p):
        raise ProblemValueError("noise_cov", f"must be scalar, ({p},) or ({p}, {p}), got {r.shape}")
    rinv_j = np.linalg.solve(r, j)
    f = np.swapaxes(j, -1, -2) @ rinv_j
    return 0.5 * (f + np.swapaxes(f, -1, -2))


def sum_gramians(per_sensor: ArrayLike, selection: ArrayLike) -> NDArray:
    """Gramian of a sensor configuration as a sum of per-sensor Gramians (7.18).

    Parameters
    ----------
    per_sensor : array_like, shape (S, G, G)
        One Gramian per candidate sensor.
    selection : array_like, shape (..., S)
        Weights or 0/1 indicators of the chosen sensors (a batch of configurations).

    Returns
    -------
    ndarray, shape (..., G, G)
    """
    return np.tensordot(np.asarray(selection, dtype=float), np.asarray(per_sensor, dtype=float), axes=([-1], [0]))


def metric(w: ArrayLike, name: str | Metric, rtol: float = DEFAULT_RTOL) -> NDArray:
    """Evaluate one metric of Gramian(s) ``w`` (shape (..., G, G)), shape (...).

    Names: those of :data:`METRICS`, and ``diag_<i>`` for the i-th diagonal element (the
    observability of one parameter, Chapter 7), with ``i < G``. See :mod:`trajopt.observability.metrics`.
    """
    w = np.asarray(w, dtype=float)
    return parse_metric(name, w.shape[-1]).value(w, rtol)


def metric_sense(name: str | Metric) -> str:
    """``"min"`` if smaller values of the metric are better, else ``"max"``."""
    return parse_metric(name).sense


def metrics(w: ArrayLike, names: tuple[str, ...] | list[str] | None = None, rtol: float = DEFAULT_RTOL) -> dict[str, NDArray]:
    """Several metrics at once (default: all of :data:`METRICS`)."""
    return {n: metric(w, n, rtol) for n in (names or tuple(METRICS))}
