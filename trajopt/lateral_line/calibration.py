"""Bootstrapping the flow sensors' calibration from the pressure sensors (§7.5.3–7.5.4).

* :func:`pressure_pair_difference` — ``ΔP_ij = P(z_i) − P(z_j)`` (7.13) of one pair of flush
  pressure sensors in the uniform flow (7.2), kPa;
* :func:`zero_difference_angle` — the angle of attack at which a pair's difference vanishes in
  the model: the set point the pressure-differencing law (7.35) steers to;
* :func:`differencing_rate` — the law (7.35), ``u_2 = −K_p ΔP_ij``;
* :func:`affine_fit` — the least-squares fit (7.34) of ``a χ + b`` to the reference squared normal
  flows of one sensor.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.foil import FoilUniformFlow, JoukowskiFoil
from trajopt.lateral_line.sensors import KPA_PER_PA

__all__ = ["pressure_pair_difference", "zero_difference_angle", "differencing_rate", "affine_fit"]


def pressure_pair_difference(foil: JoukowskiFoil, pair_deg: tuple[float, float], U: ArrayLike, alpha_deg: ArrayLike,
                             rho: float = 1000.0) -> NDArray[np.float64]:
    """``ΔP = P(z_i) − P(z_j)`` (7.13), kPa, for the flush sensors at polar angles ``pair_deg``.

    ``U`` (m/s) and ``alpha_deg`` broadcast against each other.
    """
    u, a = np.broadcast_arrays(np.asarray(U, dtype=float), np.asarray(alpha_deg, dtype=float))
    z = foil.surface_point(np.asarray(pair_deg, dtype=float))
    th = np.stack([u, np.deg2rad(a)], axis=-1)
    f = FoilUniformFlow(foil=foil).velocity(np.broadcast_to(z, u.shape + (2,)), th)
    p = -0.5 * rho * KPA_PER_PA * np.abs(f) ** 2
    return p[..., 0] - p[..., 1]


def zero_difference_angle(foil: JoukowskiFoil, pair_deg: tuple[float, float], *, U: float = 0.2,
                          bracket_deg: tuple[float, float] = (-15.0, 15.0), rho: float = 1000.0) -> float:
    """The angle of attack (degrees) in the bracket at which the pair's ΔP vanishes (Brent's method).

    ΔP scales with U², so the angle does not depend on ``U``.
    """
    from scipy.optimize import brentq

    g = lambda a: float(pressure_pair_difference(foil, pair_deg, U, a, rho))  # noqa: E731
    lo, hi = bracket_deg
    if g(lo) * g(hi) > 0:
        raise ProblemValueError("pair_deg", f"ΔP of the pair {pair_deg} does not change sign on {bracket_deg} degrees")
    return float(brentq(g, lo, hi, xtol=1e-10))


def differencing_rate(delta_p: float, gain: float) -> float:
    """The pressure-differencing law (7.35), ``u_2 = −K_p ΔP_ij`` (degrees/s for K_p in degrees/(s·kPa))."""
    if not (np.isfinite(gain) and gain > 0):
        raise ProblemValueError("gain", f"must be > 0, got {gain}")
    return -gain * float(delta_p)


def affine_fit(chi: ArrayLike, reference: ArrayLike) -> tuple[float, float]:
    """``(a, b)`` minimising ``Σ_j (a χ_j + b − r_j)²`` — (7.34) in least squares.

    Parameters
    ----------
    chi : array_like, shape (M,)
        The sensor's outputs at the M flow conditions.
    reference : array_like, shape (M,)
        The model's squared normal flow ``|f_n|²`` at the estimated conditions, (m/s)².
    """
    x = np.asarray(chi, dtype=float).ravel()
    r = np.asarray(reference, dtype=float).ravel()
    if x.shape != r.shape or x.size < 2 or np.ptp(x) == 0:
        raise ProblemValueError("chi", "need two or more distinct outputs, one reference each")
    (a, b), *_ = np.linalg.lstsq(np.stack([x, np.ones_like(x)], axis=1), r, rcond=None)
    return float(a), float(b)
