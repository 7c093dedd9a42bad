"""Fused compiled kernels for the Gaussian measurement update.

A Gaussian log-likelihood over a grid is a residual, a square, a weighted sum over the
measurement components and an add into the log-posterior. In numpy each of those is a pass
over an array the size of (components x grid points); these kernels make it one pass that
reads the prediction once and writes the accumulator once, in blocks that stay in cache.
"""

from __future__ import annotations

import numpy as np

from trajopt.jit import njit

_BLOCK = 4096


@njit(cache=True, nogil=True)
def accumulate_real(
    pred: np.ndarray, meas: np.ndarray, half_w: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """``out[j] -= sum_k half_w[k] * (pred[k, j] - meas[k])**2`` for real predictions (K, n)."""
    k_count, n = pred.shape
    for j0 in range(0, n, _BLOCK):
        j1 = min(n, j0 + _BLOCK)
        for k in range(k_count):
            mk = meas[k]
            wk = half_w[k]
            for j in range(j0, j1):
                d = pred[k, j] - mk
                out[j] -= wk * d * d


@njit(cache=True, nogil=True)
def accumulate_complex(
    pred: np.ndarray, meas: np.ndarray, half_wr: np.ndarray, half_wi: np.ndarray, out: np.ndarray
) -> None:  # pragma: no cover - compiled
    """As :func:`accumulate_real` for complex predictions: both components, own weights."""
    k_count, n = pred.shape
    for j0 in range(0, n, _BLOCK):
        j1 = min(n, j0 + _BLOCK)
        for k in range(k_count):
            mr = meas[k].real
            mi = meas[k].imag
            wr = half_wr[k]
            wi = half_wi[k]
            for j in range(j0, j1):
                p = pred[k, j]
                dr = p.real - mr
                di = p.imag - mi
                out[j] -= wr * dr * dr + wi * di * di


# exp(-700) ~ 1e-304 is still a normal float; below it masses are set to exactly zero, which
# also keeps exp off its slow underflow path
EXP_CUTOFF = -700.0


@njit(cache=True, nogil=True)
def exp_shifted(src: np.ndarray, top: float, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out = exp(src - top)``, exactly zero where ``src - top < EXP_CUTOFF``."""
    for j in range(src.size):
        v = src[j] - top
        out[j] = np.exp(v) if v > EXP_CUTOFF else 0.0
