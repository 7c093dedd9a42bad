"""The running cost ``l`` of (2.7): checks on a cost map and the two cost choices.

``"as_given"`` marches the map itself (``l = ξ`` in §6.4.2); ``"log"`` marches
``l = ln(ξ / ξ_min) + log_offset``, the logarithm shifted so that the cheapest cell costs
``log_offset`` > 0. :mod:`trajopt.levelset` says what each choice gives.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.checks import choice, positive_float

__all__ = ["COST_KINDS", "CostKind", "check_cost", "transform_cost"]

CostKind = Literal["as_given", "log"]
#: the accepted values of ``cost_kind``
COST_KINDS: tuple[str, ...] = ("as_given", "log")


def check_cost(values: ArrayLike, shape: tuple[int, int]) -> NDArray[np.float64]:
    """A float copy of a cost map after checking it.

    Parameters
    ----------
    values : array_like, shape (nx, ny)
        Running cost per node (units of the cost per unit length). ``+inf`` marks a masked
        node; every other value must be finite and > 0.
    shape : tuple of int
        The grid's ``(nx, ny)``.

    Returns
    -------
    ndarray, shape (nx, ny)

    Raises
    ------
    ProblemValueError
        ``"cost"``: wrong shape, NaN, ``-inf``, zero or negative values, or no finite value.
    """
    try:
        arr = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ProblemTypeError("cost", "expected a 2-D array of real numbers") from exc
    if arr.shape != tuple(shape):
        raise ProblemValueError("cost", f"expected shape {tuple(shape)} (len(x), len(y)), got {arr.shape}")
    bad = np.isnan(arr) | (arr <= 0.0)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise ProblemValueError(
            "cost",
            f"must be > 0 and not NaN (+inf masks a node); {int(bad.sum())} bad value(s),"
            f" first {arr[i, j]} at node ({i}, {j})",
        )
    if not np.isfinite(arr).any():
        raise ProblemValueError("cost", "every node is masked (+inf)")
    return arr


def transform_cost(
    values: NDArray[np.float64], kind: CostKind = "as_given", *, log_offset: float = 1.0
) -> NDArray[np.float64]:
    """The running cost marched for a checked cost map.

    Parameters
    ----------
    values : ndarray, shape (nx, ny)
        A cost map passed through :func:`check_cost` (``> 0``, ``+inf`` at masked nodes).
    kind : {"as_given", "log"}
        ``"as_given"``: ``l = values``. ``"log"``: ``l = ln(values / min values) + log_offset``
        (dimensionless), so the cheapest node costs ``log_offset`` and a node ``e^k`` times
        dearer costs ``log_offset + k``.
    log_offset : float
        The cost of the cheapest node under ``"log"`` (> 0): small offsets pull paths
        towards the cheapest region, large ones towards the straight line.

    Returns
    -------
    ndarray, shape (nx, ny)
        ``l`` (> 0, ``+inf`` kept at masked nodes).
    """
    choice(kind, "cost_kind", COST_KINDS)
    if kind == "as_given":
        return values.copy()
    offset = positive_float(log_offset, "log_offset")
    finite = np.isfinite(values)
    out = np.full(values.shape, np.inf)
    out[finite] = np.log(values[finite] / values[finite].min()) + offset
    return out
