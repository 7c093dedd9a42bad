"""Batched fixed-step integration of closed-loop ensembles.

The state is a tuple of arrays that all share a leading batch axis (candidates ×
perturbations, flattened or not); the right-hand side is evaluated for the whole batch at once.
Each trajectory carries a status: a trajectory that produces a non-finite state, leaves the
flow's domain or stalls is flagged and frozen at its last valid state, never propagated.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from trajopt.errors import ProblemValueError

__all__ = ["TrajectoryStatus", "Simulation", "integrate", "rk4_step", "time_grid"]

State = tuple[NDArray, ...]


class TrajectoryStatus(IntEnum):
    """Per-trajectory outcome of a simulation.

    ``INFEASIBLE`` marks a trajectory that was not flown: the flow does not let the vehicle follow
    its prescribed course (Theorem 1, (3.35)).
    """

    OK = 0
    NONFINITE = 1
    LEFT_DOMAIN = 2
    STALLED = 3
    INFEASIBLE = 4


@dataclass(frozen=True)
class Simulation:
    """What :func:`integrate` returns.

    Attributes
    ----------
    t : ndarray, shape (K,)
        Time grid (stored steps only).
    states : tuple of ndarray or None
        Stored states, each of shape ``(K, B, ...)``; None when not stored.
    final : tuple of ndarray
        State at the last step (frozen states for flagged trajectories).
    outputs : ndarray or None
        ``observe`` values on the stored grid, shape ``(B, K, ...)``.
    status : ndarray of int, shape (B,)
        :class:`TrajectoryStatus` codes.
    flagged_at : ndarray, shape (B,)
        Time at which a trajectory was flagged (NaN where status is OK).
    """

    t: NDArray
    states: State | None
    final: State
    outputs: NDArray | None
    status: NDArray
    flagged_at: NDArray

    @property
    def ok(self) -> NDArray[np.bool_]:
        """Trajectories that completed with status OK."""
        return self.status == TrajectoryStatus.OK


def time_grid(t_final: float, dt: float) -> NDArray:
    """Uniform grid ``0, dt, ..., t_final``; ``t_final`` must be a multiple of ``dt``.

    Raises
    ------
    ProblemValueError
        If ``dt`` is not positive or does not divide ``t_final`` (to 1e-9 relative).
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ProblemValueError("dt", f"must be > 0, got {dt}")
    if not (np.isfinite(t_final) and t_final > 0):
        raise ProblemValueError("horizon", f"must be > 0, got {t_final}")
    n = round(t_final / dt)
    if n < 1 or abs(n * dt - t_final) > 1e-9 * max(1.0, t_final):
        raise ProblemValueError("dt", f"must divide the horizon {t_final} into whole steps, got {dt}")
    return np.linspace(0.0, n * dt, n + 1)


def rk4_step(rhs: Callable[[float, State], State], t: float, x: State, dt: float) -> State:
    """One classical Runge–Kutta step on a tuple state."""
    k1 = rhs(t, x)
    k2 = rhs(t + dt / 2, tuple(a + (dt / 2) * b for a, b in zip(x, k1)))
    k3 = rhs(t + dt / 2, tuple(a + (dt / 2) * b for a, b in zip(x, k2)))
    k4 = rhs(t + dt, tuple(a + dt * b for a, b in zip(x, k3)))
    return tuple(a + (dt / 6) * (p + 2 * q + 2 * r + s) for a, p, q, r, s in zip(x, k1, k2, k3, k4))


def _batch_finite(x: State) -> NDArray[np.bool_]:
    ok = None
    for a in x:
        f = np.isfinite(a).reshape(a.shape[0], -1).all(axis=1)
        ok = f if ok is None else ok & f
    return ok


def integrate(
    rhs: Callable[[float, State], State],
    x0: Sequence[NDArray],
    t_final: float,
    dt: float,
    *,
    method: str = "rk4",
    observe: Callable[[float, State], NDArray] | None = None,
    on_step: Callable[[int, float, State, NDArray], None] | None = None,
    monitor: Callable[[float, State], tuple[NDArray, NDArray]] | None = None,
    stall_time: float = np.inf,
    store: bool = False,
    store_every: int = 1,
    project: Callable[[State], State] | None = None,
) -> Simulation:
    """Integrate a batched closed loop with a fixed step.

    Parameters
    ----------
    rhs : callable ``(t, state) -> dstate``
        Right-hand side on tuples of arrays with a leading batch axis B.
    x0 : sequence of ndarray
        Initial state, each array of shape ``(B, ...)``.
    t_final, dt : float
        Horizon and step; ``dt`` must divide ``t_final``.
    method : {"rk4", "euler"}
        Integration scheme.
    observe : callable ``(t, state) -> (B, ...)``, optional
        Outputs recorded on the stored grid.
    on_step : callable ``(k, t, state, active)``, optional
        Called at every grid point ``k = 0..K`` (before flagging is applied at that point the
        state is the valid one); used to accumulate Gramian inner products without storing.
    monitor : callable ``(t, state) -> (codes, stalled)``, optional
        Per-trajectory status codes (0 = fine, else a :class:`TrajectoryStatus`) and a boolean
        "making no progress" flag; a trajectory stalled for ``stall_time`` is flagged STALLED.
    store, store_every : bool, int
        Keep every ``store_every``-th state.
    project : callable ``(state) -> state``, optional
        Applied after every step (e.g. a unit-vector heading renormalised).

    Returns
    -------
    Simulation

    Notes
    -----
    Fixed-step RK4 is fourth order for smooth right-hand sides; kinks in the model (turn-rate
    saturation, piecewise flow profiles) reduce the observed order, so the step is a problem
    setting to be checked by refinement.
    """
    if method not in ("rk4", "euler"):
        raise ProblemValueError("method", f"must be 'rk4' or 'euler', got {method!r}")
    t = time_grid(t_final, dt)
    x = tuple(np.array(a, copy=True) for a in x0)
    batch = x[0].shape[0]
    status = np.zeros(batch, dtype=np.int8)
    flagged_at = np.full(batch, np.nan)
    stalled_for = np.zeros(batch)
    keep = slice(None, None, store_every)
    t_store = t[keep]
    stored: list[State] = []
    outs: list[NDArray] = []

    def step(tk: float, xk: State) -> State:
        if method == "rk4":
            xn = rk4_step(rhs, tk, xk, dt)
        else:
            d = rhs(tk, xk)
            xn = tuple(a + dt * b for a, b in zip(xk, d))
        return xn if project is None else project(xn)

    def check(k: int, xk: State) -> None:
        bad = ~_batch_finite(xk) & (status == 0)
        codes = np.where(bad, int(TrajectoryStatus.NONFINITE), 0)
        if monitor is not None:
            with np.errstate(invalid="ignore"):
                mcodes, stalled = monitor(t[k], xk)
            codes = np.where((codes == 0) & (status == 0), mcodes, codes)
            stalled_for[:] = np.where(stalled, stalled_for + dt, 0.0)
            stall = (stalled_for >= stall_time) & (status == 0) & (codes == 0)
            codes = np.where(stall, int(TrajectoryStatus.STALLED), codes)
        new = (codes != 0) & (status == 0)
        if new.any():
            status[new] = codes[new]
            flagged_at[new] = t[k]

    check(0, x)
    for k in range(len(t)):
        active = status == 0
        if on_step is not None:
            on_step(k, t[k], x, active)
        if k % store_every == 0:
            if store:
                stored.append(tuple(a.copy() for a in x))
            if observe is not None:
                outs.append(np.asarray(observe(t[k], x)))
        if k == len(t) - 1:
            break
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            xn = step(t[k], x)
        check(k + 1, xn)
        frozen = status != 0
        # flagged trajectories keep their last valid state
        x = tuple(np.where(frozen.reshape((-1,) + (1,) * (a.ndim - 1)), a, b) for a, b in zip(x, xn))
    states = tuple(np.stack([s[i] for s in stored]) for i in range(len(x))) if store else None
    outputs = np.stack(outs, axis=1) if observe is not None else None
    return Simulation(t=t_store, states=states, final=x, outputs=outputs, status=status.astype(int),
                      flagged_at=flagged_at)
