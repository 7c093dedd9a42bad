"""A G-dimensional rectilinear grid over the parameter space of a flowfield model.

The grid is what the grid-based recursive Bayesian filter (2.22)–(2.25) holds its posterior
on. Each node stands for the cell around it: for a uniformly spaced axis the cells have the
spacing as width (the end cells extend half a spacing beyond the first and last node); for a
non-uniform axis a cell reaches halfway to each neighbour and the end cells are symmetric
about their node. Probabilities on the grid are probability *masses* of these cells.
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping, Sequence

import numpy as np

from trajopt.errors import ProblemTypeError, ProblemValueError

__all__ = ["Grid"]

_UNIFORM_RTOL = 1e-9


class Grid:
    """Rectilinear grid with named axes.

    Parameters
    ----------
    axes : mapping of str to array_like, shape (n_g,)
        Parameter name to node values, in axis order. Each axis holds at least two finite,
        strictly increasing values (in the parameter's own units).

    Attributes
    ----------
    names : tuple of str
        Parameter names, one per axis.
    axes : tuple of ndarray, shape (n_g,)
        Node values per axis (read-only).
    shape : tuple of int
        ``(n_1, ..., n_G)``.
    mesh : tuple of ndarray
        Broadcastable node arrays, axis ``g`` of shape ``(1, ..., n_g, ..., 1)`` (read-only):
        this is what a likelihood's ``predict`` callable receives.

    See Also
    --------
    Grid.from_bounds : uniformly spaced axes from bounds and counts.
    """

    def __init__(self, axes: Mapping[str, object]) -> None:
        if not isinstance(axes, Mapping) or len(axes) == 0:
            raise ProblemTypeError("axes", "expected a non-empty mapping from parameter name to 1-D node values")
        names: list[str] = []
        values: list[np.ndarray] = []
        for name, raw in axes.items():
            if not isinstance(name, str) or not name:
                raise ProblemTypeError("axes", f"axis names must be non-empty strings, got {name!r}")
            field = f"axes.{name}"
            try:
                arr = np.array(raw, dtype=np.float64)
            except (TypeError, ValueError) as exc:
                raise ProblemTypeError(field, "expected a 1-D sequence of real numbers") from exc
            if arr.ndim != 1 or arr.size < 2:
                raise ProblemValueError(field, f"expected a 1-D array of at least 2 values, got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ProblemValueError(field, "every node value must be finite")
            if np.any(np.diff(arr) <= 0.0):
                raise ProblemValueError(field, "node values must be strictly increasing")
            arr.setflags(write=False)
            names.append(name)
            values.append(arr)
        self.names: tuple[str, ...] = tuple(names)
        self.axes: tuple[np.ndarray, ...] = tuple(values)
        self.shape: tuple[int, ...] = tuple(a.size for a in values)
        g = len(values)
        mesh = []
        for i, a in enumerate(values):
            shape = [1] * g
            shape[i] = a.size
            m = a.reshape(shape)
            m.setflags(write=False)
            mesh.append(m)
        self.mesh: tuple[np.ndarray, ...] = tuple(mesh)
        self._widths = tuple(_cell_widths(a) for a in values)
        self._edges = tuple(_cell_edges(a) for a in values)
        self._uniform = tuple(_is_uniform(a) for a in values)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_bounds(
        cls,
        bounds: Mapping[str, Sequence[float]],
        counts: int | Sequence[int] | Mapping[str, int],
    ) -> Grid:
        """Uniformly spaced axes from ``{name: (lower, upper)}`` and node counts.

        Parameters
        ----------
        bounds : mapping of str to (float, float)
            Lower and upper bound per parameter, lower < upper; the first and last node sit
            on the bounds.
        counts : int, sequence of int or mapping of str to int
            Nodes per axis (>= 2): one count for all, one per axis in order, or by name.

        Returns
        -------
        Grid
        """
        if not isinstance(bounds, Mapping) or len(bounds) == 0:
            raise ProblemTypeError("bounds", "expected a non-empty mapping from parameter name to (lower, upper)")
        names = list(bounds)
        if isinstance(counts, Mapping):
            missing = [n for n in names if n not in counts]
            extra = [n for n in counts if n not in names]
            if missing or extra:
                raise ProblemValueError(
                    "counts", f"must name exactly the axes {', '.join(names)} (missing {missing}, unknown {extra})"
                )
            count_list = [counts[n] for n in names]
        elif isinstance(counts, numbers.Integral):
            count_list = [counts] * len(names)
        else:
            count_list = list(counts)
            if len(count_list) != len(names):
                raise ProblemValueError("counts", f"expected {len(names)} counts, got {len(count_list)}")
        axes = {}
        for name, c in zip(names, count_list):
            if isinstance(c, bool) or not isinstance(c, numbers.Integral) or c < 2:
                raise ProblemValueError(f"counts.{name}", f"must be an integer >= 2, got {c!r}")
            b = bounds[name]
            try:
                lo, hi = (float(v) for v in b)
            except (TypeError, ValueError) as exc:
                raise ProblemTypeError(f"bounds.{name}", f"expected (lower, upper), got {b!r}") from exc
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ProblemValueError(f"bounds.{name}", f"expected finite lower < upper, got ({lo}, {hi})")
            axes[name] = np.linspace(lo, hi, int(c))
        return cls(axes)

    # ------------------------------------------------------------------ geometry
    @property
    def ndim(self) -> int:
        """Number of axes G."""
        return len(self.axes)

    @property
    def size(self) -> int:
        """Number of nodes."""
        return int(np.prod(self.shape))

    def axis_index(self, name: str | int, field: str = "axis") -> int:
        """Position of the axis called ``name`` (an integer position is checked and returned)."""
        if isinstance(name, numbers.Integral) and not isinstance(name, bool):
            if not -self.ndim <= int(name) < self.ndim:
                raise ProblemValueError(field, f"axis position must be in [-{self.ndim}, {self.ndim - 1}], got {name}")
            return int(name) % self.ndim
        if name not in self.names:
            raise ProblemValueError(field, f"unknown axis {name!r}; axes: {', '.join(self.names)}")
        return self.names.index(name)

    def spacing(self, name: str | int) -> float | None:
        """Node spacing of a uniformly spaced axis, None for a non-uniform one."""
        i = self.axis_index(name)
        if not self._uniform[i]:
            return None
        a = self.axes[i]
        return float((a[-1] - a[0]) / (a.size - 1))

    def is_uniform(self, name: str | int) -> bool:
        """Whether the axis is uniformly spaced (relative tolerance 1e-9)."""
        return self._uniform[self.axis_index(name)]

    def cell_widths(self, name: str | int) -> np.ndarray:
        """Width of the cell around each node along one axis, shape (n_g,)."""
        return self._widths[self.axis_index(name)]

    def cell_edges(self, name: str | int) -> np.ndarray:
        """Cell edges along one axis, shape (n_g + 1,)."""
        return self._edges[self.axis_index(name)]

    def cell_volumes(self) -> np.ndarray:
        """Volume of every cell (product of the widths), shape ``grid.shape``."""
        vol = np.ones(self.shape)
        for i, w in enumerate(self._widths):
            shape = [1] * self.ndim
            shape[i] = w.size
            vol = vol * w.reshape(shape)
        return vol

    def points(self) -> np.ndarray:
        """Every node as a row, shape (size, G), in C order of the grid."""
        cols = np.meshgrid(*self.axes, indexing="ij")
        return np.stack([c.ravel() for c in cols], axis=1)

    def values_at(self, index: Sequence[int]) -> dict[str, float]:
        """Parameter values of the node at a multi-index, as a dict by name."""
        return {n: float(a[int(i)]) for n, a, i in zip(self.names, self.axes, index)}

    def nearest_index(self, values: Mapping[str, float] | Sequence[float]) -> tuple[int, ...]:
        """Multi-index of the node nearest to the given parameter values."""
        if isinstance(values, Mapping):
            vals = [values[n] for n in self.names]
        else:
            vals = list(values)
            if len(vals) != self.ndim:
                raise ProblemValueError("values", f"expected {self.ndim} values, got {len(vals)}")
        return tuple(int(np.argmin(np.abs(a - float(v)))) for a, v in zip(self.axes, vals))

    def uniform_log_prior(self) -> np.ndarray:
        """Log-masses of the uniform density within the cells, shape ``grid.shape``.

        For uniformly spaced axes every node has the same mass ``1 / size``.
        """
        logv = np.zeros(self.shape)
        for i, w in enumerate(self._widths):
            shape = [1] * self.ndim
            shape[i] = w.size
            logv = logv + np.log(w / w.sum()).reshape(shape)
        return logv

    def __repr__(self) -> str:
        parts = ", ".join(f"{n}[{a[0]:g}..{a[-1]:g}; {a.size}]" for n, a in zip(self.names, self.axes))
        return f"Grid({parts})"


def _is_uniform(a: np.ndarray) -> bool:
    d = np.diff(a)
    return bool(np.all(np.abs(d - d.mean()) <= _UNIFORM_RTOL * max(abs(d.mean()), np.abs(a).max())))


def _cell_edges(a: np.ndarray) -> np.ndarray:
    mid = 0.5 * (a[1:] + a[:-1])
    first = a[0] - (mid[0] - a[0])
    last = a[-1] + (a[-1] - mid[-1])
    return np.concatenate(([first], mid, [last]))


def _cell_widths(a: np.ndarray) -> np.ndarray:
    w = np.diff(_cell_edges(a))
    w.setflags(write=False)
    return w
