"""Compiled passes of the Gaussian likelihood of a prediction linear in one parameter.

With ``beta_k(Omega) = theta * h_k(phi)`` (``theta`` the linear parameter, ``phi`` the others)
the weighted squared residual of K measurement components is the quadratic

    sum_k w_k (theta h_k - m_k)**2 = c - 2 theta A(phi) + theta**2 B(phi),

    c = sum_k w_k m_k**2,  A = sum_k w_k h_k m_k,  B = sum_k w_k h_k**2,

(complex components: the real and imaginary parts with their own weights). :func:`statistics_*`
reduce the basis ``h`` over the components to ``A`` and ``B`` on the ``phi`` sub-grid;
:func:`subtract_quadratic` evaluates the quadratic on the full grid and subtracts it from the
log-posterior in one pass.
"""

from __future__ import annotations

import numpy as np

from trajopt.jit import njit


@njit(cache=True, nogil=True)
def statistics_complex(
    h: np.ndarray, meas: np.ndarray, half_wr: np.ndarray, half_wi: np.ndarray, a_out: np.ndarray, b_out: np.ndarray
) -> float:  # pragma: no cover - compiled
    """``A``, ``B`` (into ``a_out``, ``b_out``, shape (S,)) and the return value ``c`` for complex ``h`` (K, S)."""
    k_count, s = h.shape
    c = 0.0
    for j in range(s):
        a_out[j] = 0.0
        b_out[j] = 0.0
    for k in range(k_count):
        mr = meas[k].real
        mi = meas[k].imag
        wr = half_wr[k]
        wi = half_wi[k]
        c += wr * mr * mr + wi * mi * mi
        for j in range(s):
            p = h[k, j]
            hr = p.real
            hi = p.imag
            a_out[j] += wr * hr * mr + wi * hi * mi
            b_out[j] += wr * hr * hr + wi * hi * hi
    return c


@njit(cache=True, nogil=True)
def statistics_real(
    h: np.ndarray, meas: np.ndarray, half_w: np.ndarray, a_out: np.ndarray, b_out: np.ndarray
) -> float:  # pragma: no cover - compiled
    """As :func:`statistics_complex` for a real basis ``h`` (K, S) and real measurements."""
    k_count, s = h.shape
    c = 0.0
    for j in range(s):
        a_out[j] = 0.0
        b_out[j] = 0.0
    for k in range(k_count):
        mk = meas[k]
        wk = half_w[k]
        c += wk * mk * mk
        for j in range(s):
            hk = h[k, j]
            a_out[j] += wk * hk * mk
            b_out[j] += wk * hk * hk
    return c


@njit(cache=True, nogil=True)
def subtract_quadratic(
    out: np.ndarray, theta: np.ndarray, a: np.ndarray, b: np.ndarray, c: float
) -> None:  # pragma: no cover - compiled
    """``out[i, j, l] -= c - 2 theta[j] a[i, l] + theta[j]**2 b[i, l]`` for ``out`` (I, J, L)."""
    subtract_quadratic_max(out, out, theta, a, b, c)


@njit(cache=True, nogil=True)
def subtract_quadratic_max(
    src: np.ndarray, out: np.ndarray, theta: np.ndarray, a: np.ndarray, b: np.ndarray, c: float
) -> tuple[float, int]:  # pragma: no cover - compiled
    """``out = src - (c - 2 theta[j] a[i, l] + theta[j]**2 b[i, l])`` for ``src, out`` (I, J, L), in one pass.

    Also returns what the normalisation's first pass finds: the largest value of ``out`` that is
    not NaN (``-inf`` if none) and the number of NaNs. ``src`` may be ``out`` (then it is
    :func:`subtract_quadratic`).
    """
    n_pre, n_lin, n_post = out.shape
    top = -np.inf
    nans = 0
    for i in range(n_pre):
        for j in range(n_lin):
            t = theta[j]
            t2 = 2.0 * t
            tt = t * t
            for ll in range(n_post):
                v = src[i, j, ll] - (c - t2 * a[i, ll] + tt * b[i, ll])
                out[i, j, ll] = v
                if v != v:
                    nans += 1
                elif v > top:
                    top = v
    return top, nans
