"""Grid Bayes estimation of the leader's wake parameters Ω = (y_L, z_L, Γ_L) (§6.3).

Pieces for :class:`trajopt.estimation.GridFilter` on a grid with axes
``("y_L", "z_L", "Gamma_L")`` (:func:`wake_grid`):

* :class:`WakePressureLikelihood` — the Gaussian ΔC_p likelihood (6.11), with the prediction
  tabulated once on the grid. Because ``ΔC_p = c₀(V_z) + Γ_L p(y_L, z_L)``
  (:mod:`trajopt.flows.lifting_line`), the table is ``p`` on the ``(y_L, z_L)`` nodes (one
  batched evaluation) times the ``Γ_L`` axis; the follower's ``V_z`` only shifts ``c₀``, which
  is subtracted from the measurement instead of recomputing the table.
* :func:`altitude_sign_likelihood` — the sign likelihood (6.12) of ζ = sgn(z_L) (6.8).
* :func:`wake_filter_step` — one filter cycle: the motion model ``N(ΨΩ; Σ_p)`` with
  ``Ψ = dt diag(−V_y, −V_z, 0)`` (shift and blur, :func:`trajopt.vehicles.follower.filter_shift`)
  followed by the fused measurement update (6.10).
* :func:`pressure_log_likelihood`, :func:`sign_log_likelihood` — the same log-densities as
  plain functions, and :func:`simulate_measurements` for synthetic sensor readings.

Units: wingspans, wingspans × cruise speed (Γ_L), wingspans/s (commands), seconds; ``v_z``
inputs of the pressure model are fractions of the cruise speed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.estimation import (
    Grid,
    GridFilter,
    Likelihood,
    PrecomputedGaussian,
    SignLikelihood,
)
from trajopt.flows.lifting_line import STATE_NAMES, LiftingLine, as_states
from trajopt.vehicles.follower import filter_shift

__all__ = [
    "GRID_NAMES",
    "wake_grid",
    "check_wake_grid",
    "pressure_table",
    "WakePressureLikelihood",
    "altitude_sign_likelihood",
    "pressure_log_likelihood",
    "sign_log_likelihood",
    "simulate_measurements",
    "wake_filter_step",
]

#: Axis names of a wake grid, in the order of Ω.
GRID_NAMES = STATE_NAMES


def wake_grid(
    y_bounds: Sequence[float] = (-2.0, 2.0),
    z_bounds: Sequence[float] = (-2.0, 2.0),
    gamma_bounds: Sequence[float] = (0.01, 0.1),
    counts: int | Sequence[int] = (81, 81, 19),
) -> Grid:
    """Uniform grid over ``(y_L, z_L, Γ_L)`` for the wake filter.

    Parameters
    ----------
    y_bounds, z_bounds : (float, float)
        Bounds of the leader position, wingspans.
    gamma_bounds : (float, float)
        Bounds of ``Γ_L``, wingspans × cruise speed; the lower bound must be > 0 (a lifting
        leader; the sign of the wake is what tells the two vortices apart).
    counts : int or (int, int, int)
        Nodes per axis (>= 2).

    Returns
    -------
    Grid
        Axes ``("y_L", "z_L", "Gamma_L")``.
    """
    try:
        lo = float(gamma_bounds[0])
    except (TypeError, ValueError, IndexError) as exc:
        raise ProblemTypeError("gamma_bounds", f"expected (lower, upper), got {gamma_bounds!r}") from exc
    if not lo > 0.0:
        raise ProblemValueError("gamma_bounds", f"the lower bound of Gamma_L must be > 0, got {gamma_bounds!r}")
    return Grid.from_bounds(dict(zip(GRID_NAMES, (y_bounds, z_bounds, gamma_bounds))), counts)


def check_wake_grid(grid: Grid) -> None:
    """Raise unless ``grid`` has the axes ``("y_L", "z_L", "Gamma_L")`` with ``Γ_L > 0``."""
    if not isinstance(grid, Grid):
        raise ProblemTypeError("grid", f"expected a trajopt.estimation.Grid, got {type(grid).__name__}")
    if grid.names != GRID_NAMES:
        raise ProblemValueError("grid", f"expected axes {GRID_NAMES}, got {grid.names}")
    if not np.all(grid.axes[2] > 0.0):
        raise ProblemValueError("grid.Gamma_L", "every Gamma_L node must be > 0")


def pressure_table(line: LiftingLine, grid: Grid) -> NDArray:
    """Wake part ``Γ_L p(y_L, z_L)`` of ``ΔC_p`` on every grid node, shape (S, n_y, n_z, n_Γ).

    Notes
    -----
    ``p`` (:meth:`LiftingLine.unit_pressure`) is evaluated once on the ``n_y × n_z`` position
    nodes as one batch; linearity in ``Γ_L`` gives the third axis by a product.
    """
    check_wake_grid(grid)
    y, z, g = grid.axes
    pos = np.stack(np.meshgrid(y, z, indexing="ij"), axis=-1)
    p = line.unit_pressure(pos)  # (n_y, n_z, S)
    return np.moveaxis(p, -1, 0)[..., None] * g


class WakePressureLikelihood(Likelihood):
    """The ΔC_p likelihood (6.11) tabulated on a wake grid.

    Parameters
    ----------
    line : LiftingLine
        The follower model.
    grid : Grid
        Wake grid (:func:`wake_grid`).
    sigma : float or array_like, shape (S,)
        ΔC_p noise standard deviation ``Σ_p`` (> 0), dimensionless.

    Notes
    -----
    ``log p = −½ Σ_k (ΔC_pk(Ω) − ΔC̃_pk)²/σ_k² + const`` (6.11) with the prediction
    ``c₀(V_z) + Γ_L p`` of every node. Observations take the follower's ``v_z`` (fraction of
    ``Q∞``) as an input: ``filt.update(lik, dcp, v_z=...)`` or ``lik.observe(dcp, v_z=...)``.
    Bound to ``grid``: updates on another grid are rejected.
    """

    def __init__(self, line: LiftingLine, grid: Grid, sigma: object) -> None:
        if not isinstance(line, LiftingLine):
            raise ProblemTypeError("line", f"expected a LiftingLine, got {type(line).__name__}")
        self.line = line
        self.grid = grid
        self.table = PrecomputedGaussian(pressure_table(line, grid), sigma, points_shape=grid.shape)

    @property
    def sigma(self) -> NDArray:
        """ΔC_p noise standard deviation(s)."""
        return self.table.sigma

    def accumulate(self, out: NDArray, params: tuple[NDArray, ...], measurement: object, /, **inputs: Any) -> None:
        unknown = set(inputs) - {"v_z"}
        if unknown:
            raise ProblemValueError("inputs", f"unknown input(s) {', '.join(sorted(unknown))}; accepted: v_z")
        m = np.asarray(measurement, dtype=float)
        if m.shape != (self.line.n_sensors,):
            raise ProblemValueError("measurement", f"expected {self.line.n_sensors} Delta C_p values, got shape {m.shape}")
        self.table.accumulate(out, params, m - self.line.pressure_offset(float(inputs.get("v_z", 0.0))))


def _z_of(params: tuple[NDArray, ...]) -> NDArray:
    """``z_L`` of the points (the second grid axis)."""
    return params[1]


def altitude_sign_likelihood(*, sigma: float | None = None, p_correct: float | None = None) -> SignLikelihood:
    """Likelihood (6.12) of the relative-altitude sign ζ̃ on a wake grid.

    Parameters
    ----------
    sigma : float, optional
        ``σ_ζ`` of (6.12): ``log p = −(sgn z_L − ζ̃)²/(2σ_ζ²) + const``.
    p_correct : float, optional
        Instead: the probability that the reading has the right sign.

    Returns
    -------
    trajopt.estimation.SignLikelihood
        Predicting ``z_L`` from the grid's second axis.
    """
    return SignLikelihood(_z_of, sigma=sigma, p_correct=p_correct)


def pressure_log_likelihood(prediction: ArrayLike, measurement: ArrayLike, sigma: ArrayLike) -> NDArray:
    """Log of the Gaussian density (6.11) with diagonal ``Σ_p = diag(σ²)``.

    Parameters
    ----------
    prediction : array_like, shape (..., S)
        ``ΔC_p(Ω)``.
    measurement : array_like, shape (S,)
        ``ΔC̃_p``.
    sigma : float or array_like, shape (S,)
        Noise standard deviations (> 0).

    Returns
    -------
    ndarray, shape (...)
        ``−½ Σ_k r_k²/σ_k² − Σ_k log σ_k − (S/2) log 2π`` with ``r = ΔC_p − ΔC̃_p``.
    """
    pred = np.asarray(prediction, dtype=float)
    s = np.broadcast_to(np.asarray(sigma, dtype=float), pred.shape[-1:])
    if not np.all(np.isfinite(s)) or np.any(s <= 0.0):
        raise ProblemValueError("sigma", f"must be finite and > 0, got {sigma!r}")
    r = (pred - np.asarray(measurement, dtype=float)) / s
    return -0.5 * np.sum(r * r, axis=-1) - np.sum(np.log(s)) - 0.5 * s.size * np.log(2.0 * np.pi)


def sign_log_likelihood(z_l: ArrayLike, measurement: float, sigma: float) -> NDArray:
    """Log of (6.12): ``−(sgn z_L − ζ̃)²/(2σ_ζ²) − log(√(2π) σ_ζ)``, shape of ``z_l``."""
    if not (np.isfinite(sigma) and sigma > 0.0):
        raise ProblemValueError("sigma", f"must be finite and > 0, got {sigma!r}")
    d = np.sign(np.asarray(z_l, dtype=float)) - float(measurement)
    return -0.5 * d * d / (sigma * sigma) - np.log(np.sqrt(2.0 * np.pi) * sigma)


def simulate_measurements(
    line: LiftingLine,
    omega: ArrayLike,
    rng: np.random.Generator,
    *,
    noise_std: float,
    sign_noise_std: float = 0.0,
    v_z: float = 0.0,
) -> tuple[NDArray, float]:
    """Noisy readings ``(ΔC̃_p (S,), ζ̃)`` of the true state ``Ω`` (§6.3 noise model).

    Parameters
    ----------
    line : LiftingLine
    omega : array_like, shape (3,)
        True ``(y_L, z_L, Γ_L)``.
    rng : numpy.random.Generator
    noise_std : float
        ``Σ_p``: ΔC_p noise standard deviation (>= 0).
    sign_noise_std : float
        ``σ_ζ`` of the sign reading (>= 0; 0 is the noise-free camera of (6.8)).
    v_z : float
        Follower velocity along ``b3``, fraction of ``Q∞``.
    """
    om = as_states(omega)
    if om.shape != (3,):
        raise ProblemValueError("omega", f"expected one state (3,), got shape {om.shape}")
    for name, val in (("noise_std", noise_std), ("sign_noise_std", sign_noise_std)):
        if not (np.isfinite(val) and val >= 0.0):
            raise ProblemValueError(name, f"must be finite and >= 0, got {val!r}")
    dcp = line.pressure_coefficients(om, v_z=v_z) + noise_std * rng.standard_normal(line.n_sensors)
    zeta = float(line.altitude_sign(om)) + sign_noise_std * float(rng.standard_normal())
    return dcp, zeta


def wake_filter_step(
    filt: GridFilter,
    pressure: WakePressureLikelihood,
    sign: SignLikelihood | None,
    dcp: ArrayLike,
    zeta: float | None = None,
    *,
    u: Sequence[float] | None = None,
    dt: float | None = None,
    process_noise_std: Mapping[str, float] | Sequence[float] | float | None = None,
    v_z: float = 0.0,
    boundary: str = "drop",
) -> GridFilter:
    """One cycle of the wake filter: motion update with known commands, then (6.10).

    Parameters
    ----------
    filt : GridFilter
        On a wake grid (the one ``pressure`` was built on).
    pressure : WakePressureLikelihood
    sign : SignLikelihood or None
        :func:`altitude_sign_likelihood`; None skips the sign reading.
    dcp : array_like, shape (S,)
        ΔC_p readings.
    zeta : float, optional
        Sign reading (needed with ``sign``).
    u : (V_y, V_z), optional
        Follower commands over the last ``dt`` s, wingspans/s; None: no motion update.
    dt : float, optional
        Time since the previous update, s (needed with ``u``).
    process_noise_std : mapping, sequence or float, optional
        ``Σ_p`` of the motion model, per axis, parameter units.
    v_z : float
        Follower velocity along ``b3`` now, fraction of ``Q∞`` (enters ``c₀`` of (6.5)).
    boundary : {"drop", "clamp"}
        Grid-edge handling of the motion update.

    Returns
    -------
    GridFilter
        ``filt``, updated in place.
    """
    if pressure.grid is not filt.grid:
        raise ProblemValueError("pressure", "the pressure likelihood was tabulated on a different grid than the filter's")
    if u is not None:
        if dt is None:
            raise ProblemValueError("dt", "a motion update with commands u needs the step dt")
        filt.motion_update(filter_shift(u, dt), noise_std=process_noise_std, boundary=boundary)
    elif process_noise_std is not None:
        filt.motion_update(None, noise_std=process_noise_std, boundary=boundary)
    obs = [pressure.observe(dcp, v_z=v_z)]
    if sign is not None:
        if zeta is None:
            raise ProblemValueError("zeta", "a sign likelihood needs the sign reading zeta")
        obs.append(sign.observe(zeta))
    return filt.update(obs)
