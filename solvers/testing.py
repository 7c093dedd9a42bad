"""Standard instances with known answers that every back-end of a protocol must pass.

Each instance is a small frozen dataclass implementing one protocol of
:mod:`trajopt.solvers.protocols` directly (no study behind it), with its answer derived by hand
or in closed form and written down next to it, and the tolerance it is held to. A back-end
added to :data:`trajopt.solvers.METHODS` for a protocol is checked against that protocol's
instances by :func:`cases` and :func:`check` without anything else to write::

    from trajopt.solvers.testing import cases, check
    for method, instance in cases():
        check(method, instance)          # raises InstanceMismatch with every discrepancy

The instances use non-unit scales throughout (objective factors such as 3.7, noise
σ = 0.37, cost gradients ≠ 1, a non-diagonal control weight) so that a dropped factor,
a transposed matrix or a flipped sign changes the answer.

* :class:`QuadraticGridInstance` (:class:`~trajopt.solvers.protocols.GridProblem`) — a
  separable quadratic bowl (G1) whose minimiser (or maximiser) over the box is off the grid and
  whose best grid point is known per coordinate; with flagged and non-finite regions that must
  be ignored, and an all-flagged variant that must fail as ``infeasible``.
* :class:`AxisSubsetInstance`, :class:`PairSubsetInstance`, :class:`FrameSubsetInstance`
  (:class:`~trajopt.solvers.protocols.SubsetProblem`) — additive sensor Gramians (7.18) built
  from rank-one axis directions (S1) or from pair differences (S2), so that the best
  configuration under each metric is a small resource-allocation argument; a tight frame with
  a decoy that traps greedy selection (S3), which the exact back-ends must see through; and a
  rank-deficient design that must fail as ``infeasible``.
* :class:`LinearCostPlanInstance` (:class:`~trajopt.solvers.protocols.GuidanceProblem`) — the
  horizon NLP (2.6) on a linear cost map, whose discrete optimum is a parabola in time (P1);
  and an unreachable target that must fail as ``infeasible``.
* :class:`UniformLevelSetInstance` (:class:`~trajopt.solvers.protocols.LevelSetProblem`) — a
  uniform cost, whose cost-to-go is the scaled distance to the target (L1); and a start walled
  off from the target that must fail as ``infeasible``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from trajopt.solvers.protocols import (
    GridProblem,
    GuidanceProblem,
    LevelSetProblem,
    SubsetProblem,
)
from trajopt.solvers.result import Result, Status

from trajopt.errors import ProblemValueError, TrajoptError

__all__ = [
    "InstanceMismatch",
    "QuadraticGridInstance",
    "AxisSubsetInstance",
    "PairSubsetInstance",
    "FrameSubsetInstance",
    "LinearCostPlanInstance",
    "UniformLevelSetInstance",
    "INSTANCES",
    "methods_for",
    "cases",
    "check",
    "run",
]

#: Statuses that count as a solved instance.
SUCCESS = (Status.OPTIMAL, Status.FEASIBLE)


class InstanceMismatch(AssertionError):
    """A back-end's result disagrees with an instance's known answer (every discrepancy listed)."""


def _close(a: float, b: float, *, rtol: float, atol: float = 0.0) -> bool:
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= atol + rtol * abs(b)


def _failure_problems(result: Result, expected: Status) -> list[str]:
    """Discrepancies of a result that should be the failure ``expected`` with a message."""
    out = []
    if result.status is not expected:
        out.append(f"status {result.status.value!r}, expected {expected.value!r}")
    if not isinstance(result.message, str) or not result.message.strip():
        out.append("a failure needs a message")
    if result.success:
        out.append("a failed instance reported success")
    return out


# ====================================================================== GridProblem
@dataclass(frozen=True)
class QuadraticGridInstance:
    """A separable quadratic bowl over a grid of decisions (a :class:`GridProblem`).

    Parameters
    ----------
    name : str
    axes : tuple of (name, start, stop, num)
        The varying decisions, ``numpy.linspace(start, stop, num)`` each.
    centre, width : tuple of float
        ``c_i`` and ``w_i`` of (G1), one per axis.
    fixed : tuple of (name, value, reference, width)
        Decisions held at one value ``h``; each adds ``((h − h_ref)/w_h)²`` to the bowl.
    scale, offset : float
        ``s`` and ``f_0`` of (G1).
    sense : {"min", "max"}
    flagged_below : (axis name, value), optional
        Candidates with that decision below ``value`` come back with status 1 and a
        misleadingly good objective (0.01 for ``min``, 10⁶ for ``max``): a back-end that reads
        the objective without the status picks them.
    nan_above : (axis name, value), optional
        Candidates with that decision above ``value`` have a NaN objective (status 0).
    all_flagged : bool
        Every candidate fails (status 2): the instance must end ``infeasible`` with a message.
    grid_x, box_x : dict
        The known best grid candidate and the known optimum over the box (by hand, see Notes).
    grid_objective, box_objective : float
        Their objective values (G1).
    x_tol : float
        Tolerance on ``box_x`` for a back-end that optimises over the box (decision units).
    objective_rtol : float
        Relative tolerance on the box optimum's objective for such a back-end.

    Notes
    -----
    The objective is

    .. math:: f(p) = s\\,\\bigl(f_0 \\pm q(p)\\bigr), \\qquad
              q(p) = \\sum_i \\Bigl(\\frac{p_i - c_i}{w_i}\\Bigr)^2
                     + \\sum_h \\Bigl(\\frac{h - h_{ref}}{w_h}\\Bigr)^2  \\tag{G1}

    with ``+`` for ``min`` and ``−`` for ``max``. It is separable and each term is convex and
    symmetric about ``c_i``, so over the box the optimum is ``p = c`` (inside the bounds) and
    over a product grid it is the grid value nearest ``c_i`` in each coordinate (no
    centre lies half-way between grid values). The flagged and NaN regions are chosen away from
    both answers, so they change neither.

    Which answer a result is held to follows the Result contract: a back-end that searched the
    grid returns its objective map (``Result.map``), and then ``x`` must be ``grid_x`` exactly
    and the map must hold (G1) at it; a back-end without a map optimised over the box, and
    ``x`` must be within ``x_tol`` of ``box_x``.
    """

    name: str
    axes: tuple
    centre: tuple
    width: tuple
    fixed: tuple = ()
    scale: float = 3.7
    offset: float = 1.5
    sense: str = "min"
    metric: str = "cost"
    flagged_below: tuple | None = None
    nan_above: tuple | None = None
    all_flagged: bool = False
    grid_x: dict = field(default_factory=dict)
    box_x: dict = field(default_factory=dict)
    grid_objective: float = float("nan")
    box_objective: float = float("nan")
    x_tol: float = 1e-3
    objective_rtol: float = 1e-6

    @property
    def study(self) -> str:
        return f"standard instance {self.name}"

    @property
    def objective_metric(self) -> str:
        return self.metric

    def decision_grid(self) -> dict[str, np.ndarray]:
        grid = {a: np.linspace(lo, hi, n) for a, lo, hi, n in self.axes}
        grid.update({h: np.array([float(v)]) for h, v, _, _ in self.fixed})
        return grid

    def bowl(self, points: dict[str, np.ndarray]) -> np.ndarray:
        """``f`` of (G1) at flattened candidates, shape (M,); no flags, no NaN."""
        names = [a[0] for a in self.axes]
        q = sum(((np.asarray(points[a], dtype=float) - c) / w) ** 2 for a, c, w in zip(names, self.centre, self.width))
        q = q + sum(((np.asarray(points[h], dtype=float) - ref) / w) ** 2 for h, _, ref, w in self.fixed)
        sign = 1.0 if self.sense == "min" else -1.0
        return self.scale * (self.offset + sign * q)

    def evaluate(self, points: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
        f = np.array(self.bowl(points), dtype=float)
        m = f.shape[0]
        status = np.zeros(m, dtype=np.int64)
        if self.flagged_below is not None:
            a, v = self.flagged_below
            bad = np.asarray(points[a]) < v
            status[bad] = 1
            f[bad] = 0.01 if self.sense == "min" else 1e6
        if self.nan_above is not None:
            a, v = self.nan_above
            f[np.asarray(points[a]) > v] = np.nan
        if self.all_flagged:
            status[:] = 2
        return {self.metric: f, "twice": 2.0 * f}, status

    # --- expectations ----------------------------------------------------------------------
    def problems(self, result: Result) -> list[str]:
        """Every discrepancy of ``result`` from the known answer (empty: passed)."""
        if self.all_flagged:
            return _failure_problems(result, Status.INFEASIBLE)
        out = []
        if result.status not in SUCCESS:
            return [f"status {result.status.value!r} ({result.message}), expected success"]
        if set(result.x) != set(self.decision_grid()):
            return [f"x has keys {sorted(result.x)}, expected {sorted(self.decision_grid())}"]
        on_grid = result.map is not None
        want = self.grid_x if on_grid else self.box_x
        tol = 1e-9 if on_grid else self.x_tol
        for k, v in want.items():
            if not abs(result.x[k] - v) <= tol:
                out.append(f"x[{k!r}] = {result.x[k]:.9g}, expected {v:.9g} ± {tol:g} "
                           f"({'best grid point' if on_grid else 'optimum over the box'})")
        f_want = self.grid_objective if on_grid else self.box_objective
        rtol = 1e-9 if on_grid else self.objective_rtol
        if not _close(result.objective, f_want, rtol=rtol):
            out.append(f"objective {result.objective:.12g}, expected {f_want:.12g} (rtol {rtol:g})")
        if on_grid:
            ds = result.map
            at = {k: v for k, v in self.grid_x.items() if k in ds.coords}
            value = float(ds[self.metric].sel(at, method="nearest").values.squeeze())
            if not _close(value, self.grid_objective, rtol=1e-9):
                out.append(f"map[{self.metric!r}] at the best grid point is {value:.12g}, "
                           f"expected {self.grid_objective:.12g}")
        return out


# ====================================================================== SubsetProblem
def _rotation(g: int) -> np.ndarray:
    """A fixed dense orthogonal matrix (G, G): QR of a fixed matrix with a positive diagonal of R."""
    a = np.arange(1.0, g * g + 1.0).reshape(g, g) ** 1.5 + np.eye(g) * 3.0
    q, r = np.linalg.qr(a)
    return q * np.sign(np.diag(r))


def _subset_problems(result: Result, expected_x: dict, objective: float, sense: str, rtol: float) -> list[str]:
    """Discrepancies of a subset result from its known best configuration and objective."""
    if result.status not in SUCCESS:
        return [f"status {result.status.value!r} ({result.message}), expected success"]
    out = []
    got = {k: tuple(float(v) for v in vals) for k, vals in result.x.items()}
    want = {k: tuple(float(v) for v in sorted(vals)) for k, vals in expected_x.items()}
    if got != want:
        out.append(f"x = {got}, expected {want}")
    if not _close(float(result.objective), objective, rtol=rtol):
        out.append(f"objective {result.objective:.12g}, expected {objective:.12g} (rtol {rtol:g})")
    bound = result.stats.get("bound")
    if bound is not None and np.isfinite(bound):  # a certified bound must bound the known optimum
        slack = rtol * max(1.0, abs(objective))
        wrong = bound < objective - slack if sense == "max" else bound > objective + slack
        if wrong:
            out.append(f"certified bound {bound:.12g} is on the wrong side of the optimum {objective:.12g}")
    gap = result.stats.get("certified_gap")
    if result.status is Status.OPTIMAL and gap is not None and not gap <= max(1e-5, rtol) * max(1.0, abs(objective)):
        out.append(f"status optimal with certified gap {result.stats['certified_gap']:.3g}")
    return out


@dataclass(frozen=True)
class AxisSubsetInstance:
    """Sensors that each inform one parameter direction (a :class:`SubsetProblem`).

    Parameters
    ----------
    name : str
    labels : tuple of float
        Candidate polar angles (degrees), the decision values.
    axis : tuple of int
        The parameter direction ``p(i)`` each candidate informs.
    weight : tuple of float
        Its information ``w_i`` before the noise.
    n_select : int
    metric : str
    sigma : float
        Measurement noise σ: each Gramian is divided by σ².
    point_scales : tuple of float
        ``c_k`` per operating point (K = its length): the Gramian at point k is ``c_k W``.
    aggregate : {"nominal", "worst", "sum"}
    rotate : bool
        Conjugate every Gramian by a fixed dense orthogonal ``Q`` (S1).
    expected_x : dict
        ``{"flow_deg": labels}`` of the known best configuration.
    expected_objective : float
    rtol : float
        Relative tolerance of the objective.

    Notes
    -----
    Candidate i adds ``F_i = (w_i/σ²) Q e_{p(i)} e_{p(i)}ᵀ Qᵀ`` at every point, scaled by
    ``c_k`` (7.18):

    .. math:: W_k(S) = \\frac{c_k}{σ^2}\\, Q\\,\\mathrm{diag}(d_1, …, d_G)\\,Q^{T}, \\qquad
              d_p = \\sum_{i ∈ S,\\ p(i) = p} w_i.  \\tag{S1}

    The eigenvalues of ``W_k`` are ``c_k d_p/σ²`` whatever ``Q`` is, so every spectral metric
    is a function of the per-direction totals ``d_p``, and the best configuration is a small
    allocation of sensors to directions, worked out by hand in each instance's comment. The
    operating points change the objective by a known amount and never the configuration:
    ``Σ_k log det W_k = K log det W + G Σ_k log c_k``; ``max_k ξ_k = ξ(W)/min_k c_k``.
    """

    name: str
    labels: tuple
    axis: tuple
    weight: tuple
    n_select: int
    metric: str
    expected_x: dict
    expected_objective: float
    sigma: float = 0.37
    point_scales: tuple = (1.0,)
    aggregate: str = "nominal"
    n_params: int = 3
    rotate: bool = True
    rtol: float = 1e-6
    expect_status: Status | None = None

    @property
    def study(self) -> str:
        return f"standard instance {self.name}"

    @property
    def metric_names(self) -> tuple[str, ...]:
        return (self.metric,)

    def design(self) -> Any:
        from trajopt.lateral_line import DesignGramians, SensorGroup

        g = self.n_params
        q = _rotation(g) if self.rotate else np.eye(g)
        f = np.zeros((len(self.labels), g, g))
        for i, (p, w) in enumerate(zip(self.axis, self.weight)):
            f[i] = (w / self.sigma**2) * np.outer(q[:, p], q[:, p])
        lin = np.stack([c * f for c in self.point_scales])  # (K, S, G, G)
        group = SensorGroup("flow_deg", np.asarray(self.labels, dtype=float), self.n_select, linear=lin)
        names = tuple(f"theta_{i}" for i in range(g))
        return DesignGramians((group,), self.metric, self.aggregate, parameter_names=names)

    def totals(self, subset: tuple[int, ...]) -> np.ndarray:
        """``d_p`` of (S1) of a configuration (candidate indices), shape (G,)."""
        d = np.zeros(self.n_params)
        for i in subset:
            d[self.axis[i]] += self.weight[i]
        return d

    def problems(self, result: Result) -> list[str]:
        if self.expect_status is not None:
            return _failure_problems(result, self.expect_status)
        from trajopt.observability.metrics import parse_metric

        sense = parse_metric(self.metric, self.n_params).sense
        return _subset_problems(result, self.expected_x, self.expected_objective, sense, self.rtol)


@dataclass(frozen=True)
class PairSubsetInstance:
    """Sensors whose information comes in pairs, optionally with a flow group (a :class:`SubsetProblem`).

    Parameters
    ----------
    name : str
    positions : tuple of float
        Candidate pressure-port positions (degrees), the decision values of group ``pressure_deg``.
    n_pairs_select : int
        Ports to choose.
    unit : float
        Length unit ``ℓ`` of the differences (degrees).
    m_diag : tuple of float
        Eigenvalues of ``M`` in (S2); ``M = Q diag(m) Qᵀ / σ²``.
    flow : AxisSubsetInstance, optional
        A second group (its ``labels``, ``axis``, ``weight``, ``n_select``; same σ and G).
    metric : str
    expected_x : dict
    expected_objective : float

    Notes
    -----
    A chosen pair (i, j) adds ``D_ij = ((x_i − x_j)/ℓ)² M`` (7.18), so the pressure group's
    Gramian is

    .. math:: W_p(S) = s(S)\\, M, \\qquad s(S) = \\sum_{i<j ∈ S} \\Bigl(\\frac{x_i - x_j}{ℓ}\\Bigr)^2
              = \\frac{|S|}{ℓ^2} \\sum_{i ∈ S} (x_i - \\bar x_S)^2. \\tag{S2}

    Every metric here increases with ``s``, so the best ports are the ``N``-subset of largest
    spread. With a flow group and the trace, the trace is additive over groups and each group
    is chosen on its own: the flow group's ``N`` largest ``w_i``, and the ports of largest ``s``.
    """

    name: str
    positions: tuple
    n_pairs_select: int
    metric: str
    expected_x: dict
    expected_objective: float
    unit: float = 10.0
    m_diag: tuple = (2.1, 0.6, 1.3)
    sigma: float = 0.37
    flow: AxisSubsetInstance | None = None
    rtol: float = 1e-6

    @property
    def study(self) -> str:
        return f"standard instance {self.name}"

    @property
    def metric_names(self) -> tuple[str, ...]:
        return (self.metric,)

    def m_matrix(self) -> np.ndarray:
        q = _rotation(len(self.m_diag))
        return q @ np.diag(self.m_diag) @ q.T / self.sigma**2

    def design(self) -> Any:
        from trajopt.lateral_line import DesignGramians, SensorGroup

        x = np.asarray(self.positions, dtype=float)
        s = x.size
        d2 = ((x[:, None] - x[None, :]) / self.unit) ** 2
        pw = d2[:, :, None, None] * self.m_matrix()[None, None]
        pw = pw * (1.0 - np.eye(s))[:, :, None, None]
        groups = []
        if self.flow is not None:
            groups.append(self.flow.design().groups[0])
        groups.append(SensorGroup("pressure_deg", x, self.n_pairs_select, pairwise=pw[None]))
        names = tuple(f"theta_{i}" for i in range(len(self.m_diag)))
        return DesignGramians(tuple(groups), self.metric, "nominal", parameter_names=names)

    def spread(self, subset: tuple[int, ...]) -> float:
        """``s(S)`` of (S2) for candidate indices."""
        x = np.asarray(self.positions, dtype=float)
        return float(sum(((x[i] - x[j]) / self.unit) ** 2 for i, j in itertools.combinations(subset, 2)))

    def problems(self, result: Result) -> list[str]:
        from trajopt.observability.metrics import parse_metric

        sense = parse_metric(self.metric, len(self.m_diag)).sense
        return _subset_problems(result, self.expected_x, self.expected_objective, sense, self.rtol)


@dataclass(frozen=True)
class FrameSubsetInstance:
    r"""Sensors along directions in the plane, with a greedy trap (a :class:`SubsetProblem`).

    Parameters
    ----------
    name : str
    angles : tuple of float
        Each candidate's direction θ_i (degrees), also its decision value.
    weight : tuple of float
        Its information ``w_i`` before the noise.
    n_select : int
    metric : str
    expected_x, expected_objective
        The known best configuration and its objective.
    sigma : float
        Measurement noise σ.

    Notes
    -----
    Candidate i adds ``F_i = (w_i/σ²) v_i v_iᵀ`` with ``v_i = (cos θ_i, sin θ_i)`` (7.18). For
    a configuration S, ``tr W = Σ w_i/σ²`` and, by Cauchy–Binet,

    .. math:: \det W = σ^{-4} \sum_{i<j ∈ S} w_i w_j \sin^2(θ_i - θ_j), \qquad
              λ_{min} = \tfrac12\bigl(\mathrm{tr}\,W - \sqrt{(\mathrm{tr}\,W)^2 - 4\det W}\bigr).  \tag{S3}

    Three equal sensors 60° apart form a tight frame, ``Σ w v vᵀ = (3w/2) I``, the most
    balanced Gramian they can make. The instance adds a stronger sensor (w = 6) that a greedy
    pass takes first and cannot exchange its way out of; the best configuration is the frame.
    A back-end that claims ``optimal`` must return it; one that returns ``feasible`` (a
    heuristic's local optimum) must report an objective no better than the optimum, equal to
    (S3) at its own decision, and any bound it certifies must bound the optimum.
    """

    name: str
    angles: tuple
    weight: tuple
    n_select: int
    metric: str
    expected_x: dict
    expected_objective: float
    sigma: float = 0.37
    rtol: float = 1e-6

    @property
    def study(self) -> str:
        return f"standard instance {self.name}"

    @property
    def metric_names(self) -> tuple[str, ...]:
        return (self.metric,)

    def design(self) -> Any:
        from trajopt.lateral_line import DesignGramians, SensorGroup

        th = np.deg2rad(np.asarray(self.angles, dtype=float))
        v = np.stack([np.cos(th), np.sin(th)], axis=-1)
        f = np.asarray(self.weight, dtype=float)[:, None, None] * v[:, :, None] * v[:, None, :] / self.sigma**2
        group = SensorGroup("flow_deg", np.asarray(self.angles, dtype=float), self.n_select, linear=f[None])
        return DesignGramians((group,), self.metric, "nominal", parameter_names=("theta_0", "theta_1"))

    def sigma_min(self, subset: tuple[int, ...]) -> float:
        """λ_min of (S3) for candidate indices."""
        th = np.deg2rad(np.asarray(self.angles, dtype=float))
        w = np.asarray(self.weight, dtype=float)
        tr = float(sum(w[i] for i in subset))
        det = float(sum(w[i] * w[j] * np.sin(th[i] - th[j]) ** 2 for i, j in itertools.combinations(subset, 2)))
        return 0.5 * (tr - math.sqrt(max(tr * tr - 4.0 * det, 0.0))) / self.sigma**2

    def problems(self, result: Result) -> list[str]:
        if result.status is Status.OPTIMAL or result.status not in SUCCESS:
            return _subset_problems(result, self.expected_x, self.expected_objective, "max", self.rtol)
        out = []  # a feasible (uncertified) answer: consistent, never better than the optimum
        chosen = tuple(float(a) for a in result.x.get("flow_deg", ()))
        if len(chosen) != self.n_select or not set(chosen) <= set(self.angles):
            return [f"x = {result.x} is not a configuration of {self.n_select} candidates"]
        own = self.sigma_min(tuple(self.angles.index(a) for a in chosen))
        if not _close(float(result.objective), own, rtol=self.rtol):
            out.append(f"objective {result.objective:.12g} is not λ_min of its own decision ({own:.12g}, S3)")
        if result.objective > self.expected_objective * (1 + self.rtol):
            out.append(f"objective {result.objective:.12g} beats the optimum {self.expected_objective:.12g}")
        bound = result.stats.get("bound")
        if bound is not None and np.isfinite(bound) and bound < self.expected_objective * (1 - self.rtol):
            out.append(f"certified bound {bound:.12g} is below the optimum {self.expected_objective:.12g}")
        return out


# ====================================================================== GuidanceProblem
@dataclass(frozen=True)
class LinearCostPlanInstance:
    """Open-loop horizon plans on a linear cost map (a :class:`GuidanceProblem` with ``run_kind="plan"``).

    Parameters
    ----------
    name : str
    start, target : tuple of float
        ``r_0`` and ``r_des``.
    cost_offset : float
        ``a`` in ``c(r) = a + bᵀ r``.
    cost_gradient : tuple of float
        ``b``.
    weights : tuple of float
        The κ of each plan.
    R : 2 × 2 nested tuple
        Control weight, symmetric positive definite (not diagonal here).
    horizon, u_max : float
        ``T_f`` and the box bound on each velocity component.
    intervals : int
        N.
    extent, points : float, int
        The map spans ``[−extent, extent]²`` with ``points`` nodes per axis.
    position_tol : float
        Tolerance on every planned node (map units).
    objective_rtol : float
    expect_status : Status, optional
        The failure the instance must end in (with a message) instead of plans.

    Notes
    -----
    With ``ṙ = σu`` (σ = ±1, so ``uᵀRu = ṙᵀRṙ``), ``h = T_f/N``, trapezoidal weights ``ω_k``
    and exact control energy, the transcribed objective (2.6) is

    .. math:: J = κ \\sum_{k=0}^{N} ω_k\\, c(r_k) + \\frac{1}{h}\\sum_{k=0}^{N-1}
              (r_{k+1}-r_k)^{T} R\\,(r_{k+1}-r_k).

    It is convex (linear plus a positive definite quadratic of the free nodes). Setting its
    gradient in an interior node to zero gives ``r_{k+1} − 2r_k + r_{k−1} = (κh²/2) R⁻¹b``,
    whose solution through both endpoints is the parabola

    .. math:: r_k = r_0 + (r_{des} - r_0)\\,\\frac{t_k}{T_f}
              + \\frac{κ}{4} R^{-1} b\\; t_k (t_k - T_f)  \\tag{P1}

    exactly at the nodes (the second difference of ``t²`` is ``2h²``); the instance's bounds
    are chosen inactive. ``J`` at (P1) is summed by the formula above. A cubic B-spline
    through a linear table is that linear function, so the cost map's interpolation error must
    vanish. With κ = 0, (P1) is the straight path.
    """

    name: str
    start: tuple = (-1.1, -0.6)
    target: tuple = (0.9, 0.5)
    cost_offset: float = 2.2
    cost_gradient: tuple = (0.12, -0.07)
    weights: tuple = (0.0, 3.7)
    R: tuple = ((2.5, 0.4), (0.4, 0.8))
    horizon: float = 4.0
    u_max: float = 1.3
    intervals: int = 24
    extent: float = 2.0
    points: int = 41
    position_tol: float = 1e-5
    objective_rtol: float = 1e-6
    expect_status: Status | None = None

    @property
    def study(self) -> str:
        return f"standard instance {self.name}"

    @property
    def run_kind(self) -> str:
        return "plan"

    @property
    def t_final(self) -> float:
        return self.horizon

    @property
    def t_execute(self) -> float:
        return self.horizon

    def exact_cost(self, points: np.ndarray) -> np.ndarray:
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        return self.cost_offset + pts @ np.asarray(self.cost_gradient, dtype=float)

    def cost_map(self) -> Any:
        from trajopt.guidance import CostMap

        axis = np.linspace(-self.extent, self.extent, self.points)
        yy, zz = np.meshgrid(axis, axis, indexing="ij")
        values = self.exact_cost(np.column_stack([yy.ravel(), zz.ravel()])).reshape(yy.shape)
        return CostMap(axis, axis, values, name="linear_cost")

    def horizon_options(self) -> Any:
        from trajopt.guidance import HorizonOptions

        return HorizonOptions(intervals=self.intervals, horizon=self.horizon, u_max=self.u_max, R=self.R,
                              kappa=self.weights[-1], tol=1e-10)

    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.start, dtype=float), np.asarray(self.target, dtype=float)

    def kappas(self) -> tuple[float, ...]:
        return tuple(self.weights)

    def closed_loop(self) -> Any:
        raise NotImplementedError(f"{self.name} is an open-loop plan instance: it has no sensing loop")

    def path(self, kappa: float) -> np.ndarray:
        """The nodes of (P1), shape (N+1, 2)."""
        r0, r1 = self.endpoints()
        t = np.linspace(0.0, self.horizon, self.intervals + 1)
        bend = np.linalg.solve(np.asarray(self.R, dtype=float), np.asarray(self.cost_gradient, dtype=float))
        return r0 + np.outer(t / self.horizon, r1 - r0) + 0.25 * kappa * np.outer(t * (t - self.horizon), bend)

    def objective(self, kappa: float) -> float:
        """``J`` of the transcription at the nodes of (P1)."""
        r = self.path(kappa)
        h = self.horizon / self.intervals
        w = np.full(self.intervals + 1, h)
        w[[0, -1]] *= 0.5
        dr = np.diff(r, axis=0)
        energy = float(np.einsum("ki,ij,kj->", dr, np.asarray(self.R, dtype=float), dr)) / h
        return kappa * float(w @ self.exact_cost(r)) + energy

    def problems(self, result: Result) -> list[str]:
        if self.expect_status is not None:
            out = _failure_problems(result, self.expect_status)
            if "kappa" not in result.message:
                out.append(f"the message should name the failed plan's kappa: {result.message!r}")
            return out
        if result.status not in SUCCESS:
            return [f"status {result.status.value!r} ({result.message}), expected success"]
        out = []
        rows = result.extra.get("plans", [])
        if [r["kappa"] for r in rows] != list(self.weights):
            return [f"plans for kappa {[r['kappa'] for r in rows]}, expected {list(self.weights)}"]
        plans = getattr(result.details, "plans", ())
        for kappa, row, plan in zip(self.weights, rows, plans):
            err = float(np.max(np.abs(np.asarray(plan.positions) - self.path(kappa))))
            if not err <= self.position_tol:
                out.append(f"kappa = {kappa:g}: nodes differ from (P1) by {err:.3g} > {self.position_tol:g}")
            if not _close(float(row["objective"]), self.objective(kappa), rtol=self.objective_rtol):
                out.append(f"kappa = {kappa:g}: J = {row['objective']:.12g}, expected {self.objective(kappa):.12g}")
            interp = row["interpolation_error"]["max_abs"]
            if not interp <= 1e-9:
                out.append(f"kappa = {kappa:g}: cost map interpolation error {interp:.3g} on a linear map")
        if len(plans) != len(self.weights):
            out.append(f"{len(plans)} plans in details, expected {len(self.weights)}")
        if not _close(float(result.objective), self.objective(self.weights[-1]), rtol=self.objective_rtol):
            out.append(f"objective {result.objective:.12g}, expected the last plan's J {self.objective(self.weights[-1]):.12g}")
        return out


# ====================================================================== LevelSetProblem
@dataclass(frozen=True)
class UniformLevelSetInstance:
    """A cost-to-go of a uniform cost (a :class:`LevelSetProblem` with ``run_kind="cost_to_go"``).

    Parameters
    ----------
    name : str
    cost : float
        The uniform running cost ``l``.
    start, target : tuple of float
    extent : float
        The grid spans ``[−extent, extent]²``.
    nodes : int
        Nodes per axis.
    gain, u_max : float
        The feedback law ``u = −K∇J``, ``|u| ≤ u_max``.
    wall_around_start : float, optional
        Mask a square ring of this half-width around the start: the target is then unreachable
        and the instance must end ``infeasible`` with a message.
    cost_cells : float
        Tolerance on ``J(r_0)`` in cells of cost: ``cost_cells · h · l``.

    Notes
    -----
    With a constant ``l`` the eikonal equation ``|∇J| = l`` with ``J = 0`` at the target has the
    solution

    .. math:: J(r) = l\\,\\lvert r - r_{des}\\rvert,  \\tag{L1}

    and steepest descent runs straight to the target. Fast marching is first order: the
    library's own measurement is a max error of about 0.15 h for a unit cost with the
    second-order stencil; the tolerance here is ``cost_cells`` = 0.5 cells. The followed path
    must end within one cell of the target and be no more than 2 % longer than the straight line.
    """

    name: str
    cost: float = 3.7
    start: tuple = (-1.3, 0.9)
    target: tuple = (0.6, -0.45)
    extent: float = 2.0
    nodes: int = 81
    gain: float = 0.8
    u_max: float = 1.6
    wall_around_start: float | None = None
    cost_cells: float = 0.5

    @property
    def study(self) -> str:
        return f"standard instance {self.name}"

    @property
    def run_kind(self) -> str:
        return "cost_to_go"

    @property
    def t_final(self) -> float:
        return 0.0

    @property
    def spacing(self) -> float:
        return 2.0 * self.extent / (self.nodes - 1)

    def _axes(self) -> tuple[np.ndarray, np.ndarray]:
        axis = np.linspace(-self.extent, self.extent, self.nodes)
        return axis, axis

    def cost_to_go(self) -> Any:
        from trajopt.levelset import cost_to_go

        x, y = self._axes()
        xx, yy = np.meshgrid(x, y, indexing="ij")
        mask = None
        if self.wall_around_start is not None:
            h = self.spacing
            dist = np.maximum(np.abs(xx - self.start[0]), np.abs(yy - self.start[1]))
            mask = np.abs(dist - self.wall_around_start) <= 0.75 * h
        return cost_to_go((x, y), np.full(xx.shape, self.cost), np.asarray(self.target), mask=mask)

    def feedback(self) -> Any:
        from trajopt.levelset import LevelSetFeedback

        return LevelSetFeedback(self.cost_to_go(), gain=self.gain, u_max=self.u_max)

    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.start, dtype=float), np.asarray(self.target, dtype=float)

    def closed_loop(self) -> Any:
        raise NotImplementedError(f"{self.name} is a cost-to-go instance: it has no sensing loop")

    def receding_problem(self) -> Any:
        raise NotImplementedError(f"{self.name} is a cost-to-go instance: it has no receding-horizon twin")

    def seeded(self, seed: int) -> Any:
        return self

    def seeds(self) -> list[int]:
        return [0]

    def log_xi(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, y = self._axes()
        return x, y, np.full((x.size, y.size), math.log(self.cost))

    def high_log_xi(self) -> float:
        return math.log(self.cost) + 1.0

    def problems(self, result: Result) -> list[str]:
        if self.wall_around_start is not None:
            out = _failure_problems(result, Status.INFEASIBLE)
            if not result.message.startswith("infeasible"):
                out.append(f"the message should say it is infeasible: {result.message!r}")
            return out
        if result.status not in SUCCESS:
            return [f"status {result.status.value!r} ({result.message}), expected success"]
        out = []
        r0, r1 = self.endpoints()
        dist = float(np.linalg.norm(r1 - r0))
        want = self.cost * dist
        tol = self.cost_cells * self.spacing * self.cost
        if not abs(result.objective - want) <= tol:
            out.append(f"J(r0) = {result.objective:.6g}, expected l·|r0 − r_des| = {want:.6g} ± {tol:.3g} (L1)")
        end = np.array([result.x["y_L"], result.x["z_L"]])
        miss = float(np.linalg.norm(end - r1))
        if not miss <= self.spacing * (1 + 1e-9):
            out.append(f"path ends {miss:.3g} from the target, more than one cell ({self.spacing:g})")
        length = float(result.extra.get("path_length", float("nan")))
        if not length <= 1.02 * dist:
            out.append(f"path length {length:.4g} is more than 2 % over the straight line {dist:.4g}")
        return out


# ====================================================================== the instances
_S = 0.37  # measurement noise σ of the subset instances

#: Six candidates on three directions (S1). Per-direction totals of the best configurations
#: (worked out in the comments of each instance): N = 4 must cover every direction once
#: (else a zero eigenvalue) and add one more — doubling direction 0 gives d = (7.8, 3, 4),
#: direction 1 gives (5, 5.5, 4), direction 2 gives (5, 3, 4.5); any other choice is dominated.
_AXES = {"labels": (10.0, 20.0, 30.0, 40.0, 50.0, 60.0), "axis": (0, 0, 1, 1, 2, 2),
         "weight": (5.0, 2.8, 3.0, 2.5, 4.0, 0.5), "n_select": 4, "sigma": _S}
_BALANCED = {"flow_deg": (10.0, 30.0, 40.0, 50.0)}  # d = (5, 5.5, 4)

_GRID_INSTANCES = (
    # a ∈ −2:0.2:3, b ∈ 0.5:0.2:4.5; centre (0.73, 2.26): nearest grid values 0.8 (0.07 away;
    # 0.6 is 0.13 away) and 2.3 (0.04; 2.1 is 0.16). h = 1.3 adds ((1.3 − 0.4)/1.1)².
    QuadraticGridInstance(
        "bowl_min_2d", axes=(("a", -2.0, 3.0, 26), ("b", 0.5, 4.5, 21)), centre=(0.73, 2.26), width=(0.8, 1.9),
        fixed=(("h", 1.3, 0.4, 1.1),), scale=3.7, offset=1.5, sense="min",
        flagged_below=("a", -1.0), nan_above=("b", 4.0),
        grid_x={"a": 0.8, "b": 2.3, "h": 1.3}, box_x={"a": 0.73, "b": 2.26, "h": 1.3},
        grid_objective=3.7 * (1.5 + (0.07 / 0.8) ** 2 + (0.04 / 1.9) ** 2 + (0.9 / 1.1) ** 2),
        box_objective=3.7 * (1.5 + (0.9 / 1.1) ** 2), x_tol=2e-3, objective_rtol=1e-5),
    # d ∈ 10:1:50 (maximised), centre 31.4: nearest grid value 31 (0.4 away; 32 is 0.6).
    QuadraticGridInstance(
        "bowl_max_1d", axes=(("d", 10.0, 50.0, 41),), centre=(31.4,), width=(6.5,), scale=2.9, offset=4.0,
        sense="max", metric="information", flagged_below=("d", 14.5),
        grid_x={"d": 31.0}, box_x={"d": 31.4},
        grid_objective=2.9 * (4.0 - (0.4 / 6.5) ** 2), box_objective=2.9 * 4.0, x_tol=5e-3, objective_rtol=1e-6),
    # every candidate's simulation fails: no answer
    QuadraticGridInstance(
        "all_flagged", axes=(("a", -1.0, 1.0, 9), ("b", 0.0, 2.0, 9)), centre=(0.1, 0.9), width=(1.0, 1.0),
        all_flagged=True),
)

_SUBSET_INSTANCES = (
    # D-optimal: det ∝ 7.8·3·4 = 93.6, 5·5.5·4 = 110, 5·3·4.5 = 67.5 → (5, 5.5, 4);
    # log det W = log 110 − 3 log σ².
    AxisSubsetInstance("axes_log_det", metric="log_det", expected_x=_BALANCED,
                       expected_objective=math.log(110.0) - 3 * math.log(_S**2), **_AXES),
    # E-optimal: λ_min ∝ min(7.8,3,4) = 3, min(5,5.5,4) = 4, min(5,3,4.5) = 3 → 4/σ².
    AxisSubsetInstance("axes_sigma_min", metric="sigma_min", expected_x=_BALANCED,
                       expected_objective=4.0 / _S**2, **_AXES),
    # A-optimal: Σ 1/d = 0.7115, 0.6318, 0.7556 → (5, 5.5, 4): σ²(1/5 + 1/5.5 + 1/4).
    AxisSubsetInstance("axes_trace_inverse", metric="trace_inverse", expected_x=_BALANCED,
                       expected_objective=_S**2 * (1 / 5 + 1 / 5.5 + 1 / 4), **_AXES),
    # trace is Σ w: the four largest weights 5, 4, 3, 2.8 (labels 10, 50, 30, 20) → 14.8/σ².
    AxisSubsetInstance("axes_trace", metric="trace", expected_x={"flow_deg": (10.0, 20.0, 30.0, 50.0)},
                       expected_objective=14.8 / _S**2, **_AXES),
    # condition number with N = 3: one sensor per direction (else ∞), d ∈ {5, 2.8} × {3, 2.5}
    # × {4, 0.5}; max d / min d of the eight: (2.8, 3, 4) → 4/2.8 = 1.4286 is least (next
    # (2.8, 2.5, 4) → 1.6, (5, 3, 4) → 1.667), and it is the only one no single exchange
    # improves, so greedy + swaps must reach it too. Scale-free: σ does not enter. Not
    # concave in the Gramian: a relaxation may decline it.
    AxisSubsetInstance("axes_condition_number", metric="condition_number",
                       expected_x={"flow_deg": (20.0, 30.0, 50.0)}, expected_objective=4.0 / 2.8,
                       **{**_AXES, "n_select": 3}),
    # worst case of ξ over c = (1, 0.45, 2.2): max_k 1/(c_k λ_min) = σ²/(0.45·4).
    AxisSubsetInstance("axes_worst_xi", metric="unobservability_index", aggregate="worst",
                       point_scales=(1.0, 0.45, 2.2), expected_x=_BALANCED,
                       expected_objective=_S**2 / (0.45 * 4.0), **_AXES),
    # Σ_k log det(c_k W) = 3 log det W + 3 Σ_k log c_k over c = (1, 0.45, 2.2).
    AxisSubsetInstance("axes_sum_log_det", metric="log_det", aggregate="sum", point_scales=(1.0, 0.45, 2.2),
                       expected_x=_BALANCED,
                       expected_objective=3 * (math.log(110.0) - 3 * math.log(_S**2)) + 3 * math.log(0.45 * 2.2),
                       **_AXES),
    # a tight frame of three w = 4 sensors at 15°, 75°, 135° gives W = 6/σ² I, λ_min = 6/σ²;
    # the w = 6 sensor at 165° lures a greedy pass (by (S3) its best triple has λ_min 4.88/σ²).
    FrameSubsetInstance("frame_trap_sigma_min", angles=(15.0, 75.0, 135.0, 45.0, 60.0, 165.0),
                        weight=(4.0, 4.0, 4.0, 1.0, 1.0, 6.0), n_select=3, metric="sigma_min", sigma=_S,
                        expected_x={"flow_deg": (15.0, 75.0, 135.0)}, expected_objective=6.0 / _S**2),
    # every candidate informs direction 0 only: every configuration is singular, ξ = ∞ for all.
    AxisSubsetInstance("rank_deficient", labels=(10.0, 20.0, 30.0, 40.0), axis=(0, 0, 0, 0),
                       weight=(1.0, 2.0, 3.0, 4.0), n_select=2, n_params=2, metric="unobservability_index", sigma=_S,
                       expected_x={}, expected_objective=float("nan"), expect_status=Status.INFEASIBLE),
    # ports at 0, 9, 20, 31, 50, 52 deg, ℓ = 10 deg, N = 3: the spread s of (S2) is largest for
    # {0, 50, 52}: 0² + 5² + 5.2² = 52.08 (next {0, 9, 52}: 0.81 + 27.04 + 18.49 = 46.34);
    # log det(s M) = 3 log 52.08 + log(2.1·0.6·1.3) − 3 log σ².
    PairSubsetInstance("pairs_log_det", positions=(0.0, 9.0, 20.0, 31.0, 50.0, 52.0), n_pairs_select=3,
                       metric="log_det", expected_x={"pressure_deg": (0.0, 50.0, 52.0)},
                       expected_objective=3 * math.log(52.08) + math.log(2.1 * 0.6 * 1.3) - 3 * math.log(_S**2)),
    # λ_min(s M) = 52.08 · 0.6/σ².
    PairSubsetInstance("pairs_sigma_min", positions=(0.0, 9.0, 20.0, 31.0, 50.0, 52.0), n_pairs_select=3,
                       metric="sigma_min", expected_x={"pressure_deg": (0.0, 50.0, 52.0)},
                       expected_objective=52.08 * 0.6 / _S**2),
    # trace, flow (N = 2 of the six above: 5 and 4, labels 10 and 50) plus ports (N = 3):
    # additive over groups → (5 + 4)/σ² + 52.08 · (2.1 + 0.6 + 1.3)/σ².
    PairSubsetInstance("flow_and_pairs_trace", positions=(0.0, 9.0, 20.0, 31.0, 50.0, 52.0), n_pairs_select=3,
                       metric="trace",
                       flow=AxisSubsetInstance("flow", metric="trace", expected_x={}, expected_objective=0.0,
                                               **{**_AXES, "n_select": 2}),
                       expected_x={"flow_deg": (10.0, 50.0), "pressure_deg": (0.0, 50.0, 52.0)},
                       expected_objective=(9.0 + 52.08 * 4.0) / _S**2),
)

_GUIDANCE_INSTANCES = (
    LinearCostPlanInstance("linear_cost_plan"),
    # |Δy| = 2.0 in T_f = 1 s needs 2.0 per s > u_max = 1.3: rejected before IPOPT
    LinearCostPlanInstance("unreachable_target", horizon=1.0, intervals=8, expect_status=Status.INFEASIBLE),
)

_LEVELSET_INSTANCES = (
    UniformLevelSetInstance("uniform_cost"),
    UniformLevelSetInstance("walled_start", wall_around_start=0.3),
)

#: protocol → its standard instances
INSTANCES: dict[type, tuple] = {
    GridProblem: _GRID_INSTANCES,
    SubsetProblem: _SUBSET_INSTANCES,
    GuidanceProblem: _GUIDANCE_INSTANCES,
    LevelSetProblem: _LEVELSET_INSTANCES,
}


# ====================================================================== running them
def methods_for(protocol: type) -> list[str]:
    """The methods of :data:`trajopt.solvers.METHODS` with a back-end for ``protocol``."""
    from trajopt.solvers import METHODS

    return [m for m, table in METHODS.items() if any(p is protocol for p, _ in table)]


def cases() -> Iterator[tuple[str, Any]]:
    """Every ``(method, instance)`` pair: each method serving a protocol × each instance of it."""
    for protocol, instances in INSTANCES.items():
        for method in methods_for(protocol):
            for instance in instances:
                yield method, instance


def _declined(instance: Any, exc: TrajoptError) -> bool:
    """Whether ``exc`` is a back-end's documented refusal of a metric not concave in the Gramian."""
    if not isinstance(exc, ProblemValueError) or exc.field != "objective.metric":
        return False
    from trajopt.observability.metrics import parse_metric

    metric = getattr(instance, "metric", None)
    return metric is not None and not parse_metric(metric).relaxable


def run(method: str, instance: Any, **options: Any) -> Result | None:
    """Solve ``instance`` with ``method``; None when the back-end declines a non-concave metric."""
    from trajopt.solvers import solve

    try:
        return solve(instance, method, **options)
    except TrajoptError as exc:
        if _declined(instance, exc):
            return None
        raise


def check(method: str, instance: Any, **options: Any) -> Result | None:
    """Solve ``instance`` with ``method`` and hold the result to the instance's known answer.

    Parameters
    ----------
    method : str
        A method of :data:`trajopt.solvers.METHODS` serving the instance's protocol.
    instance : one of :data:`INSTANCES`
    **options
        Passed to the back-end.

    Returns
    -------
    Result or None
        The result (None when a relaxation-based back-end declined a metric that is not concave
        in the Gramian with ``ProblemValueError`` on ``objective.metric``, its documented refusal).

    Raises
    ------
    InstanceMismatch
        Listing every discrepancy (status, decision, objective, certificate, ...).
    """
    result = run(method, instance, **options)
    if result is None:
        return None
    problems = instance.problems(result)
    if problems:
        raise InstanceMismatch(f"{method} on {instance.name}: " + "; ".join(problems))
    return result
