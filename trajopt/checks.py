"""Input checks: the one copy of each rule trajopt uses to refuse a bad value.

Every check raises the typed errors of :mod:`trajopt.errors` (a ``ValueError`` or
``TypeError`` subclass), naming the field and the accepted range, so that bad input is
reported the same way everywhere in trajopt:

* :func:`finite_float`, :func:`positive_float`, :func:`fraction`, :func:`positive_array` —
  real numbers;
* :func:`count` — whole numbers with a lower bound;
* :func:`n_jobs` — a worker count: an integer >= 1, or -1 for every core;
* :func:`one_of` (:func:`choice` for strings) — one of a listed set, e.g. the parallel
  back-ends :data:`trajopt.parallel.BACKENDS`;
* :func:`as_rng`, :func:`per_axis` — seeds and per-parameter options.

Examples
--------
>>> from trajopt.checks import positive_float, n_jobs
>>> positive_float(2, "flow.r_max")
2.0
>>> n_jobs(-1, "solver.n_jobs")
-1
>>> positive_float(-1.0, "flow.r_max", unit="m")
Traceback (most recent call last):
...
trajopt.errors.ProblemValueError: flow.r_max: must be finite and > 0 m, got -1.0
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping

import numpy as np

from trajopt.errors import ProblemTypeError, ProblemValueError


def as_rng(rng: object, field: str = "rng") -> np.random.Generator:
    """Return a :class:`numpy.random.Generator` from a generator or an integer seed."""
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, numbers.Integral) and not isinstance(rng, bool):
        if int(rng) < 0:
            raise ProblemValueError(field, f"a seed must be a non-negative integer, got {rng}")
        return np.random.default_rng(int(rng))
    raise ProblemTypeError(
        field, f"expected a numpy.random.Generator or a non-negative integer seed, got {type(rng).__name__}"
    )


def finite_float(value: object, field: str) -> float:
    """Return ``value`` as a finite float (a real number, not a bool)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ProblemTypeError(field, f"expected a real number, got {type(value).__name__}")
    v = float(value)
    if not np.isfinite(v):
        raise ProblemValueError(field, f"must be finite, got {value!r}")
    return v


def positive_float(value: object, field: str, *, allow_zero: bool = False, unit: str = "") -> float:
    """Return ``value`` as a finite float > 0 (or >= 0 with ``allow_zero``).

    ``unit`` is named in the refusal (``"must be finite and > 0 s"``).
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ProblemTypeError(field, f"expected a real number, got {type(value).__name__}")
    v = float(value)
    ok = np.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ProblemValueError(field, f"must be finite and {bound}{' ' + unit if unit else ''}, got {value!r}")
    return v


def count(value: object, field: str, *, minimum: int = 1) -> int:
    """Return ``value`` as an int >= ``minimum`` (an integer, not a bool)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ProblemTypeError(field, f"expected an integer >= {minimum}, got {value!r}")
    if value < minimum:
        raise ProblemValueError(field, f"must be an integer >= {minimum}, got {value!r}")
    return int(value)


def n_jobs(value: object, field: str = "n_jobs") -> int:
    """Return a worker count: an integer >= 1, or -1 for every core.

    More workers than cores or tasks are accepted here and capped where the work is dealt
    (:func:`trajopt.parallel.cap_workers`).
    """
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ProblemTypeError(field, f"expected an integer >= 1 or -1 (every core), got {value!r}")
    if value != -1 and value < 1:
        raise ProblemValueError(field, f"must be an integer >= 1, or -1 (every core), got {value}")
    return int(value)


def one_of(value: object, field: str, accepted: tuple) -> object:
    """Return ``value`` if it is one of ``accepted``."""
    if isinstance(value, bool) != any(isinstance(a, bool) for a in accepted) or value not in accepted:
        raise ProblemValueError(field, f"must be one of {', '.join(map(repr, accepted))}, got {value!r}")
    return value


def fraction(value: object, field: str, *, low_open: bool = False, high_open: bool = False) -> float:
    """Return ``value`` as a float in [0, 1] (ends open as requested)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ProblemTypeError(field, f"expected a real number, got {type(value).__name__}")
    v = float(value)
    lo_ok = v > 0.0 if low_open else v >= 0.0
    hi_ok = v < 1.0 if high_open else v <= 1.0
    if not (np.isfinite(v) and lo_ok and hi_ok):
        lo = "(0" if low_open else "[0"
        hi = "1)" if high_open else "1]"
        raise ProblemValueError(field, f"must be in {lo}, {hi}, got {value!r}")
    return v


def positive_array(value: object, field: str, *, allow_zero: bool = False) -> np.ndarray:
    """Return ``value`` as a float64 array of finite values > 0 (or >= 0)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ProblemTypeError(field, f"expected real numbers, got {value!r}") from exc
    bad = ~np.isfinite(arr) | ((arr < 0.0) if allow_zero else (arr <= 0.0))
    if np.any(bad):
        rng = "[0, inf)" if allow_zero else "(0, inf)"
        raise ProblemValueError(field, f"every entry must be finite and in {rng}, got {value!r}")
    return arr


def choice(value: object, field: str, accepted: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of the ``accepted`` strings."""
    if not isinstance(value, str):
        raise ProblemValueError(field, f"must be one of {', '.join(map(repr, accepted))}, got {value!r}")
    return one_of(value, field, accepted)


def per_axis(value: object, names: tuple[str, ...], field: str, *, default: float = 0.0) -> np.ndarray:
    """Spread a per-parameter option over the parameters.

    ``value`` may be None (``default`` everywhere), a scalar (the same for every parameter),
    a sequence of one value per parameter (in order), or a mapping from parameter name to
    value (missing names get ``default``).
    """
    g = len(names)
    if value is None:
        return np.full(g, float(default))
    if isinstance(value, Mapping):
        unknown = [k for k in value if k not in names]
        if unknown:
            raise ProblemValueError(
                field, f"unknown parameter name(s) {', '.join(map(str, unknown))}; accepted: {', '.join(names)}"
            )
        out = np.full(g, float(default))
        for k, v in value.items():
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise ProblemTypeError(f"{field}.{k}", f"expected a real number, got {type(v).__name__}")
            out[names.index(k)] = float(v)
        return out
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ProblemTypeError(field, f"expected a number, a sequence of {g} numbers or a mapping by name") from exc
    if arr.ndim == 0:
        return np.full(g, float(arr))
    if arr.shape != (g,):
        raise ProblemValueError(
            field, f"expected {g} values (one per parameter {', '.join(names)}), got shape {arr.shape}"
        )
    return arr.copy()
