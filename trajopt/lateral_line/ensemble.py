"""Several closed-loop lateral-line runs stepped in lock-step, the truth measured for all at once.

Each run is the loop of :func:`trajopt.lateral_line.estimation_loop.run_matrix_loop` — measure the
truth at ``q`` (7.14) plus white noise, fuse it in a :class:`~trajopt.estimation.matrix_filter.MatrixGridFilter`
(7.26), steer on the mode with the law ((7.28) or (7.30)), move ``q`` by ``sign · u · dt``
and shift the filter by the same amount (``Ψ = Δt diag(0, u)``) — but the ``R`` runs share one
evaluation of the true flow per step (:meth:`SensorProbe.measure_many`), which is what a step
costs; the filter steps stay per run. Run ``r`` draws its noise exactly as ``run_matrix_loop``
does from its own generator, so with the same generator it reproduces that loop step for step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.lateral_line.estimation_loop import LoopTrace
from trajopt.errors import ProblemValueError
from trajopt.estimation.matrix_filter import MatrixGridFilter

__all__ = ["run_loop_ensemble"]


def run_loop_ensemble(
    measure_many: Callable[[NDArray], NDArray],
    filters: Sequence[MatrixGridFilter],
    *,
    axis: int,
    names: tuple[str, str],
    q0: ArrayLike,
    law: Callable[[float], float],
    sign: float,
    steps: int,
    dt: float,
    measurement_std: ArrayLike,
    rngs: Sequence[np.random.Generator],
) -> list[LoopTrace]:
    """Run ``R`` closed loops together (module notes).

    Parameters
    ----------
    measure_many : callable ``q (R,) -> ndarray (R, M)``
        Noise-free truth measurements (7.14) at every run's controlled coordinate.
    filters : sequence of MatrixGridFilter, length R
        One filter per run, holding its prior; updated in place.
    axis : {0, 1}
        Index of ``q``'s axis on the filters' grid; ``names`` the two axes' names.
    q0 : array_like, shape (R,)
        Initial values.
    law : callable ``q̂ -> u``
        The feedback law.
    sign : float
        ``q`` moves by ``sign · u · dt`` (+1 for α̇ = u_2, −1 for ẏ_obs = −u_1 (7.16)).
    steps : int
    dt : float
        s.
    measurement_std : float or array_like, shape (M,)
        Truth noise std per measurement.
    rngs : sequence of numpy.random.Generator, length R
        Each run's noise.

    Returns
    -------
    list of LoopTrace
        One per run, as :func:`~trajopt.lateral_line.estimation_loop.run_matrix_loop` returns them.
    """
    q = np.array(q0, dtype=float).reshape(-1)
    nr = q.size
    if len(filters) != nr or len(rngs) != nr:
        raise ProblemValueError("filters", f"need one filter and one generator per run ({nr}), got {len(filters)}, {len(rngs)}")
    if axis not in (0, 1):
        raise ProblemValueError("axis", f"must be 0 or 1, got {axis}")
    if int(steps) < 1:
        raise ProblemValueError("steps", f"must be >= 1, got {steps}")
    if not (np.isfinite(dt) and dt > 0):
        raise ProblemValueError("dt", f"must be > 0 s, got {dt}")
    n = int(steps)
    m0 = np.asarray(measure_many(q), dtype=float)
    std = np.broadcast_to(np.asarray(measurement_std, dtype=float), m0.shape[1:])
    noise = np.stack([g.normal(0.0, 1.0, (n,) + m0.shape[1:]) * std for g in rngs])  # (R, T, M)
    sizes = [a.size for a in filters[0].axes] if nr else [0, 0]
    qs, cmd = np.empty((nr, n)), np.empty((nr, n))
    est, sd = np.empty((nr, n, 2)), np.empty((nr, n, 2))
    marg = [np.empty((nr, n, sizes[0])), np.empty((nr, n, sizes[1]))]
    for k in range(n):
        beta = (m0 if k == 0 else np.asarray(measure_many(q), dtype=float)) + noise[:, k]
        for r, f in enumerate(filters):
            f.update(beta[r])
            est[r, k] = f.mode()
            m_a, m_b = f.marginals()
            marg[0][r, k], marg[1][r, k] = m_a, m_b
            for i, mm in enumerate((m_a, m_b)):
                mu = mm @ f.axes[i]
                sd[r, k, i] = np.sqrt(max(mm @ (f.axes[i] - mu) ** 2, 0.0))
            u = law(est[r, k, axis])
            qs[r, k], cmd[r, k] = q[r], u
            move = sign * u * dt
            q[r] += move
            f.motion(axis, move)
    t = dt * np.arange(n)
    return [LoopTrace(t=t, q=qs[r], estimate={names[0]: est[r, :, 0], names[1]: est[r, :, 1]},
                      std={names[0]: sd[r, :, 0], names[1]: sd[r, :, 1]}, command=cmd[r],
                      marginals={names[0]: marg[0][r], names[1]: marg[1][r]}, final_q=float(q[r]),
                      axis=names[axis], dt=float(dt)) for r in range(nr)]
