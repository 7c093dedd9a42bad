"""The benchmark registry and timing helper shared by the entry modules."""

from __future__ import annotations

import os
import platform
import resource
import sys
import time
from collections.abc import Callable

__all__ = ["benchmark", "best_time", "REGISTRY", "machine", "run_entry", "load_average"]

#: entry name -> function returning a JSON-serialisable dict
REGISTRY: dict[str, Callable[[], dict]] = {}


def benchmark(name: str) -> Callable[[Callable[[], dict]], Callable[[], dict]]:
    """Register ``func`` as the benchmark entry ``name`` (a second entry of the same name is an error)."""

    def register(func: Callable[[], dict]) -> Callable[[], dict]:
        if name in REGISTRY and REGISTRY[name] is not func:
            raise ValueError(f"benchmark entry {name!r} is registered twice")
        REGISTRY[name] = func
        return func

    return register


def best_time(func: Callable[[], object], repeat: int = 3, number: int = 1) -> float:
    """Best wall time of ``number`` calls of ``func`` over ``repeat`` rounds, per call (s)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            func()
        best = min(best, (time.perf_counter() - t0) / number)
    return best


def _cpu_info() -> tuple[str, set[str]]:
    """CPU model name and flag set from ``/proc/cpuinfo`` (empty where it is not available)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            text = fh.read()
    except OSError:
        return platform.processor() or platform.machine(), set()
    model, flags = "", set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and not model:
            model = value.strip()
        elif key == "flags" and not flags:
            flags = set(value.split())
    return model or platform.machine(), flags


def machine() -> dict:
    """The machine an entry ran on: CPU model, the SIMD flags that matter here, cores, threads used."""
    import numba

    model, flags = _cpu_info()
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return {
        "cpu": model,
        "simd": {f: f in flags for f in ("avx2", "fma", "avx512f", "avx512dq", "avx512vl")},
        "cores": cores,
        "numba_threads": int(numba.get_num_threads()),
        "numba_threading_layer": _threading_layer(),
        "python": sys.version.split()[0],
        "numba": numba.__version__,
    }


def load_average() -> float | None:
    """The one-minute load average (``None`` where the platform has none)."""
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return None


def _threading_layer() -> str:
    import numba

    try:
        return str(numba.threading_layer())
    except ValueError:  # no parallel region has run yet
        return "not yet chosen"


def _peak_rss_mb() -> float:
    """Peak resident set size of this process so far (MB); ``ru_maxrss`` is in kB on Linux, bytes on macOS."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0


def run_entry(name: str) -> dict:
    """Run the entry ``name`` and add ``peak_rss_mb`` (peak RSS of the process after it), ``machine``,
    the one-minute load average before and after it (``entry_load_average_1min``) and the CPU time
    of this process over the whole entry, baselines and warm-ups included (``entry_cpu_seconds``).

    The peak is the process's high-water mark, so an entry run after a larger one reports the
    larger one's peak too; run one entry per process (``trajopt bench NAME``) for its own peak.
    Entries that fan out to worker processes add their workers' peaks themselves where they know them.
    """
    before = load_average()
    cpu0 = time.process_time()
    report = dict(REGISTRY[name]())
    report["entry_cpu_seconds"] = time.process_time() - cpu0
    report["entry_load_average_1min"] = [before, load_average()]
    report["peak_rss_mb"] = _peak_rss_mb()
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    if children:
        report["peak_rss_children_mb"] = children / (1024.0 * 1024.0) if sys.platform == "darwin" else children / 1024.0
    report["machine"] = machine()
    return report
