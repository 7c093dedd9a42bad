"""Observability of the leader's wake parameters Ω = (y_L, z_L, Γ_L) from the follower's sensors (§6.2).

For a stationary leader the output ``q(Ω) = [ΔC_p1..5, sgn z_L]`` is a static map, and the
empirical Gramian (2.15) of the three states with perturbations ``Ω ± ε_i e_i`` is

``W(i, j) = (β^{+i} − β^{−i})ᵀ Σ⁻¹ (β^{+j} − β^{−j}) / (4 ε_i ε_j) = JᵀΣ⁻¹J``,

with ``J`` the central-difference Jacobian (six perturbed evaluations per leader position) and
``Σ`` the sensor noise covariance (identity by default, which is (2.15) as printed). Its
metrics are the unobservability index ξ = 1/σ_min (2.20), the estimation condition number
σ_max/σ_min (2.21), and the least observable direction — the eigenvector of the smallest
eigenvalue — whose largest component (in the units of Ω) names the least observable state.

How the map is fast. ``ΔC_p = c₀ + Γ_L p(y_L, z_L)`` (:mod:`trajopt.flows.lifting_line`):

* the two ``Γ_L`` perturbations are exact and free, ``(β^{+Γ} − β^{−Γ})/(2ε_Γ) = p``;
* ``p`` is the difference of the responses ``R(t, |z|)`` to a single unit vortex at
  ``(t, z) = (y_L ± b/2, z_L)``, ``R_s(t, z) = −Σ_i H_si g(y_i − t, z)`` with the sensor
  matrix ``H = K A⁻¹`` (the back-substitution done once for the five sensor rows);
* ``R`` is tabulated once per distinct vortex coordinate: on a grid whose spacing divides
  ``b/2`` neighbouring leader positions share vortex positions, and ``R`` depends on ``z``
  only through ``z²``, so the 201 × 201 map with 6 perturbed evaluations per position needs
  ``R`` at about 1.3·10⁵ vortex positions instead of 4·10⁵ (a compiled loop of
  ``D`` divisions and ``5 D`` multiply-adds each);
* the 3 × 3 eigenproblems are solved in closed form (trigonometric method), vectorised over
  the grid (:func:`sym3_eigenvalues_xp`, written once over an array namespace so that a
  CasADi NLP can use the same ξ).

:func:`observability_map_loop` is the plain baseline: a Python loop over positions, six
perturbed lifting-line solves each with a fresh ``numpy.linalg.solve``, and the Gramian
metrics of :mod:`trajopt.observability.gramian`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.flows.lifting_line import (
    STATE_NAMES,
    LiftingLine,
    as_states,
    casadi_namespace,
    pressure_coefficients_xp,
)
from trajopt.flows.wake import SINGULAR_DISTANCE
from trajopt.observability.gramian import metric
from trajopt.observability.metrics import DEFAULT_RTOL
from trajopt.checks import positive_float
from trajopt.jit import njit

if TYPE_CHECKING:  # xarray is imported by the map that returns a dataset
    import xarray as xr

__all__ = [
    "MAP_RTOL",
    "DEFAULT_POSITION_EPS",
    "DEFAULT_GAMMA_EPS_FRACTION",
    "default_axis",
    "perturbation_sizes",
    "observability_map",
    "observability_map_loop",
    "map_jacobians",
    "map_gramians",
    "local_gramians",
    "gramian_metrics",
    "sym3_eigenvalues_xp",
    "smallest_eigenvector",
    "vortex_response",
    "casadi_observability_function",
]

#: Rank tolerance of the map's metrics: σ_min counts as zero below MAP_RTOL · σ_max. Smaller than
#: :data:`trajopt.observability.metrics.DEFAULT_RTOL` because the sign sensor makes the z_L = 0 row legitimately
#: ill-conditioned (W_zz = 1/ε_z², condition numbers up to ~1e12 for Γ_L = 0.05), and the closed-form
#: eigenvalues track an SVD of J to ~1e-8 there.
MAP_RTOL = 1e-14
#: Default perturbation of y_L and z_L in (2.15), wingspans.
DEFAULT_POSITION_EPS = 1e-3
#: Default perturbation of Γ_L as a fraction of the nominal Γ_L (exact for any size: ΔC_p is linear in Γ_L).
DEFAULT_GAMMA_EPS_FRACTION = 1e-3

_TWO_PI = 2.0 * np.pi
_ROUND_DECIMALS = 12  # vortex coordinates equal to 1e-12 wingspans share one table entry


# ---------------------------------------------------------------------------- input checks
def default_axis(n: int = 201, half_width: float = 2.0) -> NDArray:
    """``n`` equally spaced leader coordinates over ``±half_width`` wingspans (Fig 6.2: 201 over ±2)."""
    return np.linspace(-half_width, half_width, n)


def _axis(values: ArrayLike | None, field: str) -> NDArray:
    a = default_axis() if values is None else np.asarray(values, dtype=float)
    if a.ndim != 1 or a.size < 1 or not np.all(np.isfinite(a)):
        raise ProblemValueError(field, f"expected a non-empty 1-D array of finite values, got shape {a.shape}")
    return a


def perturbation_sizes(gamma_l: float, eps: Sequence[float] | None = None) -> NDArray:
    """Perturbations ``(ε_y, ε_z, ε_Γ)`` of (2.15), checked; default ``(1e-3, 1e-3, 1e-3 Γ_L)``.

    Raises
    ------
    ProblemValueError
        ``gamma_l`` not > 0 (the perturbed wakes must keep the leader's sign of lift), an
        ``eps`` entry not > 0, or ``ε_Γ >= Γ_L``.
    """
    g = positive_float(gamma_l, "gamma_l")
    if eps is None:
        return np.array([DEFAULT_POSITION_EPS, DEFAULT_POSITION_EPS, DEFAULT_GAMMA_EPS_FRACTION * g])
    e = np.asarray(eps, dtype=float)
    if e.shape != (3,) or not np.all(np.isfinite(e)) or np.any(e <= 0.0):
        raise ProblemValueError("eps", f"expected three finite perturbations > 0 (y_L, z_L, Gamma_L), got {eps!r}")
    if e[2] >= g:
        raise ProblemValueError("eps", f"the Gamma_L perturbation {e[2]:g} must be < gamma_l = {g:g} (Gamma_L - eps > 0)")
    return e


def _noise_weights(noise_std: ArrayLike, n_sensors: int) -> NDArray:
    s = np.broadcast_to(np.asarray(noise_std, dtype=float), (n_sensors,))
    if not np.all(np.isfinite(s)) or np.any(s <= 0.0):
        raise ProblemValueError("noise_std", f"ΔC_p noise standard deviations must be finite and > 0, got {noise_std!r}")
    return 1.0 / (s * s)


# ---------------------------------------------------------------------------- compiled table
@njit(cache=True, nogil=True)
def _response_kernel(t: NDArray, z2: NDArray, yc: NDArray, ht: NDArray, a2: float, out: NDArray) -> None:  # pragma: no cover - compiled
    """``out[k, s] = Σ_i ht[i, s] g(yc[i] − t[k], z2[k])`` with ``g = s f(s² + z²)``, ``f`` of :func:`trajopt.flows.wake.vortex_profile`."""
    n_sensors = ht.shape[1]
    for k in range(t.size):
        tk = t[k]
        zk = z2[k]
        for s in range(n_sensors):
            out[k, s] = 0.0
        for i in range(yc.size):
            d = yc[i] - tk
            q = d * d + zk
            if a2 > 0.0:
                f = -math.expm1(-q / a2) / q if q > 0.0 else 1.0 / a2
            else:
                f = 1.0 / q
            g = d * f
            for s in range(n_sensors):
                out[k, s] += ht[i, s] * g


def _check_vortex_clear(line: LiftingLine, t: NDArray, z_abs: NDArray) -> None:
    """Raise ``leader_position`` if a potential vortex at ``(t, ±z_abs)`` sits on a collocation point."""
    if line.wake.core_radius > 0.0:
        return
    tt = t[z_abs < SINGULAR_DISTANCE]
    if tt.size == 0:
        return
    dist = np.abs(tt[:, None] - line.collocation_y[None, :]).min(axis=1)
    k = int(np.argmin(dist))
    if dist[k] < SINGULAR_DISTANCE:
        raise ProblemValueError(
            "leader_position",
            f"a leader wake vortex at (y, z) = ({tt[k]:.12g}, 0) passes through a collocation point of the "
            "follower's lifting line, where the line-vortex upwash (6.1) is singular; move the leader or give "
            "the wake a core_radius > 0",
        )


def vortex_response(line: LiftingLine, t: ArrayLike, z: ArrayLike) -> NDArray:
    """``ΔC_p`` response to one unit vortex at ``(t, z)``: ``R_s = −Σ_i H_si g(y_i − t, z)``, shape (n, S).

    Parameters
    ----------
    line : LiftingLine
    t, z : array_like, shape (n,)
        Vortex positions (span, height), wingspans; pairs, not a product.

    Returns
    -------
    ndarray, shape (n, S)
        Per unit vortex circulation; ``p(y_L, z_L) = R(y_L + b/2, z_L) − R(y_L − b/2, z_L)``.

    Raises
    ------
    ProblemValueError
        ``leader_position``: a potential vortex on a collocation point.
    """
    tt = np.ascontiguousarray(np.asarray(t, dtype=float).reshape(-1))
    zz = np.asarray(z, dtype=float).reshape(-1)
    if tt.shape != zz.shape:
        raise ProblemValueError("z", f"t and z must have the same length, got {tt.size} and {zz.size}")
    _check_vortex_clear(line, tt, np.abs(zz))
    ht = np.ascontiguousarray(-line.sensor_matrix.T / _TWO_PI)
    out = np.empty((tt.size, line.n_sensors))
    _response_kernel(tt, np.ascontiguousarray(zz * zz), line.collocation_y, ht, line.wake.core_radius**2, out)
    return out


def _unique(values: NDArray) -> tuple[NDArray, NDArray]:
    """Distinct values (to 1e-12) and the index of each input among them."""
    keys = np.round(values, _ROUND_DECIMALS)
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    return values[first], inverse.reshape(values.shape)


def _table(line: LiftingLine, t: NDArray, z_abs: NDArray) -> NDArray:
    """``R`` on the product of distinct ``t`` and ``|z|``, shape (n_t, n_z, S)."""
    tt, zz = np.meshgrid(t, z_abs, indexing="ij")
    return vortex_response(line, tt.ravel(), zz.ravel()).reshape(t.size, z_abs.size, line.n_sensors)


# ---------------------------------------------------------------------------- Gramians
def _gram(cols: Sequence[NDArray], weights: NDArray) -> NDArray:
    """``JᵀΣ⁻¹J`` from the three Jacobian columns (..., S), shape (..., 3, 3)."""
    shape = cols[0].shape[:-1]
    w = np.empty(shape + (3, 3))
    for a in range(3):
        wa = cols[a] * weights
        for b in range(a, 3):
            w[..., a, b] = w[..., b, a] = np.einsum("...s,...s->...", wa, cols[b])
    return w


def map_jacobians(
    line: LiftingLine,
    y_l: NDArray,
    z_l: NDArray,
    gamma_l: float,
    eps: NDArray,
    *,
    sign_sensor: bool = True,
) -> NDArray:
    """Central-difference Jacobians of ``q(Ω)`` on the grid ``y_l × z_l``, shape (n_y, n_z, S (+1), 3).

    Parameters
    ----------
    line : LiftingLine
    y_l, z_l : ndarray, shape (n_y,), (n_z,)
        Leader coordinates, wingspans.
    gamma_l : float
        Nominal wake circulation (> 0), wingspans × cruise speed.
    eps : ndarray, shape (3,)
        Perturbations (:func:`perturbation_sizes`).
    sign_sensor : bool
        Append the row of ζ = sgn(z_L) (6.8): ``(sgn(z + ε_z) − sgn(z − ε_z))/(2ε_z)`` in the
        ``z_L`` column, non-zero only where the perturbation crosses ``z_L = 0``.

    Returns
    -------
    ndarray
        ``J[..., k, i] = (β_k^{+i} − β_k^{−i})/(2ε_i)``, columns ``(y_L, z_L, Γ_L)``:
        ``[Γ_L (p(y+ε) − p(y−ε))/(2ε_y), Γ_L (p(z+ε) − p(z−ε))/(2ε_z), p]``. The ``Γ_L`` column
        is exact, ``((Γ+ε) − (Γ−ε)) p/(2ε) = p``, so the six perturbed evaluations per position
        need ``p`` at five leader positions, from one table of single-vortex responses.
    """
    half = line.wake.half_span
    ey, ez, _ = eps
    t_nom = np.concatenate([y_l + half, y_l - half])
    ta, ita = _unique(np.concatenate([t_nom, t_nom + ey, t_nom - ey]))
    za, jza = _unique(np.abs(z_l))
    tb, itb = _unique(t_nom)
    zb, jzb = _unique(np.abs(np.concatenate([z_l + ez, z_l - ez])))
    ra = _table(line, ta, za)
    rb = _table(line, tb, zb)
    ia = ita.reshape(3, 2, y_l.size)[..., :, None]
    ib = itb.reshape(2, y_l.size)[..., :, None]
    jb = jzb.reshape(2, z_l.size)[:, None, :]
    ja = jza[None, :]
    n_out = line.n_sensors + (1 if sign_sensor else 0)
    jac = np.zeros((y_l.size, z_l.size, n_out, 3))
    s = line.n_sensors
    jac[..., :s, 0] = ra[ia[1, 0], ja] - ra[ia[1, 1], ja] - ra[ia[2, 0], ja] + ra[ia[2, 1], ja]
    jac[..., :s, 0] *= gamma_l / (2.0 * ey)
    jac[..., :s, 1] = rb[ib[0], jb[0]] - rb[ib[1], jb[0]] - rb[ib[0], jb[1]] + rb[ib[1], jb[1]]
    jac[..., :s, 1] *= gamma_l / (2.0 * ez)
    jac[..., :s, 2] = ra[ia[0, 0], ja] - ra[ia[0, 1], ja]
    if sign_sensor:
        jac[..., s, 1] = ((np.sign(z_l + ez) - np.sign(z_l - ez)) / (2.0 * ez))[None, :]
    return jac


def _weights(line: LiftingLine, noise_std: ArrayLike, sign_noise_std: float, sign_sensor: bool) -> NDArray:
    w = _noise_weights(noise_std, line.n_sensors)
    if sign_sensor:
        sz = positive_float(sign_noise_std, "sign_noise_std")
        w = np.append(w, 1.0 / (sz * sz))
    return w


def map_gramians(
    line: LiftingLine,
    y_l: NDArray,
    z_l: NDArray,
    gamma_l: float,
    eps: NDArray,
    *,
    noise_std: ArrayLike = 1.0,
    sign_noise_std: float = 1.0,
    sign_sensor: bool = True,
) -> NDArray:
    """Empirical Gramians (2.15) ``JᵀΣ⁻¹J`` on the grid ``y_l × z_l``, shape (n_y, n_z, 3, 3).

    Parameters
    ----------
    line, y_l, z_l, gamma_l, eps, sign_sensor
        As in :func:`map_jacobians`.
    noise_std : float or array_like, shape (S,)
        ΔC_p noise standard deviation(s); 1 gives (2.15) unweighted.
    sign_noise_std : float
        Standard deviation weighting the sign sensor's output.

    Notes
    -----
    With ``sign_sensor`` (the dissertation's six outputs) the sign adds ``1/(ε_z σ_ζ)²`` to
    ``W_zz`` where ``|z_L| < ε_z``; there ``ΔC_p`` alone, even in ``z_L``, leaves ``z_L``
    unobservable (its ``z_L`` column vanishes at ``z_L = 0``).
    """
    jac = map_jacobians(line, y_l, z_l, gamma_l, eps, sign_sensor=sign_sensor)
    weights = _weights(line, noise_std, sign_noise_std, sign_sensor)
    return _gram([jac[..., i] for i in range(3)], weights)


def local_gramians(
    line: LiftingLine,
    omega: ArrayLike,
    eps: Sequence[float] | None = None,
    *,
    noise_std: ArrayLike = 1.0,
    sign_noise_std: float = 1.0,
    sign_sensor: bool = True,
) -> NDArray:
    """Empirical Gramians (2.15) at arbitrary states, shape (*S, 3, 3).

    Parameters
    ----------
    line : LiftingLine
    omega : array_like, shape (*S, 3)
        States ``(y_L, z_L, Γ_L)`` with ``Γ_L > 0``.
    eps : sequence of 3 floats, optional
        Perturbations; default ``(1e-3, 1e-3, 1e-3 Γ_L)`` per state.
    noise_std, sign_noise_std, sign_sensor
        As in :func:`map_gramians`.
    """
    om = as_states(omega)
    if np.any(om[..., 2] <= 0.0):
        raise ProblemValueError("gamma_l", "Gamma_L must be > 0 for the Gramian of a lifting leader")
    flat = om.reshape(-1, 3)
    if eps is None:
        ey = ez = DEFAULT_POSITION_EPS
    else:
        ey, ez, _ = perturbation_sizes(float(flat[:, 2].min()), eps)
    half = line.wake.half_span
    y, z, g = flat[:, 0], flat[:, 1], flat[:, 2]
    shifts = [(0.0, 0.0), (ey, 0.0), (-ey, 0.0), (0.0, ez), (0.0, -ez)]
    t = np.concatenate([np.concatenate([y + dy + half, y + dy - half]) for dy, _ in shifts])
    zz = np.concatenate([np.concatenate([z + dz, z + dz]) for _, dz in shifts])
    r = vortex_response(line, t, zz).reshape(len(shifts), 2, -1, line.n_sensors)
    p = r[:, 0] - r[:, 1]
    cols = [(g / (2.0 * ey))[:, None] * (p[1] - p[2]), (g / (2.0 * ez))[:, None] * (p[3] - p[4]), p[0]]
    if sign_sensor:
        zero = np.zeros((flat.shape[0], 1))
        sign_row = ((np.sign(z + ez) - np.sign(z - ez)) / (2.0 * ez))[:, None]
        cols = [np.concatenate([cols[0], zero], axis=1), np.concatenate([cols[1], sign_row], axis=1),
                np.concatenate([cols[2], zero], axis=1)]
    w = _gram(cols, _weights(line, noise_std, sign_noise_std, sign_sensor))
    return w.reshape(om.shape[:-1] + (3, 3))


# ---------------------------------------------------------------------------- 3 × 3 eigenproblems
def sym3_eigenvalues_xp(xp: Any, a00: Any, a01: Any, a02: Any, a11: Any, a12: Any, a22: Any) -> tuple[Any, Any, Any]:
    """Eigenvalues ``(λ_min, λ_mid, λ_max)`` of symmetric 3 × 3 matrices in closed form, over ``xp``.

    Parameters
    ----------
    xp : namespace
        Needs ``sqrt``, ``acos``, ``cos``, ``fmin``, ``fmax``, ``where``: ``numpy`` or
        :func:`trajopt.flows.lifting_line.casadi_namespace`.
    a00, a01, a02, a11, a12, a22 : arrays (or CasADi symbols)
        Upper triangle.

    Notes
    -----
    ``λ_max`` from the trigonometric solution of the characteristic cubic: with
    ``q = tr A/3``, ``p = (‖A − qI‖_F²/6)^{1/2}``, ``B = (A − qI)/p``,
    ``φ = acos(det B / 2)/3``, ``λ_max = q + 2p cos φ``. The trigonometric formula loses the
    two smaller eigenvalues to ``√ε_mach λ_max`` when they are close to each other relative
    to ``λ_max`` (a Gramian with one very observable direction), so they are the roots of
    ``x² − (tr A − λ_max) x + det A/λ_max``, the smaller one as the quotient of the product
    by the larger: ``λ_min`` then carries the accuracy of ``det A``, about ``ε_mach`` times
    the condition number of the two-by-two block it belongs to.
    """
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    p = xp.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1) / 6.0)
    ps = xp.where(p <= 0.0, 1.0, p)
    det_b = b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02) + a02 * (a01 * a12 - b11 * a02)
    r = xp.fmin(xp.fmax(det_b / (2.0 * ps * ps * ps), -1.0), 1.0)
    lam_max = q + 2.0 * p * xp.cos(xp.acos(r) / 3.0)
    det_a = a00 * (a11 * a22 - a12 * a12) - a01 * (a01 * a22 - a12 * a02) + a02 * (a01 * a12 - a11 * a02)
    rest = 3.0 * q - lam_max
    prod = det_a / xp.where(lam_max == 0.0, 1.0, lam_max)
    lam_mid = 0.5 * (rest + xp.sqrt(xp.fmax(rest * rest - 4.0 * prod, 0.0)))
    lam_min = xp.where(lam_mid == 0.0, rest - lam_mid, prod / xp.where(lam_mid == 0.0, 1.0, lam_mid))
    return lam_min, lam_mid, lam_max


def smallest_eigenvector(w: NDArray, lam_min: NDArray) -> NDArray:
    """Unit eigenvector of ``λ_min`` of symmetric 3 × 3 matrices ``w`` (..., 3, 3), shape (..., 3).

    The largest of the three cross products of rows of ``W − λ_min I`` (all parallel to the
    eigenvector when ``λ_min`` is simple); sign fixed so that the largest component is positive.
    """
    m = np.array(w, dtype=float, copy=True)
    for i in range(3):
        m[..., i, i] -= lam_min
    c = np.stack([np.cross(m[..., 0, :], m[..., 1, :]), np.cross(m[..., 0, :], m[..., 2, :]),
                  np.cross(m[..., 1, :], m[..., 2, :])], axis=-2)
    n2 = np.einsum("...ki,...ki->...k", c, c)
    best = np.argmax(n2, axis=-1)
    v = np.take_along_axis(c, best[..., None, None], axis=-2)[..., 0, :]
    norm = np.sqrt(np.take_along_axis(n2, best[..., None], axis=-1))
    degenerate = norm[..., 0] <= 0.0
    v = np.where(degenerate[..., None], np.array([0.0, 0.0, 1.0]), v / np.where(norm > 0.0, norm, 1.0))
    big = np.take_along_axis(v, np.argmax(np.abs(v), axis=-1)[..., None], axis=-1)
    return v * np.where(big < 0.0, -1.0, 1.0)


def gramian_metrics(w: NDArray, rtol: float = DEFAULT_RTOL) -> dict[str, NDArray]:
    """ξ (2.20), condition number (2.21) and the least observable direction of Gramians (..., 3, 3).

    Returns
    -------
    dict
        ``unobservability_index`` and ``condition_number`` (shape (...), ``inf`` where
        ``σ_min <= rtol σ_max`` as in :mod:`trajopt.observability.metrics`), ``least_observable_vector``
        (..., 3) and ``least_observable_state`` (..., int8: 0 = y_L, 1 = z_L, 2 = Γ_L, the
        largest component of that vector), ``sigma_min`` and ``sigma_max``.
    """
    lam_min, _, lam_max = sym3_eigenvalues_xp(
        np, w[..., 0, 0], w[..., 0, 1], w[..., 0, 2], w[..., 1, 1], w[..., 1, 2], w[..., 2, 2]
    )
    smin = np.abs(lam_min)
    smax = np.abs(lam_max)
    zero = (smin <= rtol * smax) | (smax == 0.0)
    safe = np.where(zero, 1.0, smin)
    vec = smallest_eigenvector(w, lam_min)
    return {
        "unobservability_index": np.where(zero, np.inf, 1.0 / safe),
        "condition_number": np.where(zero, np.inf, smax / safe),
        "least_observable_vector": vec,
        "least_observable_state": np.argmax(np.abs(vec), axis=-1).astype(np.int8),
        "sigma_min": smin,
        "sigma_max": smax,
    }


# ---------------------------------------------------------------------------- the map
def _dataset(y: NDArray, z: NDArray, m: dict[str, NDArray], attrs: dict[str, Any]) -> xr.Dataset:
    import xarray as xr

    dims = ("y_L", "z_L")
    state_meaning = "0: y_L, 1: z_L, 2: Gamma_L"
    return xr.Dataset(
        {
            "unobservability_index": (dims, m["unobservability_index"], {"long_name": "xi = 1/sigma_min (2.20)"}),
            "condition_number": (dims, m["condition_number"], {"long_name": "sigma_max/sigma_min (2.21)"}),
            "least_observable_state": (
                dims, m["least_observable_state"],
                {"long_name": "largest component of the sigma_min eigenvector", "flag_values": [0, 1, 2],
                 "flag_meanings": "y_L z_L Gamma_L", "description": state_meaning},
            ),
            "least_observable_vector": (dims + ("state",), m["least_observable_vector"],
                                        {"long_name": "unit eigenvector of sigma_min, in the units of Omega"}),
        },
        coords={"y_L": ("y_L", y, {"units": "wingspans"}), "z_L": ("z_L", z, {"units": "wingspans"}),
                "state": ("state", list(STATE_NAMES))},
        attrs=attrs,
    )


def _attrs(line: LiftingLine, gamma_l: float, eps: NDArray, noise_std: ArrayLike, sign_noise_std: float,
           sign_sensor: bool, rtol: float, method: str) -> dict[str, Any]:
    attrs: dict[str, Any] = {f"model_{k}": (v if not isinstance(v, list) else np.asarray(v)) for k, v in line.describe().items()}
    attrs.update({
        "gamma_l": gamma_l, "eps_y_l": float(eps[0]), "eps_z_l": float(eps[1]), "eps_gamma_l": float(eps[2]),
        "noise_std": np.asarray(noise_std, dtype=float), "sign_noise_std": float(sign_noise_std),
        "sign_sensor": int(bool(sign_sensor)), "rtol": float(rtol), "method": method,
        "description": "empirical observability Gramian (2.15) of (y_L, z_L, Gamma_L) from five Delta C_p sensors "
                       "(6.6)-(6.7) and sgn(z_L) (6.8); stationary leader",
    })
    return attrs


def _map_inputs(
    line: LiftingLine | None, y_l: ArrayLike | None, z_l: ArrayLike | None, gamma_l: float,
    eps: Sequence[float] | None,
) -> tuple[LiftingLine, NDArray, NDArray, NDArray]:
    """The map's model, axes and perturbations, defaulted and checked."""
    if line is None:
        line = LiftingLine()
    elif not isinstance(line, LiftingLine):
        raise ProblemTypeError("line", f"expected a LiftingLine, got {type(line).__name__}")
    return line, _axis(y_l, "y_l"), _axis(z_l, "z_l"), perturbation_sizes(gamma_l, eps)


def observability_map(
    line: LiftingLine | None = None,
    *,
    y_l: ArrayLike | None = None,
    z_l: ArrayLike | None = None,
    gamma_l: float = 1.0,
    eps: Sequence[float] | None = None,
    noise_std: ArrayLike = 1.0,
    sign_noise_std: float = 1.0,
    sign_sensor: bool = True,
    rtol: float = MAP_RTOL,
) -> xr.Dataset:
    """Observability of Ω over a grid of stationary leader positions (Fig 6.2).

    Parameters
    ----------
    line : LiftingLine, optional
        The follower model; default ``LiftingLine()`` (C-17, D = 40).
    y_l, z_l : array_like, shape (n_y,), (n_z,), optional
        Leader coordinates, wingspans; default 201 points over ±2 each.
    gamma_l : float
        Nominal ``Γ_L`` (> 0), wingspans × cruise speed.
    eps : sequence of 3 floats, optional
        Perturbations ``(ε_y, ε_z, ε_Γ)``; default ``(1e-3, 1e-3, 1e-3 Γ_L)``.
    noise_std, sign_noise_std, sign_sensor
        As in :func:`map_gramians`.
    rtol : float
        σ_min counts as zero below ``rtol σ_max`` (ξ = ∞).

    Returns
    -------
    xarray.Dataset
        Coordinates ``y_L``, ``z_L`` (and ``state``); data variables
        ``unobservability_index``, ``condition_number``, ``least_observable_state``
        (int8 index into ``state``) and ``least_observable_vector`` (``y_L``, ``z_L``,
        ``state``); the settings in ``attrs``.

    Raises
    ------
    ProblemValueError
        ``gamma_l`` not > 0, bad ``eps``, or ``leader_position`` when a wake vortex (of a
        perturbed leader) sits on a collocation point.
    """
    line, y, z, e = _map_inputs(line, y_l, z_l, gamma_l, eps)
    w = map_gramians(line, y, z, float(gamma_l), e, noise_std=noise_std, sign_noise_std=sign_noise_std,
                     sign_sensor=sign_sensor)
    m = gramian_metrics(w, rtol)
    return _dataset(y, z, m, _attrs(line, float(gamma_l), e, noise_std, sign_noise_std, sign_sensor, rtol, "table"))


def _loop_outputs(line: LiftingLine, omega: NDArray, sign_sensor: bool) -> NDArray:
    """``q(Ω)`` for one state by a fresh dense solve of (6.5) (the baseline's evaluation)."""
    w_l = omega[2] * line.wake.upwash(line.collocation_y, omega[:2])
    circ = np.linalg.solve(line.influence_matrix, line.normal_wash() - w_l)
    dcp = line.station_matrix @ circ
    return np.append(dcp, np.sign(omega[1])) if sign_sensor else dcp


def observability_map_loop(
    line: LiftingLine | None = None,
    *,
    y_l: ArrayLike | None = None,
    z_l: ArrayLike | None = None,
    gamma_l: float = 1.0,
    eps: Sequence[float] | None = None,
    noise_std: ArrayLike = 1.0,
    sign_noise_std: float = 1.0,
    sign_sensor: bool = True,
    rtol: float = MAP_RTOL,
) -> xr.Dataset:
    """Baseline of :func:`observability_map`: a Python loop over positions.

    Same arguments and result. Each position costs six perturbed evaluations of ``q(Ω)``,
    each a fresh ``numpy.linalg.solve`` of (6.5); the Gramian is (2.15) and its metrics
    come from :func:`trajopt.observability.gramian.metric`.
    """
    line, y, z, e = _map_inputs(line, y_l, z_l, gamma_l, eps)
    weights = _weights(line, noise_std, sign_noise_std, sign_sensor)
    w = np.empty((y.size, z.size, 3, 3))
    for i, yi in enumerate(y):
        for j, zj in enumerate(z):
            nominal = np.array([yi, zj, gamma_l], dtype=float)
            diffs = []
            for k in range(3):
                step = np.zeros(3)
                step[k] = e[k]
                diffs.append(_loop_outputs(line, nominal + step, sign_sensor) - _loop_outputs(line, nominal - step, sign_sensor))
            d = np.array(diffs)
            w[i, j] = (d * weights) @ d.T / (4.0 * np.outer(e, e))
    xi = metric(w, "unobservability_index", rtol)
    cond = metric(w, "condition_number", rtol)
    _, vecs = np.linalg.eigh(w)
    vec = vecs[..., :, 0]
    vec = vec * np.where(np.take_along_axis(vec, np.argmax(np.abs(vec), axis=-1)[..., None], axis=-1) < 0, -1.0, 1.0)
    m = {"unobservability_index": xi, "condition_number": cond, "least_observable_vector": vec,
         "least_observable_state": np.argmax(np.abs(vec), axis=-1).astype(np.int8)}
    return _dataset(y, z, m, _attrs(line, float(gamma_l), e, noise_std, sign_noise_std, sign_sensor, rtol, "loop"))


# ---------------------------------------------------------------------------- CasADi
def casadi_observability_function(
    line: LiftingLine,
    eps: Sequence[float] = (DEFAULT_POSITION_EPS, DEFAULT_POSITION_EPS),
    *,
    noise_std: float = 1.0,
    name: str = "wake_log_xi",
) -> Any:
    """CasADi function ``(r = (y_L, z_L), Γ_L) -> (log ξ, W)`` of the ΔC_p sensors' empirical Gramian.

    Parameters
    ----------
    line : LiftingLine
    eps : (ε_y, ε_z)
        Position perturbations, wingspans (the ``Γ_L`` difference is exact by linearity).
    noise_std : float
        ΔC_p noise standard deviation.
    name : str

    Returns
    -------
    casadi.Function
        Inputs ``r`` (2) and ``gamma_l`` (1); outputs ``log_xi`` (1) and ``gramian`` (3 × 3).
        The Gramian is (2.15) of the five ``ΔC_p`` outputs (the sign sensor is left out: it is
        a step function of ``z_L``), ξ from :func:`sym3_eigenvalues_xp` — the same expressions
        as the numpy map, smooth wherever ``λ_min`` is simple.
    """
    import casadi as ca

    ey, ez = (float(v) for v in eps)
    if not (ey > 0 and ez > 0):
        raise ProblemValueError("eps", f"position perturbations must be > 0, got {eps!r}")
    xp = casadi_namespace()
    c = line.xp_constants
    r = ca.SX.sym("r", 2)
    g = ca.SX.sym("gamma_l")

    def dcp(y: Any, z: Any, gam: Any) -> Any:
        return pressure_coefficients_xp(xp, y, z, gam, c)

    j_y = (dcp(r[0] + ey, r[1], g) - dcp(r[0] - ey, r[1], g)) / (2.0 * ey)
    j_z = (dcp(r[0], r[1] + ez, g) - dcp(r[0], r[1] - ez, g)) / (2.0 * ez)
    j_g = dcp(r[0], r[1], 1.0) - dcp(r[0], r[1], 0.0)
    jac = ca.horzcat(j_y, j_z, j_g) / noise_std
    w = ca.mtimes(jac.T, jac)
    lam_min, _, _ = sym3_eigenvalues_xp(xp, w[0, 0], w[0, 1], w[0, 2], w[1, 1], w[1, 2], w[2, 2])
    return ca.Function(name, [r, g], [-ca.log(lam_min), w], ["r", "gamma_l"], ["log_xi", "gramian"])
