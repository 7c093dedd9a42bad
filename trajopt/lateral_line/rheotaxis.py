"""Rheotaxis: the angle-of-attack law (7.28) closed through the grid Bayesian filter (§7.4.1).

A streamlined body with a lateral line sits in a uniform flow (7.2) of speed ``U`` at angle of
attack ``α``, its cross-stream position held fixed (``u_1 = 0``). Every step of length ``dt``:

1. the lateral line measures ``β`` (7.14) at the true ``(U, α)``, plus white noise;
2. the grid filter fuses the measurements (7.26) and its mode gives ``α̂`` (2.23);
3. the body turns at ``u_2 = K_α (α_des − α̂)`` (7.28), so that the true angle moves by
   ``u_2 dt`` — the first-order discretisation of (7.29) with ``ψ = α̂ − α``;
4. the filter's motion update shifts ``α`` by the same ``u_2 dt`` and blurs with process noise
   (the motion matrix ``Ψ = Δt diag(0, u_2)`` and ``Σ_p`` of §7.4.1).

The functions take built objects (a :class:`~trajopt.lateral_line.LateralLine`, the true
:class:`~trajopt.flows.foil.FoilUniformFlow`, a :class:`~trajopt.estimation.GridFilter`) and
return the traces; judging them is the caller's business.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.estimation import Grid, GridFilter, PrecomputedGaussian

if TYPE_CHECKING:
    from trajopt.flows.foil import FoilUniformFlow
    from trajopt.lateral_line import LateralLine

__all__ = ["rheotaxis_rate", "lateral_line_likelihood", "simulate_rheotaxis", "RheotaxisTrace"]


def rheotaxis_rate(alpha_hat: float, alpha_des: float, gain: float) -> float:
    """The turn rate of the proportional law (7.28), ``u_2 = K_α (α_des − α̂)``.

    Parameters
    ----------
    alpha_hat : float
        Estimated angle of attack (any angle unit).
    alpha_des : float
        Desired angle of attack, same unit (0 for rheotaxis).
    gain : float
        ``K_α > 0``, 1/s.

    Returns
    -------
    float
        ``u_2``, the angle unit per second.
    """
    return gain * (alpha_des - alpha_hat)


@dataclass(frozen=True)
class RheotaxisTrace:
    """The closed loop, one entry per measurement step.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Time of each measurement, s.
    alpha_deg : ndarray, shape (T,)
        True angle of attack when measured, degrees.
    alpha_hat_deg : ndarray, shape (T,)
        The filter's mode after fusing that measurement, degrees.
    alpha_std_deg : ndarray, shape (T,)
        The posterior standard deviation of ``α`` after fusing it, degrees.
    U_hat : ndarray, shape (T,)
        The filter's mode of the speed, m/s.
    rate_deg_s : ndarray, shape (T,)
        The commanded turn rate ``u_2`` (7.28), degrees per second.
    alpha_marginals : ndarray, shape (T, n_α)
        Marginal posterior of ``α`` after each update (Fig 7.9c).
    U_marginals : ndarray, shape (T, n_U)
        Marginal posterior of ``U`` after each update (Fig 7.9d).
    final_alpha_deg : float
        The true angle after the last turn, degrees.
    U : float
        The true speed, m/s.
    alpha_des_deg, gain, dt : float
        The law's set point (degrees), gain ``K_α`` (1/s) and the step (s).
    """

    t: NDArray
    alpha_deg: NDArray
    alpha_hat_deg: NDArray
    alpha_std_deg: NDArray
    U_hat: NDArray
    rate_deg_s: NDArray
    alpha_marginals: NDArray
    U_marginals: NDArray
    final_alpha_deg: float
    U: float
    alpha_des_deg: float
    gain: float
    dt: float

    @property
    def estimate_error_deg(self) -> NDArray:
        """``ψ = α̂ − α`` of (7.29) at every step, degrees."""
        return self.alpha_hat_deg - self.alpha_deg


def _true_theta(U: float, alpha_deg: float) -> NDArray:
    return np.array([U, np.deg2rad(alpha_deg)])


def _grid_theta(grid: Grid, speed_axis: str, alpha_axis: str) -> NDArray:
    """``(U, α rad)`` at every grid node, shape ``grid.shape + (2,)``, in the grid's axis order."""
    mesh = grid.mesh
    u = mesh[grid.axis_index(speed_axis, "speed_axis")]
    a = mesh[grid.axis_index(alpha_axis, "alpha_axis")]
    return np.stack(np.broadcast_arrays(u, np.deg2rad(a)), axis=-1)


def lateral_line_likelihood(line: LateralLine, flow: FoilUniformFlow, grid: Grid, measurement_std: ArrayLike, *, speed_axis: str = "U",
                            alpha_axis: str = "alpha_deg") -> PrecomputedGaussian:
    """The Gaussian likelihood (7.24)–(7.25) of a lateral line's measurements, tabulated on a grid.

    Parameters
    ----------
    line : LateralLine
        Its measurement vector (7.14) is predicted at every node.
    flow : FoilUniformFlow
        The flow model (7.2) whose parameters the grid spans.
    grid : Grid
        Axes ``speed_axis`` (m/s) and ``alpha_axis`` (degrees).
    measurement_std : float or array_like, shape (M,)
        Noise standard deviation of each measurement (real and imaginary parts alike).

    Returns
    -------
    PrecomputedGaussian
    """
    pred = np.moveaxis(line.measurements(flow, _grid_theta(grid, speed_axis, alpha_axis)), -1, 0)
    return PrecomputedGaussian(pred, measurement_std, points_shape=grid.shape)


def _noise(rng: np.random.Generator, std: NDArray, complex_valued: bool) -> NDArray:
    e = rng.normal(0.0, std)
    return e + 1j * rng.normal(0.0, std) if complex_valued else e


def _check_loop(steps: int, dt: float, gain: float, std: NDArray, m: int) -> None:
    if int(steps) < 1:
        raise ProblemValueError("steps", f"must be >= 1, got {steps}")
    if not (np.isfinite(dt) and dt > 0):
        raise ProblemValueError("dt", f"must be > 0 s, got {dt}")
    if not (np.isfinite(gain) and gain > 0):
        raise ProblemValueError("gain", f"must be > 0 (1/s), got {gain}")
    if std.shape != (m,) or not np.all(np.isfinite(std) & (std > 0)):
        raise ProblemValueError("measurement_std", f"need {m} standard deviations > 0, got {std.tolist()}")


def simulate_rheotaxis(
    line: LateralLine,
    flow: FoilUniformFlow,
    filt: GridFilter,
    *,
    steps: int,
    dt: float,
    gain: float,
    measurement_std: ArrayLike,
    process_std: Mapping[str, float],
    rng: np.random.Generator,
    alpha_des_deg: float = 0.0,
    speed_axis: str = "U",
    alpha_axis: str = "alpha_deg",
) -> RheotaxisTrace:
    """Run the rheotaxis loop (7.28)–(7.29) with the grid filter in the loop (module notes).

    Parameters
    ----------
    line : LateralLine
        The sensors; the loop measures its full vector ``β`` (7.14).
    flow : FoilUniformFlow
        The true flow at the start: its ``U`` is held, its ``alpha`` is the initial orientation.
    filt : GridFilter
        Holds the prior on a grid with axes ``speed_axis`` (m/s) and ``alpha_axis`` (degrees);
        updated in place.
    steps : int
        Measurement steps.
    dt : float
        Step, s.
    gain : float
        ``K_α`` of (7.28), 1/s.
    measurement_std : float or array_like, shape (M,)
        White-noise standard deviation of each measurement (the same value in the likelihood).
    process_std : mapping of axis name to float
        Process-noise standard deviation per step, in the axis's units (``sqrt(Σ_p dt)``).
    rng : numpy.random.Generator
        Draws the measurement noise.
    alpha_des_deg : float
        Set point of (7.28), degrees (0: rheotaxis).

    Returns
    -------
    RheotaxisTrace
    """
    m = line.n_flow + line.n_differences
    std = np.asarray(measurement_std, dtype=float)
    std = np.full(m, float(std)) if std.ndim == 0 else std
    _check_loop(steps, dt, gain, std, m)
    lik = lateral_line_likelihood(line, flow, filt.grid, std, speed_axis=speed_axis, alpha_axis=alpha_axis)
    complex_valued = np.iscomplexobj(lik.prediction)
    U, alpha = float(flow.U), float(np.rad2deg(flow.alpha))
    rows: dict[str, list] = {k: [] for k in ("alpha", "hat", "std", "U_hat", "rate", "ma", "mu")}
    for _ in range(int(steps)):
        beta = line.measurements(flow, _true_theta(U, alpha)) + _noise(rng, std, complex_valued)
        filt.update(lik, beta)  # (7.26)
        est, marg = filt.map_estimate(), filt.marginals()
        rate = rheotaxis_rate(est[alpha_axis], alpha_des_deg, gain)  # (7.28)
        step = {"alpha": alpha, "hat": est[alpha_axis], "std": filt.std()[alpha_axis], "U_hat": est[speed_axis],
                "rate": rate, "ma": marg[alpha_axis], "mu": marg[speed_axis]}
        for key, value in step.items():
            rows[key].append(value)
        alpha = alpha + rate * dt  # (7.29), first order
        filt.motion_update({alpha_axis: rate * dt}, noise_std=dict(process_std), boundary="clamp")
    return RheotaxisTrace(t=dt * np.arange(int(steps)), alpha_deg=np.array(rows["alpha"]),
                          alpha_hat_deg=np.array(rows["hat"]), alpha_std_deg=np.array(rows["std"]),
                          U_hat=np.array(rows["U_hat"]), rate_deg_s=np.array(rows["rate"]),
                          alpha_marginals=np.array(rows["ma"]), U_marginals=np.array(rows["mu"]),
                          final_alpha_deg=float(alpha), U=U, alpha_des_deg=float(alpha_des_deg), gain=float(gain),
                          dt=float(dt))
