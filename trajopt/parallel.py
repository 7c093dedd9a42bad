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

:func:`imap_unordered` is the lower layer a study sweep uses (:mod:`trajopt.app.sweep.run`): it
yields ``(index, result)`` as results arrive, on loky processes or on Dask (a scheduler at an
address, or a ``distributed.LocalCluster`` started for the call) through joblib's dask backend,
so the caller can checkpoint each result in its own process as it comes.

The package exports the study sweep as ``trajopt.sweep`` (the function): import this module's
names with ``from trajopt.parallel import parallel_map``.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from trajopt import checks
from trajopt.errors import ProblemValueError

__all__ = ["parallel_map", "progress_bar", "set_progress", "suspended_progress", "imap_unordered", "available_cores", "cap_workers",
           "dask_client", "start_resource_tracker", "BACKENDS"]

#: the joblib back-ends trajopt runs parallel work on: loky processes (the default), threads,
#: multiprocessing, in-process one after the other, and Dask (through joblib's dask backend)
BACKENDS = ("loky", "threading", "multiprocessing", "sequential", "dask")

_PROGRESS = {"enabled": True, "suspended": 0}
_SUSPEND_LOCK = threading.Lock()


def set_progress(enabled: bool) -> None:
    """Turn progress bars on (the default, on a terminal) or off (``--quiet``)."""
    _PROGRESS["enabled"] = bool(enabled)


def progress_bar(total: int, desc: str | None, *, initial: int = 0):
    """A tqdm bar on stderr, disabled when ``desc`` is None, progress is off or stderr is no terminal
    (then :class:`trajopt.progress.LogLines` where the command line turned log lines on).

    ``initial`` counts pieces already done (a resumed sweep's checkpoints), left out of the ETA.
    """
    from tqdm import tqdm

    from trajopt import progress

    stream = sys.stderr
    on = desc is not None and _PROGRESS["enabled"] and not _PROGRESS["suspended"]
    shown = on and getattr(stream, "isatty", lambda: False)()
    if on and not shown and progress.log_lines():  # off a terminal: a line every 10 % or 30 s
        return progress.LogLines(total, desc, initial=initial)
    return tqdm(total=total, desc=desc, file=stream, disable=not shown, leave=False, dynamic_ncols=True, initial=initial)


@contextmanager
def suspended_progress() -> Iterator[None]:
    """No new bars while the block runs (a sweep's task, under the sweep's own bar): neither
    :func:`progress_bar`'s nor :mod:`trajopt.progress`'s.

    Counted, not a flag: tasks running in threads of one process (a Dask worker) may nest and
    end in any order, and the last one out turns bars back on.
    """
    from trajopt import progress

    with _SUSPEND_LOCK:
        if _PROGRESS["suspended"] == 0:  # the first in holds trajopt.progress's bars off too
            _PROGRESS["progress_was"] = progress.enabled()
            progress.set_enabled(False)
        _PROGRESS["suspended"] += 1
    try:
        yield
    finally:
        with _SUSPEND_LOCK:
            _PROGRESS["suspended"] -= 1
            if _PROGRESS["suspended"] == 0:
                progress.set_enabled(_PROGRESS.pop("progress_was", True))


def _indexed(func: Callable[[Any], Any], index: int, item: Any) -> tuple[int, Any]:
    """``(index, func(item))``: results arriving out of order find their place."""
    return index, func(item)


def start_resource_tracker() -> None:
    """Start the standard library's resource tracker, keeping this thread's signal mask.

    Worker processes inherit the signal mask of the thread that starts them. The command line
    blocks SIGINT in its main thread (its watcher thread takes Ctrl-C), so workers started from it
    ignore the Ctrl-C that a terminal sends to the whole process group, and stop when the run
    stops. Python 3.11's ``multiprocessing.resource_tracker.ensure_running`` unblocks SIGINT and
    SIGTERM in the calling thread after starting the tracker, whatever the mask was; joblib starts
    the tracker just before its first workers, which then start with SIGINT unblocked and print
    ``KeyboardInterrupt`` tracebacks when Ctrl-C meets them still importing. Starting the tracker
    here first, and putting the mask back, keeps the block. It is started once per process.
    """
    if not hasattr(signal, "pthread_sigmask"):
        return
    from multiprocessing import resource_tracker

    mask = signal.pthread_sigmask(signal.SIG_BLOCK, set())
    try:
        resource_tracker.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)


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
        Workers (1 runs in-process; -1 all cores); on this machine's back-ends capped at the
        cores and the items (:func:`cap_workers`).
    backend : str, optional
        One of :data:`BACKENDS`; None uses the active ``joblib.parallel_config`` (loky by default).
    cache_dir : path, optional
        Directory for the resume cache.
    desc : str, optional
        Label of the progress bar; None draws none.

    Returns
    -------
    list
        ``[func(item) for item in items]``.
    """
    import joblib  # here, not at import: building a problem does not load it

    items = list(items)
    if backend is not None:
        checks.one_of(backend, "backend", BACKENDS)
    if backend != "dask":  # on this machine: no more workers than cores or items
        n_jobs = cap_workers(n_jobs, len(items))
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
        if backend in (None, "loky", "multiprocessing"):
            start_resource_tracker()
        stream = joblib.Parallel(n_jobs=n_jobs, backend=backend, verbose=verbose, return_as="generator_unordered")(tasks)
        for i, r in stream:
            results[i] = r
            bar.update()
        return results


def available_cores() -> int:
    """Cores this process may run on (its CPU affinity where the OS reports it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def cap_workers(n_jobs: int, tasks: int, *, cores: int | None = None, where: str = "n_jobs") -> int:
    """Workers to use: ``n_jobs`` (-1: every core) capped at the tasks and the cores.

    Raises
    ------
    ProblemTypeError, ProblemValueError
        Naming ``where`` for a non-integer, or an integer < 1 other than -1.
    """
    checks.n_jobs(n_jobs, where)
    cores = available_cores() if cores is None else cores
    return max(1, min(cores if n_jobs == -1 else n_jobs, cores, max(tasks, 1)))


#: how long ``--scheduler ADDRESS`` is tried before the sweep stops with a one-line error
SCHEDULER_TIMEOUT = "10s"


@contextmanager
def dask_client(scheduler: str | None, n_workers: int) -> Iterator[Any]:
    """A ``distributed.Client``: to ``scheduler`` (an address), else on a LocalCluster started here.

    The LocalCluster has ``n_workers`` single-threaded worker processes and no dashboard; it is
    closed when the block ends. The client is the default one while the block runs, which is
    the one joblib's dask backend uses.

    Raises
    ------
    ProblemValueError
        ``--backend`` when ``distributed`` is not installed; ``--scheduler`` when the address
        cannot be reached within :data:`SCHEDULER_TIMEOUT`.
    """
    try:
        from distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover - distributed is a dependency
        raise ProblemValueError("--backend", "dask needs the distributed package (pip install 'dask[distributed]')") from None
    if scheduler:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ProblemValueError("--scheduler", f"cannot reach a Dask scheduler at {scheduler}: {exc}") from None
        try:
            yield client
        finally:
            client.close()
        return
    import logging

    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                           silence_logs=logging.ERROR)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def imap_unordered(func: Callable[[Any], Any], items: Sequence[Any], *, n_jobs: int = 1, backend: str = "loky",
                   scheduler: str | None = None) -> Iterator[tuple[int, Any]]:
    """Yield ``(index, func(items[index]))`` for every item, as results arrive.

    Parameters
    ----------
    func : callable
        A picklable (module-level) function of one argument.
    items : sequence
        Its arguments (picklable).
    n_jobs : int
        Workers; 1 with the loky back-end runs in this process, in order.
    backend : str
        One of :data:`BACKENDS`. ``"dask"`` runs on the scheduler at ``scheduler``, or on a
        LocalCluster of ``n_jobs`` workers started for this call, through
        ``joblib.parallel_config(backend="dask")``; the others are joblib's own.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); only with ``backend="dask"``.

    Yields
    ------
    (int, object)
        The item's index and its result; each index exactly once.
    """
    import joblib

    checks.one_of(backend, "--backend", BACKENDS)
    if scheduler and backend != "dask":
        raise ProblemValueError("--scheduler", "goes with --backend dask")
    tasks = [joblib.delayed(_indexed)(func, i, it) for i, it in enumerate(items)]
    if backend != "dask":
        if n_jobs == 1 or backend == "sequential":
            for i, it in enumerate(items):
                yield i, func(it)
            return
        if backend in ("loky", "multiprocessing"):
            start_resource_tracker()
        yield from joblib.Parallel(n_jobs=n_jobs, backend=backend, return_as="generator_unordered")(tasks)
        return
    with dask_client(scheduler, n_jobs) as client:
        workers = max(1, sum(client.nthreads().values())) if scheduler else n_jobs
        with joblib.parallel_config(backend="dask"):
            yield from joblib.Parallel(n_jobs=workers, return_as="generator_unordered")(tasks)
