"""One controlled coordinate closed through a grid Bayesian filter (rheotaxis (7.28), station-holding (7.30)).

Both behaviours of §7.4 have the same shape: a scalar ``q`` (the angle of attack α for rheotaxis,
the obstacle's cross-stream offset ``y_obs`` for station-holding) is estimated by the grid filter
(2.22) from the lateral line's measurements and steered by a proportional law on the estimate.
Every step of length ``dt``:

1. the truth is measured at the current ``q`` (``measure(q)``), plus white noise of std ``σ``;
2. the filter fuses the measurement vector (7.26); its mode gives ``q̂`` (2.23);
3. the law gives the command ``u = law(q̂)``, which the gantry (7.11) executes (clipped to its
   limits), moving ``q`` by ``sign · u · dt`` (``sign = +1`` for α̇ = u_2, ``−1`` for
   ``ẏ_obs = −u_1`` (7.16));
4. the filter's motion update shifts its ``q`` axis by the same amount and blurs with the
   process noise (the motion matrix ``Ψ = Δt diag(0, u)`` of §7.4).

The truth and the filter's model are separate objects, so the loop runs with model error.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.estimation import GridFilter, Likelihood
from trajopt.estimation.matrix_filter import MatrixGridFilter
from trajopt.vehicles.foil_gantry import FoilGantry

__all__ = ["LoopTrace", "run_estimation_loop", "run_matrix_loop"]


@dataclass(frozen=True)
class LoopTrace:
    """The closed loop, one entry per measurement step.

    Attributes
    ----------
    t : ndarray, shape (T,)
        Time of each measurement, s.
    q : ndarray, shape (T,)
        True controlled coordinate when measured.
    estimate : dict of str to ndarray (T,)
        The filter's mode of every grid axis after fusing that measurement.
    std : dict of str to ndarray (T,)
        Posterior standard deviation of every axis after fusing it.
    command : ndarray, shape (T,)
        The executed command ``u``.
    marginals : dict of str to ndarray (T, n_axis)
        Marginal posterior masses of every axis after each update.
    final_q : float
        ``q`` after the last move.
    axis : str
        The grid axis of ``q``.
    dt : float
        Step, s.
    """

    t: NDArray
    q: NDArray
    estimate: dict
    std: dict
    command: NDArray
    marginals: dict
    final_q: float
    axis: str
    dt: float

    @property
    def estimate_error(self) -> NDArray:
        """``ψ = q̂ − q`` at every step (the perturbation of (7.29)/(7.31))."""
        return self.estimate[self.axis] - self.q


def run_estimation_loop(
    measure: Callable[[float], NDArray],
    likelihood: Likelihood,
    filt: GridFilter,
    *,
    axis: str,
    q0: float,
    law: Callable[[float], float],
    sign: float,
    steps: int,
    dt: float,
    measurement_std: ArrayLike,
    process_std: Mapping[str, float],
    rng: np.random.Generator,
    gantry: FoilGantry | None = None,
    command_axis: int = 1,
    boundary: str = "clamp",
) -> LoopTrace:
    """Run the loop of the module notes.

    Parameters
    ----------
    measure : callable ``q -> ndarray (M,)``
        Noise-free truth measurements (7.14) at the controlled coordinate ``q``.
    likelihood : Likelihood
        The filter's measurement model on its grid (e.g. a :class:`~trajopt.estimation.PrecomputedGaussian`).
    filt : GridFilter
        Holds the prior; updated in place.
    axis : str
        Grid axis of ``q``.
    q0 : float
        Initial ``q``.
    law : callable ``q̂ -> u``
        The feedback law ((7.28) or (7.30)).
    sign : {+1, −1}
        ``q`` moves by ``sign · u · dt``.
    steps : int
    dt : float
        s.
    measurement_std : float or array_like (M,)
        Truth noise std per measurement.
    process_std : mapping of axis name to float
        Process-noise std per step in the axis's units (``sqrt(Σ_p dt)``).
    rng : numpy.random.Generator
    gantry : FoilGantry, optional
        Actuator limits (default: none).
    command_axis : {0, 1}
        Which gantry input ``u`` is: 0 for ``u_1`` (cm/s), 1 for ``u_2`` (degrees/s).
    boundary : {"clamp", "drop"}
        What the motion update does with mass pushed or blurred past the grid's edge
        (:meth:`GridFilter.motion_update`).

    Returns
    -------
    LoopTrace
    """
    if int(steps) < 1:
        raise ProblemValueError("steps", f"must be >= 1, got {steps}")
    if not (np.isfinite(dt) and dt > 0):
        raise ProblemValueError("dt", f"must be > 0 s, got {dt}")
    if sign not in (1, -1, 1.0, -1.0):
        raise ProblemValueError("sign", f"must be +1 or -1, got {sign}")
    filt.grid.axis_index(axis, "axis")
    gantry = FoilGantry() if gantry is None else gantry
    m0 = np.asarray(measure(float(q0)))
    std = np.broadcast_to(np.asarray(measurement_std, dtype=float), m0.shape)
    names = filt.grid.names
    n = int(steps)
    qs = np.empty(n)
    cmd = np.empty(n)
    est = {k: np.empty(n) for k in names}
    sd = {k: np.empty(n) for k in names}
    marg = {k: np.empty((n, filt.grid.shape[i])) for i, k in enumerate(names)}
    q = float(q0)
    for k in range(n):
        beta = (m0 if k == 0 else measure(q)) + rng.normal(0.0, std)
        filt.update(likelihood, beta)  # (7.26)
        mode = filt.map_estimate()
        s = filt.std()
        for name, mm in filt.marginals().items():
            marg[name][k] = mm
            est[name][k] = mode[name]
            sd[name][k] = s[name]
        u = law(mode[axis])
        u = gantry.command(u, 0.0)[0] if command_axis == 0 else gantry.command(0.0, u)[1]
        qs[k], cmd[k] = q, u
        move = sign * u * dt
        q = q + move
        filt.motion_update({axis: move}, noise_std=dict(process_std), boundary=boundary)
    return LoopTrace(t=dt * np.arange(n), q=qs, estimate=est, std=sd, command=cmd, marginals=marg, final_q=q,
                     axis=axis, dt=float(dt))


def run_matrix_loop(
    measure: Callable[[float], NDArray],
    filt: MatrixGridFilter,
    *,
    axis: int,
    names: tuple[str, str],
    q0: float,
    law: Callable[[float], float],
    sign: float,
    steps: int,
    dt: float,
    measurement_std: ArrayLike,
    rng: np.random.Generator,
) -> LoopTrace:
    """The loop of :func:`run_estimation_loop` on a :class:`MatrixGridFilter` (the fast path).

    ``axis`` is the index (0 or 1) of ``q``'s grid axis, ``names`` the two axes' names; the
    process noise and the boundary are the filter's own. Same steps, same trace.
    """
    if int(steps) < 1:
        raise ProblemValueError("steps", f"must be >= 1, got {steps}")
    if not (np.isfinite(dt) and dt > 0):
        raise ProblemValueError("dt", f"must be > 0 s, got {dt}")
    n = int(steps)
    m0 = np.asarray(measure(float(q0)))
    std = np.broadcast_to(np.asarray(measurement_std, dtype=float), m0.shape)
    noise = rng.normal(0.0, 1.0, (n,) + m0.shape) * std
    ax = filt.axes
    qs, cmd = np.empty(n), np.empty(n)
    est = np.empty((n, 2))
    sd = np.empty((n, 2))
    marg = [np.empty((n, ax[0].size)), np.empty((n, ax[1].size))]
    q = float(q0)
    for k in range(n):
        filt.update((m0 if k == 0 else measure(q)) + noise[k])
        est[k] = filt.mode()
        m_a, m_b = filt.marginals()
        marg[0][k], marg[1][k] = m_a, m_b
        for i, mm in enumerate((m_a, m_b)):
            mu = mm @ ax[i]
            sd[k, i] = np.sqrt(max(mm @ (ax[i] - mu) ** 2, 0.0))
        u = law(est[k, axis])
        qs[k], cmd[k] = q, u
        move = sign * u * dt
        q += move
        filt.motion(axis, move)
    return LoopTrace(t=dt * np.arange(n), q=qs, estimate={names[0]: est[:, 0], names[1]: est[:, 1]},
                     std={names[0]: sd[:, 0], names[1]: sd[:, 1]}, command=cmd,
                     marginals={names[0]: marg[0], names[1]: marg[1]}, final_q=q, axis=names[axis], dt=float(dt))
