"""Fixed-horizon optimal path on a cost map: one parametric NLP, solved warm by IPOPT.

The problem is the metric (2.6) with the running cost (6.14) on the relative kinematics (6.13):

    minimise    J = ∫_0^{T_f} kappa c(r(t)) + u(t)^T R u(t) dt
    subject to  dr/dt = sigma u,        r(0) = r0,   r(T_f) = r_des,
                |u_y|, |u_z| <= u_max   (``bound="box"``)
                or also ||u|| <= u_max  (``bound="norm"``),
                r(t) inside the cost map's rectangle,

where ``r = (y_L, z_L)`` is the target's (leader's) position seen from the follower, ``u`` the
follower's velocity command and ``sigma = -1`` (6.13): the follower moving by ``u`` moves the
relative position by ``-u``. ``sigma`` is :attr:`HorizonOptions.velocity_sign`.

Transcription (multiple shooting, exact for these dynamics): N intervals of width
``h = T_f / N``, piecewise-constant controls ``u_k`` on ``[t_k, t_{k+1}]``, node positions
``r_k`` with ``r_{k+1} = r_k + sigma h u_k`` as equality constraints (``r_0`` and ``r_N`` are
parameters, ``r_1 .. r_{N-1}`` decisions). The state cost is integrated by the trapezoidal
rule over the nodes, the control energy exactly (``h u_k^T R u_k``). Decision vector:
``x = [u_0, ..., u_{N-1}, r_1, ..., r_{N-1}]`` (each a 2-vector); constraints
``g = [r_{k+1} - r_k - sigma h u_k]_k`` then, with the norm bound, ``[|u_k|^2]_k``.

The NLP is built once per planner with parameters ``p = (r0, r_des, kappa)`` and called as a
function every planning cycle; ``casadi.nlpsol`` with the controls' bounds as variable bounds
solved faster here than ``Opti.to_function`` (about 5 ms against 7 ms cold on a 201 × 201
map, N = 50), where the bounds become general constraints. A warm solve starts from a plan
shifted along time (:meth:`HorizonPlanner.shift`) with its multipliers ``lam_x``, ``lam_g``.

Statuses are IPOPT's own ``return_status`` strings (e.g. ``"Solve_Succeeded"``) plus a
``success`` flag; this library does not depend on the solver layer, whose status table maps
these strings to trajopt's ``Status``. Two strings come from here rather than from IPOPT:
``"Infeasible_Problem_Detected"`` is also returned, without calling IPOPT, when the target
cannot be reached under the bounds or an endpoint lies off the map, and
``"Solver_Exception"`` when CasADi raises during the call.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from trajopt.errors import ProblemValueError, check_budget
from trajopt.guidance.costmap import CostMap
from trajopt.checks import positive_float

__all__ = [
    "HorizonOptions",
    "HorizonPlanner",
    "Plan",
    "SUCCESS_STATUSES",
    "PRECHECK_STATUS",
    "EXCEPTION_STATUS",
    "straight_path",
    "bent_starts",
    "minimum_horizon",
]

#: most multiple-shooting intervals of one horizon NLP (its variables, constraints and CasADi graph grow
#: linearly; 50 in the shipped files)
MAX_INTERVALS = 10_000

#: IPOPT return statuses counted as a usable solution.
SUCCESS_STATUSES = frozenset({"Solve_Succeeded", "Solved_To_Acceptable_Level"})
#: Status of a problem rejected before IPOPT runs (unreachable target, endpoint off the map).
PRECHECK_STATUS = "Infeasible_Problem_Detected"
#: Status when CasADi raises during the solver call.
EXCEPTION_STATUS = "Solver_Exception"

_BOUNDS = ("box", "norm")
#: Relative slack of the reachability test, below IPOPT's bound relaxation (1e-8).
_REACH_RTOL = 1e-9
#: Fraction of the map's size by which the path is kept inside its edges (the spline is 0 off it).
_MAP_MARGIN = 1e-6


def _check_weight(name: str, R: tuple[tuple[float, float], tuple[float, float]]) -> None:
    """Raise unless ``R`` is a finite, symmetric, positive definite 2 × 2 matrix."""
    mat = np.asarray(R, dtype=float)
    if mat.shape != (2, 2) or not np.all(np.isfinite(mat)):
        raise ProblemValueError(name, f"must be a finite 2 x 2 matrix, got shape {mat.shape}")
    if not np.allclose(mat, mat.T):
        raise ProblemValueError(name, "must be symmetric")
    if np.linalg.eigvalsh(mat).min() <= 0:
        raise ProblemValueError(name, f"must be positive definite, eigenvalues {np.linalg.eigvalsh(mat)}")


def _check_kappa(value: float, name: str = "kappa") -> float:
    """``value`` as a float, or raise unless it is finite and ≥ 0."""
    value = float(value)
    if not (math.isfinite(value) and value >= 0):
        raise ProblemValueError(name, f"must be finite and >= 0, got {value}")
    return value


@dataclass(frozen=True)
class HorizonOptions:
    """Settings of the horizon NLP (2.6)/(6.14); validated on construction.

    Parameters
    ----------
    intervals : int
        N, the number of transcription intervals (≥ 2).
    horizon : float
        T_f, the horizon length (s, > 0).
    u_max : float
        Bound on each velocity component (and on the norm with ``bound="norm"``), in position
        units per second (wingspans/s in the wake study; 0.7 in Fig 6.3).
    bound : {"box", "norm"}
        ``"box"``: ``|u_y|, |u_z| <= u_max``; ``"norm"``: additionally ``||u|| <= u_max``.
    R : 2 × 2 nested tuple
        Control weight of (2.6); symmetric positive definite.
    kappa : float
        Default weight of the map cost (6.14) (≥ 0); each solve may override it.
    velocity_sign : {-1.0, 1.0}
        sigma in ``dr/dt = sigma u``; -1 is (6.13) (``r`` is the target seen from the
        vehicle whose velocity is ``u``).
    max_iter : int
        IPOPT iteration limit (≥ 1).
    tol : float
        IPOPT convergence tolerance (> 0).
    warm_mu_init : float
        Initial barrier parameter of warm solves (> 0): small, since a warm start is close.
    warm_bound_push : float
        How far (absolute and relative) a warm start's primal and dual values are pushed
        inside their bounds (> 0).

    Raises
    ------
    ProblemValueError
        Naming the field that is out of range.
    """

    intervals: int = 50
    horizon: float = 5.0
    u_max: float = 0.7
    bound: str = "box"
    R: tuple[tuple[float, float], tuple[float, float]] = ((1.0, 0.0), (0.0, 1.0))
    kappa: float = 1.0
    velocity_sign: float = -1.0
    max_iter: int = 200
    tol: float = 1e-8
    warm_mu_init: float = 1e-4
    warm_bound_push: float = 1e-6

    def __post_init__(self) -> None:
        R = tuple(tuple(float(v) for v in row) for row in np.asarray(self.R, dtype=float).reshape(-1, 2))
        object.__setattr__(self, "R", R)
        if int(self.intervals) != self.intervals or self.intervals < 2:
            raise ProblemValueError("intervals", f"must be an integer >= 2, got {self.intervals}")
        check_budget("intervals", int(self.intervals), limit=MAX_INTERVALS, what="multiple-shooting intervals")
        if int(self.max_iter) != self.max_iter or self.max_iter < 1:
            raise ProblemValueError("max_iter", f"must be an integer >= 1, got {self.max_iter}")
        for name in ("horizon", "u_max", "tol", "warm_mu_init", "warm_bound_push"):
            positive_float(float(getattr(self, name)), name)
        _check_weight("R", self.R)
        _check_kappa(self.kappa)
        if self.bound not in _BOUNDS:
            raise ProblemValueError("bound", f"must be one of {', '.join(_BOUNDS)}, got {self.bound!r}")
        if self.velocity_sign not in (-1.0, 1.0):
            raise ProblemValueError("velocity_sign", f"must be -1 or 1, got {self.velocity_sign}")

    @property
    def step(self) -> float:
        """Interval width ``h = T_f / N`` (s)."""
        return self.horizon / self.intervals


@dataclass(frozen=True, eq=False)
class Plan:
    """One horizon solution (or a shifted one), with what the solver said.

    Attributes
    ----------
    times : ndarray, shape (N+1,)
        Node times relative to the planning instant, ``0 .. T_f`` (s).
    positions : ndarray, shape (N+1, 2)
        Planned relative positions ``r_k`` at the nodes.
    controls : ndarray, shape (N, 2)
        Piecewise-constant velocity commands ``u_k`` on ``[t_k, t_{k+1}]``.
    target : ndarray, shape (2,)
        ``r_des`` the plan was solved for.
    kappa : float
        Map-cost weight it was solved with.
    objective : float
        J of (2.6) for ``positions``/``controls`` under the transcription's quadrature; inf
        for a problem rejected before IPOPT.
    status : str
        IPOPT's ``return_status`` (or :data:`PRECHECK_STATUS`, :data:`EXCEPTION_STATUS`).
    success : bool
        ``status`` in :data:`SUCCESS_STATUSES` and every value finite.
    iterations : int
        IPOPT iterations (0 when rejected before IPOPT).
    solve_seconds : float
        Wall time of the solver call (s).
    message : str
        One line for logs and reports.
    warm : bool
        Whether the solve was warm-started.
    shifted_by : float
        Time the plan has been shifted since it was solved (s); 0 for a fresh solve. A
        shifted plan keeps the report (status, success, ...) of the solve it came from.
    lam_x, lam_g : ndarray
        Multipliers of the variable bounds and constraints, in the NLP's layout (see the
        module docstring), for warm starts.
    """

    times: np.ndarray
    positions: np.ndarray
    controls: np.ndarray
    target: np.ndarray
    kappa: float
    objective: float
    status: str
    success: bool
    iterations: int
    solve_seconds: float
    message: str
    warm: bool = False
    shifted_by: float = 0.0
    lam_x: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    lam_g: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)


def minimum_horizon(r0: np.ndarray, r_des: np.ndarray, u_max: float, bound: str = "box") -> float:
    """Shortest horizon T_f that reaches ``r_des`` from ``r0`` under the velocity bound.

    Parameters
    ----------
    r0, r_des : array_like, shape (2,)
    u_max : float
        Velocity bound (position units per second, > 0).
    bound : {"box", "norm"}

    Returns
    -------
    float
        ``max_i |r_des,i - r0,i| / u_max`` for the box, ``||r_des - r0|| / u_max`` for the norm
        (s). At this horizon the binding component runs at its bound throughout (Fig 6.3:
        ``|V_y| = 0.7`` for the whole path).
    """
    delta = np.asarray(r_des, dtype=float) - np.asarray(r0, dtype=float)
    distance = np.linalg.norm(delta) if bound == "norm" else np.abs(delta).max()
    return float(distance / u_max)


def straight_path(
    r0: np.ndarray, r_des: np.ndarray, horizon: float, intervals: int, velocity_sign: float = -1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The constant-velocity path ``r(t) = r0 + (r_des - r0) t / T_f``.

    With ``kappa = 0`` it is the minimum-energy optimum of (2.6) whenever it satisfies the
    bounds (Jensen: the mean of ``u`` is fixed, and ``u^T R u`` is strictly convex).

    Parameters
    ----------
    r0, r_des : array_like, shape (2,)
    horizon : float
        T_f (s).
    intervals : int
        N.
    velocity_sign : float
        sigma of ``dr/dt = sigma u``.

    Returns
    -------
    times : ndarray, shape (N+1,)
    positions : ndarray, shape (N+1, 2)
    controls : ndarray, shape (N, 2)
        ``(r_des - r0) / (sigma T_f)`` on every interval.
    """
    r0 = np.asarray(r0, dtype=float)
    r_des = np.asarray(r_des, dtype=float)
    times = np.linspace(0.0, horizon, intervals + 1)
    positions = r0 + np.outer(times / horizon, r_des - r0)
    controls = np.tile((r_des - r0) / (velocity_sign * horizon), (intervals, 1))
    return times, positions, controls


def bent_starts(
    r0: np.ndarray, r_des: np.ndarray, options: HorizonOptions, bounds: tuple[tuple[float, float], tuple[float, float]],
    amplitudes: tuple[float, ...] = (-1.5, -0.75, 0.75, 1.5),
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Initial paths for a multi-start: the straight path bent across itself.

    Each path is ``r0 + (r_des − r0) s + a b(s) n`` at the nodes ``s = t_k / T_f``, with ``n``
    the unit normal of the straight line, ``b`` a half sine ``sin(π s)`` or a full one
    ``sin(2π s)`` and ``a`` each of ``amplitudes`` (length units), clipped into ``bounds``
    (a hair inside), with the controls that fly it clipped to ``±u_max``: a start need not be
    feasible, only in another basin.

    Returns
    -------
    list of (positions (N+1, 2), controls (N, 2))
    """
    r0, r_des = np.asarray(r0, dtype=float), np.asarray(r_des, dtype=float)
    times, straight, _ = straight_path(r0, r_des, options.horizon, options.intervals, options.velocity_sign)
    s = times / options.horizon
    d = r_des - r0
    length = float(np.linalg.norm(d))
    normal = np.array([-d[1], d[0]]) / length if length > 0 else np.array([0.0, 1.0])
    (y0, y1), (z0, z1) = bounds
    inset = 1e-3 * max(y1 - y0, z1 - z0)
    lo, hi = np.array([y0 + inset, z0 + inset]), np.array([y1 - inset, z1 - inset])
    out = []
    for shape in (np.sin(np.pi * s), np.sin(2 * np.pi * s)):
        for a in amplitudes:
            q = np.clip(straight + a * shape[:, None] * normal, lo, hi)
            q[0], q[-1] = r0, r_des
            u = np.clip(np.diff(q, axis=0) / (options.velocity_sign * options.step), -options.u_max, options.u_max)
            out.append((q, u))
    return out


def _as_point(name: str, value: np.ndarray) -> np.ndarray:
    """``value`` as a finite float array of shape (2,), or a ProblemValueError naming it."""
    point = np.asarray(value, dtype=float).reshape(-1)
    if point.shape != (2,) or not np.all(np.isfinite(point)):
        raise ProblemValueError(name, f"must be 2 finite numbers (y, z), got {value!r}")
    return point


def _interval_average(values: np.ndarray, step: float, shift: float, rate: float, tail: np.ndarray) -> np.ndarray:
    """Average of a piecewise-constant signal over each interval mapped to old time.

    ``values[k]`` holds on ``[k h, (k+1) h]``; past the end the signal equals ``tail``. New
    interval k is the old-time interval ``[shift + rate k h, shift + rate (k+1) h]``; the
    average is taken from the signal's running integral, so shifted controls integrate exactly
    to the shifted positions. Shapes: values (N, m), tail (m,) → (N, m).
    """
    n = values.shape[0]
    end = n * step
    nodes = np.arange(n + 1) * step
    running = np.vstack([np.zeros(values.shape[1]), np.cumsum(values * step, axis=0)])
    query = shift + rate * nodes
    inside = np.minimum(query, end)
    integral = np.column_stack([np.interp(inside, nodes, running[:, j]) for j in range(values.shape[1])])
    integral += np.outer(query - inside, tail)
    return np.diff(integral, axis=0) / (rate * step)


def _node_values(values: np.ndarray, step: float, shift: float, rate: float) -> np.ndarray:
    """Node values (N+1, m) interpolated at old times ``shift + rate t_k``, held at the last node."""
    nodes = np.arange(values.shape[0]) * step
    query = np.minimum(shift + rate * nodes, nodes[-1])
    return np.column_stack([np.interp(query, nodes, values[:, j]) for j in range(values.shape[1])])


class HorizonPlanner:
    """The horizon NLP (2.6)/(6.14) on a cost map, built once and solved per planning cycle.

    Parameters
    ----------
    cost_map : CostMap
        The running cost ``c(r)``; its B-spline is fitted once (and shared by planners on the
        same map). Paths are kept inside its rectangle.
    options : HorizonOptions

    Attributes
    ----------
    build_seconds : float
        Wall time of building the NLP and both solvers (including the spline fit if it was
        not fitted yet), in s.
    times : ndarray, shape (N+1,)
        Node times ``0 .. T_f``.

    Examples
    --------
    On a small map with a costly bump at the origin (the wake study's map is ``log xi``):

    >>> import numpy as np
    >>> from trajopt.guidance import CostMap, HorizonOptions, HorizonPlanner
    >>> y = z = np.linspace(-2.0, 2.0, 41)
    >>> Y, Z = np.meshgrid(y, z, indexing="ij")
    >>> cost_map = CostMap(y, z, 1.0 + 4.0 * np.exp(-(Y**2 + Z**2) / 0.5))
    >>> planner = HorizonPlanner(cost_map, HorizonOptions(horizon=5.0, u_max=0.7))
    >>> plan = planner.solve([-0.8, 1.4], [0.785, 0.0], kappa=2.0)
    >>> plan.success, plan.status
    (True, 'Solve_Succeeded')
    >>> warm = planner.shift(plan, 1.0, retime=True)  # the rest of the plan over a full horizon
    >>> estimate = plan.positions[5]                  # where the next cycle starts (here: on plan)
    >>> nxt = planner.solve(estimate, [0.785, 0.0], kappa=2.0, warm=warm)
    >>> nxt.success, bool(np.allclose(nxt.positions[-1], [0.785, 0.0]))
    (True, True)
    """

    def __init__(self, cost_map: CostMap, options: HorizonOptions | None = None) -> None:
        start = time.perf_counter()
        self.cost_map = cost_map
        self.options = options if options is not None else HorizonOptions()
        self.times = np.linspace(0.0, self.options.horizon, self.options.intervals + 1)
        self.times.setflags(write=False)
        nlp, self._objective = self._transcribe(cost_map.spline)
        self._cold = ca.nlpsol("horizon_cold", "ipopt", nlp, self._ipopt_options(warm=False))
        self._warm = ca.nlpsol("horizon_warm", "ipopt", nlp, self._ipopt_options(warm=True))
        self._lbx, self._ubx, self._lbg, self._ubg = self._bounds()
        self.build_seconds = time.perf_counter() - start

    # --- construction -------------------------------------------------------------------------

    def _cost(self, spline: ca.Function, nodes: ca.MX, controls: ca.MX, kappa: ca.MX) -> ca.MX:
        """J of (2.6)/(6.14): trapezoidal state cost plus exact control energy. nodes (2, N+1)."""
        opts = self.options
        weights = np.full(opts.intervals + 1, opts.step)
        weights[[0, -1]] *= 0.5
        state_cost = ca.mtimes(spline.map(opts.intervals + 1)(nodes), ca.DM(weights))
        energy = opts.step * ca.sum2(ca.sum1(controls * ca.mtimes(ca.DM(opts.R), controls)))
        return kappa * state_cost + energy

    def _transcribe(self, spline: ca.Function) -> tuple[dict, ca.Function]:
        """The NLP dict for nlpsol and the objective as a function of (nodes, controls, kappa)."""
        opts = self.options
        n = opts.intervals
        controls = ca.MX.sym("u", 2, n)
        interior = ca.MX.sym("r", 2, n - 1)
        p = ca.MX.sym("p", 5)
        nodes = ca.horzcat(p[0:2], interior, p[2:4])
        defects = nodes[:, 1:] - nodes[:, :-1] - opts.velocity_sign * opts.step * controls
        g = [ca.vec(defects)]
        if opts.bound == "norm":
            g.append(ca.sum1(controls**2).T)
        nlp = {
            "x": ca.vertcat(ca.vec(controls), ca.vec(interior)),
            "p": p,
            "f": self._cost(spline, nodes, controls, p[4]),
            "g": ca.vertcat(*g),
        }
        sym_nodes = ca.MX.sym("nodes", 2, n + 1)
        sym_controls = ca.MX.sym("controls", 2, n)
        kappa = ca.MX.sym("kappa")
        objective = ca.Function(
            "objective", [sym_nodes, sym_controls, kappa], [self._cost(spline, sym_nodes, sym_controls, kappa)]
        )
        return nlp, objective

    def _ipopt_options(self, *, warm: bool) -> dict:
        """Silent IPOPT options; warm ones start from the given primal-dual point."""
        opts = self.options
        ipopt = {"print_level": 0, "sb": "yes", "max_iter": int(opts.max_iter), "tol": opts.tol}
        if warm:
            push = opts.warm_bound_push
            ipopt.update(
                warm_start_init_point="yes",
                mu_init=opts.warm_mu_init,
                warm_start_bound_push=push,
                warm_start_bound_frac=push,
                warm_start_slack_bound_push=push,
                warm_start_slack_bound_frac=push,
                warm_start_mult_bound_push=push,
            )
        return {"print_time": False, "ipopt": ipopt}

    def _bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Variable bounds (controls by u_max, interior nodes by the map) and constraint bounds.

        The nodes' box is the map's rectangle shrunk by :data:`_MAP_MARGIN` of its size, so
        that IPOPT's relaxation of bounds (1e-8) never evaluates the spline off the map.
        """
        opts = self.options
        n = opts.intervals
        (y0, y1), (z0, z1) = self.cost_map.bounds
        dy, dz = _MAP_MARGIN * (y1 - y0), _MAP_MARGIN * (z1 - z0)
        y0, y1, z0, z1 = y0 + dy, y1 - dy, z0 + dz, z1 - dz
        lbx = np.concatenate([np.full(2 * n, -opts.u_max), np.tile([y0, z0], n - 1)])
        ubx = np.concatenate([np.full(2 * n, opts.u_max), np.tile([y1, z1], n - 1)])
        lbg = np.zeros(2 * n)
        ubg = np.zeros(2 * n)
        if opts.bound == "norm":
            lbg = np.concatenate([lbg, np.full(n, -np.inf)])
            ubg = np.concatenate([ubg, np.full(n, opts.u_max**2)])
        return lbx, ubx, lbg, ubg

    # --- layout -------------------------------------------------------------------------------

    def _pack(self, positions: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """Decision vector from node positions (N+1, 2) and controls (N, 2)."""
        return np.concatenate([controls.ravel(), positions[1:-1].ravel()])

    def _unpack(self, x: np.ndarray, r0: np.ndarray, r_des: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Node positions (N+1, 2) and controls (N, 2) from the decision vector."""
        n = self.options.intervals
        controls = x[: 2 * n].reshape(n, 2)
        positions = np.vstack([r0, x[2 * n :].reshape(n - 1, 2), r_des])
        return positions, controls

    # --- public -------------------------------------------------------------------------------

    def objective(self, positions: np.ndarray, controls: np.ndarray, kappa: float | None = None) -> float:
        """J of (2.6)/(6.14) for any path on this planner's nodes, with the NLP's quadrature.

        Parameters
        ----------
        positions : ndarray, shape (N+1, 2)
        controls : ndarray, shape (N, 2)
        kappa : float, optional
            Defaults to ``options.kappa``.

        Returns
        -------
        float
        """
        kappa = _check_kappa(self.options.kappa if kappa is None else kappa)
        value = self._objective(np.asarray(positions, float).T, np.asarray(controls, float).T, kappa)
        return float(value)

    def unreachable_reason(self, r0: np.ndarray, r_des: np.ndarray) -> str | None:
        """Why no path can exist between ``r0`` and ``r_des`` (shape (2,)), or None.

        Checks that both lie on the map and that ``r_des`` is within ``u_max T_f`` of ``r0``
        per axis (box) or in norm (norm bound).
        """
        opts = self.options
        for name, point in (("r0", r0), ("r_des", r_des)):
            if not self.cost_map.contains(point):
                return f"{name} = {point.tolist()} lies outside the cost map {self.cost_map.bounds}"
        need = minimum_horizon(r0, r_des, opts.u_max, opts.bound)
        if need > opts.horizon * (1.0 + _REACH_RTOL):
            return (
                f"target unreachable: it needs a horizon of {need:.6g} s at u_max = {opts.u_max:g} "
                f"({opts.bound} bound), the horizon is {opts.horizon:g} s"
            )
        return None

    def solve(
        self, r0: np.ndarray, r_des: np.ndarray, *, kappa: float | None = None, warm: Plan | None = None
    ) -> Plan:
        """Solve the horizon problem from ``r0`` to ``r_des``.

        Parameters
        ----------
        r0 : array_like, shape (2,)
            Initial relative position (the current estimate r̂_0).
        r_des : array_like, shape (2,)
            Relative position to reach at ``T_f``.
        kappa : float, optional
            Map-cost weight (≥ 0); defaults to ``options.kappa``.
        warm : Plan, optional
            Start from this plan's primal values and multipliers (normally
            ``self.shift(previous, T_e)``); cold (from the straight path) when None.

        Returns
        -------
        Plan
            Never raises on a failed solve: ``success`` is False and ``status``/``message``
            say why. An unreachable target or an endpoint off the map is reported as
            :data:`PRECHECK_STATUS` without calling IPOPT.

        Raises
        ------
        ProblemValueError
            For non-finite or mis-shaped ``r0``/``r_des``, a negative ``kappa``, or a ``warm``
            plan from a planner with a different layout.
        """
        r0 = _as_point("r0", r0)
        r_des = _as_point("r_des", r_des)
        kappa = _check_kappa(self.options.kappa if kappa is None else kappa)
        if warm is not None:
            self._check_warm(warm)
        reason = self.unreachable_reason(r0, r_des)
        if reason is not None:
            return self._rejected(r0, r_des, kappa, reason)
        return self._run_ipopt(r0, r_des, kappa, warm)

    def solve_starts(
        self, r0: np.ndarray, r_des: np.ndarray, starts: list[tuple[np.ndarray, np.ndarray]], *,
        kappa: float | None = None,
    ) -> list[Plan]:
        """Cold solves of the horizon problem from the straight path and from each of ``starts``.

        Parameters
        ----------
        r0, r_des, kappa
            As :meth:`solve`.
        starts : list of (positions (N+1, 2), controls (N, 2))
            Initial points (e.g. :func:`bent_starts`, or a fast-marching path of the same cost);
            their end nodes are not decisions (``r0`` and ``r_des`` are the NLP's parameters).

        Returns
        -------
        list of Plan
            The straight start's plan first, then one per start, in order; which to keep is the
            caller's choice (the lowest objective among the successful ones, or the lowest under
            an independent cost).
        """
        r0 = _as_point("r0", r0)
        r_des = _as_point("r_des", r_des)
        kappa = _check_kappa(self.options.kappa if kappa is None else kappa)
        reason = self.unreachable_reason(r0, r_des)
        if reason is not None:
            return [self._rejected(r0, r_des, kappa, reason)]
        plans = [self._run_ipopt(r0, r_des, kappa, None)]
        n = self.options.intervals
        for i, (positions, controls) in enumerate(starts):
            positions = np.asarray(positions, dtype=float)
            controls = np.asarray(controls, dtype=float)
            if positions.shape != (n + 1, 2) or controls.shape != (n, 2):
                raise ProblemValueError("starts", f"start {i}: expected positions ({n + 1}, 2) and controls ({n}, 2), "
                                                  f"got {positions.shape} and {controls.shape}")
            plans.append(self._run_ipopt(r0, r_des, kappa, None, x0=self._pack(positions, controls)))
        return plans

    def shift(self, plan: Plan, dt: float, *, retime: bool = False) -> Plan:
        """``plan`` moved ``dt`` seconds along time: a fallback or the next cycle's warm start.

        New node ``t_k`` takes the old plan at time ``tau_k = dt + rate t_k``:

        * ``retime=False`` (``rate = 1``): the plan as it would be flown on; past ``T_f`` it
          rests at its end with ``u = 0``. This is the fallback the receding loop applies when
          a solve fails.
        * ``retime=True`` (``rate = (T_f - dt) / T_f``): the rest of the path, ``[dt, T_f]``,
          spread over a full horizon (the same path flown more slowly, controls times
          ``rate``). With a fixed horizon the next optimum is close to this, and it is the
          better warm start: on a 201 × 201 map with kappa = 2, T_e = 1 s, N = 50, IPOPT took
          7 iterations from it, against 18 from the plain shift and 11 cold.

        Positions are interpolated at ``tau_k``; controls and interval multipliers averaged
        over ``[tau_k, tau_{k+1}]`` (so the result satisfies the dynamics exactly); past
        ``T_f`` bound multipliers are 0 and the dynamics multipliers keep their last value.
        With ``retime`` the dynamics and control-bound multipliers are scaled by ``rate``
        like the controls.

        Parameters
        ----------
        plan : Plan
            A plan of this planner.
        dt : float
            Shift (s, ≥ 0), normally the execution time T_e. ``retime`` needs ``dt < T_f``.
        retime : bool

        Returns
        -------
        Plan
            Same solver report as ``plan``, ``shifted_by`` increased by ``dt`` and the
            objective re-evaluated for the shifted path.
        """
        if not (math.isfinite(dt) and dt >= 0):
            raise ProblemValueError("dt", f"must be finite and >= 0, got {dt}")
        self._check_warm(plan)
        horizon = self.options.horizon
        if retime and dt >= horizon:
            raise ProblemValueError("dt", f"retiming needs dt < T_f = {horizon:g}, got {dt}")
        rate = (horizon - dt) / horizon if retime else 1.0
        h = self.options.step
        positions = _node_values(plan.positions, h, dt, rate)
        controls = rate * _interval_average(plan.controls, h, dt, rate, np.zeros(2))
        return replace(
            plan,
            positions=positions,
            controls=controls,
            objective=self.objective(positions, controls, plan.kappa),
            shifted_by=plan.shifted_by + dt,
            lam_x=self._shift_lam_x(plan.lam_x, dt, rate),
            lam_g=self._shift_lam_g(plan.lam_g, dt, rate),
        )

    # --- solving ------------------------------------------------------------------------------

    def _check_warm(self, plan: Plan) -> None:
        """Raise unless ``plan`` has this planner's shapes."""
        n = self.options.intervals
        shapes = (plan.positions.shape, plan.controls.shape, plan.lam_x.size, plan.lam_g.size)
        if shapes != ((n + 1, 2), (n, 2), self._lbx.size, self._lbg.size):
            raise ProblemValueError("warm", f"plan does not match this planner's layout (N = {n})")

    def _shift_lam_x(self, lam_x: np.ndarray, dt: float, rate: float) -> np.ndarray:
        """Shift the bound multipliers: controls' by interval averaging, nodes' by interpolation."""
        n, h = self.options.intervals, self.options.step
        lam_u = rate * _interval_average(lam_x[: 2 * n].reshape(n, 2), h, dt, rate, np.zeros(2))
        lam_nodes = np.vstack([np.zeros(2), lam_x[2 * n :].reshape(n - 1, 2), np.zeros(2)])
        lam_r = _node_values(lam_nodes, h, dt, rate)[1:-1]
        return np.concatenate([lam_u.ravel(), lam_r.ravel()])

    def _shift_lam_g(self, lam_g: np.ndarray, dt: float, rate: float) -> np.ndarray:
        """Shift the constraint multipliers: dynamics (tail = last value), norm (tail = 0)."""
        n, h = self.options.intervals, self.options.step
        dyn = lam_g[: 2 * n].reshape(n, 2)
        parts = [rate * _interval_average(dyn, h, dt, rate, dyn[-1]).ravel()]
        if lam_g.size > 2 * n:
            parts.append(_interval_average(lam_g[2 * n :].reshape(n, 1), h, dt, rate, np.zeros(1)).ravel())
        return np.concatenate(parts)

    def _rejected(self, r0: np.ndarray, r_des: np.ndarray, kappa: float, reason: str) -> Plan:
        """A failed Plan for a problem IPOPT is not asked to solve (the straight path, marked)."""
        opts = self.options
        times, positions, controls = straight_path(r0, r_des, opts.horizon, opts.intervals, opts.velocity_sign)
        return Plan(
            times=times,
            positions=positions,
            controls=controls,
            target=r_des,
            kappa=kappa,
            objective=float("inf"),
            status=PRECHECK_STATUS,
            success=False,
            iterations=0,
            solve_seconds=0.0,
            message=f"not solved: {reason}",
            lam_x=np.zeros(self._lbx.size),
            lam_g=np.zeros(self._lbg.size),
        )

    def _initial_point(self, r0: np.ndarray, r_des: np.ndarray, warm: Plan | None,
                       x0: np.ndarray | None = None) -> dict:
        """Solver arguments for the start: the warm plan with multipliers, ``x0``, or the straight path."""
        if x0 is not None:
            return {"x0": x0}
        if warm is not None:
            return {"x0": self._pack(warm.positions, warm.controls), "lam_x0": warm.lam_x, "lam_g0": warm.lam_g}
        opts = self.options
        _, positions, controls = straight_path(r0, r_des, opts.horizon, opts.intervals, opts.velocity_sign)
        return {"x0": self._pack(positions, controls)}

    def _run_ipopt(self, r0: np.ndarray, r_des: np.ndarray, kappa: float, warm: Plan | None,
                   x0: np.ndarray | None = None) -> Plan:
        """Call the cold or warm solver (from ``x0`` when given) and wrap its answer in a Plan."""
        solver = self._warm if warm is not None else self._cold
        args = self._initial_point(r0, r_des, warm, x0)
        start = time.perf_counter()
        try:
            sol = solver(
                p=np.concatenate([r0, r_des, [kappa]]), lbx=self._lbx, ubx=self._ubx, lbg=self._lbg, ubg=self._ubg,
                **args,
            )
        except RuntimeError as exc:
            seconds = time.perf_counter() - start
            failed = self._rejected(r0, r_des, kappa, f"CasADi raised: {exc}")
            return replace(failed, status=EXCEPTION_STATUS, solve_seconds=seconds, warm=warm is not None)
        seconds = time.perf_counter() - start
        stats = solver.stats()
        x = np.asarray(sol["x"], dtype=float).ravel()
        positions, controls = self._unpack(x, r0, r_des)
        status = str(stats.get("return_status", "unknown"))
        iterations = int(stats.get("iter_count", 0))
        objective = float(sol["f"])
        finite = bool(np.all(np.isfinite(x)) and math.isfinite(objective))
        success = status in SUCCESS_STATUSES and finite
        return Plan(
            times=self.times,
            positions=positions,
            controls=controls,
            target=r_des,
            kappa=kappa,
            objective=objective,
            status=status,
            success=success,
            iterations=iterations,
            solve_seconds=seconds,
            message=self._message(status, iterations, success, finite),
            warm=warm is not None,
            lam_x=np.asarray(sol["lam_x"], dtype=float).ravel(),
            lam_g=np.asarray(sol["lam_g"], dtype=float).ravel(),
        )

    @staticmethod
    def _message(status: str, iterations: int, success: bool, finite: bool) -> str:
        """One line describing the IPOPT outcome."""
        if success:
            return f"IPOPT {status} in {iterations} iterations"
        if not finite:
            return f"IPOPT {status} after {iterations} iterations with non-finite values"
        return f"IPOPT {status} after {iterations} iterations"
