"""Grid Bayes estimation of the sheared Rankine vortex ``Ω = (W_ref, h0, r_max, μ)`` (§4.4, (4.32)).

Each vehicle measures the horizontal flow ``β̃_k = f(r_k, z_k; Ω) + η_k`` with
``η_k ~ N(0, diag(σ_u², σ_v²))``; the measurements of all vehicles are fused on a 4-D grid by
:class:`trajopt.estimation.GridFilter` (2.22)/(2.25) with the complex Gaussian likelihood (4.32).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.estimation import GaussianLikelihood, Grid, GridFilter, Likelihood, as_leading
from trajopt.flows.rankine import RankineVortex, rankine_profile
from trajopt.flows.shear import LogShearFlow, log_profile

__all__ = ["SHEAR_PARAMETERS", "sheared_rankine_prediction", "sheared_rankine_flow", "SeparableShearLikelihood",
           "ShearFlowEstimator"]

#: the estimated parameters, in grid-axis order
SHEAR_PARAMETERS = ("W_ref", "h0", "r_max", "mu")

_UNIT_VORTEX = RankineVortex(r_max=1.0, v_max=1.0, mu=0.0)


def sheared_rankine_prediction(params: tuple[NDArray, ...], *, positions: ArrayLike, altitudes: ArrayLike,
                               h_ref: float = 1000.0) -> NDArray:
    """Predicted flow ``W_ref ln(z/h0)/ln(h_ref/h0) f_hor(r; r_max, μ)`` (4.3)–(4.4) on a grid.

    Parameters
    ----------
    params : (W_ref, h0, r_max, mu)
        Broadcastable parameter arrays (a grid's mesh).
    positions : array_like of complex, shape (K,)
        Vehicle positions (m); the unit-peak Rankine vortex (3.34) is centred at the origin.
    altitudes : array_like, shape (K,)
        Vehicle altitudes (m).

    Returns
    -------
    ndarray of complex, shape ``(K,) + points_shape``
    """
    w_ref, h0, r_max, mu = params
    z = as_leading(np.asarray(positions, dtype=complex), params)
    alt = as_leading(np.asarray(altitudes, dtype=float), params)
    return _UNIT_VORTEX.evaluate(z, r_max, 1.0, mu) * log_profile(alt, w_ref, h0, h_ref)


def sheared_rankine_flow(w_ref: float, h0: float, r_max: float, mu: float, h_ref: float = 1000.0) -> LogShearFlow:
    """The flow model (4.3)–(4.4) with a unit-peak Rankine vortex for given ``Ω``."""
    return LogShearFlow(w_ref=w_ref, h0=h0, h_ref=h_ref, horizontal=RankineVortex(r_max=r_max, v_max=1.0, mu=mu))


def _axes_of_open_mesh(params: tuple[NDArray, ...]) -> tuple[NDArray, ...] | None:
    """The 1-D axes of an open (``ij``-sparse) mesh of four parameters, or None if it is not one."""
    if len(params) != 4:
        return None
    axes = []
    for i, p in enumerate(params):
        p = np.asarray(p)
        if p.ndim != 4 or any(d != 1 for j, d in enumerate(p.shape) if j != i):
            return None
        axes.append(p.reshape(-1))
    return tuple(axes)


class SeparableShearLikelihood(Likelihood):
    """The Gaussian likelihood (4.32) of all vehicles' flow measurements, by separation of (4.3).

    Parameters
    ----------
    sigma_u, sigma_v : float
        Noise standard deviations of the real and imaginary flow components (m/s), > 0.
    h_ref : float
        Reference altitude of (4.4) (m).

    Notes
    -----
    The predicted flow of (4.3)–(4.4) at vehicle ``k`` factorises over the grid,
    ``f_k(Ω) = V_k(W_ref, h0) H_k(r_max, μ)`` with the real profile
    ``V_k = W_ref ln(z_k/h0)/ln(h_ref/h0)`` and the complex unit-peak Rankine flow
    ``H_k = i r_k g(|r_k|; r_max, 1, μ)`` (3.34). With ``Σ = diag(σ_u², σ_v²)``,

    ``log p = Σ_k [V_k (m_u,k H_u,k/σ_u² + m_v,k H_v,k/σ_v²) − ½ V_k² (H_u,k²/σ_u² + H_v,k²/σ_v²)] + const``,

    a sum over the vehicles of outer products of a ``(W_ref, h0)`` table and an ``(r_max, μ)``
    table: two matrix products instead of the flow evaluated at every grid point. The same
    log-likelihood up to the measurement-only constant (which the normalisation (2.22)
    removes); on a parameter set that is not an open 4-D mesh the dense prediction is used.
    """

    def __init__(self, sigma_u: float, sigma_v: float, h_ref: float = 1000.0) -> None:
        if not (sigma_u > 0 and sigma_v > 0):
            raise ProblemValueError("sigma", f"must be > 0, got {(sigma_u, sigma_v)}")
        self.sigma_u, self.sigma_v, self.h_ref = float(sigma_u), float(sigma_v), float(h_ref)

    def accumulate(self, out: NDArray, params: tuple[NDArray, ...], measurement: ArrayLike, /, *,
                   positions: ArrayLike, altitudes: ArrayLike) -> None:
        """Add ``log p(β̃ | Ω)`` (4.32) of the measurements ``β̃_k`` (complex, m/s) into ``out``."""
        m = np.atleast_1d(np.asarray(measurement, dtype=complex))
        r = np.atleast_1d(np.asarray(positions, dtype=complex))
        z = np.atleast_1d(np.asarray(altitudes, dtype=float))
        wu, wv = 1.0 / self.sigma_u**2, 1.0 / self.sigma_v**2
        axes = _axes_of_open_mesh(params)
        if axes is None:
            pred = sheared_rankine_prediction(params, positions=r, altitudes=z, h_ref=self.h_ref)
            d = pred - as_leading(m, params)
            out -= 0.5 * (wu * d.real**2 + wv * d.imag**2).sum(axis=0)
            return
        w_ref, h0, r_max, mu = axes
        vert = log_profile(z[:, None, None], w_ref[None, :, None], h0[None, None, :], self.h_ref)  # (K, W, h0)
        g, _ = rankine_profile(np.abs(r)[:, None, None], r_max[None, :, None], 1.0, mu[None, None, :])
        hor = 1j * r[:, None, None] * g  # (K, r_max, μ)
        k = r.size
        v = vert.reshape(k, -1)
        left = np.concatenate([v, v * v])  # (2K, W·h0)
        right = np.concatenate([(wu * m.real[:, None, None] * hor.real + wv * m.imag[:, None, None] * hor.imag),
                                -0.5 * (wu * hor.real**2 + wv * hor.imag**2)]).reshape(2 * k, -1)  # (2K, r_max·μ)
        # a small inner dimension: einsum's own loop (a threaded BLAS call costs more on a loaded machine)
        out += np.einsum("ki,kj->ij", left, right).reshape(out.shape)


@dataclass(frozen=True)
class ShearFlowEstimator:
    """A 4-D grid filter over ``Ω`` from a uniform prior.

    Parameters
    ----------
    bounds : dict
        ``{name: (low, high)}`` for each of :data:`SHEAR_PARAMETERS`.
    points : int
        Grid points per axis, ≥ 2.
    sigma : (σ_u, σ_v)
        Measurement noise standard deviations (m/s), > 0.
    h_ref : float
        Reference altitude of (4.4) (m).
    """

    bounds: dict
    points: int = 25
    sigma: tuple[float, float] = (2.0, 2.0)
    h_ref: float = 1000.0

    def __post_init__(self) -> None:
        missing = [p for p in SHEAR_PARAMETERS if p not in self.bounds]
        if missing:
            raise ProblemValueError("bounds", f"missing {', '.join(missing)}; need {', '.join(SHEAR_PARAMETERS)}")
        if not self.points >= 2:
            raise ProblemValueError("points", f"must be >= 2, got {self.points}")
        if not min(self.sigma) > 0:
            raise ProblemValueError("sigma", f"must be > 0, got {self.sigma}")
        if not self.bounds["h0"][0] > 0:
            raise ProblemValueError("bounds.h0", "roughness heights must be > 0")

    def filter(self) -> GridFilter:
        """A fresh filter with the uniform prior."""
        grid = Grid.from_bounds({p: tuple(self.bounds[p]) for p in SHEAR_PARAMETERS}, self.points)
        return GridFilter(grid)

    def likelihood(self) -> SeparableShearLikelihood:
        """The complex Gaussian likelihood (4.32), evaluated by separation (:class:`SeparableShearLikelihood`)."""
        return SeparableShearLikelihood(self.sigma[0], self.sigma[1], self.h_ref)

    def dense_likelihood(self) -> GaussianLikelihood:
        """The complex Gaussian likelihood (4.32) with the flow predicted at every grid point."""
        h_ref = self.h_ref

        def predict(params, *, positions, altitudes):
            return sheared_rankine_prediction(params, positions=positions, altitudes=altitudes, h_ref=h_ref)

        return GaussianLikelihood(predict, sigma=self.sigma[0], sigma_imag=self.sigma[1])

    def flow_of(self, estimate: dict) -> LogShearFlow:
        """The control model built from an estimate ``{W_ref, h0, r_max, mu}``."""
        return sheared_rankine_flow(estimate["W_ref"], estimate["h0"], estimate["r_max"], estimate["mu"], self.h_ref)
