"""Compiled passes over a grid posterior: the normalisation, with the mode and the 1-D marginals.

The grid filter (2.22)–(2.25) renormalises its log-masses after every update, and a closed
loop asks for the mode (2.23) and the 1-D marginals after every update too. Done separately in
numpy these are an argmax and one reduction per axis over the whole grid; here they come out of
the normalisation's own passes.

Once a posterior has concentrated, nearly every cell lies more than ``-EXP_CUTOFF`` below the
mode and has exactly zero mass: :func:`log_normalise_mode` then takes the exponential, the mode
and the marginals over the few cells above the cutoff only (the others add exact zeros), and
gives bit for bit what the dense passes of :func:`log_normalise_mode_dense` give.
"""

from __future__ import annotations

import numpy as np

from trajopt.jit import njit

# exp(-700) ~ 1e-304 is still a normal float; below it masses are set to exactly zero
EXP_CUTOFF = -700.0


#: above this fraction of cells above the cutoff, the dense passes are faster
DENSE_FRACTION = 0.25


@njit(cache=True, nogil=True)
def log_normalise_mode(
    buf: np.ndarray, prob: np.ndarray, shape: np.ndarray, marginals: np.ndarray, active: np.ndarray
) -> tuple[float, int, int]:  # pragma: no cover - compiled
    """:func:`log_normalise_mode_dense`, with the cells above the cutoff listed in ``active`` (int64, (N,)).

    The exponential, its sum, the mode and the marginals are taken over the listed cells in C
    order; the cells left out have zero mass and log-masses at least ``-EXP_CUTOFF`` below the
    mode, so they add exact zeros and cannot be the first maximum: the outputs equal
    :func:`log_normalise_mode_dense`'s bit for bit. Where more than ``DENSE_FRACTION`` of the
    cells are above the cutoff the dense passes finish the work.
    """
    top, nans = _max_and_nans(buf)
    return log_normalise_mode_after_max(buf, top, nans, prob, shape, marginals, active)


@njit(cache=True, nogil=True)
def log_normalise_mode_after_max(
    buf: np.ndarray, top: float, nans: int, prob: np.ndarray, shape: np.ndarray, marginals: np.ndarray,
    active: np.ndarray
) -> tuple[float, int, int]:  # pragma: no cover - compiled
    """:func:`log_normalise_mode` given the largest non-NaN value ``top`` of ``buf`` and its NaN count.

    For loops that find both while writing ``buf`` (:func:`subtract_quadratic_max`).
    """
    n = buf.size
    if nans > 0 or not np.isfinite(top):
        return top, nans, -1
    na = 0
    for j in range(n):
        v = buf[j] - top
        buf[j] = v
        prob[j] = 0.0
        if v > EXP_CUTOFF:
            active[na] = j
            na += 1
    if na > DENSE_FRACTION * n:
        return top, nans, _finish_dense(buf, prob, shape, marginals)
    total = 0.0
    for k in range(na):
        j = active[k]
        e = np.exp(buf[j])
        prob[j] = e
        total += e
    log_total = np.log(total)
    inv = 1.0 / total
    for j in range(n):
        buf[j] = buf[j] - log_total
    g = shape.size
    offsets = _offsets_cleared(shape, marginals)
    n_last = shape[g - 1]
    last = offsets[g - 1]
    best = -np.inf
    mode = -1
    k = 0
    while k < na:  # one row along the last axis at a time, as the dense marginalisation sums them
        base = (active[k] // n_last) * n_last
        end = base + n_last
        s = 0.0
        while k < na and active[k] < end:
            j = active[k]
            v = buf[j]
            if v > best:
                best = v
                mode = j
            p = prob[j] * inv
            prob[j] = p
            marginals[last + j - base] += p
            s += p
            k += 1
        rem = base // n_last
        for a in range(g - 2, -1, -1):
            marginals[offsets[a] + rem % shape[a]] += s
            rem //= shape[a]
    return top, nans, mode


@njit(cache=True, nogil=True)
def _finish_dense(buf: np.ndarray, prob: np.ndarray, shape: np.ndarray,
                  marginals: np.ndarray) -> int:  # pragma: no cover - compiled
    """The passes of :func:`log_normalise_mode_dense` after ``buf -= max``: the masses, the marginals, the mode."""
    n = buf.size
    total = 0.0
    for j in range(n):
        v = buf[j]
        e = np.exp(v) if v > EXP_CUTOFF else 0.0
        prob[j] = e
        total += e
    log_total = np.log(total)
    inv = 1.0 / total
    best = -np.inf
    mode = -1
    for j in range(n):
        v = buf[j] - log_total
        buf[j] = v
        if v > best:
            best = v
            mode = j
    _scale_and_marginalise(prob, inv, shape, marginals)
    return mode


@njit(cache=True, nogil=True)
def log_normalise_mode_dense(
    buf: np.ndarray, prob: np.ndarray, shape: np.ndarray, marginals: np.ndarray
) -> tuple[float, int, int]:  # pragma: no cover - compiled
    """Normalise log-masses in place; write the masses, their 1-D marginals and the mode.

    Parameters
    ----------
    buf, prob : ndarray, shape (N,)
        C-ordered log-masses (normalised in place) and the masses written.
    shape : ndarray of int64, shape (G,)
        The grid's shape (``N = prod(shape)``).
    marginals : ndarray, shape (``shape.sum()``,)
        Receives the 1-D marginals, one axis after the other.

    Returns
    -------
    (max, nan_count, mode)
        Of the input; when ``nan_count > 0`` or the maximum is not finite nothing is modified
        and ``mode`` is -1. Otherwise ``buf`` becomes ``buf - logsumexp(buf)``,
        ``prob = exp(buf)`` (zero where ``buf - max < EXP_CUTOFF``) and ``mode`` is the flat index
        of the first maximum of the normalised ``buf`` (what ``numpy.argmax`` returns).
    """
    top, nans = _max_and_nans(buf)
    if nans > 0 or not np.isfinite(top):
        return top, nans, -1
    for j in range(buf.size):
        buf[j] = buf[j] - top
    return top, nans, _finish_dense(buf, prob, shape, marginals)


@njit(cache=True, nogil=True)
def _max_and_nans(buf: np.ndarray) -> tuple[float, int]:  # pragma: no cover - compiled
    """The largest value of ``buf`` that is not NaN (``-inf`` if none) and the number of NaNs."""
    top = -np.inf
    nans = 0
    for j in range(buf.size):
        v = buf[j]
        if v != v:
            nans += 1
        elif v > top:
            top = v
    return top, nans


@njit(cache=True, nogil=True)
def _offsets_cleared(shape: np.ndarray, marginals: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Where each axis's marginal starts in ``marginals`` (which is zeroed)."""
    offsets = np.zeros(shape.size, dtype=np.int64)
    for a in range(1, shape.size):
        offsets[a] = offsets[a - 1] + shape[a - 1]
    for j in range(marginals.size):
        marginals[j] = 0.0
    return offsets


@njit(cache=True, nogil=True)
def _scale_and_marginalise(
    prob: np.ndarray, scale: float, shape: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """``prob *= scale`` and every 1-D marginal of the scaled masses into ``out`` (overwritten).

    Rows along the last axis are summed once; the row sum is added to the marginal of each
    leading axis at the row's index.
    """
    g = shape.size
    offsets = _offsets_cleared(shape, out)
    n_last = shape[g - 1]
    last = offsets[g - 1]
    idx = np.zeros(max(g - 1, 1), dtype=np.int64)
    n_rows = prob.size // n_last if n_last > 0 else 0
    for row in range(n_rows):
        base = row * n_last
        s = 0.0
        for ll in range(n_last):
            p = prob[base + ll] * scale
            prob[base + ll] = p
            out[last + ll] += p
            s += p
        for a in range(g - 1):
            out[offsets[a] + idx[a]] += s
        a = g - 2
        while a >= 0:
            idx[a] += 1
            if idx[a] < shape[a]:
                break
            idx[a] = 0
            a -= 1
