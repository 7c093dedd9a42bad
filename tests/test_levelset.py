"""Known-answer tests of the level-set cost-to-go (2.7), its feedback law (2.8)/(6.15) and
the guarded path follower."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from trajopt.errors import ProblemValueError
from trajopt.levelset import (
    FollowStatus,
    LevelSetFeedback,
    cost_to_go,
    follow_path,
    masked_gradient,
    segment_is_clear,
)

EXTENT = 2.0


def square(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Axes over ``[-2, 2]²`` with ``n`` nodes each, and their ``"ij"`` mesh."""
    x = np.linspace(-EXTENT, EXTENT, n)
    xx, yy = np.meshgrid(x, x, indexing="ij")
    return x, x.copy(), xx, yy


def entered_invalid_cells(field, path: np.ndarray, samples: int = 25) -> int:
    """How many densely sampled points of the path's segments lie in the cell of a node
    that is not reachable (independent of the follower's own segment check)."""
    s = np.linspace(0.0, 1.0, samples)
    pts = (path[:-1, None, :] * (1.0 - s)[None, :, None] + path[1:, None, :] * s[None, :, None]).reshape(-1, 2)
    (x0, y0), (dx, dy) = field.origin, field.spacing
    i = np.clip(np.rint((pts[:, 0] - x0) / dx).astype(int), 0, field.shape[0] - 1)
    j = np.clip(np.rint((pts[:, 1] - y0) / dy).astype(int), 0, field.shape[1] - 1)
    return int((~field.reachable[i, j]).sum())


# --- known answers -------------------------------------------------------------------------

def max_distance_error(n: int, target: tuple[float, float], order: int = 2) -> tuple[float, float]:
    """Grid spacing and max |J − |r − r_des|| for a unit cost on an n × n grid."""
    x, y, xx, yy = square(n)
    field = cost_to_go((x, y), np.ones((n, n)), target, order=order)
    return field.spacing[0], float(np.abs(field.J - np.hypot(xx - target[0], yy - target[1])).max())


def test_constant_cost_gives_distance_converging_at_first_order():
    """With l = 1, J is the Euclidean distance. scikit-fmm's second-order stencil does not
    give second order here: the max error falls at first order (fitted orders measured 0.84–1.09
    over four target positions, 0.93 for this one; about 1 also with a fixed disc radius), with a
    small constant (max error ≈ 0.14–0.16 h; the first-order stencil gives ≈ 1.2–1.9 h, order
    ≈ 0.77). Asserted: order ≥ 0.8, error ≤ 0.25 h, and ≥ 5× below the first-order stencil's."""
    target = (-0.7, 0.3)
    levels = np.array([max_distance_error(n, target) for n in (101, 201, 401, 801)])
    h, err = levels[:, 0], levels[:, 1]
    observed = np.polyfit(np.log(h), np.log(err), 1)[0]
    assert observed >= 0.8, f"observed order {observed:.2f}"
    assert np.all(err <= 0.25 * h), err / h
    _, err_first = max_distance_error(401, target, order=1)
    assert err[2] <= 0.2 * err_first


def gradient_angle_errors(n: int, target: tuple[float, float]) -> np.ndarray:
    """Angles (degrees) between ∇J and the exact (r − r_des)/|r − r_des| for a unit cost, at
    interior nodes more than 0.3 from the target."""
    x, y, xx, yy = square(n)
    field = cost_to_go((x, y), np.ones(xx.shape), target)
    d = np.hypot(xx - target[0], yy - target[1])
    dot = field.grad_x * (xx - target[0]) + field.grad_y * (yy - target[1])
    cosine = dot / np.hypot(field.grad_x, field.grad_y) / np.maximum(d, 1e-12)
    keep = d > 0.3
    keep[[0, -1], :] = keep[:, [0, -1]] = False
    return np.degrees(np.arccos(np.clip(cosine[keep], -1.0, 1.0)))


def test_gradient_is_unit_and_points_away_from_the_target_for_unit_cost():
    """Eikonal |∇J| = l, and ∇J along r − r_des with a direction error whose mean falls at
    first order (measured at h = 0.04, 0.02, 0.01, 0.005: mean 0.74°, 0.40°, 0.20°, 0.10°;
    max 3.5°, 2.9°, 1.9°, 1.1°, on the grid diagonals just outside the disc)."""
    x, y, xx, yy = square(201)
    target = (0.4, -0.2)
    field = cost_to_go((x, y), np.ones(xx.shape), target)
    away = np.hypot(xx - target[0], yy - target[1]) > 0.3
    assert np.abs(np.hypot(field.grad_x, field.grad_y)[away] - 1.0).max() < 0.02
    coarse, fine = gradient_angle_errors(201, target), gradient_angle_errors(401, target)
    assert coarse.max() < 3.5 and coarse.mean() < 0.5
    assert fine.max() < coarse.max() and fine.mean() < 0.6 * coarse.mean()


def test_anisotropic_spacing_still_gives_distance():
    x = np.linspace(-EXTENT, EXTENT, 401)
    y = np.linspace(-1.0, 1.0, 51)
    xx, yy = np.meshgrid(x, y, indexing="ij")
    field = cost_to_go((x, y), np.ones(xx.shape), (0.3, 0.1))
    assert field.target_radius == pytest.approx(2 * (y[1] - y[0]))
    err = np.abs(field.J - np.hypot(xx - 0.3, yy - 0.1)).max()
    assert err < 0.5 * max(field.spacing)  # measured 0.39 max(dx, dy) at dy = 4 dx


def test_masked_gradient_is_exact_for_a_linear_field_next_to_invalid_nodes():
    x, y, xx, yy = square(21)
    J = 3.0 * xx - 2.0 * yy
    valid = np.ones(J.shape, dtype=bool)
    valid[5:8, 9:12] = False
    valid[0, :] = False
    gx, gy = masked_gradient(np.where(valid, J, 1e9), valid, (x[1] - x[0], y[1] - y[0]))
    assert np.allclose(gx[valid], 3.0) and np.allclose(gy[valid], -2.0)
    assert not gx[~valid].any() and not gy[~valid].any()


# --- walls, masks, the follower ----------------------------------------------------------

def wall_with_gap(xx: np.ndarray, yy: np.ndarray) -> np.ndarray:
    """The wall |x| < 0.1 with a gap at 0.8 < y < 1.2."""
    return (np.abs(xx) < 0.1) & (np.abs(yy - 1.0) > 0.2)


def gap_route_length(start, target) -> float:
    """Shortest path from start (x > 0) to target (x < 0), both below the gap, through it."""
    return math.dist(start, (0.1, 0.8)) + 0.2 + math.dist((-0.1, 0.8), target)


def test_high_cost_wall_is_walked_around_through_the_gap():
    x, y, xx, yy = square(201)
    cost = np.where(wall_with_gap(xx, yy), 1000.0, 1.0)
    start, target = (1.5, -1.5), (-1.5, 0.0)
    field = cost_to_go((x, y), cost, target)
    route = gap_route_length(start, target)
    assert field.value_at(start) == pytest.approx(route, rel=0.01)
    result = follow_path(field, start, gain=10.0)
    assert result.status == "reached", result.message
    through_wall = np.abs(result.path[:, 0]) < 0.1
    assert np.all(np.abs(result.path[through_wall, 1] - 1.0) <= 0.2 + field.spacing[1])
    assert result.length == pytest.approx(route, rel=0.02)


def obstacle_field(n: int = 161):
    """Unit cost with a masked wall (gap at 0.8 < y < 1.2) and a masked disc behind it."""
    x, y, xx, yy = square(n)
    mask = wall_with_gap(xx, yy) | (np.hypot(xx + 1.0, yy + 0.6) < 0.35)
    return cost_to_go((x, y), np.ones(xx.shape), (-1.0, -1.5), mask=mask)


@pytest.mark.parametrize("start", [(1.5, -1.5), (1.8, 1.9), (0.15, -0.5), (-1.0, 0.6), (-1.0, -0.2)])
def test_follower_never_enters_masked_cells_and_stops_at_the_target(start):
    field = obstacle_field()
    result = follow_path(field, start, gain=5.0)
    assert result.status == "reached", result.message
    assert entered_invalid_cells(field, result.path) == 0
    assert math.dist(result.path[-1], field.target) <= max(field.spacing)
    rises = np.diff(result.values)[np.diff(result.values) >= 0]
    assert len(rises) <= result.fallbacks and np.all(rises < max(field.spacing))
    assert len(result.times) == len(result.path) == len(result.controls) + 1


def test_cut_locus_behind_an_obstacle_is_left_by_the_discrete_fallback():
    """On the symmetry axis behind a disc obstacle the two sides' gradients cancel across the
    cut locus: descent runs into the obstacle and the discrete fallback picks a side."""
    x, y, xx, yy = square(161)
    mask = np.hypot(xx, yy) < 0.5
    field = cost_to_go((x, y), np.ones(xx.shape), (-1.5, 0.0), mask=mask)
    result = follow_path(field, (1.5, 0.0), gain=5.0)
    assert result.status == "reached", result.message
    assert result.fallbacks >= 1
    assert entered_invalid_cells(field, result.path) == 0
    assert result.length == pytest.approx(2 * math.sqrt(1.5**2 - 0.25) + 0.5 * 2 * math.asin(1 / 3), rel=0.03)


def test_segment_check_refuses_a_diagonal_slip_between_masked_cells():
    x, y, _, _ = square(11)
    mask = np.zeros((11, 11), dtype=bool)
    mask[6, 5] = mask[5, 6] = True
    field = cost_to_go((x, y), np.ones((11, 11)), (-1.6, -1.6), mask=mask, target_radius=0.4)
    assert not segment_is_clear(field, (x[5], y[5]), (x[6], y[6]))
    assert segment_is_clear(field, (x[5], y[5]), (x[4], y[4]))


def test_unreachable_start_is_a_status_not_an_exception():
    x, y, xx, yy = square(81)
    ring = np.abs(np.hypot(xx - 1.0, yy - 1.0) - 0.5) < 0.1
    field = cost_to_go((x, y), np.ones(xx.shape), (-1.0, -1.0), mask=ring)
    island = np.hypot(xx - 1.0, yy - 1.0) < 0.35
    assert not field.reachable[island].any() and np.all(field.J[island] == field.fill_value)
    assert field.fill_value > field.J[field.reachable].max()
    inside = follow_path(field, (1.0, 1.0))
    assert inside.status == FollowStatus.UNREACHABLE and "unreachable from r0" in inside.message
    on_ring = follow_path(field, (1.5, 1.0))
    assert on_ring.status == "unreachable" and "masked" in on_ring.message


def test_wake_sign_convention_flies_the_same_path_with_opposite_controls():
    """ṙ = −u (σ = −1, the leader-relative position of (6.13)): u = +K ∇J, same closed loop."""
    field = obstacle_field(81)
    plain = follow_path(field, (1.5, -1.5), gain=5.0)
    wake = follow_path(field, (1.5, -1.5), gain=5.0, motion_sign=-1)
    assert wake.status == "reached"
    assert np.allclose(wake.path, plain.path) and np.allclose(wake.controls, -plain.controls)


def test_step_budget_is_a_status():
    x, y, _, _ = square(81)
    field = cost_to_go((x, y), np.ones((81, 81)), (-1.5, -1.5))
    result = follow_path(field, (1.5, 1.5), max_steps=5)
    assert result.status == "max_steps" and result.steps == 5


def test_local_minimum_away_from_the_target_stalls_with_a_message():
    """Fast marching leaves no local minimum, so the stall is provoked on a hand-made field:
    a dip in J away from the target, where the gradient vanishes and no neighbour is lower."""
    x, y, xx, yy = square(81)
    field = cost_to_go((x, y), np.ones(xx.shape), (-1.5, -1.5))
    dip = np.where(field.reachable, field.J - 3.0 * np.exp(-((xx - 1.0) ** 2 + (yy - 1.0) ** 2) / 0.05), field.J)
    gx, gy = masked_gradient(dip, field.reachable, field.spacing)
    pitted = dataclasses.replace(field, J=dip, grad_x=gx, grad_y=gy)
    result = follow_path(pitted, (1.2, 1.1), gain=5.0)
    assert result.status == "stalled" and "no step lowers J" in result.message
    assert math.dist(result.path[-1], (1.0, 1.0)) <= max(field.spacing)


def test_infinite_cost_masks_a_node():
    x, y, xx, yy = square(41)
    cost = np.where(np.abs(xx) < 0.15, np.inf, 1.0)
    field = cost_to_go((x, y), cost, (-1.0, 0.0))
    assert field.masked[np.abs(xx) < 0.15].all()
    assert not field.reachable[xx > 0.15].any()


# --- the feedback law ----------------------------------------------------------------------

def unit_field(n: int = 201):
    x, y, _, _ = square(n)
    return cost_to_go((x, y), np.ones((n, n)), (-0.5, 0.25))


def test_feedback_points_down_the_gradient_and_saturates():
    field = unit_field()
    rng = np.random.default_rng(1)
    pts = rng.uniform(-1.9, 1.9, (300, 2))
    pts = pts[np.hypot(*(pts - field.target).T) > 0.3]
    low = LevelSetFeedback(field, gain=0.5, u_max=2.0)
    high = LevelSetFeedback(field, gain=10.0, u_max=0.7)
    wake = LevelSetFeedback(field, gain=10.0, u_max=0.7, motion_sign=-1)
    for p in pts:
        away = (p - field.target) / np.linalg.norm(p - field.target)
        u = low(p)
        assert np.dot(u, field.gradient_at(p)) < 0
        assert np.dot(u, away) / np.linalg.norm(u) < -math.cos(math.radians(6.0))
        assert np.linalg.norm(u) == pytest.approx(0.5, rel=0.03)
        assert np.linalg.norm(high(p)) == pytest.approx(0.7)
        assert np.allclose(wake(p), -high(p))


def _fly_held(law, start, hold: float, steps: int) -> np.ndarray:
    """Euler steps of ``ṙ = u(r)`` with ``u`` held for ``hold`` (a sampled loop); the positions."""
    r = [np.asarray(start, dtype=float)]
    for _ in range(steps):
        r.append(r[-1] + hold * law(r[-1]))
    return np.array(r)


def test_held_command_stops_on_the_target_disc_where_the_raw_law_chatters():
    """Unit cost: ``J = |r − r_des| − ρ`` outside the disc and ``|∇J| = 1``, so the bound
    ``J/(|∇J| Δt)`` is the distance to the disc over the hold. Flown from 1.5 away at a speed
    that crosses the disc (radius ρ ≈ 0.03) in one step, the held law lands on the disc edge and
    stays; the raw law (6.15) overshoots and keeps crossing the target."""
    field = unit_field()
    rho, hold = field.target_radius, 0.2
    start = field.target + np.array([1.5, 0.0])
    raw = _fly_held(LevelSetFeedback(field, gain=10.0, u_max=1.0), start, hold, 40)
    held = _fly_held(LevelSetFeedback(field, gain=10.0, u_max=1.0, hold=hold), start, hold, 40)
    d_raw = np.linalg.norm(raw - field.target, axis=1)
    d_held = np.linalg.norm(held - field.target, axis=1)
    # more than one held step from the disc the bound is inactive: steps of u_max·Δt straight in
    # (to the march's first-order accuracy in the gradient's direction)
    far = d_held[:-1] > rho + hold * 1.0 + 0.05
    assert far.sum() >= 5
    np.testing.assert_allclose(np.diff(d_held)[far], -hold * 1.0, atol=1e-4)
    # the held law ends on the disc and stays within a cell of its edge: no overshoot
    assert np.all(d_held[-10:] <= rho + field.spacing[0])
    assert np.all(np.diff(d_held) <= 1e-12)
    # the raw law's last steps jump across the target by about u_max·Δt
    assert d_raw[-10:].max() > 0.5 * hold
    # hold = 0 is the law as written
    law0 = LevelSetFeedback(field, gain=10.0, u_max=1.0, hold=0.0)
    p = field.target + np.array([0.05, 0.02])
    np.testing.assert_allclose(law0(p), LevelSetFeedback(field, gain=10.0, u_max=1.0)(p))


@pytest.mark.parametrize("hold", [-0.1, float("nan"), True, "0.2"])
def test_bad_hold_is_refused_naming_it(hold):
    with pytest.raises(ProblemValueError) as err:
        LevelSetFeedback(unit_field(), gain=1.0, u_max=1.0, hold=hold)
    assert err.value.field == "hold"


def test_feedback_is_continuous_away_from_cut_loci():
    """|Δu| ≤ C |δ| for small perturbations: the distance field's Hessian is 1/d, so with
    d ≥ 0.3 and K = 1 the Lipschitz constant is ~3; bilinear interpolation of a
    finite-difference gradient is allowed a factor 5 on that."""
    field = unit_field()
    law = LevelSetFeedback(field, gain=1.0, u_max=5.0)
    rng = np.random.default_rng(2)
    pts = rng.uniform(-1.9, 1.9, (300, 2))
    pts = pts[np.hypot(*(pts - field.target).T) > 0.3]
    for scale in (1e-2, 1e-4):
        delta = rng.normal(size=pts.shape) * scale * field.spacing[0]
        ratio = [np.linalg.norm(law(p + d) - law(p)) / np.linalg.norm(d) for p, d in zip(pts, delta)]
        assert max(ratio) < 5 * (1 / 0.3)


def test_feedback_clamps_outside_the_grid_and_refuses_nan():
    field = unit_field(51)
    law = LevelSetFeedback(field, gain=1.0, u_max=5.0)
    assert np.allclose(law((10.0, 0.3)), law((EXTENT, 0.3)))
    with pytest.raises(ProblemValueError) as err:
        law((np.nan, 0.0))
    assert err.value.field == "r_hat"


# --- the cost choice -----------------------------------------------------------------------

def test_log_cost_stays_near_the_straight_line_while_the_raw_cost_detours():
    """ξ falls by 10⁷ from the bottom edge to the top edge. With l = ξ the path between two
    points near the bottom goes to the cheapest region (the top edge) whatever the detour;
    with l = ln(ξ/ξ_min) + 1 it stays within a few per cent of the straight line."""
    x, y, xx, yy = square(161)
    xi = 10.0 ** (-7.0 * (yy + EXTENT) / (2 * EXTENT))
    start, target = (1.5, -1.5), (-1.5, -1.5)
    raw = follow_path(cost_to_go((x, y), xi, target), start, gain=1e9)
    log = follow_path(cost_to_go((x, y), xi, target, cost_kind="log"), start, gain=10.0)
    straight = math.dist(start, target)
    assert raw.status == "reached" and log.status == "reached"
    assert raw.length > 2.5 * straight and raw.path[:, 1].max() > 1.5
    assert log.length < 1.1 * straight and log.path[:, 1].max() < -1.0


# --- bad input -----------------------------------------------------------------------------

def bad_call(case: str):
    """Call ``cost_to_go``/``follow_path`` with one bad argument."""
    x, y, xx, yy = square(41)
    ones = np.ones(xx.shape)
    mask = np.hypot(xx - 1.0, yy) < 0.3
    if case == "target outside":
        return cost_to_go((x, y), ones, (2.5, 0.0))
    if case == "target masked":
        return cost_to_go((x, y), ones, (1.0, 0.0), mask=mask)
    if case == "cost zero":
        return cost_to_go((x, y), np.where(mask, 0.0, 1.0), (0.0, 0.0))
    if case == "cost nan":
        return cost_to_go((x, y), np.where(mask, np.nan, 1.0), (0.0, 0.0))
    if case == "cost negative":
        return cost_to_go((x, y), np.where(mask, -1.0, 1.0), (0.0, 0.0))
    if case == "axes non-uniform":
        return cost_to_go((x**3 / 4.0, y), ones, (0.0, 0.0))
    if case == "axes too coarse":
        return cost_to_go((x, y), ones, (0.0, 0.0), target_radius=0.05)
    if case == "start outside":
        return follow_path(cost_to_go((x, y), ones, (0.0, 0.0)), (0.0, 3.0))
    raise AssertionError(case)


@pytest.mark.parametrize(
    "case, field",
    [
        ("target outside", "target"),
        ("target masked", "target"),
        ("cost zero", "cost"),
        ("cost nan", "cost"),
        ("cost negative", "cost"),
        ("axes non-uniform", "axes"),
        ("axes too coarse", "axes"),
        ("start outside", "start"),
    ],
)
def test_bad_input_raises_naming_the_parameter(case, field):
    with pytest.raises(ProblemValueError) as err:
        bad_call(case)
    assert err.value.field == field
    assert str(err.value).startswith(f"{field}: ") and "\n" not in str(err.value)
