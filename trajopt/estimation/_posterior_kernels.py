"""Compiled passes over a grid posterior: the normalisation, with the mode and the 1-D marginals.

The grid filter (2.22)–(2.25) renormalises its log-masses after every update, and a closed
loop asks for the mode (2.23) and the 1-D marginals after every update too. Done separately in
numpy these are an argmax and one reduction per axis over the whole grid; here they come out of
the normalisation's own passes.
"""

from __future__ import annotations

import numba
import numpy as np

# exp(-700) ~ 1e-304 is still a normal float; below it masses are set to exactly zero
EXP_CUTOFF = -700.0


@numba.njit(cache=True, nogil=True)
def log_normalise_mode(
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
    n = buf.size
    top = -np.inf
    nans = 0
    for j in range(n):
        v = buf[j]
        if v != v:
            nans += 1
        elif v > top:
            top = v
    if nans > 0 or not np.isfinite(top):
        return top, nans, -1
    total = 0.0
    for j in range(n):
        v = buf[j] - top
        buf[j] = v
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
    return top, nans, mode


@numba.njit(cache=True, nogil=True)
def _scale_and_marginalise(
    prob: np.ndarray, scale: float, shape: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """``prob *= scale`` and every 1-D marginal of the scaled masses into ``out`` (overwritten).

    Rows along the last axis are summed once; the row sum is added to the marginal of each
    leading axis at the row's index.
    """
    g = shape.size
    offsets = np.zeros(g, dtype=np.int64)
    for a in range(1, g):
        offsets[a] = offsets[a - 1] + shape[a - 1]
    for j in range(out.size):
        out[j] = 0.0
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
