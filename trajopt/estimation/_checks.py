"""Input validation shared by the estimation modules.

Every check raises the typed errors of :mod:`trajopt.errors`, naming the argument and the
accepted range, so that bad input is reported the same way everywhere in trajopt.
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


def positive_float(value: object, field: str, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite float > 0 (or >= 0 with ``allow_zero``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ProblemTypeError(field, f"expected a real number, got {type(value).__name__}")
    v = float(value)
    ok = np.isfinite(v) and (v >= 0.0 if allow_zero else v > 0.0)
    if not ok:
        rng = "[0, inf)" if allow_zero else "(0, inf)"
        raise ProblemValueError(field, f"must be finite and in {rng}, got {value!r}")
    return v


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
    if not isinstance(value, str) or value not in accepted:
        raise ProblemValueError(field, f"must be one of {', '.join(map(repr, accepted))}, got {value!r}")
    return value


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
