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
from trajopt.estimation import GaussianLikelihood, Grid, GridFilter, as_leading
from trajopt.flows.rankine import RankineVortex
from trajopt.flows.shear import LogShearFlow, log_profile

__all__ = ["SHEAR_PARAMETERS", "sheared_rankine_prediction", "sheared_rankine_flow", "ShearFlowEstimator"]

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

    def likelihood(self) -> GaussianLikelihood:
        """The complex Gaussian likelihood (4.32)."""
        h_ref = self.h_ref

        def predict(params, *, positions, altitudes):
            return sheared_rankine_prediction(params, positions=positions, altitudes=altitudes, h_ref=h_ref)

        return GaussianLikelihood(predict, sigma=self.sigma[0], sigma_imag=self.sigma[1])

    def flow_of(self, estimate: dict) -> LogShearFlow:
        """The control model built from an estimate ``{W_ref, h0, r_max, mu}``."""
        return sheared_rankine_flow(estimate["W_ref"], estimate["h0"], estimate["r_max"], estimate["mu"], self.h_ref)
