"""Feasibility of speed-regulated trajectories in a shear flow: Theorem 5 (4.16) and Fig 4.3 maps.

A trajectory traversed at total horizontal speed ``s0`` is feasible under (4.5) in a moderate
flow (4.3) if at every point there is an altitude whose flow speed ``|f|`` closes the velocity
triangle ``s0 e^{iγ} = v0 e^{iθ} + f``: by the law of cosines

    ``|f| = s0 cos φ ± (v0² − s0² sin² φ)^{1/2}``,  ``φ = γ − arg f``               (4.16)

must be real, positive and below ``v0``, the altitude must be reachable, which for the log
profile (4.4) is ``z1 = h0 (h_ref/h0)^{|f| / (W_ref |f_hor|)}``, and ``B(x) ≠ 0`` there (4.12).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.shear import LogShearFlow
from trajopt.geometry import inner

__all__ = ["required_flow_speeds", "altitude_for_flow_speed", "PointFeasibility", "point_feasibility",
           "straight_feasibility", "circle_feasibility"]


def required_flow_speeds(s0: ArrayLike, phi: ArrayLike, v0: ArrayLike) -> tuple[NDArray, NDArray]:
    """Both roots of (4.16), NaN where they are complex.

    Parameters
    ----------
    s0 : array_like
        Desired total horizontal speed (m/s).
    phi : array_like
        Angle between the course and the flow, ``γ − arg f`` (rad).
    v0 : array_like
        Flow-relative speed (m/s).

    Returns
    -------
    (low, high) : arrays
        ``s0 cos φ ∓ (v0² − s0² sin² φ)^{1/2}``.
    """
    s0 = np.asarray(s0, dtype=float)
    disc = np.asarray(v0, dtype=float) ** 2 - (s0 * np.sin(phi)) ** 2
    root = np.sqrt(np.where(disc >= 0, disc, np.nan))
    c = s0 * np.cos(phi)
    return c - root, c + root


def altitude_for_flow_speed(speed: ArrayLike, horizontal_speed: ArrayLike, w_ref: float, h0: float,
                            h_ref: float) -> NDArray:
    """Altitude at which the log profile (4.4) gives flow speed ``speed``: (4.4) inverted.

    ``z1 = h0 exp(speed ln(h_ref/h0) / (w_ref |f_hor|))``; ``inf`` where ``|f_hor| = 0``.
    """
    hs = np.asarray(horizontal_speed, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        expo = np.asarray(speed, dtype=float) * np.log(h_ref / h0) / (w_ref * hs)
        return np.where(hs > 0, h0 * np.exp(expo), np.inf)


@dataclass(frozen=True)
class PointFeasibility:
    """Theorem 5 at sample points of a trajectory.

    Attributes
    ----------
    feasible : ndarray of bool
        A root of (4.16) is real, positive, below ``v0``, reachable in the altitude band, and
        ``B(x) ≠ 0`` (4.12) there (the speed responds to the climb rate).
    altitude : ndarray
        The lowest admissible altitude (m), NaN where infeasible.
    reason : str
        Why the first infeasible point fails (empty when all are feasible).
    """

    feasible: NDArray
    altitude: NDArray
    reason: str = ""


def point_feasibility(flow: LogShearFlow, r: ArrayLike, e_gamma: ArrayLike, s0: ArrayLike, v0: float,
                      altitude_band: tuple[float, float] | None = None) -> PointFeasibility:
    """Theorem 5 at horizontal points ``r`` travelled along ``e^{iγ}`` at speed ``s0``.

    Parameters
    ----------
    flow : LogShearFlow
        Separable shear flow (4.3)–(4.4); its horizontal part sets the flow direction.
    r : array_like of complex
        Points on the trajectory (m).
    e_gamma : array_like of complex
        Unit course directions at those points.
    s0 : array_like
        Desired speeds (m/s), > 0.
    v0 : float
        Flow-relative speed (m/s), > 0.
    altitude_band : (low, high), optional
        Admissible altitudes (m); default ``(h0, inf)``.
    """
    if not v0 > 0:
        raise ProblemValueError("v0", f"must be > 0, got {v0}")
    if np.any(~(np.asarray(s0, dtype=float) > 0)):
        raise ProblemValueError("s0", "desired speeds must be > 0")
    lo, hi = (flow.h0, np.inf) if altitude_band is None else altitude_band
    if not lo >= flow.h0:
        raise ProblemValueError("altitude_band", f"must lie above h0 = {flow.h0} m, got low = {lo}")
    r = np.asarray(r, dtype=complex)
    f_hor = flow.horizontal.velocity(r)
    hs = np.abs(f_hor)
    phi = np.angle(np.asarray(e_gamma, dtype=complex)) - np.angle(f_hor)
    e = np.asarray(e_gamma, dtype=complex)
    unit = np.where(hs > 0, f_hor / np.where(hs > 0, hs, 1.0), 0.0)
    s0a = np.asarray(s0, dtype=float)
    best = np.full(np.broadcast_shapes(r.shape, np.shape(s0)), np.nan)
    for root in required_flow_speeds(s0, phi, v0):
        alt = altitude_for_flow_speed(root, hs, flow.w_ref, flow.h0, flow.h_ref)
        with np.errstate(invalid="ignore", divide="ignore"):
            # B(x) of (4.12) at that altitude: f = |f| û, ∂f/∂z1 = W_ref |f_hor| û / (z1 ln(h_ref/h0))
            fz = flow.w_ref * hs / (alt * np.log(flow.h_ref / flow.h0)) * unit
            f = root * unit
            b = inner(fz, e) - inner(f, 1j * e) * inner(fz, 1j * e) / (s0a - inner(f, e))
        ok = np.isfinite(root) & (root > 0) & (root < v0) & (alt > lo) & (alt <= hi) & (np.abs(b) > 1e-12)
        best = np.where(ok & ~(best <= alt), alt, best)
    feasible = np.isfinite(best)
    reason = ""
    if not np.all(feasible):
        reason = ("Theorem 5: no altitude gives a flow speed |f| of (4.16) that is real, positive, below "
                  f"v0 = {v0:g} m/s and within altitudes ({lo:g}, {hi:g}] m with B != 0 (4.12) at "
                  f"{int((~feasible).sum())} of {feasible.size} points")
    return PointFeasibility(feasible=feasible, altitude=best, reason=reason)


def straight_feasibility(flow: LogShearFlow, s0: ArrayLike, gamma0: ArrayLike, v0: float,
                         altitude_band: tuple[float, float] | None = None, at: complex = 0j) -> PointFeasibility:
    """Fig 4.3(a): straight trajectories of course ``γ0`` and speed ``s0`` (broadcast), flow at ``at``.

    In a uniform horizontal flow a straight line is feasible wherever its one point is.
    """
    g = np.asarray(gamma0, dtype=float)
    return point_feasibility(flow, np.full(np.broadcast_shapes(g.shape, np.shape(s0)), at), np.exp(1j * g), s0, v0,
                             altitude_band)


def circle_feasibility(flow: LogShearFlow, centers: ArrayLike, radius: float, s0: float, v0: float,
                       direction: int = 1, samples: int = 90,
                       altitude_band: tuple[float, float] | None = None) -> NDArray:
    """Fig 4.3(c): whether the circle about each centre is feasible at constant speed ``s0``.

    Parameters
    ----------
    centers : array_like of complex, shape C
        Circle centres (m).
    radius : float
        ``|ω0|⁻¹`` (m), > 0.
    samples : int
        Points checked per circle.

    Returns
    -------
    ndarray of bool, shape C
    """
    if not radius > 0:
        raise ProblemValueError("radius", f"must be > 0, got {radius}")
    c = np.asarray(centers, dtype=complex)[..., None]
    ang = np.linspace(0.0, 2 * np.pi, samples, endpoint=False)
    pts = c + radius * np.exp(1j * ang)
    e = direction * 1j * np.exp(1j * ang) * np.ones_like(c)
    return point_feasibility(flow, pts, e, s0, v0, altitude_band).feasible.all(axis=-1)
