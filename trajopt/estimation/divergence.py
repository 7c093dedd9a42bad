"""Kullback–Leibler divergence between discrete densities, (7.23) and (7.27).

Conventions
-----------
* Inputs are normalised over the event axes first (so likelihood functions on a grid can be
  passed as they are); pass ``normalise=False`` for inputs that already sum to one.
* ``0 log(0 / q) = 0`` for any ``q``: cells where ``p`` vanishes contribute nothing.
* Where ``p > 0`` and ``q = 0`` the divergence is ``+inf`` — unless a floor ``eps`` is
  given, in which case ``q`` is replaced by ``max(q, eps)`` (after normalisation) and
  renormalised before the sum.
* Densities may be given as log-densities (``log=True``), ``-inf`` marking zeros.

The event axes are the last ``event_ndim`` axes (all axes when None); any leading axes are a
batch, so 10 000 divergences (Figure 7.6) are one call. Batch axes broadcast between ``p``
and ``q`` (e.g. many likelihoods against one reference density).
"""

from __future__ import annotations

import numbers

import numpy as np

from trajopt.errors import ProblemTypeError, ProblemValueError

__all__ = ["kl_divergence", "symmetric_kl"]


def _event_axes(ndim: int, event_ndim: int | None) -> tuple[int, ...]:
    if event_ndim is None:
        return tuple(range(ndim))
    if isinstance(event_ndim, bool) or not isinstance(event_ndim, numbers.Integral) or not 1 <= event_ndim <= ndim:
        raise ProblemValueError(
            "event_ndim", f"must be an integer in [1, {ndim}] (or None for all axes), got {event_ndim!r}"
        )
    return tuple(range(ndim - int(event_ndim), ndim))


def _prepare(x: object, name: str, axes: tuple[int, ...], log: bool, normalise: bool) -> np.ndarray:
    """Return the density in the linear domain (normalised over ``axes`` if asked)."""
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ProblemTypeError(name, "expected an array of real numbers") from exc
    if log:
        if np.any(np.isnan(a)) or np.any(a == np.inf):
            raise ProblemValueError(name, "log-densities must be finite or -inf")
        if normalise:
            from scipy.special import logsumexp  # scipy.special is slow to import

            lse = logsumexp(a, axis=axes, keepdims=True)
            if np.any(lse == -np.inf):
                raise ProblemValueError(name, "a log-density is -inf everywhere (zero total mass)")
            a = a - lse
        return np.exp(a)
    if not np.all(np.isfinite(a)) or np.any(a < 0):
        raise ProblemValueError(name, "densities must be finite and non-negative")
    if normalise:
        total = a.sum(axis=axes, keepdims=True)
        if np.any(total <= 0):
            raise ProblemValueError(name, "a density has zero total mass")
        a = a / total
    return a


def kl_divergence(
    p: object,
    q: object,
    *,
    event_ndim: int | None = None,
    log: bool = False,
    eps: float | None = None,
    normalise: bool = True,
) -> np.ndarray | float:
    """KL divergence ``KL(p || q) = sum_j p_j ln(p_j / q_j)`` of discrete densities, nats.

    Parameters
    ----------
    p, q : array_like
        Densities (or log-densities with ``log=True``) over the same cells; the last
        ``event_ndim`` axes are the cells, leading axes a batch (broadcast between p and q).
    event_ndim : int, optional
        Number of trailing event axes (default: all axes, a single divergence).
    log : bool
        Inputs are log-densities.
    eps : float, optional
        Floor for ``q`` (> 0, < 1/number of cells): makes the result finite where ``q``
        vanishes; ``q`` is renormalised after flooring.
    normalise : bool
        Normalise p and q over the event axes first (default True).

    Returns
    -------
    float or ndarray, shape = batch shape
        Divergence >= 0, ``+inf`` where ``p > 0 = q`` and no floor is given.

    Notes
    -----
    (7.23), with the conventions of the module notes.
    """
    pa = np.asarray(p)
    qa = np.asarray(q)
    if pa.ndim == 0 or qa.ndim == 0:
        raise ProblemValueError("p/q", "densities need at least one axis")
    nd = max(pa.ndim, qa.ndim)
    axes = _event_axes(nd, event_ndim)
    ne = len(axes)
    if pa.ndim < ne or qa.ndim < ne or pa.shape[pa.ndim - ne :] != qa.shape[qa.ndim - ne :]:
        raise ProblemValueError("p/q", f"event shapes differ: p {pa.shape}, q {qa.shape} (event_ndim={ne})")
    ax_p = tuple(range(pa.ndim - ne, pa.ndim))
    ax_q = tuple(range(qa.ndim - ne, qa.ndim))
    pp = _prepare(pa, "p", ax_p, log, normalise)
    qq = _prepare(qa, "q", ax_q, log, normalise)
    if eps is not None:
        if isinstance(eps, bool) or not isinstance(eps, numbers.Real) or not 0 < float(eps):
            raise ProblemValueError("eps", f"must be a number > 0, got {eps!r}")
        cells = int(np.prod(qq.shape[qq.ndim - ne :]))
        if float(eps) * cells >= 1.0:
            raise ProblemValueError("eps", f"must be < 1 / number of cells = {1.0 / cells:g}, got {eps!r}")
        qq = np.maximum(qq, float(eps))
        qq = qq / qq.sum(axis=ax_q, keepdims=True)
    try:
        from scipy.special import rel_entr

        terms = rel_entr(pp, qq)
    except ValueError as exc:
        raise ProblemValueError("p/q", f"batch shapes do not broadcast: p {pa.shape}, q {qa.shape}") from exc
    out = terms.sum(axis=tuple(range(terms.ndim - ne, terms.ndim)))
    # rounding can leave a tiny negative value for (nearly) identical densities
    out = np.maximum(out, 0.0)
    return float(out) if out.ndim == 0 else out


def symmetric_kl(
    p: object,
    q: object,
    *,
    event_ndim: int | None = None,
    log: bool = False,
    eps: float | None = None,
    normalise: bool = True,
) -> np.ndarray | float:
    """Symmetrised KL divergence ``(KL(p || q) + KL(q || p)) / 2``, nats.

    Parameters are those of :func:`kl_divergence` (``eps`` floors whichever density is in
    the second slot of each term).

    Notes
    -----
    (7.27), used to compare the likelihood functions of two sensing modalities.
    """
    kw = dict(event_ndim=event_ndim, log=log, eps=eps, normalise=normalise)
    a = kl_divergence(p, q, **kw)
    b = kl_divergence(q, p, **kw)
    out = 0.5 * (np.asarray(a) + np.asarray(b))
    return float(out) if out.ndim == 0 else out
