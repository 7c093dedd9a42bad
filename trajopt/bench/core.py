"""The benchmark registry and timing helper shared by the entry modules."""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["benchmark", "best_time", "REGISTRY"]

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
