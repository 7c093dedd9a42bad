"""The leader tracked from the follower's wing: truth, sensors and the grid filter, advanced together (§6.3, §6.5).

:class:`WakeSensingLoop` is the plant-and-estimator half of a closed loop. It holds

* the true wake state ``Ω = (y_L, z_L, Γ_L)``, moved exactly by the relative kinematics (6.9)
  under the follower's piecewise-constant commands ``u = (V_y, V_z)``
  (:func:`trajopt.vehicles.follower.relative_step`);
* the sensors: five noisy ``ΔC_p`` readings (6.6)–(6.7) of the lifting line and a noisy
  ``sgn z_L`` reading (6.8) (:func:`trajopt.wake.estimation.simulate_measurements`), taken at a
  fixed rate (5 Hz in §6.5);
* the grid Bayes filter over ``(y_L, z_L, Γ_L)`` (§6.3): at every sensor instant the motion
  update with the known commands (``Ψ = dt diag(−V_y, −V_z, 0)`` plus process noise), then the
  fused likelihood (6.10)–(6.12) (:func:`trajopt.wake.estimation.wake_filter_step`).

A guidance law only sees :meth:`WakeSensingLoop.estimate` (the MAP position, (2.23)) and hands
commands to :meth:`WakeSensingLoop.fly`; it never sees the truth. Everything the loop did is in
:meth:`WakeSensingLoop.history`.

Units: wingspans, seconds, wingspans/s for commands, wingspans × cruise speed for ``Γ_L``. The
lifting line takes ``V_z`` as a fraction of the cruise speed: ``velocity_scale = b / Q∞``
converts (:func:`trajopt.vehicles.follower.command_to_cruise_units`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.estimation import Grid, GridFilter, GridHistory
from trajopt.flows.lifting_line import LiftingLine, as_states
from trajopt.flows.wake import real_number
from trajopt.vehicles.follower import relative_step
from trajopt.wake.estimation import (
    GRID_NAMES,
    WakePressureLikelihood,
    altitude_sign_likelihood,
    check_wake_grid,
    simulate_measurements,
    wake_filter_step,
)

__all__ = ["WakeSensingLoop", "WakeTrackingHistory", "TIME_TOL"]

#: Two clock readings closer than this (s) are the same instant.
TIME_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class WakeTrackingHistory:
    """What a :class:`WakeSensingLoop` did, at its sensor instants and per flown piece.

    Attributes
    ----------
    times : ndarray, shape (K+1,)
        Sensor instants ``0, dt, 2 dt, ...`` (s); the filter was updated at each.
    truth : ndarray, shape (K+1, 3)
        True ``(y_L, z_L, Γ_L)`` at the instants.
    estimate : ndarray, shape (K+1, 3)
        MAP estimate (2.23) after each update.
    marginals : dict of str to ndarray, shape (K+1, n)
        1-D posterior marginals (masses) of ``y_L``, ``z_L``, ``Gamma_L`` after each update.
    axes : tuple of ndarray
        The filter grid's axes, in the order of ``GRID_NAMES``.
    spacing : ndarray, shape (3,)
        Grid spacing of each axis (a cell).
    piece_times : ndarray, shape (P+1,)
        Breakpoints of every command actually flown (s).
    piece_controls : ndarray, shape (P, 2)
        The command ``(V_y, V_z)`` on each piece, wingspans/s.
    """

    times: NDArray
    truth: NDArray
    estimate: NDArray
    marginals: dict[str, NDArray]
    axes: tuple[NDArray, ...]
    spacing: NDArray
    piece_times: NDArray
    piece_controls: NDArray

    @property
    def final_position(self) -> NDArray:
        """True ``(y_L, z_L)`` at the end, shape (2,)."""
        return self.truth[-1, :2].copy()

    @property
    def final_estimate(self) -> NDArray:
        """Estimated ``(y_L, z_L)`` at the end, shape (2,)."""
        return self.estimate[-1, :2].copy()

    def cell_errors(self) -> NDArray:
        """``|estimate − truth|`` in cells of the filter grid, shape (K+1, 3)."""
        return np.abs(self.estimate - self.truth) / self.spacing

    def control_effort(self, weight: ArrayLike | None = None) -> float:
        """``∫ uᵀ R u dt`` over everything flown (``R = I`` by default), wingspans²/s."""
        u = self.piece_controls
        r = np.eye(2) if weight is None else np.asarray(weight, dtype=float)
        return float(np.sum(np.diff(self.piece_times) * np.einsum("pi,ij,pj->p", u, r, u)))

    def mean_commands(self) -> NDArray:
        """Mean command over each sensor interval, shape (K, 2): ``∫u dt / dt``."""
        out = np.zeros((self.times.size - 1, 2))
        starts = self.piece_times[:-1]
        index = np.clip(np.searchsorted(self.times, starts + TIME_TOL, side="right") - 1, 0, out.shape[0] - 1)
        np.add.at(out, index, np.diff(self.piece_times)[:, None] * self.piece_controls)
        return out / np.diff(self.times)[:, None]


class WakeSensingLoop:
    """True leader, follower sensors and grid Bayes filter, advanced by the follower's commands.

    Parameters
    ----------
    line : LiftingLine
        The follower's wing and its sensors (the truth's measurement model and the filter's).
    truth : array_like, shape (3,)
        True initial ``(y_L, z_L, Γ_L)``; ``Γ_L > 0``.
    grid : Grid
        The filter's grid over ``("y_L", "z_L", "Gamma_L")``
        (:func:`trajopt.wake.estimation.wake_grid`), every axis uniformly spaced.
    pressure_noise_std : float
        ``Σ_p``: standard deviation of each ``ΔC_p`` reading, also the likelihood's (6.11) (> 0).
    sign_noise_std : float
        Standard deviation of the noise on the sign reading (>= 0; 0 is the noise-free (6.8)).
    sign_sigma : float
        ``σ_ζ`` of the sign likelihood (6.12) (> 0).
    process_noise_std : mapping of str to float, optional
        Standard deviation per grid axis of the motion model's noise over one sensor interval.
    rate : float
        Sensor and filter rate, Hz (> 0); 5 in §6.5.
    velocity_scale : float
        ``b / Q∞`` (s): a command in wingspans/s times this is a fraction of the cruise speed,
        the units of ``V_z`` in the lifting line (6.5) (> 0).
    seed : int
        Seed of the measurement noise.
    boundary : {"drop", "clamp"}
        Grid-edge handling of the filter's motion update.

    Raises
    ------
    ProblemValueError
        Naming the parameter: a bad truth (``truth``), grid, rate, noise or scale; a truth on a
        wake-vortex singularity is ``leader_position`` (from the first measurement).
    """

    def __init__(
        self,
        line: LiftingLine,
        truth: ArrayLike,
        grid: Grid,
        *,
        pressure_noise_std: float,
        sign_noise_std: float = 0.0,
        sign_sigma: float = 0.1,
        process_noise_std: Mapping[str, float] | None = None,
        rate: float = 5.0,
        velocity_scale: float = 1.0,
        seed: int = 0,
        boundary: str = "clamp",
    ) -> None:
        check_wake_grid(grid)
        for name in GRID_NAMES:
            if not grid.is_uniform(name):
                raise ProblemValueError("grid", f"the {name} axis must be uniformly spaced "
                                        "(the motion update shifts and blurs it)")
        om = as_states(truth, "truth")
        if om.shape != (3,):
            raise ProblemValueError("truth", f"expected one state (y_L, z_L, Gamma_L), got shape {om.shape}")
        if not om[2] > 0.0:
            raise ProblemValueError("truth", f"Gamma_L must be > 0 (a lifting leader), got {om[2]!r}")
        self.line = line
        self.grid = grid
        self.step = 1.0 / real_number(rate, "rate", low=0.0, low_open=True)
        self.velocity_scale = real_number(velocity_scale, "velocity_scale", low=0.0, low_open=True)
        self.pressure_noise_std = real_number(pressure_noise_std, "pressure_noise_std", low=0.0, low_open=True)
        self.sign_noise_std = real_number(sign_noise_std, "sign_noise_std", low=0.0)
        self.process_noise_std = dict(process_noise_std or {})
        if boundary not in ("drop", "clamp"):
            raise ProblemValueError("boundary", f"must be 'drop' or 'clamp', got {boundary!r}")
        self.boundary = boundary
        self._pressure = WakePressureLikelihood(line, grid, self.pressure_noise_std)
        self._sign = altitude_sign_likelihood(sigma=real_number(sign_sigma, "sign_sigma", low=0.0, low_open=True))
        self._rng = np.random.default_rng(seed)
        self._filter = GridFilter(grid)
        self._record = GridHistory(grid)
        self._truth = om.copy()
        self._truths: list[NDArray] = []
        self._pieces: list[tuple[float, float, NDArray]] = []
        self._instant = 0  # index of the last sensor instant
        self._moved = np.zeros(2)  # ∫ u dt since the last sensor instant
        self.time = 0.0
        self._measure(np.zeros(2), motion=False)

    # ------------------------------------------------------------------ what a guidance law sees
    def estimate(self) -> NDArray:
        """The filter's MAP estimate of ``(y_L, z_L)`` (2.23) after its latest update, shape (2,)."""
        est = self._filter.map_estimate()
        return np.array([est["y_L"], est["z_L"]])

    def fly(self, times: ArrayLike, controls: ArrayLike) -> NDArray:
        """Fly piecewise-constant commands from the loop's clock on, updating the filter on the way.

        Parameters
        ----------
        times : array_like, shape (M+1,)
            Breakpoints (s), increasing, starting at the loop's clock :attr:`time`.
        controls : array_like, shape (M, 2)
            ``(V_y, V_z)`` on each ``[times[m], times[m+1]]``, wingspans/s.

        Returns
        -------
        ndarray, shape (2,)
            The true ``(y_L, z_L)`` at ``times[-1]``.

        Notes
        -----
        Each piece is split at the sensor instants ``k dt``. The truth moves exactly by (6.9)
        over each part; at an instant the filter's motion update uses the mean command over the
        past interval (the exact displacement ``Ψ``) and the readings are taken with the
        command then in force as the follower's ``V_z`` in (6.5), known to the filter.
        """
        t = np.asarray(times, dtype=float).reshape(-1)
        u = np.asarray(controls, dtype=float).reshape(-1, 2)
        if t.size != u.shape[0] + 1 or not np.all(np.isfinite(t)) or not np.all(np.isfinite(u)):
            raise ProblemValueError("controls", "expected M finite commands for M + 1 finite breakpoints, "
                                    f"got {u.shape} and {t.shape}")
        if abs(t[0] - self.time) > TIME_TOL or np.any(np.diff(t) < 0.0):
            raise ProblemValueError("times",
                                    f"breakpoints must increase from the loop's clock {self.time:g} s, got {t[:3]}...")
        for a, b, command in zip(t[:-1], t[1:], u):
            self._fly_piece(float(a), float(b), command)
        return self._truth[:2].copy()

    def history(self) -> WakeTrackingHistory:
        """Everything recorded so far (copies)."""
        pieces = self._pieces
        piece_times = np.array([pieces[0][0]] + [p[1] for p in pieces]) if pieces else np.array([0.0])
        piece_controls = np.array([p[2] for p in pieces]) if pieces else np.zeros((0, 2))
        return WakeTrackingHistory(
            times=np.array(self._record.times),
            truth=np.array(self._truths),
            estimate=np.column_stack([self._record.estimates("map")[n] for n in GRID_NAMES]),
            marginals={n: self._record.marginal(n) for n in GRID_NAMES},
            axes=tuple(np.array(a) for a in self.grid.axes),
            spacing=np.array([self.grid.spacing(n) for n in GRID_NAMES], dtype=float),
            piece_times=piece_times,
            piece_controls=piece_controls,
        )

    @property
    def truth(self) -> NDArray:
        """The true state now, shape (3,) (for the runner's records, not for guidance)."""
        return self._truth.copy()

    # ------------------------------------------------------------------ internals
    def _fly_piece(self, a: float, b: float, command: NDArray) -> None:
        """Move the truth over ``[a, b]`` under ``command``, stopping at every sensor instant."""
        while b - a > TIME_TOL:
            instant = (self._instant + 1) * self.step
            end = min(b, instant)
            if end - a > TIME_TOL:
                self._truth = relative_step(self._truth, command, end - a)
                self._moved += (end - a) * command
                self._pieces.append((a, end, command.copy()))
            a = end
            self.time = end
            if abs(end - instant) <= TIME_TOL:
                self._instant += 1
                self.time = instant
                self._measure(command, motion=True)

    def _measure(self, command: NDArray, *, motion: bool) -> None:
        """Readings at the current truth, then one filter cycle (motion update first when ``motion``)."""
        v_z = float(command[1]) * self.velocity_scale
        dcp, zeta = simulate_measurements(
            self.line, self._truth, self._rng, noise_std=self.pressure_noise_std, sign_noise_std=self.sign_noise_std,
            v_z=v_z,
        )
        mean = self._moved / self.step
        wake_filter_step(
            self._filter, self._pressure, self._sign, dcp, zeta,
            u=mean if motion else None, dt=self.step if motion else None,
            process_noise_std=self.process_noise_std if motion else None, v_z=v_z, boundary=self.boundary,
        )
        self._moved = np.zeros(2)
        self._record.record(self._filter, self.time)
        self._truths.append(self._truth.copy())
