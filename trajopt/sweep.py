"""Parallel (and distributed) map with on-disk caching, so an interrupted sweep resumes.

Built on joblib: ``backend`` is any joblib backend (``"loky"`` processes by default, or
``"dask"`` under ``joblib.parallel_config(backend="dask")`` with a ``distributed`` client).
With ``cache_dir`` every item's result is memoised by joblib.Memory under a hash of the
function and its argument: rerunning a sweep after an interruption recomputes only the items
that had not finished, and never repeats one that had. Results come back in input order and
do not depend on the number of workers (each item is computed independently and
deterministically; seeds travel inside the items).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import joblib

__all__ = ["parallel_map"]


def parallel_map(
    func: Callable[[Any], Any],
    items: Iterable[Any],
    *,
    n_jobs: int = 1,
    backend: str | None = None,
    cache_dir: str | Path | None = None,
    verbose: int = 0,
) -> list[Any]:
    """Apply ``func`` to every item, in parallel, in order.

    Parameters
    ----------
    func : callable
        A picklable (module-level) function of one argument.
    items : iterable
        Arguments; each must be picklable and hashable by joblib when ``cache_dir`` is set.
    n_jobs : int
        Workers (1 runs in-process; -1 all cores).
    backend : str, optional
        joblib backend name; None uses the active ``joblib.parallel_config`` (loky by default).
    cache_dir : path, optional
        Directory for the resume cache.

    Returns
    -------
    list
        ``[func(item) for item in items]``.
    """
    items = list(items)
    f = joblib.Memory(str(cache_dir), verbose=0).cache(func) if cache_dir is not None else func
    if n_jobs == 1 and backend is None:
        return [f(it) for it in items]
    tasks = (joblib.delayed(f)(it) for it in items)
    if backend == "dask":
        # the dask backend is selected through parallel_config (it needs a distributed Client);
        # passing it to Parallel by name forwards joblib's own keywords to Client.submit
        with joblib.parallel_config(backend="dask"):
            return list(joblib.Parallel(n_jobs=n_jobs, verbose=verbose)(tasks))
    return list(joblib.Parallel(n_jobs=n_jobs, backend=backend, verbose=verbose)(tasks))
