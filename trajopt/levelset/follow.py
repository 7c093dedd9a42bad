"""A robust path follower: integrate the closed loop ``ṙ = σ u`` down a cost-to-go field.

:func:`follow_path` steps ``r ← r + Δt σ u(r)`` with the feedback law (2.8)/(6.15) from a
start to the target and returns a :class:`FollowResult` with a status. Plain gradient descent
on a fast-marched field stalls on cut loci and saddles (where central differences of the two
sides cancel) and may slide into an obstacle, so every step is guarded:

* a step that would leave the grid is clamped onto its edge (the path slides along it);
* a step is taken only if it crosses no cell of an unreachable or masked
  node (checked exactly, cell by cell, along the segment), and lowers the interpolated ``J``;
* where ``|∇J|`` is below ``grad_tol`` × the local cost (the eikonal equation gives
  ``|∇J| = l``), where the step would be shorter than ``min_step_fraction`` of a cell, or
  where a step is refused, the follower falls back to a discrete step: to the node of lowest
  ``J`` among the nearest node and its 8 neighbours that is lower than the current ``J`` and
  reachable along a clear segment, or, wedged in a masked corner, a short detour over nodes
  (onto the nearest node, then down node by node);
* it stops as ``"reached"`` within ``handoff_radius`` (default one cell) of the target, as
  ``"stalled"`` when no step lowers ``J``, as ``"max_steps"`` after ``max_steps`` steps, and
  returns ``"unreachable"`` at once for a start in a masked or cut-off cell.

Every Euler step and every fallback ends strictly lower in ``J`` than it started, so the
follower cannot cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.checks import count, fraction, positive_float
from trajopt.levelset.feedback import LevelSetFeedback
from trajopt.levelset.field import CostToGo, check_point
from trajopt.levelset.kernels import PACK_GRAD_X, interpolate

__all__ = ["FollowStatus", "FollowResult", "follow_path", "segment_is_clear"]

#: the 3 × 3 neighbourhood of a node, itself included
_NEIGHBOURS = tuple((di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1))
#: most nodes a fallback detour visits
_DETOUR_NODES = 4
#: how close to a cell boundary a point counts as touching both cells (in cells)
_TOUCH = 1e-9


class FollowStatus(str, Enum):
    """How :func:`follow_path` ended (compares equal to its string value)."""

    REACHED = "reached"
    UNREACHABLE = "unreachable"
    STALLED = "stalled"
    MAX_STEPS = "max_steps"


@dataclass(frozen=True, eq=False)
class FollowResult:
    """A followed path.

    Attributes
    ----------
    status : FollowStatus
    message : str
        One line: what happened, where.
    path : ndarray, shape (N, 2)
        Positions ``r_0 … r_{N−1}`` (length units); ``path[0]`` is the start.
    times : ndarray, shape (N,)
        Time at each position: Euler steps advance it by their ``Δt``, discrete fallback
        steps by ``|Δr| / u_max`` (as if flown at saturation).
    controls : ndarray, shape (N − 1, 2)
        The control ``u`` applied on each step (``ṙ = σ u``); on a fallback step the
        saturated control along the step.
    values : ndarray, shape (N,)
        ``J`` at each position: decreasing at every step except the snap onto a node that
        starts a fallback detour (by less than one cell's cost), and lower at the end of
        every Euler step or fallback than before it.
    fallbacks : int
        How many times the discrete fallback replaced an Euler step.
    """

    status: FollowStatus
    message: str
    path: NDArray[np.float64]
    times: NDArray[np.float64]
    controls: NDArray[np.float64]
    values: NDArray[np.float64]
    fallbacks: int

    @property
    def reached(self) -> bool:
        """Whether the target was reached."""
        return self.status is FollowStatus.REACHED

    @property
    def steps(self) -> int:
        """Number of steps taken."""
        return len(self.path) - 1

    @property
    def length(self) -> float:
        """Arc length of the path (length units)."""
        return float(np.hypot(*np.diff(self.path, axis=0).T).sum())


def follow_path(
    field: CostToGo,
    start: ArrayLike,
    *,
    gain: float = 1.0,
    u_max: float = 1.0,
    motion_sign: int = 1,
    dt: float | None = None,
    max_steps: int | None = None,
    handoff_radius: float | None = None,
    step_fraction: float = 0.5,
    grad_tol: float = 1e-3,
    min_step_fraction: float = 1e-3,
) -> FollowResult:
    """Follow ``ṙ = σ u``, ``u = −σ K ∇J(r)`` saturated at ``u_max`` (2.8)/(6.15), from ``start``.

    Parameters
    ----------
    field : CostToGo
        The cost-to-go to follow.
    start : array_like, shape (2,)
        ``r_0``, inside the grid (length units).
    gain, u_max, motion_sign
        The feedback law, as :class:`~trajopt.levelset.feedback.LevelSetFeedback`: ``ṙ = σ u``
        (σ = −1 for the leader-relative position of (6.13), which moves by ``−u``).
    dt : float, optional
        Euler time step; default ``step_fraction × min(dx, dy) / u_max``. A step longer than
        ``step_fraction × min(dx, dy)`` is shortened to that length (and its ``Δt`` with it).
    max_steps : int, optional
        Step budget; default ``20 (nx + ny) / step_fraction``.
    handoff_radius : float, optional
        Stop as ``"reached"`` within this distance of the target; default ``max(dx, dy)``
        (one cell), inside the target disc. At most the disc radius.
    step_fraction : float
        Longest step, in cells, in ``(0, 1]``.
    grad_tol : float
        Near-zero-gradient guard: fall back where ``|∇J| < grad_tol · l`` (≥ 0).
    min_step_fraction : float
        No-progress guard: fall back where an Euler step would be shorter than this many cells.

    Returns
    -------
    FollowResult
        Status ``"reached"``, ``"unreachable"`` (the start's cell is masked or cut off from
        the target), ``"stalled"`` or ``"max_steps"``, with a one-line message.

    Raises
    ------
    ProblemValueError
        ``"start"`` outside the grid or not finite, or an option out of range (named).
    """
    law = LevelSetFeedback(field, gain, u_max, motion_sign)
    r0 = check_point(start, "start", field.x, field.y)
    settings = _settings(field, law, dt, max_steps, handoff_radius, step_fraction, grad_tol, min_step_fraction)
    if not field.is_valid_at(r0):
        why = "it lies in a masked cell" if field.masked[field.node_of(r0)] else "its cell is cut off from the target"
        message = f"the target is unreachable from r0={_point(r0)}: {why}"
        return _result(FollowStatus.UNREACHABLE, message, [r0], [0.0], [], [field.value_at(r0)], 0)
    return _trace(field, law, r0, settings)


@dataclass(frozen=True)
class _Settings:
    """The follower's checked options (times in s, lengths in the map's units)."""

    dt: float
    budget: int
    handoff: float
    grad_tol: float
    shortest: float
    longest: float


def _settings(
    field: CostToGo,
    law: LevelSetFeedback,
    dt: float | None,
    max_steps: int | None,
    handoff_radius: float | None,
    step_fraction: float,
    grad_tol: float,
    min_step_fraction: float,
) -> _Settings:
    """Check :func:`follow_path`'s options and fill in the defaults."""
    cell_min, cell_max = min(field.spacing), max(field.spacing)
    step_fraction = fraction(step_fraction, "step_fraction", low_open=True)
    longest = step_fraction * cell_min
    default_budget = int(20 * sum(field.shape) / step_fraction)
    budget = default_budget if max_steps is None else count(max_steps, "max_steps")
    handoff = cell_max if handoff_radius is None else positive_float(handoff_radius, "handoff_radius")
    if handoff > field.target_radius:
        raise ProblemValueError(
            "handoff_radius", f"must be at most the target radius {field.target_radius:.6g}, got {handoff:.6g}"
        )
    return _Settings(
        dt=longest / law.u_max if dt is None else positive_float(dt, "dt"),
        budget=budget,
        handoff=handoff,
        grad_tol=positive_float(grad_tol, "grad_tol", allow_zero=True),
        shortest=positive_float(min_step_fraction, "min_step_fraction") * cell_min,
        longest=longest,
    )


def _trace(field: CostToGo, law: LevelSetFeedback, r0: NDArray, settings: _Settings) -> FollowResult:
    """The guarded stepping loop of :func:`follow_path`."""
    r, value, t = r0, field.value_at(r0), 0.0
    path, times, controls, values, fallbacks = [r0], [0.0], [], [value], 0
    while True:
        distance = math.dist(r, field.target)
        if distance <= settings.handoff:
            status = FollowStatus.REACHED
            msg = f"reached within {distance:.3g} of the target in {len(controls)} steps"
            msg += f" ({fallbacks} discrete fallbacks)"
            break
        if len(controls) >= settings.budget:
            status = FollowStatus.MAX_STEPS
            msg = f"not reached within max_steps={settings.budget}: stopped {distance:.3g} from the target"
            msg += f" at {_point(r)}"
            break
        step = _euler_step(field, law, r, value, settings)
        moves = [step] if step is not None else _fallback_moves(field, law, r, value)
        fallbacks += step is None and bool(moves)
        if not moves:
            status = FollowStatus.STALLED
            msg = f"stalled at {_point(r)}, {distance:.3g} from the target: no step lowers J = {value:.6g}"
            break
        for r, value, u, step_dt in moves:
            t += step_dt
            path.append(r)
            times.append(t)
            controls.append(u)
            values.append(value)
    return _result(status, msg, path, times, controls, values, fallbacks)


def _point(r: NDArray) -> str:
    """``(x, y)`` for a message."""
    return f"({r[0]:.6g}, {r[1]:.6g})"


def _euler_step(field: CostToGo, law: LevelSetFeedback, r: NDArray, value: float, settings: _Settings):
    """One guarded Euler step ``r + Δt σ u(r)``: ``(r_new, J_new, u, Δt)`` or None if refused."""
    gx, gy, _ = interpolate(field.packed, *field.lattice, r[0], r[1], PACK_GRAD_X)
    if math.hypot(gx, gy) <= settings.grad_tol * field.cost[field.node_of(r)]:
        return None
    ux, uy = law.control(r[0], r[1])
    dt = settings.dt
    vx, vy = law.motion_sign * ux * dt, law.motion_sign * uy * dt
    length = math.hypot(vx, vy)
    if length < settings.shortest:
        return None
    shrink = min(1.0, settings.longest / length)
    new = field.clamp((r[0] + shrink * vx, r[1] + shrink * vy))
    if not segment_is_clear(field, r, new):
        return None
    new_value = field.value_at(new)
    if not new_value < value:
        return None
    return new, new_value, (ux, uy), shrink * dt


def _fallback_moves(field: CostToGo, law: LevelSetFeedback, r: NDArray, value: float) -> list:
    """Discrete moves from ``r`` that end below ``J = value`` (empty when there are none).

    First a single move to the lowest node of the 3 × 3 block around ``r``'s nearest node
    that is below ``value`` along a clear segment. Failing that (``r`` wedged against a
    masked corner, lower than every node it can see), a detour: onto the nearest node, then
    node to lowest clear neighbour until ``J`` is below ``value`` (at most
    :data:`_DETOUR_NODES` nodes). A fast-marched node always has a lower upwind neighbour,
    so the detour only fails where the march left a local minimum.
    """
    lower = _lowest_clear_neighbour(field, r, value)
    if lower is not None:
        return [_discrete_move(law, r, lower)]
    i, j = field.node_of(r)
    here = (np.array([field.x[i], field.y[j]]), float(field.J[i, j]))
    if not segment_is_clear(field, r, here[0]):
        return []
    moves = [_discrete_move(law, r, here)] if math.dist(r, here[0]) > 0.0 else []
    for _ in range(_DETOUR_NODES):
        lower = _lowest_clear_neighbour(field, here[0], here[1])
        if lower is None:
            return []
        moves.append(_discrete_move(law, here[0], lower))
        here = lower
        if here[1] < value:
            return moves
    return []


def _lowest_clear_neighbour(field: CostToGo, r: NDArray, below: float) -> tuple[NDArray, float] | None:
    """``(node, J)`` of the lowest reachable node of the 3 × 3 block around ``r``'s nearest
    node with ``J < below`` and a clear segment from ``r``, or None."""
    i0, j0 = field.node_of(r)
    nx, ny = field.shape
    best = None
    for di, dj in _NEIGHBOURS:
        i, j = i0 + di, j0 + dj
        if not (0 <= i < nx and 0 <= j < ny and field.reachable[i, j]):
            continue
        candidate = float(field.J[i, j])
        if candidate >= below or (best is not None and candidate >= best[1]):
            continue
        node = np.array([field.x[i], field.y[j]])
        if segment_is_clear(field, r, node):
            best = (node, candidate)
    return best


def _discrete_move(law: LevelSetFeedback, r: NDArray, to: tuple[NDArray, float]):
    """The move ``(node, J, u, Δt)`` from ``r`` to a node, flown at saturation."""
    node, value = to
    length = math.hypot(node[0] - r[0], node[1] - r[1])
    scale = law.motion_sign * law.u_max / length
    return node, value, (scale * (node[0] - r[0]), scale * (node[1] - r[1])), length / law.u_max


def segment_is_clear(field: CostToGo, a: ArrayLike, b: ArrayLike) -> bool:
    """Whether the segment ``a → b`` stays within cells of reachable nodes.

    The cell of node ``(i, j)`` is the rectangle of half a spacing around it. The segment is
    cut where it crosses cell boundaries; the cell of every piece, and every cell touching a
    crossing point (both cells when the point is on a shared edge, all four at a corner, so a
    diagonal step cannot slip between two masked cells), must belong to a reachable node.
    """
    x0, y0, dx, dy = field.lattice
    ax, ay = (float(a[0]) - x0) / dx, (float(a[1]) - y0) / dy
    bx, by = (float(b[0]) - x0) / dx, (float(b[1]) - y0) / dy
    cuts = sorted({0.0, 1.0, *_crossings(ax, bx), *_crossings(ay, by)})
    probes = [0.5 * (s + t) for s, t in zip(cuts, cuts[1:])] + cuts
    reachable = field.reachable
    nx, ny = field.shape
    for s in probes:
        for i in _touching(ax + s * (bx - ax), nx):
            for j in _touching(ay + s * (by - ay), ny):
                if not reachable[i, j]:
                    return False
    return True


def _crossings(fa: float, fb: float) -> list[float]:
    """Parameters ``s`` in (0, 1) where ``fa + s (fb − fa)`` crosses a half-integer (a cell edge)."""
    if fa == fb:
        return []
    lo, hi = min(fa, fb), max(fa, fb)
    first, last = math.ceil(lo - 0.5), math.floor(hi - 0.5)
    return [((k + 0.5) - fa) / (fb - fa) for k in range(first, last + 1) if 0.0 < ((k + 0.5) - fa) / (fb - fa) < 1.0]


def _touching(f: float, n: int) -> tuple[int, ...]:
    """Node indices whose closed cell holds the fractional coordinate ``f`` (clamped)."""
    k = int(math.floor(f + 0.5))
    if abs(f - (k - 0.5)) <= _TOUCH:
        nodes = (k - 1, k)
    elif abs(f - (k + 0.5)) <= _TOUCH:
        nodes = (k, k + 1)
    else:
        nodes = (k,)
    return tuple(sorted({min(max(m, 0), n - 1) for m in nodes}))


def _result(
    status: FollowStatus, message: str, path: list, times: list, controls: list, values: list, fallbacks: int
) -> FollowResult:
    """Pack the traced lists into a :class:`FollowResult`."""
    return FollowResult(
        status=status,
        message=message,
        path=np.array(path, dtype=np.float64).reshape(-1, 2),
        times=np.array(times, dtype=np.float64),
        controls=np.array(controls, dtype=np.float64).reshape(-1, 2),
        values=np.array(values, dtype=np.float64),
        fallbacks=fallbacks,
    )
