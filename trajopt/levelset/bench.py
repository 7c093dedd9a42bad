"""Timings of the level-set machinery (reported, not asserted).

:func:`levelset_timings` returns the numbers the benchmark entry ``levelset`` reports:

* ``seconds`` — a cost map plus its cost-to-go on an ``n × n`` grid (default 801 × 801):
  building the map, checks, fast marching, the masked gradient and the packed look-up array
  (goal ≤ 1 s);
* ``fmm_seconds`` — ``skfmm.travel_time`` alone on the same map, in the same run;
* ``feedback_seconds`` — one evaluation of the feedback law (6.15) at a random estimate
  through :meth:`~trajopt.levelset.LevelSetFeedback.control` (goal ≤ 10 µs), with
  ``feedback_array_seconds`` for the array-in, array-out ``__call__`` and, as the baseline,
  ``feedback_baseline_seconds``: the same law through one
  :class:`scipy.interpolate.RegularGridInterpolator` call per evaluation.

Each time is the best of ``repeat`` rounds.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import skfmm
from numpy.typing import NDArray
from scipy.interpolate import RegularGridInterpolator

from trajopt.levelset.feedback import LevelSetFeedback
from trajopt.levelset.field import cost_to_go

__all__ = ["levelset_timings", "synthetic_cost_map"]

#: extent of the synthetic map, ``[-EXTENT, EXTENT]²`` (length units)
EXTENT = 3.0
#: target of the timed field, as in Fig 6.3(c)
TARGET = (-1.7, -1.7)


def synthetic_cost_map(n: int) -> tuple[tuple[NDArray, NDArray], NDArray]:
    """A smooth positive map spanning seven orders of magnitude, like an unobservability map.

    Returns
    -------
    ((x, y), cost) : the axes, shape (n,) each, over ``[-3, 3]``, and the cost, shape (n, n),
        ``10^(−7 s)`` with ``s ∈ [0, 1]`` a sum of two Gaussian bumps.
    """
    x = np.linspace(-EXTENT, EXTENT, n)
    xx, yy = np.meshgrid(x, x, indexing="ij")
    bumps = np.exp(-((xx - 1.0) ** 2 + (yy + 0.5) ** 2)) + np.exp(-((xx + 1.0) ** 2 + (yy + 0.5) ** 2))
    return (x, x.copy()), 10.0 ** (-7.0 * bumps / bumps.max())


def _best(func: Callable[[], object], repeat: int) -> float:
    """Best wall time of one call of ``func`` over ``repeat`` rounds (s)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        func()
        best = min(best, time.perf_counter() - t0)
    return best


def levelset_timings(n: int = 801, *, evaluations: int = 20_000, repeat: int = 3, seed: int = 0) -> dict:
    """Time the cost-to-go on an ``n × n`` grid and the feedback law on it.

    Returns
    -------
    dict
        ``seconds``, ``fmm_seconds``, ``feedback_seconds``, ``feedback_array_seconds``,
        ``feedback_baseline_seconds`` (s), ``grid`` (``[n, n]``), ``reachable_fraction``.
    """

    def build():
        axes, cost = synthetic_cost_map(n)
        return cost_to_go(axes, cost, TARGET)

    field = build()
    seconds = _best(build, repeat)
    x, y = field.x, field.y
    phi = np.hypot(x[:, None] - TARGET[0], y[None, :] - TARGET[1]) - field.target_radius
    speed = 1.0 / field.cost
    dx = [float(field.spacing[0]), float(field.spacing[1])]
    fmm_seconds = _best(lambda: skfmm.travel_time(phi, speed, dx=dx, order=2), repeat)

    law = LevelSetFeedback(field, gain=1e7, u_max=1.0)
    points = np.random.default_rng(seed).uniform(-EXTENT, EXTENT, (evaluations, 2))
    pairs = points.tolist()
    law.control(*pairs[0])

    def scalar_loop():
        for px, py in pairs:
            law.control(px, py)

    def array_loop():
        for p in points:
            law(p)

    gradient = RegularGridInterpolator((x, y), np.stack([field.grad_x, field.grad_y], axis=-1))
    few = points[: max(1, evaluations // 10)]

    def baseline_loop():
        for p in few:
            u = -law.gain * gradient(p)[0]
            u *= min(1.0, law.u_max / max(float(np.hypot(*u)), 1e-300))

    return {
        "seconds": seconds,
        "fmm_seconds": fmm_seconds,
        "feedback_seconds": _best(scalar_loop, repeat) / evaluations,
        "feedback_array_seconds": _best(array_loop, repeat) / evaluations,
        "feedback_baseline_seconds": _best(baseline_loop, repeat) / len(few),
        "grid": [n, n],
        "reachable_fraction": float(field.reachable.mean()),
    }
