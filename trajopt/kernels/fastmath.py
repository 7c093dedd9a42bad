"""Vectorisable ``log2``, ``exp2`` and the power ``z**c`` over lanes of float64 arrays.

The numba build here has no vector maths library, so ``math.exp``/``math.log`` inside a loop
are scalar calls and stop LLVM from vectorising the loop. The functions below use only
arithmetic, ``floor``, comparisons and integer bit operations on views of the arrays, so each
lane loop compiles to SIMD code.

Notes
-----
``log2`` (F.1): write ``z = 2^e m`` with ``m`` in ``[√½, √2)`` (exponent and mantissa read from
the IEEE-754 bits), then ``ln m = 2 atanh s = 2 Σ_{k=0}^{10} s^{2k+1}/(2k+1)``,
``s = (m − 1)/(m + 1)``, ``|s| ≤ 0.1716``; the first omitted term is below ``6·10⁻¹⁹`` relative.

``exp2`` (F.2): ``2^t = 2^n · e^{r}``, ``n = ⌊t + ½⌋``, ``r = (t − n) ln 2``, ``|r| ≤ 0.3466``,
``e^r`` by its Taylor polynomial of degree 13 (truncation below ``4·10⁻¹⁸`` relative); ``2^n``
is assembled in the exponent bits. ``t`` is clamped to ``[−1000, 1000]``.

Measured against numpy (``tests/test_fast_kernel.py``): ``log2`` within 2 ulp of
``numpy.log2`` on ``[10⁻³, 10⁶]`` (away from ``z = 1``, where the absolute error is below
``3·10⁻¹⁶``), ``exp2`` within 2 ulp of ``numpy.exp2`` on ``[−60, 60]``, and ``z**c`` within
``2 + 2|c log2 z|`` ulp of ``numpy.power`` (the rounding of the exponent ``c log2 z`` is
amplified by its size), i.e. ≤ 16 ulp for ``z ≤ 10⁴``, ``|c| ≤ 1``.

numba's on-disk cache keys a compiled function on its own source file only: after editing this
module, delete the cached ``planar_circle_soa*`` entries under ``trajopt/kernels/__pycache__``
(or run with a fresh ``NUMBA_CACHE_DIR``), or the kernel keeps the old inlined copy.
"""

from __future__ import annotations

import numpy as np

from trajopt.jit import njit

__all__ = ["log2_lanes", "exp2_lanes", "pow_lanes", "EXP_TAYLOR", "ATANH_SERIES"]

_MANT = np.int64((1 << 52) - 1)
_EXP0 = np.int64(1023 << 52)
_SQRT2 = 1.4142135623730951
_LN2 = 0.6931471805599453
_INV_LN2 = 1.4426950408889634

#: Taylor coefficients 1/k! of e^r, k = 0..13 (F.2), highest degree last.
EXP_TAYLOR = tuple(1.0 / float(np.prod(np.arange(1, k + 1, dtype=float))) for k in range(14))
#: Coefficients 2/(2k+1) of ln m = s Σ c_k s^{2k} (F.1), k = 0..10.
ATANH_SERIES = tuple(2.0 / (2 * k + 1) for k in range(11))

(_E0, _E1, _E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10, _E11, _E12, _E13) = EXP_TAYLOR
(_A0, _A1, _A2, _A3, _A4, _A5, _A6, _A7, _A8, _A9, _A10) = ATANH_SERIES


@njit(cache=True, inline="always")
def _ln_mantissa(m: float) -> float:
    """ln m for m in [√½, √2) by the atanh series (F.1)."""
    s = (m - 1.0) / (m + 1.0)
    s2 = s * s
    p = _A10
    p = p * s2 + _A9
    p = p * s2 + _A8
    p = p * s2 + _A7
    p = p * s2 + _A6
    p = p * s2 + _A5
    p = p * s2 + _A4
    p = p * s2 + _A3
    p = p * s2 + _A2
    p = p * s2 + _A1
    p = p * s2 + _A0
    return s * p


@njit(cache=True, inline="always")
def _exp_reduced(r: float) -> float:
    """e^r for |r| ≤ ln2/2 by its degree-13 Taylor polynomial (F.2)."""
    p = _E13
    p = p * r + _E12
    p = p * r + _E11
    p = p * r + _E10
    p = p * r + _E9
    p = p * r + _E8
    p = p * r + _E7
    p = p * r + _E6
    p = p * r + _E5
    p = p * r + _E4
    p = p * r + _E3
    p = p * r + _E2
    p = p * r + _E1
    return p * r + _E0


@njit(cache=True, inline="always")
def _split(z: np.ndarray, mbits: np.ndarray, ebuf: np.ndarray, n: int) -> None:
    """Exponent (as float, into ``ebuf``) and mantissa bits in [1, 2) (into ``mbits``) of z[:n] > 0."""
    zi = z.view(np.int64)
    for i in range(n):
        b = zi[i]
        ebuf[i] = float(((b >> 52) & 0x7FF) - 1023)
        mbits[i] = (b & _MANT) | _EXP0


@njit(cache=True, inline="always")
def _log2_from_split(m: float, e: float) -> float:
    big = m > _SQRT2
    m = 0.5 * m if big else m
    e = e + 1.0 if big else e
    return e + _ln_mantissa(m) * _INV_LN2


@njit(cache=True, inline="always")
def _exp2_parts(t: float) -> tuple[float, np.int64]:
    """``(e^r, bits of 2^n)`` with 2^t = e^r · 2^n (F.2)."""
    t = min(max(t, -1000.0), 1000.0)
    nf = np.floor(t + 0.5)
    p = _exp_reduced((t - nf) * _LN2)
    return p, (np.int64(nf) + 1023) << 52


@njit(cache=True)
def log2_lanes(z: np.ndarray, out: np.ndarray, mbits: np.ndarray, ebuf: np.ndarray) -> None:
    """``out[i] = log2 z[i]`` (F.1) for positive normal ``z``; ``mbits`` (int64), ``ebuf`` are scratch."""
    n = z.shape[0]
    _split(z, mbits, ebuf, n)
    m = mbits.view(np.float64)
    for i in range(n):
        out[i] = _log2_from_split(m[i], ebuf[i])


@njit(cache=True)
def exp2_lanes(t: np.ndarray, out: np.ndarray, sbits: np.ndarray) -> None:
    """``out[i] = 2^t[i]`` (F.2); ``sbits`` (int64) is scratch."""
    n = t.shape[0]
    for i in range(n):
        p, s = _exp2_parts(t[i])
        out[i] = p
        sbits[i] = s
    sc = sbits.view(np.float64)
    for i in range(n):
        out[i] *= sc[i]


@njit(cache=True, inline="always")
def pow_core(z: np.ndarray, c: np.ndarray, out: np.ndarray, mbits: np.ndarray, ebuf: np.ndarray,
             sbits: np.ndarray, n: int) -> None:
    """``out[i] · sbits[i].view(float) = z[i]**c[i]`` for i < n: the caller multiplies the scale in.

    Leaving the last multiply to the caller lets it fuse into the caller's own lane loop.
    """
    _split(z, mbits, ebuf, n)
    m = mbits.view(np.float64)
    for i in range(n):
        p, s = _exp2_parts(c[i] * _log2_from_split(m[i], ebuf[i]))
        out[i] = p
        sbits[i] = s


@njit(cache=True)
def pow_lanes(z: np.ndarray, c: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = z[i]**c[i]`` = 2^(c log2 z) for positive normal ``z`` ((F.1), (F.2))."""
    n = z.shape[0]
    mbits = np.empty(n, np.int64)
    ebuf = np.empty(n)
    sbits = np.empty(n, np.int64)
    pow_core(z, c, out, mbits, ebuf, sbits, n)
    sc = sbits.view(np.float64)
    for i in range(n):
        out[i] *= sc[i]
