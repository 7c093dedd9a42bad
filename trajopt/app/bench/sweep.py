"""Benchmark entry ``sweep``: 40 ``rankine_circle_center`` variants (the full 81-candidate Fig 5.4
map at 40 vortex strengths ``flow.v_max``) on 2 loky workers against 1 worker, in the same run,
and the same sweep on a Dask LocalCluster of 2 workers, with the LocalCluster's cost per task.

One worker is one core: it runs in this process with its compiled kernels held to one thread
(two workers get one thread each), so ``ratio`` is the 2-core time against the 1-core time.
Every configuration first runs a short warm-up sweep, so worker start-up and kernel loading are
not in the timed sweeps (the cluster's start-up is reported on its own). The three datasets are
compared: ``identical`` says whether they are equal.

The LocalCluster's overhead is stated two ways: ``dask_overhead_per_task_seconds``, the extra
wall time per variant of the Dask sweep over the loky one on the same 2 workers, and
``dask_roundtrip_per_task_seconds`` against ``loky_roundtrip_per_task_seconds``, the wall time
per task of 200 empty tasks through each back-end on 2 workers.

``cpu_share_2_workers`` is the CPU the two workers got per second of wall time (2 on an idle
2-core machine): on a shared machine whose kernel shares CPU among sessions
(``sched_autogroup``) it stays near what one worker gets, and so does the ratio.
"""

from __future__ import annotations

import os
import time

import numpy as np

from trajopt.app.bench import benchmark

__all__ = ["sweep_entry", "VARIANTS"]

#: the swept field and its 40 values
VARIANTS = {"flow.v_max": {"start": 0.4, "stop": 1.4, "num": 40}}
_WARMUP = {"flow.v_max": [0.45, 0.55]}


def _noop(x: int) -> int:
    return x


def _roundtrip(n: int, **backend) -> float:
    from trajopt.parallel import imap_unordered

    t0 = time.perf_counter()
    for _ in imap_unordered(_noop, list(range(n)), n_jobs=2, **backend):
        pass
    return (time.perf_counter() - t0) / n


def _timed(**kwargs) -> tuple[float, float, float, object]:
    """Wall time, summed task wall and CPU time, and dataset of the 40-variant sweep (after a warm-up)."""
    from trajopt.app.sweep.run import run_sweep

    run_sweep("rankine_circle_center", _WARMUP, progress=False, **kwargs)
    t0 = time.perf_counter()
    outcome = run_sweep("rankine_circle_center", VARIANTS, progress=False, **kwargs)
    wall = time.perf_counter() - t0
    return (wall, sum(r["seconds"] for r in outcome.rows), sum(r["cpu_seconds"] for r in outcome.rows),
            outcome.dataset)


def _autogroup() -> bool:
    """Whether the kernel shares CPU fairly among sessions (then workers started by one session
    share that session's part of a loaded machine, and more workers add no CPU)."""
    try:
        with open("/proc/sys/kernel/sched_autogroup_enabled", encoding="ascii") as fh:
            return fh.read().strip() == "1"
    except OSError:
        return False


@benchmark("sweep")
def sweep_entry() -> dict:
    """``seconds`` (2 loky workers), ``baseline_seconds`` (1 worker, one thread), ``ratio``;
    ``dask_seconds`` on a LocalCluster of 2 workers, its start-up and per-task overheads; the
    load average before and after (the machine is shared)."""
    from distributed import LocalCluster

    load_before = os.getloadavg()
    one, one_tasks, one_cpu, ds_one = _timed(n_jobs=1, threads=1)
    two, two_tasks, two_cpu, ds_two = _timed(n_jobs=2, threads=1)
    loky_rt = _roundtrip(200, backend="loky")
    t0 = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=40) as cluster:
        startup = time.perf_counter() - t0
        address = cluster.scheduler_address
        dask, dask_tasks, dask_cpu, ds_dask = _timed(n_jobs=2, threads=1, backend="dask", scheduler=address)
        dask_rt = _roundtrip(200, backend="dask", scheduler=address)
    n = len(ds_one["flow.v_max"])
    return {
        "variants": n,
        "seconds": two,
        "baseline_seconds": one,
        "ratio": one / two,
        "goal_ratio": 1.8,
        "task_seconds_1_worker": one_tasks / n,
        "task_seconds_2_workers": two_tasks / n,
        "task_cpu_seconds_1_worker": one_cpu / n,
        "task_cpu_seconds_2_workers": two_cpu / n,
        "cpu_share_2_workers": two_cpu / two,
        "dask_seconds": dask,
        "dask_ratio": one / dask,
        "dask_task_seconds": dask_tasks / n,
        "dask_task_cpu_seconds": dask_cpu / n,
        "dask_overhead_per_task_seconds": (dask - two) / n,
        "dask_roundtrip_per_task_seconds": dask_rt,
        "loky_roundtrip_per_task_seconds": loky_rt,
        "localcluster_startup_seconds": startup,
        "identical": bool(ds_one.identical(ds_two) and ds_one.identical(ds_dask)),
        "statuses": {str(k): int(v) for k, v in zip(*np.unique(ds_one["status"].values.astype(str), return_counts=True))},
        "sched_autogroup": _autogroup(),
        "load_average_before": list(load_before),
        "load_average_after": list(os.getloadavg()),
    }
