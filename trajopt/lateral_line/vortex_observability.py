"""Observability of one stationary vortex near the foil from a lateral line (§7.4.2, Fig 7.11).

For a vortex of circulation ``Γ`` at ``z_v = x + iy`` in the uniform stream (7.7)–(7.8), the
empirical observability Gramian (2.15) of ``(x, y, Γ)`` from one measurement of the vector
(7.14) — each entry divided by its noise std — is

    ``W_ij = Δβ_i · Δβ_j / (4 ε_i ε_j)``,  ``Δβ_i = β(Ω + ε_i e_i) − β(Ω − ε_i e_i)``,

and the unobservability index ξ = 1/σ_min(W) (2.20) maps the blind spots around the body.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.foil import FoilVortexFlow
from trajopt.lateral_line.model import LateralLine
from trajopt.observability.metrics import condition_number, unobservability_index

__all__ = ["vortex_gramians", "vortex_observability"]


def vortex_gramians(line: LateralLine, U: float, alpha: float, x: ArrayLike, y: ArrayLike, gamma: float,
                    eps: tuple[float, float, float], sigma: ArrayLike, *, kutta: str = "total") -> NDArray[np.float64]:
    """Empirical Gramians (2.15) of ``(x, y, Γ)`` at vortex positions, shape (M, 3, 3).

    Parameters
    ----------
    line : LateralLine
    U, alpha : float
        Free stream, m/s and rad.
    x, y : array_like, shape (M,)
        Vortex positions, cm (outside the foil and farther than ``ε`` from it).
    gamma : float
        Circulation, (m/s)·cm.
    eps : (float, float, float)
        Perturbations of x, y (cm) and Γ ((m/s)·cm), > 0.
    sigma : float or array_like (N_f + N_m,)
        Noise std of every measurement (the outputs are divided by it).
    """
    e = np.asarray(eps, dtype=float)
    if e.shape != (3,) or not np.all(np.isfinite(e) & (e > 0)):
        raise ProblemValueError("eps", f"need three perturbations > 0, got {eps!r}")
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    theta = np.stack([np.full_like(x, U), np.full_like(x, alpha), x, y, np.full_like(x, gamma)], axis=-1)  # (M, 5)
    flow = FoilVortexFlow(foil=line.foil, U=U, alpha=alpha, vortices=(complex(0.0, 50.0),), gammas=(gamma,), kutta=kutta)
    pert = np.zeros((6, 5))
    for i, col in enumerate((2, 3, 4)):
        pert[2 * i, col], pert[2 * i + 1, col] = e[i], -e[i]
    th = theta[:, None, :] + pert[None, :, :]  # (M, 6, 5)
    beta = line.measurements(flow, th) / np.asarray(sigma, dtype=float)  # (M, 6, K)
    d = (beta[:, 0::2] - beta[:, 1::2]) / (2.0 * e[None, :, None])  # (M, 3, K)
    return np.einsum("mik,mjk->mij", d, d)


def vortex_observability(line: LateralLine, U: float, alpha: float, x: ArrayLike, y: ArrayLike, gamma: float,
                         eps: tuple[float, float, float], sigma: ArrayLike, *, clearance: float | None = None) -> dict:
    """ξ (2.20) and the condition number (2.21) at vortex positions; ``status`` 1 inside the foil.

    Positions inside the foil, or closer than ``clearance`` cm to it (default: the largest
    position perturbation), get ξ = ∞ and status 1.

    Returns
    -------
    dict with ``unobservability_index``, ``condition_number`` (shape (M,)) and ``status`` (int, (M,))
    """
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    c = float(max(eps[0], eps[1]) if clearance is None else clearance)
    z = x + 1j * y
    foil = line.foil
    ok = np.ones(z.shape, dtype=bool)
    for dz in (c, -c, 1j * c, -1j * c, 0.0):
        ok &= np.asarray(foil.contains(z + dz))
    xi = np.full(z.shape, np.inf)
    cn = np.full(z.shape, np.inf)
    if ok.any():
        w = vortex_gramians(line, U, alpha, x[ok], y[ok], gamma, eps, sigma)
        xi[ok] = unobservability_index(w)
        cn[ok] = condition_number(w)
    return {"unobservability_index": xi, "condition_number": cn, "status": (~ok).astype(int)}
