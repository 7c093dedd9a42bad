"""Parallel (and distributed) map with on-disk caching, so an interrupted sweep resumes.

Built on joblib: ``backend`` is any joblib backend (``"loky"`` processes by default, or
``"dask"`` under ``joblib.parallel_config(backend="dask")`` with a ``distributed`` client).
With ``cache_dir`` every item's result is memoised by joblib.Memory under a hash of the
function and its argument: rerunning a sweep after an interruption recomputes only the items
that had not finished, and never repeats one that had. Results come back in input order and
do not depend on the number of workers (each item is computed independently and
deterministically; seeds travel inside the items).

Progress: a tqdm bar with ETA on stderr as results arrive (``Parallel(return_as=
"generator_unordered")``, results put back in input order), drawn only when stderr is a
terminal and :func:`set_progress` has not turned it off (``trajopt run --quiet``).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import joblib

__all__ = ["parallel_map", "progress_bar", "set_progress"]

_PROGRESS = {"enabled": True}


def set_progress(enabled: bool) -> None:
    """Turn progress bars on (the default, on a terminal) or off (``--quiet``)."""
    _PROGRESS["enabled"] = bool(enabled)


def progress_bar(total: int, desc: str | None):
    """A tqdm bar on stderr, disabled when ``desc`` is None, progress is off or stderr is no terminal."""
    from tqdm import tqdm

    stream = sys.stderr
    shown = desc is not None and _PROGRESS["enabled"] and getattr(stream, "isatty", lambda: False)()
    return tqdm(total=total, desc=desc, file=stream, disable=not shown, leave=False, dynamic_ncols=True)


def _indexed(func: Callable[[Any], Any], index: int, item: Any) -> tuple[int, Any]:
    """``(index, func(item))``: results arriving out of order find their place."""
    return index, func(item)


def parallel_map(
    func: Callable[[Any], Any],
    items: Iterable[Any],
    *,
    n_jobs: int = 1,
    backend: str | None = None,
    cache_dir: str | Path | None = None,
    verbose: int = 0,
    desc: str | None = None,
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
    desc : str, optional
        Label of the progress bar; None draws none.

    Returns
    -------
    list
        ``[func(item) for item in items]``.
    """
    items = list(items)
    f = joblib.Memory(str(cache_dir), verbose=0).cache(func) if cache_dir is not None else func
    with progress_bar(len(items), desc) as bar:
        if n_jobs == 1 and backend is None:
            out = []
            for it in items:
                out.append(f(it))
                bar.update()
            return out
        results: list[Any] = [None] * len(items)
        tasks = (joblib.delayed(_indexed)(f, i, it) for i, it in enumerate(items))
        if backend == "dask":
            # the dask backend is selected through parallel_config (it needs a distributed Client);
            # passing it to Parallel by name forwards joblib's own keywords to Client.submit
            with joblib.parallel_config(backend="dask"):
                stream = joblib.Parallel(n_jobs=n_jobs, verbose=verbose, return_as="generator_unordered")(tasks)
                for i, r in stream:
                    results[i] = r
                    bar.update()
            return results
        stream = joblib.Parallel(n_jobs=n_jobs, backend=backend, verbose=verbose, return_as="generator_unordered")(tasks)
        for i, r in stream:
            results[i] = r
            bar.update()
        return results
