"""The cost-to-go field ``J(r) = min ∫ l ds`` to a target (2.7), by fast marching.

:func:`cost_to_go` checks a cost map on a regular 2-D grid, marches it with
``skfmm.travel_time`` (speed ``1/l``, second-order stencil) from a small disc around the
target, and returns a :class:`CostToGo`: the field, its gradient, and which nodes are masked
or unreachable. Grids are ``"ij"``-indexed: ``cost[i, j]`` is the cost at ``(x[i], y[j])``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import skfmm
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.checks import positive_float
from trajopt.levelset.cost import CostKind, check_cost, transform_cost
from trajopt.levelset.kernels import PACK_GRAD_X, PACK_GRAD_Y, PACK_VALID, PACK_VALUE, interpolate

__all__ = [
    "CostToGo",
    "cost_to_go",
    "masked_gradient",
    "check_point",
    "MIN_NODES",
    "DEFAULT_RADIUS_CELLS",
    "AXIS_RTOL",
]

#: fewest nodes per axis accepted
MIN_NODES = 5
#: default target-disc radius, in cells (``max(dx, dy)``); the smallest accepted radius is one cell
DEFAULT_RADIUS_CELLS = 2.0
#: relative tolerance on the spacing of a regular axis
AXIS_RTOL = 1e-6


@dataclass(frozen=True, eq=False)
class CostToGo:
    """A cost-to-go field (2.7) on a regular grid, with its gradient and validity masks.

    Attributes
    ----------
    x, y : ndarray, shapes (nx,), (ny,)
        Node coordinates, uniformly spaced and increasing (length units of the map).
    cost : ndarray, shape (nx, ny)
        The running cost ``l`` that was marched (after ``cost_kind``); ``+inf`` at masked nodes.
    J : ndarray, shape (nx, ny)
        Cost-to-go (units of ``l`` × length); ``fill_value`` where ``reachable`` is False.
    grad_x, grad_y : ndarray, shape (nx, ny)
        ``∂J/∂x``, ``∂J/∂y`` (units of ``l``) from :func:`masked_gradient`; 0 where unreachable.
    masked : ndarray of bool, shape (nx, ny)
        Nodes excluded from the map (the ``mask`` argument or ``+inf`` cost).
    reachable : ndarray of bool, shape (nx, ny)
        Nodes the march reached (never masked ones).
    target : ndarray, shape (2,)
        The target point ``r_des``.
    target_radius : float
        Radius of the target disc (length units).
    fill_value : float
        The value of ``J`` at unreachable nodes, larger than every reachable value.
    cost_kind : str
        ``"as_given"`` or ``"log"`` (see :func:`trajopt.levelset.cost.transform_cost`).

    Notes
    -----
    All arrays are read-only. The feedback law and the path follower read a packed copy
    ``packed = [grad_x, grad_y, reachable, J]`` of shape (nx, ny, 4) and
    ``lattice = (x0, y0, dx, dy)``, both built once here.
    """

    x: NDArray[np.float64]
    y: NDArray[np.float64]
    cost: NDArray[np.float64]
    J: NDArray[np.float64]
    grad_x: NDArray[np.float64]
    grad_y: NDArray[np.float64]
    masked: NDArray[np.bool_]
    reachable: NDArray[np.bool_]
    target: NDArray[np.float64]
    target_radius: float
    fill_value: float
    cost_kind: str = "as_given"
    packed: NDArray[np.float64] = field(init=False, repr=False)
    lattice: tuple[float, float, float, float] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        packed = np.empty(self.J.shape + (4,))
        packed[..., PACK_GRAD_X] = self.grad_x
        packed[..., PACK_GRAD_Y] = self.grad_y
        packed[..., PACK_VALID] = self.reachable
        packed[..., PACK_VALUE] = self.J
        object.__setattr__(self, "packed", packed)
        lattice = (float(self.x[0]), float(self.y[0]), _mean_step(self.x), _mean_step(self.y))
        object.__setattr__(self, "lattice", lattice)
        for name in ("x", "y", "cost", "J", "grad_x", "grad_y", "masked", "reachable", "target", "packed"):
            getattr(self, name).flags.writeable = False

    @property
    def disc_value(self) -> float:
        """The largest ``J`` at a node of the target disc (where the march starts): a point
        with ``J`` at or below it is, to the grid's resolution, in the target set."""
        xx, yy = np.meshgrid(self.x - self.target[0], self.y - self.target[1], indexing="ij")
        inside = (np.hypot(xx, yy) <= self.target_radius) & self.reachable
        return float(self.J[inside].max()) if inside.any() else 0.0

    @property
    def shape(self) -> tuple[int, int]:
        """``(nx, ny)``."""
        return self.J.shape

    @property
    def spacing(self) -> tuple[float, float]:
        """``(dx, dy)`` (length units)."""
        return self.lattice[2], self.lattice[3]

    @property
    def origin(self) -> tuple[float, float]:
        """``(x[0], y[0])``."""
        return self.lattice[0], self.lattice[1]

    def contains(self, r: ArrayLike) -> bool:
        """Whether the point ``r`` (shape (2,)) lies in the grid's closed rectangle."""
        px, py = float(r[0]), float(r[1])
        return bool(self.x[0] <= px <= self.x[-1] and self.y[0] <= py <= self.y[-1])

    def clamp(self, r: ArrayLike) -> NDArray[np.float64]:
        """The point of the grid's closed rectangle nearest to ``r``, shape (2,)."""
        return np.array([min(max(float(r[0]), self.x[0]), self.x[-1]), min(max(float(r[1]), self.y[0]), self.y[-1])])

    def node_of(self, r: ArrayLike) -> tuple[int, int]:
        """Index ``(i, j)`` of the node nearest to ``r`` (clamped to the grid)."""
        x0, y0, dx, dy = self.lattice
        i = min(max(int(round((float(r[0]) - x0) / dx)), 0), self.shape[0] - 1)
        j = min(max(int(round((float(r[1]) - y0) / dy)), 0), self.shape[1] - 1)
        return i, j

    def is_valid_at(self, r: ArrayLike) -> bool:
        """Whether ``r`` lies in the grid and in the cell of a reachable node."""
        return self.contains(r) and bool(self.reachable[self.node_of(r)])

    def value_at(self, r: ArrayLike) -> float:
        """``J(r)`` by bilinear interpolation over the reachable corners of ``r``'s cell
        (``fill_value`` when none is reachable; ``r`` is clamped to the grid)."""
        value, _, weight = interpolate(self.packed, *self.lattice, float(r[0]), float(r[1]), PACK_VALUE)
        return value if weight > 0.0 else self.fill_value

    def gradient_at(self, r: ArrayLike) -> NDArray[np.float64]:
        """``∇J(r)``, shape (2,), by bilinear interpolation as :meth:`value_at` (zero when no
        corner is reachable)."""
        gx, gy, _ = interpolate(self.packed, *self.lattice, float(r[0]), float(r[1]), PACK_GRAD_X)
        return np.array([gx, gy])


def cost_to_go(
    axes: tuple[ArrayLike, ArrayLike],
    cost: ArrayLike,
    target: ArrayLike,
    *,
    mask: ArrayLike | None = None,
    target_radius: float | None = None,
    cost_kind: CostKind = "as_given",
    log_offset: float = 1.0,
    order: int = 2,
) -> CostToGo:
    """The cost-to-go ``J(r) = min_L ∫ l ds`` from every node to ``target`` (2.7).

    Parameters
    ----------
    axes : (array_like, array_like), shapes (nx,), (ny,)
        Node coordinates ``(x, y)``: each increasing, uniformly spaced, at least
        :data:`MIN_NODES` nodes (length units; the spacings may differ between axes).
    cost : array_like, shape (nx, ny)
        The map ``l`` (e.g. the unobservability index ξ), > 0 and not NaN; ``+inf`` masks a node.
    target : array_like, shape (2,)
        ``r_des``, inside the grid, on an unmasked node's cell.
    mask : array_like of bool, shape (nx, ny), optional
        True where a node is excluded (an obstacle): never marched through or entered.
    target_radius : float, optional
        Radius ρ of the target disc; default :data:`DEFAULT_RADIUS_CELLS` × ``max(dx, dy)``.
        Must be at least one cell, ``max(dx, dy)``, so that the disc holds a node and its
        boundary crosses grid lines, and no node within it may be masked.
    cost_kind : {"as_given", "log"}
        March ``l = cost`` or ``l = ln(cost / min cost) + log_offset``.
    log_offset : float
        Cost of the cheapest node under ``"log"`` (> 0).
    order : {1, 2}
        Order of scikit-fmm's stencil.

    Returns
    -------
    CostToGo

    Raises
    ------
    ProblemValueError
        Naming ``"axes"`` (not 1-D, too short, not increasing, not uniform, or too coarse for
        the disc), ``"cost"``, ``"mask"``, ``"target"`` (outside the grid, on or overlapping
        a masked node), ``"target_radius"``, ``"cost_kind"``, ``"log_offset"`` or ``"order"``.

    Notes
    -----
    The target is the disc ``|r − r_des| < ρ``: the cone ``φ = |r − r_des| − ρ`` is marched
    outwards by ``skfmm.travel_time(φ, speed=1/l, dx=[dx, dy], order=order)``, which returns
    the travel time ``T`` from the circle ``φ = 0``. Outside the disc ``J = T + l_t ρ``;
    inside it ``J = l_t |r − r_des|`` (the cone), with ``l_t`` the mean cost over the disc's
    nodes, so ``J`` is continuous across the circle and is the distance to ``r_des`` when
    ``l`` is constant. A point target would put the march's singularity on a node; the disc
    moves it onto a resolved circle. Measured for a unit cost (``tests/test_levelset.py``),
    the max error falls at first order under refinement, ≈ 0.15 h with the second-order
    stencil against ≈ 1.5 h (order ≈ 0.77) with the first-order one: the stencil sets the
    constant, not the order. The order stays near 1 with a fixed ρ too (measured for
    ρ = 0.1, 0.2 on a 4 × 4 square), so tying ρ to the spacing costs nothing in order.
    Nodes the march does not reach (cut off by masked nodes) come back masked: they
    are recorded in ``reachable`` and given ``fill_value``.
    """
    x, y = _check_axes(axes)
    dx, dy = _mean_step(x), _mean_step(y)
    values = check_cost(cost, (x.size, y.size))
    masked = _check_mask(mask, values.shape) | np.isinf(values)
    l = transform_cost(values, cost_kind, log_offset=log_offset)
    l[masked] = np.inf
    if order not in (1, 2) or isinstance(order, bool):
        raise ProblemValueError("order", f"must be 1 or 2, got {order!r}")
    tgt = check_point(target, "target", x, y)
    rho = _target_radius(target_radius, dx, dy)
    dist = np.hypot(x[:, None] - tgt[0], y[None, :] - tgt[1])
    _check_disc(dist, rho, masked)
    travel, reached = _march(dist - rho, l, masked, (dx, dy), order)
    l_t = float(l[dist < rho].mean())
    J = np.where(dist < rho, l_t * dist, travel + l_t * rho)
    reachable = reached & ~masked
    fill = 2.0 * float(J[reachable].max()) + 1.0
    J[~reachable] = fill
    gx, gy = masked_gradient(J, reachable, (dx, dy))
    return CostToGo(
        x=x, y=y, cost=l, J=J, grad_x=gx, grad_y=gy, masked=masked, reachable=reachable,
        target=tgt, target_radius=rho, fill_value=fill, cost_kind=cost_kind,
    )


def masked_gradient(
    J: NDArray[np.float64], valid: NDArray[np.bool_], spacing: tuple[float, float]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``∇J`` on a regular grid from valid nodes only.

    Parameters
    ----------
    J : ndarray, shape (nx, ny)
    valid : ndarray of bool, shape (nx, ny)
        Nodes whose values may be used.
    spacing : (float, float)
        ``(dx, dy)``.

    Returns
    -------
    (gx, gy) : ndarray, shape (nx, ny)
        Per axis: the central difference where both neighbours are valid, the one-sided
        difference where one is (grid edges, masked or unreachable neighbours), 0 where
        neither is or the node itself is invalid. Values at invalid nodes never enter, so the
        fill value of unreachable nodes cannot put a wall of spurious gradient along an
        obstacle: along a wall the gradient stays the one-sided derivative of the marched field.
    """
    return _axis_derivative(J, valid, spacing[0], 0), _axis_derivative(J, valid, spacing[1], 1)


def _axis_derivative(J: NDArray, valid: NDArray, h: float, axis: int) -> NDArray:
    """Derivative of ``J`` along ``axis`` by the rule of :func:`masked_gradient`."""
    a, v = np.moveaxis(J, axis, 0), np.moveaxis(valid, axis, 0)
    forward = np.zeros_like(a)
    backward = np.zeros_like(a)
    has_next = np.zeros_like(v)
    has_prev = np.zeros_like(v)
    step = (a[1:] - a[:-1]) / h
    pair = v[1:] & v[:-1]
    forward[:-1] = np.where(pair, step, 0.0)
    backward[1:] = np.where(pair, step, 0.0)
    has_next[:-1] = pair
    has_prev[1:] = pair
    both = has_next & has_prev
    out = np.where(both, 0.5 * (forward + backward), forward + backward)
    return np.moveaxis(out, 0, axis)


def _check_axes(axes: object) -> tuple[NDArray, NDArray]:
    """``(x, y)`` as float arrays after checking that they form a regular grid."""
    if not isinstance(axes, (tuple, list)) or len(axes) != 2:
        raise ProblemTypeError("axes", "expected a pair (x, y) of 1-D node arrays")
    out = []
    for name, raw in zip("xy", axes):
        try:
            arr = np.array(raw, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise ProblemTypeError("axes", f"{name}: expected a 1-D array of real numbers") from exc
        if arr.ndim != 1 or arr.size < MIN_NODES:
            raise ProblemValueError(
                "axes", f"{name}: expected a 1-D array of at least {MIN_NODES} nodes, got shape {arr.shape}"
            )
        steps = np.diff(arr)
        if not (np.isfinite(arr).all() and (steps > 0).all()):
            raise ProblemValueError("axes", f"{name}: nodes must be finite and strictly increasing")
        h = _mean_step(arr)
        if np.abs(steps - h).max() > AXIS_RTOL * h:
            raise ProblemValueError(
                "axes",
                f"{name}: nodes must be uniformly spaced"
                f" (spacing varies from {steps.min():.6g} to {steps.max():.6g})",
            )
        out.append(arr)
    return out[0], out[1]


def _mean_step(axis: NDArray) -> float:
    """The spacing of a uniform axis, ``(last − first) / (n − 1)``."""
    return float((axis[-1] - axis[0]) / (axis.size - 1))


def _check_mask(mask: ArrayLike | None, shape: tuple[int, int]) -> NDArray[np.bool_]:
    """The mask as a boolean array of the grid's shape (all False when None)."""
    if mask is None:
        return np.zeros(shape, dtype=bool)
    arr = np.asarray(mask)
    if arr.dtype != np.bool_:
        raise ProblemTypeError("mask", f"expected a boolean array, got dtype {arr.dtype}")
    if arr.shape != tuple(shape):
        raise ProblemValueError("mask", f"expected shape {tuple(shape)}, got {arr.shape}")
    return arr.copy()


def check_point(point: ArrayLike, name: str, x: NDArray, y: NDArray) -> NDArray[np.float64]:
    """``point`` as a finite float (2,) array inside the rectangle of the axes ``x``, ``y``
    (``ProblemValueError`` naming ``name`` otherwise)."""
    try:
        p = np.array(point, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ProblemTypeError(name, "expected a point (x, y)") from exc
    if p.shape != (2,) or not np.isfinite(p).all():
        raise ProblemValueError(name, f"expected a finite point (x, y), got {point!r}")
    if not (x[0] <= p[0] <= x[-1] and y[0] <= p[1] <= y[-1]):
        raise ProblemValueError(
            name,
            f"({p[0]:.6g}, {p[1]:.6g}) lies outside the grid [{x[0]:.6g}, {x[-1]:.6g}] × [{y[0]:.6g}, {y[-1]:.6g}]",
        )
    return p


def _target_radius(target_radius: float | None, dx: float, dy: float) -> float:
    """The disc radius: the default, or the given one after checking the grid resolves it."""
    cell = max(dx, dy)
    if target_radius is None:
        return DEFAULT_RADIUS_CELLS * cell
    rho = positive_float(target_radius, "target_radius")
    if rho < cell:
        raise ProblemValueError(
            "axes",
            f"grid too coarse for the target disc: spacing {cell:.6g} exceeds target_radius {rho:.6g}"
            " (refine the grid or enlarge the disc)",
        )
    return rho


def _check_disc(dist: NDArray, rho: float, masked: NDArray) -> None:
    """The disc must hold no masked node and leave nodes outside it to march."""
    inside = dist < rho
    if (inside & masked).any() or masked.flat[np.argmin(dist)]:
        raise ProblemValueError("target", f"the target disc (radius {rho:.6g}) touches masked nodes")
    if inside.all():
        raise ProblemValueError("target_radius", f"the target disc (radius {rho:.6g}) covers the whole grid")


def _march(
    phi: NDArray, l: NDArray, masked: NDArray, spacing: tuple[float, float], order: int
) -> tuple[NDArray, NDArray]:
    """Travel time from ``φ = 0`` at speed ``1/l`` and the nodes it reached (scikit-fmm)."""
    speed = np.where(masked, 1.0, 1.0 / np.where(masked, 1.0, l))
    phi_m = np.ma.MaskedArray(phi, mask=masked)
    travel = skfmm.travel_time(phi_m, speed, dx=[float(spacing[0]), float(spacing[1])], order=order)
    reached = ~np.ma.getmaskarray(travel)
    data = np.ma.getdata(travel).astype(np.float64, copy=True)
    reached &= np.isfinite(data)
    data[~reached] = 0.0
    return data, reached
