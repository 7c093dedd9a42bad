"""Benchmark registry behind ``trajopt bench``.

Each entry is a function returning a JSON-serialisable dict; entries that compare against a
baseline report ``seconds``, ``baseline_seconds`` (measured in the same run) and ``ratio``
(``baseline_seconds / seconds``). Benchmarks are not tests: they time, they do not assert.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable

__all__ = ["benchmark", "available", "run", "best_time"]

_REGISTRY: dict[str, Callable[[], dict]] = {}
_MODULES = (
    "trajopt.bench.gramian",
    "trajopt.bench.estimation",
    "trajopt.bench.adaptive",
    "trajopt.bench.sensors",
)


def benchmark(name: str) -> Callable[[Callable[[], dict]], Callable[[], dict]]:
    """Register ``func`` as the benchmark entry ``name``."""

    def register(func: Callable[[], dict]) -> Callable[[], dict]:
        _REGISTRY[name] = func
        return func

    return register


def _load() -> None:
    for mod in _MODULES:
        try:
            importlib.import_module(mod)
        except ModuleNotFoundError as exc:  # a module not written yet is skipped, others raise
            if exc.name != mod:
                raise


def available() -> list[str]:
    """Names of every registered benchmark entry."""
    _load()
    return sorted(_REGISTRY)


def run(names: list[str] | None = None) -> dict[str, dict]:
    """Run the named entries (all when ``names`` is empty) and return their reports."""
    _load()
    chosen = names or sorted(_REGISTRY)
    unknown = [n for n in chosen if n not in _REGISTRY]
    if unknown:
        raise KeyError(f"unknown benchmark(s) {', '.join(unknown)}; available: {', '.join(sorted(_REGISTRY))}")
    return {n: _REGISTRY[n]() for n in chosen}


def best_time(func: Callable[[], object], repeat: int = 3, number: int = 1) -> float:
    """Best wall time of ``number`` calls of ``func`` over ``repeat`` rounds, per call (s)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            func()
        best = min(best, (time.perf_counter() - t0) / number)
    return best
