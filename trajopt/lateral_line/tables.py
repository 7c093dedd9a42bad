"""Compiled one-shot likelihoods on a grid: measurement tables, χ² tables and the one-shot KL (7.23)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.foil import JoukowskiFoil
from trajopt.lateral_line.sensors import (
    _angles,
    _batched,
    _check_measurement,
    _direction,
    _measure,
    sensor_tips,
    surface_pressure,
)

__all__ = ["uniform_flow_table", "half_chi2_table", "one_shot_kl"]


def uniform_flow_table(
    foil: JoukowskiFoil,
    polar_deg: ArrayLike,
    U_axis: ArrayLike,
    alpha_axis: ArrayLike,
    *,
    kind: str = "total",
    length: float = 1.0,
    rho: float = 1000.0,
) -> NDArray:
    """Measurements of candidate sensors in the uniform flow (7.2) over a ``(U, α)`` grid.

    Parameters
    ----------
    foil : JoukowskiFoil
    polar_deg : array_like, shape (S,)
        Candidate polar angles, degrees.
    U_axis, alpha_axis : array_like, shapes (nU,), (nα,)
        Grid axes, m/s and rad.
    kind : str
        A flow-sensor measurement kind, or ``"pressure"`` for flush pressure sensors (kPa).
    length : float
        Flow-sensor protrusion, cm.
    rho : float
        Water density, kg/m³.

    Returns
    -------
    ndarray, shape (S, nU, nα)
        Complex for ``"total"``, real otherwise.

    Notes
    -----
    The flow (7.2)–(7.4) is linear in U, so the table is the ``U = 1`` values on the α axis
    times ``U`` (the flow) or ``U²`` (squared components and pressures): one flow evaluation
    per (candidate, α) instead of per grid node.
    """
    from trajopt.flows.foil import FoilUniformFlow

    a = np.asarray(alpha_axis, dtype=float).reshape(-1)
    u = np.asarray(U_axis, dtype=float).reshape(-1)
    th = np.stack([np.ones_like(a), a], axis=-1)  # (nα, 2)
    flow = FoilUniformFlow(foil=foil)
    if kind == "pressure":
        z = foil.surface_point(_angles(polar_deg, "polar_deg"))
        f = flow.velocity(_batched(z, th), th)  # (nα, S)
        unit = surface_pressure(f, rho)
        power = 2
    else:
        _check_measurement(kind, "kind")
        tips, nrm, tan = sensor_tips(foil, polar_deg, length)
        f = flow.velocity(_batched(tips, th), th)
        unit = _measure(f, kind, _direction(kind, nrm, tan, f.shape))
        power = 1 if kind == "total" else 2
    unit = unit.T  # (S, nα)
    return unit[:, None, :] * (u**power)[None, :, None]


def half_chi2_table(predictions: NDArray, truth_index: tuple[int, ...], sigma: float | tuple[float, float]) -> NDArray[np.float64]:
    """``r[s, m] = |β_s(Ω_m) − β_s(Ω*)|² / (2σ²)`` for noise-free measurements at the truth node.

    Parameters
    ----------
    predictions : ndarray, shape (S, *grid)
        Candidate measurements over the grid (complex: independent σ_u, σ_v as in (7.22)).
    truth_index : tuple of int
        Grid multi-index of the truth Ω*.
    sigma : float or (float, float)

    Returns
    -------
    ndarray, shape (S, prod(grid))
        Minus each candidate's log-likelihood (7.22)/(7.24) up to a constant, zero at the truth.
    """
    s = np.atleast_1d(np.asarray(sigma, dtype=float))
    if not np.all(np.isfinite(s)) or np.any(s <= 0) or s.size not in (1, 2):
        raise ProblemValueError("sigma", f"must be > 0 (one value, or (σ_u, σ_v)), got {sigma!r}")
    su, sv = (s[0], s[-1])
    p = np.asarray(predictions)
    ref = p[(slice(None),) + tuple(truth_index)]
    d = p - ref.reshape(ref.shape + (1,) * (p.ndim - 1))
    if np.iscomplexobj(d):
        r = d.real**2 / (2 * su**2) + d.imag**2 / (2 * sv**2)
    else:
        r = d**2 / (2 * su**2)
    return np.ascontiguousarray(r.reshape(p.shape[0], -1), dtype=np.float64)


def _kl_kernel_factory():
    import numba

    @numba.njit(parallel=True, cache=True)
    def kernel(table, configs, truth, out):  # pragma: no cover - compiled
        n_conf, n = configs.shape
        m = table.shape[1]
        for c in numba.prange(n_conf):
            acc = np.zeros(m)
            for i in range(n):
                row = configs[c, i]
                for j in range(m):
                    acc[j] += table[row, j]
            lo = acc[0]
            for j in range(m):
                if acc[j] < lo:
                    lo = acc[j]
            s = 0.0
            for j in range(m):
                s += np.exp(lo - acc[j])
            out[c] = acc[truth] + np.log(s) - lo

    return kernel


_KL_KERNEL = None


def one_shot_kl(table: NDArray, configurations: ArrayLike, truth: int) -> NDArray[np.float64]:
    """KL divergence of each configuration's one-shot posterior from a Kronecker delta at the truth.

    Parameters
    ----------
    table : ndarray, shape (S, M)
        Per-candidate minus log-likelihoods on the M grid nodes (:func:`half_chi2_table`).
    configurations : array_like of int, shape (C, n)
        Candidate indices of each configuration.
    truth : int
        Flat grid index of the truth.

    Returns
    -------
    ndarray, shape (C,)
        ``KL(δ || p) = −ln p(Ω*)`` in nats, with ``p`` the likelihood product normalised over
        the grid (uniform prior).

    Notes
    -----
    (7.23) with ``φ = δ_{Ω*}``: only the truth cell contributes, ``KL = −ln p_*``; the
    likelihood is the product (7.22) over the configuration's sensors, i.e. the sum of their
    table rows, normalised with a log-sum-exp. One compiled pass per configuration over the
    grid (numba, parallel over configurations).
    """
    global _KL_KERNEL
    tab = np.ascontiguousarray(table, dtype=np.float64)
    cfg = np.ascontiguousarray(np.asarray(configurations, dtype=np.int64))
    if cfg.ndim != 2 or cfg.size == 0:
        raise ProblemValueError("configurations", f"expected shape (C, n) of candidate indices, got {cfg.shape}")
    if cfg.min() < 0 or cfg.max() >= tab.shape[0]:
        raise ProblemValueError("configurations", f"indices must be in [0, {tab.shape[0] - 1}]")
    if not 0 <= int(truth) < tab.shape[1]:
        raise ProblemValueError("truth", f"must be a flat grid index in [0, {tab.shape[1] - 1}], got {truth}")
    if _KL_KERNEL is None:
        _KL_KERNEL = _kl_kernel_factory()
    out = np.empty(cfg.shape[0])
    _KL_KERNEL(tab, cfg, int(truth), out)
    return out
