"""Motion update of a log-density on a grid: a shift by known motion plus process noise.

For linear motion with known control inputs the transition density of (2.22) is
``p(Omega(t) | Omega(t - dt)) = N(Psi Omega(t - dt); Sigma_p)``; in the studies of Chapters 6
and 7 ``Psi`` displaces some parameters by a known amount per step (e.g.
``Psi = dt diag(-V_y, -V_z, 0)``, (6.13), ``Psi = dt diag(0, u_2)``, (7.28)). On a grid this
is a shift of the density by that displacement followed by a separable Gaussian blur with
the (diagonal) process-noise covariance ``Sigma_p``.
"""

from __future__ import annotations

import numpy as np

from trajopt.errors import ProblemValueError
from trajopt.estimation import _kernels
from trajopt.estimation.grid import Grid

__all__ = ["shift_log_density", "blur_log_density", "propagate_log_density", "BOUNDARIES"]

BOUNDARIES = ("drop", "clamp")
_FRAC_TOL = 1e-12
_TRUNCATE = 6.0
_SMALL_SIGMA = 0.8  # grid cells; below this a three-tap kernel carries the variance


def _cells(grid: Grid, a: int, d: float) -> tuple[float, int, float]:
    """Spacing, whole cells and fraction of a cell of a displacement ``d`` along axis ``a``."""
    h = grid.spacing(a)
    if h is None:
        raise ProblemValueError(f"shift.{grid.names[a]}", "a motion update needs a uniformly spaced axis")
    t = d / h
    s = int(np.floor(t))
    f = t - s
    if f > 1.0 - _FRAC_TOL:
        s, f = s + 1, 0.0
    elif f < _FRAC_TOL:
        f = 0.0
    return h, s, f


def _shift_integer(logp: np.ndarray, axis: int, k: int, clamp: bool) -> np.ndarray:
    """Move every cell ``k`` places up ``axis`` (log domain); see :func:`shift_log_density`."""
    from scipy.special import logsumexp  # scipy.special is slow to import; needed only when clamping

    n = logp.shape[axis]
    out = np.full_like(logp, -np.inf)
    src = np.moveaxis(logp, axis, 0)
    dst = np.moveaxis(out, axis, 0)
    if k >= 0:
        if k < n:
            dst[k:] = src[: n - k]
        if clamp:
            dst[n - 1] = logsumexp(src[max(n - 1 - k, 0) :], axis=0)
    else:
        kk = -k
        if kk < n:
            dst[: n - kk] = src[kk:]
        if clamp:
            dst[0] = logsumexp(src[: min(kk + 1, n)], axis=0)
    return out


def shift_log_density(
    logp: np.ndarray, grid: Grid, shift: np.ndarray, *, boundary: str = "drop"
) -> tuple[np.ndarray, np.ndarray]:
    """Shift a log-density by a (fractional) displacement per axis, with linear interpolation.

    Parameters
    ----------
    logp : ndarray, shape ``grid.shape``
        Log-probability masses (need not be normalised).
    grid : Grid
        The grid; every axis with a non-zero shift must be uniformly spaced.
    shift : ndarray, shape (G,)
        Displacement of the density along each axis, in parameter units: the mass at
        ``x`` moves to ``x + shift``.
    boundary : {"drop", "clamp"}
        ``"drop"``: mass moved beyond the grid is discarded. ``"clamp"``: it is kept in the
        edge cells it would have crossed. In both cases cells uncovered on the inflow side
        receive zero mass (log-probability ``-inf``).

    Returns
    -------
    logp : ndarray, shape ``grid.shape``
        Shifted log-masses (not renormalised).
    interp_var : ndarray, shape (G,)
        Variance added by the linear interpolation of a fractional shift, ``f (1 - f) h**2``
        per axis (``f`` the fractional part of the shift in cells, ``h`` the spacing).

    Notes
    -----
    The shift in the mean of ``N(Psi Omega; Sigma_p)`` in (2.22). A shift of ``s + f``
    cells (``s`` integer, ``0 <= f < 1``) gives cell ``i`` the mass
    ``(1 - f) p[i - s] + f p[i - s - 1]``, computed in the log domain (``logaddexp``) so
    that nothing underflows; the total mass is conserved except across the boundary, and
    a whole-cell shift is exact.
    """
    clamp = boundary == "clamp"
    out = logp
    interp_var = np.zeros(grid.ndim)
    for a in range(grid.ndim):
        d = float(shift[a])
        if d == 0.0:
            continue
        h, s, f = _cells(grid, a, d)
        if f == 0.0:
            out = _shift_integer(out, a, s, clamp)
            continue
        lo = _shift_integer(out, a, s, clamp)
        hi = _shift_integer(out, a, s + 1, clamp)
        lo += np.log1p(-f)
        hi += np.log(f)
        out = np.logaddexp(lo, hi, out=lo)
        interp_var[a] = f * (1.0 - f) * h * h
    return out, interp_var


def _shift_prob_integer(prob: np.ndarray, axis: int, k: int, weight: float, clamp: bool, out: np.ndarray) -> None:
    """``out += weight * (prob moved k cells up axis)`` in the probability domain."""
    n = prob.shape[axis]
    src = np.moveaxis(prob, axis, 0)
    dst = np.moveaxis(out, axis, 0)
    if k >= 0:
        if k < n:
            dst[k:] += weight * src[: n - k]
        if clamp and k > 0:
            dst[n - 1] += weight * src[max(n - k, 0) :].sum(axis=0)
    else:
        kk = -k
        if kk < n:
            dst[: n - kk] += weight * src[kk:]
        if clamp:
            dst[0] += weight * src[: min(kk, n)].sum(axis=0)


def _to_prob(logp: np.ndarray) -> tuple[np.ndarray, float]:
    top = float(np.max(logp))
    prob = np.empty_like(logp)
    src = np.ascontiguousarray(logp)
    _kernels.exp_shifted(src.reshape(-1), top, prob.reshape(-1))
    return prob, top


def _to_log(prob: np.ndarray, top: float) -> np.ndarray:
    with np.errstate(divide="ignore"):
        out = np.log(prob, out=prob)
    out += top
    return out


def _blur_prob(prob: np.ndarray, grid: Grid, std: np.ndarray, boundary: str) -> np.ndarray:
    from scipy.ndimage import correlate1d, gaussian_filter1d  # slow to import; needed only with process noise

    mode = "reflect" if boundary == "clamp" else "constant"
    work = np.empty_like(prob)
    for a in range(grid.ndim):
        if std[a] <= 0.0:
            continue
        h = grid.spacing(a)
        if h is None:
            raise ProblemValueError(f"noise_std.{grid.names[a]}", "process noise needs a uniformly spaced axis")
        s = float(std[a]) / h
        if s < _SMALL_SIGMA:
            w = 0.5 * s * s
            correlate1d(prob, np.array([w, 1.0 - 2.0 * w, w]), axis=a, mode=mode, cval=0.0, output=work)
        else:
            gaussian_filter1d(prob, s, axis=a, mode=mode, cval=0.0, truncate=_TRUNCATE, output=work)
        prob, work = work, prob
    return prob


def blur_log_density(logp: np.ndarray, grid: Grid, std: np.ndarray, *, boundary: str = "drop") -> np.ndarray:
    """Convolve a log-density with a separable Gaussian (process noise).

    Parameters
    ----------
    logp : ndarray, shape ``grid.shape``
        Log-probability masses.
    grid : Grid
        The grid; every axis with a non-zero ``std`` must be uniformly spaced.
    std : ndarray, shape (G,)
        Process-noise standard deviation per axis, parameter units (the square roots of
        the diagonal of ``Sigma_p``); zero leaves an axis untouched.
    boundary : {"drop", "clamp"}
        ``"drop"``: mass blurred beyond the grid is lost (zero padding). ``"clamp"``: it is
        reflected back at the edge (half-sample symmetric padding), conserving mass.

    Returns
    -------
    ndarray, shape ``grid.shape``
        Blurred log-masses (not renormalised); cells whose mass is below ``exp(-700)``
        times the largest become ``-inf``.

    Notes
    -----
    ``Sigma_p`` of (2.22), diagonal. The blur runs in the probability domain after
    subtracting the maximum log-probability: ``scipy.ndimage.gaussian_filter1d`` along each
    axis with the standard deviation in grid units (kernel truncated at 6 standard
    deviations), which has the requested variance to within 1e-6 relative for a standard
    deviation of one cell or more. Below 0.8 cells a sampled Gaussian loses the variance (it
    is 14 % short at half a cell), so there the kernel is the three-tap ``[a, 1 - 2a, a]``
    with ``a = s**2 / 2`` (``s`` in cells), whose variance is exactly ``s**2``.
    """
    if not np.any(std > 0.0):
        return logp
    prob, top = _to_prob(logp)
    return _to_log(_blur_prob(prob, grid, std, boundary), top)


def propagate_log_density(
    logp: np.ndarray,
    grid: Grid,
    shift: np.ndarray,
    std: np.ndarray,
    *,
    boundary: str = "drop",
    compensate_interpolation: bool = True,
) -> np.ndarray:
    """Shift by known motion, then blur with process noise (the motion step of (2.22)).

    Parameters
    ----------
    logp : ndarray, shape ``grid.shape``
        Log-probability masses.
    grid : Grid
        The grid.
    shift, std : ndarray, shape (G,)
        Displacement and process-noise standard deviation per axis, parameter units.
    boundary : {"drop", "clamp"}
        As in :func:`shift_log_density` and :func:`blur_log_density`.
    compensate_interpolation : bool
        Take the variance that linear interpolation of a fractional shift adds,
        ``f (1 - f) h**2``, off the process-noise variance of that axis (down to zero).

    Returns
    -------
    ndarray, shape ``grid.shape``
        Propagated log-masses (not renormalised).

    Notes
    -----
    Without process noise the shift runs in the log domain (nothing underflows); with it,
    shift and blur share one pass into and out of the probability domain.
    """
    if not np.any(std > 0.0):
        out, _ = shift_log_density(logp, grid, shift, boundary=boundary)
        return out
    clamp = boundary == "clamp"
    prob, top = _to_prob(logp)
    q = std.astype(np.float64).copy()
    for a in range(grid.ndim):
        d = float(shift[a])
        if d == 0.0:
            continue
        h, s, f = _cells(grid, a, d)
        out = np.zeros_like(prob)
        if f == 0.0:
            _shift_prob_integer(prob, a, s, 1.0, clamp, out)
        else:
            _shift_prob_integer(prob, a, s, 1.0 - f, clamp, out)
            _shift_prob_integer(prob, a, s + 1, f, clamp, out)
            if compensate_interpolation:
                q[a] = np.sqrt(max(q[a] * q[a] - f * (1.0 - f) * h * h, 0.0))
        prob = out
    return _to_log(_blur_prob(prob, grid, q, boundary), top)
