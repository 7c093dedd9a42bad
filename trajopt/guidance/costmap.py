"""Gridded 2-D cost maps and their smooth B-spline interpolants.

A cost map is the running cost ``c(r)`` of the guidance metric (2.6) tabulated over the
relative-position plane ``r = (y, z)``: for the wake study the logarithm of the unobservability
index, ``c(r) = log xi(r)`` (the cost (6.14) with the log the text uses for Fig 6.3). IPOPT
needs a twice-differentiable cost, so the table is represented by a cubic B-spline
(``casadi.interpolant(..., "bspline", ...)``); a ``linear`` interpolant has kinks that can
stall IPOPT.

The spline is defined on the grid's rectangle only: CasADi's B-spline evaluates to 0 outside
it, a jump that would mislead the optimiser, so planners keep the path inside
:attr:`CostMap.bounds`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from trajopt.errors import ProblemValueError

__all__ = ["CostMap", "gaussian_sum_map"]

#: Fewest grid points per axis for a cubic B-spline.
MIN_POINTS = 4


def _check_axis(name: str, axis: np.ndarray) -> None:
    """Raise unless ``axis`` is a finite, strictly increasing 1-D array of ≥ 4 points."""
    if axis.ndim != 1 or axis.size < MIN_POINTS:
        raise ProblemValueError(name, f"needs a 1-D axis of at least {MIN_POINTS} points, got shape {axis.shape}")
    if not np.all(np.isfinite(axis)) or not np.all(np.diff(axis) > 0):
        raise ProblemValueError(name, "must be finite and strictly increasing")


@dataclass(frozen=True, eq=False)
class CostMap:
    """A running cost ``c(y, z)`` tabulated on a rectangular grid.

    Parameters
    ----------
    y : ndarray, shape (ny,)
        Grid of the first relative-position coordinate (e.g. wingspans), strictly increasing.
    z : ndarray, shape (nz,)
        Grid of the second coordinate, strictly increasing.
    values : ndarray, shape (ny, nz)
        ``c(y[i], z[j])`` in ``values[i, j]`` ("ij" indexing); finite everywhere.
    name : str
        Label of the cost (e.g. ``"log_xi"``), used in messages and figure labels.

    Raises
    ------
    ProblemValueError
        Naming ``y``, ``z`` or ``values`` when an axis is too short, not increasing or not
        finite, or the values do not match the axes or hold NaN/inf.
    """

    y: np.ndarray
    z: np.ndarray
    values: np.ndarray
    name: str = "cost"

    def __post_init__(self) -> None:
        for field in ("y", "z", "values"):
            array = np.array(getattr(self, field), dtype=float)
            array.setflags(write=False)
            object.__setattr__(self, field, array)
        _check_axis("y", self.y)
        _check_axis("z", self.z)
        if self.values.shape != (self.y.size, self.z.size):
            raise ProblemValueError(
                "values", f"shape {self.values.shape} does not match the axes ({self.y.size}, {self.z.size})"
            )
        if not np.all(np.isfinite(self.values)):
            raise ProblemValueError("values", "must be finite everywhere (fill unreachable cells with a large value)")

    @property
    def bounds(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """``((y_min, y_max), (z_min, z_max))``: the rectangle on which the spline is defined."""
        return (float(self.y[0]), float(self.y[-1])), (float(self.z[0]), float(self.z[-1]))

    def contains(self, point: np.ndarray) -> bool:
        """Whether ``point`` (shape (2,)) lies inside :attr:`bounds` (boundary included)."""
        (y0, y1), (z0, z1) = self.bounds
        return bool(y0 <= point[0] <= y1 and z0 <= point[1] <= z1)

    @cached_property
    def spline(self) -> ca.Function:
        """Cubic B-spline interpolant of the table, fitted on first use and kept.

        Returns
        -------
        casadi.Function
            ``c(r)`` with ``r`` a 2-vector ``(y, z)`` and a scalar output; twice continuously
            differentiable inside :attr:`bounds`, 0 outside. Fitting a 201 × 201 table takes
            about 0.5 s, which is why it is cached: planners sharing a map share the fit.
        """
        return ca.interpolant(self.name, "bspline", [self.y, self.z], self.values.ravel(order="F"))


def gaussian_sum_map(
    centres: Sequence[Sequence[float]],
    widths: Sequence[float],
    amplitudes: Sequence[float],
    *,
    floor: float = 1.0,
    extent: float = 2.0,
    points: int = 201,
    name: str = "log_gaussian_sum",
) -> CostMap:
    """A synthetic smooth cost map: the log of a floor plus a sum of Gaussians.

    ``c(r) = log(floor + sum_i a_i exp(-|r - c_i|^2 / (2 s_i^2)))`` on a ``points`` × ``points``
    grid over ``[-extent, extent]^2``. Positive amplitudes make high-cost bumps (like the
    high-xi pockets of Fig 6.2), negative ones low-cost valleys.

    Parameters
    ----------
    centres : sequence of (y, z), length K
    widths : sequence of float, length K
        Standard deviations ``s_i`` > 0, same units as the grid.
    amplitudes : sequence of float, length K
    floor : float
        Constant added inside the log; the argument must stay > 0 on the grid.
    extent : float
        Half-width of the square grid (> 0).
    points : int
        Grid points per axis (≥ 4).
    name : str

    Returns
    -------
    CostMap

    Raises
    ------
    ProblemValueError
        On mismatched lengths, non-positive widths or extent, or a log argument ≤ 0.
    """
    centres_arr = np.asarray(centres, dtype=float).reshape(-1, 2)
    widths_arr = np.asarray(widths, dtype=float).ravel()
    amps = np.asarray(amplitudes, dtype=float).ravel()
    if not (len(centres_arr) == widths_arr.size == amps.size):
        raise ProblemValueError("centres", "centres, widths and amplitudes must have the same length")
    if np.any(widths_arr <= 0):
        raise ProblemValueError("widths", "must all be > 0")
    if extent <= 0:
        raise ProblemValueError("extent", f"must be > 0, got {extent}")
    axis = np.linspace(-extent, extent, int(points))
    yy, zz = np.meshgrid(axis, axis, indexing="ij")
    arg = np.full(yy.shape, float(floor))
    for (cy, cz), s, a in zip(centres_arr, widths_arr, amps):
        arg += a * np.exp(-((yy - cy) ** 2 + (zz - cz) ** 2) / (2.0 * s * s))
    if np.any(arg <= 0):
        raise ProblemValueError("floor", "floor plus the Gaussians must stay > 0 on the grid (log of a non-positive)")
    return CostMap(axis, axis, np.log(arg), name=name)
