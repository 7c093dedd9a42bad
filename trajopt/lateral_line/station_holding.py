"""Station-holding behind an obstacle: the cross-stream law (7.30) and the ultimate bounds of §7.4.

With the estimate modelled as ``ŷ_obs = y_obs + ψ``, ``|ψ| <= ζ``, the law
``u_1 = K_s ŷ_obs`` gives ``ẏ_obs = −K_s (y_obs + ψ)`` (7.31). The Lyapunov function
``V = y_obs²/2`` has ``V̇ <= −K_s |y_obs| (|y_obs| − ζ)``, so ``y_obs`` is uniformly ultimately
bounded; the same argument covers the rheotaxis loop (7.29).
"""

from __future__ import annotations

import math

import numpy as np

from trajopt.errors import ProblemValueError

__all__ = ["station_holding_velocity", "ultimate_bound", "discrete_bound", "bound_ratio"]


def station_holding_velocity(y_obs_hat: float, gain: float) -> float:
    """Cross-stream velocity command of (7.30), ``u_1 = K_s ŷ_obs``.

    Parameters
    ----------
    y_obs_hat : float
        Estimated cross-stream position of the obstacle relative to the foil, cm.
    gain : float
        ``K_s > 0``, 1/s.

    Returns
    -------
    float
        ``u_1``, cm/s (the foil moves toward the obstacle's side).
    """
    if not (math.isfinite(gain) and gain > 0):
        raise ProblemValueError("gain", f"must be > 0 (1/s), got {gain}")
    return gain * float(y_obs_hat)


def ultimate_bound(zeta: float, gain: float) -> float:
    """Ultimate bound on the tracking error of (7.29)/(7.31) for ``|ψ| <= ζ``.

    Notes
    -----
    The perturbation enters (7.29) and (7.31) multiplied by the gain, so ``V̇ < 0`` whenever
    ``|e| > ζ``: the bound is ``ζ``. The text writes ``ζ/K``; the two agree at ``K = 1`` (the
    gain of Figs 7.9–7.10). This returns the larger of the two, ``ζ · max(1, 1/K)``, so a check
    against it is never tighter than either statement.
    """
    if not (math.isfinite(gain) and gain > 0):
        raise ProblemValueError("gain", f"must be > 0 (1/s), got {gain}")
    if not (math.isfinite(zeta) and zeta >= 0):
        raise ProblemValueError("zeta", f"must be finite and >= 0, got {zeta}")
    return float(zeta) * max(1.0, 1.0 / gain)


def discrete_bound(zeta: float, gain: float, dt: float, e0: float, steps: int) -> float:
    """Bound on ``|e_k|`` of the first-order discretisation ``e_{k+1} = (1 − K dt) e_k − K dt ψ_k``.

    Parameters
    ----------
    zeta : float
        ``max |ψ|`` over the steps considered.
    gain, dt : float
        ``K`` (1/s) and the step (s), with ``0 < K dt <= 1``.
    e0 : float
        Error at the first step considered.
    steps : int
        Steps since then.

    Returns
    -------
    float
        ``|1 − K dt|^k |e0| + ζ (1 − |1 − K dt|^k)``: the decayed initial error plus the
        geometric sum of the perturbations, which tends to ``ζ`` (:func:`ultimate_bound` at K = 1).
    """
    r = 1.0 - gain * dt
    if not 0.0 <= r < 1.0:
        raise ProblemValueError("dt", f"need 0 < K dt <= 1 for the first-order loop, got K dt = {gain * dt}")
    decay = r ** int(steps)
    return decay * abs(float(e0)) + float(zeta) * (1.0 - decay)


def bound_ratio(trace, target: float, gain: float, transient: float) -> tuple[float, float, float]:
    """How one station-holding run sits inside its bounds after ``transient``.

    Parameters
    ----------
    trace : a loop trace with ``t``, ``q``, ``dt``, ``final_q`` and ``estimate_error`` (s, cm)
    target : float
        The station, cm.
    gain : float
        The feedback gain K, 1/s.
    transient : float
        Start of the steady state, s.

    Returns
    -------
    (float, float, float)
        ``max_k |e_k| / bound_k`` against :func:`discrete_bound`, the filter error bound
        ``ζ = max |ψ|`` after the transient, and ``|e_final|`` over :func:`ultimate_bound`.
    """
    e = np.abs(trace.q - target)
    w = np.flatnonzero(trace.t >= transient)
    zeta = float(np.max(np.abs(trace.estimate_error[w])))
    k0 = int(w[0])
    bounds = np.array([discrete_bound(zeta, gain, trace.dt, e[k0], k - k0) for k in w])
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(bounds > 0, e[w] / bounds, np.where(e[w] > 0, np.inf, 0.0))
    e_final = abs(trace.final_q - target)
    ub = ultimate_bound(zeta, gain)
    final = e_final / ub if ub > 0 else (0.0 if e_final == 0 else np.inf)
    return float(np.max(ratio)), zeta, float(final)
