"""Benchmark entries behind ``trajopt bench``.

Each entry is a function returning a JSON-serialisable dict; entries that compare against a
baseline report ``seconds``, ``baseline_seconds`` (measured in the same run) and ``ratio``
(``baseline_seconds / seconds``). Benchmarks are not tests: they time, they do not assert.

The entry modules are imported below, each registering its entries with :func:`benchmark`.
Like :mod:`trajopt.app.cli`, this package is part of the project's face: its entries may build
studies from :mod:`trajopt.problems` and call :mod:`trajopt.solvers`.
"""

from __future__ import annotations

from trajopt.app.bench.core import REGISTRY, benchmark, best_time, run_entry

from trajopt.app.bench import adaptive, estimation, gramian, lateral_loop, levelset, sensors, shear, sweep, user_flow, wake  # noqa: E402,F401  (register their entries)

__all__ = ["benchmark", "available", "run", "best_time"]


def available() -> list[str]:
    """Names of every registered benchmark entry."""
    return sorted(REGISTRY)


def run(names: list[str] | None = None) -> dict[str, dict]:
    """Run the named entries (all when ``names`` is empty) and return their reports.

    Each report gets ``peak_rss_mb`` and ``machine`` (:func:`trajopt.app.bench.core.run_entry`);
    each entry runs in a fresh interpreter (:func:`trajopt.app.bench.child.run_in_child`).
    """
    from trajopt.app.bench.child import run_in_child

    chosen = names or sorted(REGISTRY)
    unknown = [n for n in chosen if n not in REGISTRY]
    if unknown:
        raise KeyError(f"unknown benchmark(s) {', '.join(unknown)}; available: {', '.join(sorted(REGISTRY))}")
    return {n: run_in_child(n) for n in chosen}
