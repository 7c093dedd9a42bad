"""Per-sensor information in the form the subset solvers take, and the decision type of a placement.

* :class:`SensorGroup` — candidate sensors of one kind and the information each (or each pair)
  adds; :class:`DesignGramians` — the groups, the :class:`~trajopt.observability.metrics.Metric` scored and the
  aggregation over operating points (``trajopt.solvers.subset``, ``trajopt.solvers.greedy``, ``trajopt.solvers.convex``,
  ``trajopt.solvers.milp``).
* :class:`Angles` — a tuple of polar angles in degrees (the decision of a placement).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.observability.metrics import Metric, parse_metric

__all__ = ["AGGREGATES", "Angles", "SensorGroup", "DesignGramians"]

AGGREGATES = ("nominal", "worst", "sum")


class Angles(tuple):
    """Polar angles in degrees, a tuple of floats that formats element-wise.

    ``f"{Angles((84.9, 105.6)):g}"`` gives ``"[84.9, 105.6]"``, so a one-line summary of a
    decision prints the same way whether a value is one number or a list of angles.
    """

    def __new__(cls, values: ArrayLike = ()) -> Angles:
        return super().__new__(cls, (float(v) for v in np.asarray(values, dtype=float).reshape(-1)))

    def __format__(self, spec: str) -> str:
        return "[" + ", ".join(format(v, spec) for v in self) + "]"


@dataclass(frozen=True, eq=False)
class SensorGroup:
    """Candidate sensors of one kind, of which ``n_select`` are chosen.

    Parameters
    ----------
    name : str
        Key of the decision in ``Result.x`` (e.g. ``"flow_sensors_deg"``).
    labels : ndarray, shape (S,)
        Candidate polar angles, degrees.
    n_select : int
        Sensors to choose, 1 ≤ n ≤ S.
    linear : ndarray, shape (K, S, G, G), optional
        Information each candidate adds on its own, at each of K operating points.
    pairwise : ndarray, shape (K, S, S, G, G), optional
        Information each chosen pair adds (symmetric in the pair, zero diagonal).
    """

    name: str
    labels: NDArray
    n_select: int
    linear: NDArray | None = None
    pairwise: NDArray | None = None

    def __post_init__(self) -> None:
        s = len(self.labels)
        if not 1 <= self.n_select <= s:
            raise ProblemValueError("n_select", f"{self.name}: must be in [1, {s}] (the number of candidates), "
                                                f"got {self.n_select}")
        if self.linear is None and self.pairwise is None:
            raise ProblemValueError("linear", f"{self.name}: a group needs linear or pairwise information")
        if self.linear is not None and self.linear.shape[1] != s:
            raise ProblemValueError("linear", f"{self.name}: must have {s} candidates, got shape {self.linear.shape}")
        if self.pairwise is not None and self.pairwise.shape[1:3] != (s, s):
            raise ProblemValueError("pairwise", f"{self.name}: must be ({s}, {s}) per point, got {self.pairwise.shape}")

    @property
    def size(self) -> int:
        return len(self.labels)

    @property
    def n_configurations(self) -> int:
        return comb(self.size, self.n_select)

    def shape(self) -> tuple[int, int]:
        a = self.linear if self.linear is not None else self.pairwise
        return a.shape[0], a.shape[-1]

    def gramian(self, selection: NDArray) -> NDArray:
        """Information of 0/1 (or fractional) selections, shape (..., S) → (..., K, G, G)."""
        z = np.asarray(selection, dtype=float)
        k, g = self.shape()
        out = np.zeros(z.shape[:-1] + (k, g, g))
        if self.linear is not None:
            out = out + np.einsum("...s,ksij->...kij", z, self.linear, optimize=True)
        if self.pairwise is not None:
            out = out + 0.5 * np.einsum("...s,...t,kstij->...kij", z, z, self.pairwise, optimize=True)
        return out

    def gramian_of_indices(self, idx: NDArray) -> NDArray:
        """Information of index sets, shape (..., n) → (..., K, G, G)."""
        idx = np.asarray(idx, dtype=np.intp)
        k, g = self.shape()
        out = np.zeros(idx.shape[:-1] + (k, g, g))
        if self.linear is not None:
            lin = np.moveaxis(self.linear, 1, 0)  # (S, K, G, G)
            out = out + lin[idx].sum(axis=-4)
        if self.pairwise is not None:
            pw = np.moveaxis(self.pairwise, (1, 2), (0, 1))  # (S, S, K, G, G)
            n = idx.shape[-1]
            for a in range(n):
                for b in range(a + 1, n):
                    out = out + pw[idx[..., a], idx[..., b]]
        return out

    def scaled(self, factor: float) -> SensorGroup:
        return SensorGroup(self.name, self.labels, self.n_select,
                           None if self.linear is None else self.linear * factor,
                           None if self.pairwise is None else self.pairwise * factor)


@dataclass(frozen=True, eq=False)
class DesignGramians:
    """Per-sensor information of a placement problem and its objective.

    Parameters
    ----------
    groups : tuple of SensorGroup
        One group per sensor kind (flow, pressure), each with its own count.
    metric : str or Metric
        A metric name of :func:`trajopt.observability.metrics.parse_metric` (``log_det``, ``sigma_min``,
        ``unobservability_index``, ``trace``, ``trace_inverse``, ``diag_<i>``, ...); stored as
        the parsed :class:`~trajopt.observability.metrics.Metric`, checked against the number of parameters.
    aggregate : {"nominal", "worst", "sum"}
        Over the K operating points: the single one, the worst case, or the sum.
    operating_points : ndarray, shape (K, G)
        ``(U, α)`` of each point (m/s, rad), for reports.
    parameter_names : tuple of str
    rtol : float
        Rank tolerance of the metrics.

    Notes
    -----
    A configuration's Gramian is ``W_k(z) = Σ_i z_i F_ki + Σ_{i<j} z_i z_j D_kij`` (7.18);
    the *utility* is the aggregated metric with its sign chosen so that larger is better: the
    per-point utilities ``u_k`` are summed (``sum``) or their minimum taken (``worst``,
    ``nominal``), so the objective is the worst (or summed) metric in its own units.
    """

    groups: tuple
    metric: Metric
    aggregate: str = "nominal"
    operating_points: NDArray | None = None
    parameter_names: tuple = ("ln_U", "alpha")
    rtol: float = 1e-10

    def __post_init__(self) -> None:
        if self.aggregate not in AGGREGATES:
            raise ProblemValueError("aggregate", f"must be one of {', '.join(AGGREGATES)}, got {self.aggregate!r}")
        if not self.groups:
            raise ProblemValueError("groups", "a design needs at least one sensor group")
        shapes = {g.shape() for g in self.groups}
        if len(shapes) != 1:
            raise ProblemValueError("groups", f"every group must share (operating points, parameters), got {shapes}")
        k, g = shapes.pop()
        if self.aggregate == "nominal" and k != 1:
            raise ProblemValueError("aggregate", f"'nominal' needs one operating point, got {k}")
        object.__setattr__(self, "metric", parse_metric(self.metric, g))

    @property
    def sense(self) -> str:
        return self.metric.sense

    @property
    def n_points(self) -> int:
        return self.groups[0].shape()[0]

    @property
    def n_params(self) -> int:
        return self.groups[0].shape()[1]

    @property
    def n_configurations(self) -> int:
        out = 1
        for g in self.groups:
            out *= g.n_configurations
        return out

    def with_metric(self, metric: str | Metric) -> DesignGramians:
        """The same information scored by another metric."""
        return replace(self, metric=metric)

    def gramian_of_indices(self, indices: list | tuple) -> NDArray:
        """Gramians ``(..., K, G, G)`` of index sets, one array ``(..., n_g)`` per group."""
        out = 0.0
        for g, idx in zip(self.groups, indices):
            out = out + g.gramian_of_indices(idx)
        return np.asarray(out)

    def metric_values(self, w: NDArray) -> NDArray:
        """The metric at every operating point, shape (..., K)."""
        return np.asarray(self.metric.value(w, self.rtol), dtype=float)

    def point_utilities(self, w: NDArray) -> NDArray:
        """The utility (metric signed so larger is better) at every operating point, shape (..., K)."""
        return self.metric.signed(self.metric_values(w))

    def aggregate_utilities(self, u: NDArray) -> NDArray:
        """Per-point utilities aggregated: the sum for ``sum``, else the minimum (the worst point)."""
        return u.sum(axis=-1) if self.aggregate == "sum" else u.min(axis=-1)

    def utility(self, w: NDArray) -> NDArray:
        """Aggregated utility of Gramians ``(..., K, G, G)``, shape (...): larger is better."""
        return self.aggregate_utilities(self.point_utilities(w))

    def objective(self, w: NDArray) -> NDArray:
        """Aggregated metric of Gramians ``(..., K, G, G)`` in its own units, shape (...)."""
        return self.metric.signed(self.utility(w))

    def objective_from_utility(self, u: float) -> float:
        """The objective (in the metric's units) of an aggregated utility."""
        return float(self.metric.signed(u)) + 0.0  # + 0.0: no −0.0 in reports

    def decision(self, indices: list | tuple) -> dict[str, Angles]:
        """``{group name: sorted chosen polar angles (deg)}`` of one configuration."""
        return {g.name: Angles(np.sort(np.asarray(g.labels, dtype=float)[np.asarray(idx, dtype=np.intp)]))
                for g, idx in zip(self.groups, indices)}

    def scaled(self, factor: float) -> DesignGramians:
        """The same design with every Gramian multiplied by ``factor`` (> 0)."""
        return replace(self, groups=tuple(g.scaled(factor) for g in self.groups))

    def reference_scale(self) -> float:
        """A typical Gramian size: ``trace/G`` of the uniform fractional design.

        Averaged over the operating points, or — for the worst case, where the smallest point
        binds — the smallest of them.
        """
        w = 0.0
        for g in self.groups:
            z = np.full(g.size, g.n_select / g.size)
            w = w + g.gramian(z)
        per_point = np.trace(np.asarray(w), axis1=-2, axis2=-1) / self.n_params
        per_point = per_point[np.isfinite(per_point) & (per_point > 0)]
        if per_point.size == 0:
            return 1.0
        return float(per_point.min() if self.aggregate == "worst" else per_point.mean())
