"""A sweep's rows gathered into one ``xarray.Dataset``: a coordinate per swept field (and
``seed``), the objective, decision, status, message and verdict as variables.

Variables (each over every dimension of the sweep):

``objective``
    The solved objective (NaN where the task failed or the solve has none).
``x_<name>``
    Each scalar decision variable.
``status``, ``message``
    The :class:`trajopt.solvers.Status` value (``"error"`` when the task raised) and its message.
``passed``
    The closed-loop validation verdict: 1 passed, 0 failed, NaN not validated.
``check_<name>``
    The value of each check of the verdict (NaN where a task has no such check).

Only what a task computed goes in (no wall times), so a sweep's dataset is the same for any
``n_jobs``, back-end, order or resume.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from trajopt.app.sweep.plan import SweepPlan

__all__ = ["to_dataset"]


def _coordinate(values: Sequence[Any]) -> np.ndarray:
    if all(isinstance(v, str) for v in values):
        return np.array(values, dtype=object)
    if all(isinstance(v, int) for v in values):
        return np.array(values, dtype=np.int64)
    return np.array([float(v) for v in values])


def _grid(rows: Sequence[dict], shape: tuple[int, ...], pick, dtype=float) -> np.ndarray:
    if dtype is object:
        return np.array([pick(r) for r in rows], dtype=object).reshape(shape)
    return np.array([pick(r) for r in rows], dtype=dtype).reshape(shape)


def to_dataset(plan: SweepPlan, rows: Sequence[dict], attrs: dict[str, Any] | None = None):
    """Gather the rows of a sweep (in the plan's task order) into a Dataset.

    Parameters
    ----------
    plan : SweepPlan
    rows : sequence of dict
        One row per task (:func:`trajopt.app.sweep.task.run_task`), in ``plan.tasks`` order.
    attrs : dict, optional
        Extra dataset attributes (strings or numbers).

    Returns
    -------
    xarray.Dataset
        Dimensions ``plan.dims``, shape ``plan.shape``.
    """
    import xarray as xr

    if len(rows) != len(plan.tasks):
        raise ValueError(f"{len(rows)} rows for {len(plan.tasks)} tasks")
    dims, shape = plan.dims, plan.shape
    data: dict[str, tuple] = {
        "objective": (dims, _grid(rows, shape, lambda r: r["objective"])),
        "passed": (dims, _grid(rows, shape, lambda r: r["passed"])),
        "status": (dims, _grid(rows, shape, lambda r: r["status"], object)),
        "message": (dims, _grid(rows, shape, lambda r: r["message"], object)),
    }
    for name in sorted({k for r in rows for k in r["x"]}):
        data[f"x_{name}"] = (dims, _grid(rows, shape, lambda r, n=name: r["x"].get(n, math.nan)))
    for name in sorted({k for r in rows for k in r.get("checks", {})}):
        data[f"check_{name}"] = (dims, _grid(rows, shape, lambda r, n=name: r.get("checks", {}).get(n, math.nan)))
    coords = {a.field: _coordinate(a.values) for a in plan.axes}
    if plan.seed_field:
        coords["seed"] = np.array(plan.seeds, dtype=np.int64)
    ds = xr.Dataset(data, coords=coords)
    ds["objective"].attrs["long_name"] = "objective of the solved variant"
    ds["passed"].attrs["long_name"] = "closed-loop validation verdict (1 passed, 0 failed, NaN not validated)"
    if plan.seed_field:
        ds["seed"].attrs["long_name"] = f"seed given to {plan.seed_field}"
    ds.attrs.update({"problem_digest": plan.problem_digest, "seed_field": plan.seed_field or "",
                     "swept": ", ".join(a.field for a in plan.axes)})
    ds.attrs.update(attrs or {})
    return ds
