"""One options convention for every back-end.

Each back-end declares a frozen options dataclass deriving from :class:`Options`; its
``__post_init__`` validates every field and raises :class:`trajopt.errors.ProblemValueError`
naming the field. ``solve(problem, method, **options)`` builds it with :meth:`Options.parse`,
which rejects unknown keywords with the accepted list (:class:`trajopt.errors.UnknownOptionError`).

Examples
--------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class MyOptions(Options):
...     chunk: int = 100
...     def __post_init__(self):
...         positive_int(self, "chunk")
>>> MyOptions.parse("my method", {"chunk": 10}).chunk
10
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, TypeVar

from trajopt import checks
from trajopt.errors import ProblemTypeError, ProblemValueError, UnknownOptionError

__all__ = ["Options", "positive_int", "non_negative_int", "positive_float", "fraction", "flag", "n_jobs_field", "one_of"]

T = TypeVar("T", bound="Options")


@dataclass(frozen=True)
class Options:
    """Base of the back-ends' option dataclasses."""

    @classmethod
    def accepted(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls) if f.init)

    @classmethod
    def parse(cls: type[T], where: str, given: dict[str, Any], **defaults: Any) -> T:
        """Build the options from keyword arguments.

        Parameters
        ----------
        where : str
            How the caller is named in errors, e.g. ``"solve(method='grid')"``.
        given : dict
            The keyword options the user passed (``None`` values mean "not given").
        **defaults
            Defaults taken from the problem (e.g. its ``solver.n_jobs``), used where ``given``
            has no value.
        """
        unknown = [k for k in given if k not in cls.accepted()]
        if unknown:
            raise UnknownOptionError(where, unknown, cls.accepted())
        values = {k: v for k, v in defaults.items() if v is not None}
        values.update({k: v for k, v in given.items() if v is not None})
        return cls(**values)


def positive_int(obj: Options, name: str, *, maximum: int | None = None) -> None:
    """Require ``obj.name`` to be an integer in ``[1, maximum]``."""
    v = getattr(obj, name)
    if isinstance(v, bool) or not isinstance(v, int):
        raise ProblemTypeError(name, f"expected an integer, got {v!r}")
    if v < 1 or (maximum is not None and v > maximum):
        rng = f"[1, {maximum}]" if maximum is not None else ">= 1"
        raise ProblemValueError(name, f"must be {rng}, got {v}")


def positive_float(obj: Options, name: str, *, allow_zero: bool = False) -> None:
    """Require ``obj.name`` to be a finite number > 0 (or >= 0): :func:`trajopt.checks.positive_float`."""
    checks.positive_float(getattr(obj, name), name, allow_zero=allow_zero)


def fraction(obj: Options, name: str) -> None:
    """Require ``obj.name`` to be in (0, 1): :func:`trajopt.checks.fraction`."""
    checks.fraction(getattr(obj, name), name, low_open=True, high_open=True)


def n_jobs_field(obj: Options, name: str = "n_jobs") -> None:
    """Require a worker count, an integer >= 1 or -1 (every core): :func:`trajopt.checks.n_jobs`."""
    checks.n_jobs(getattr(obj, name), name)


def one_of(obj: Options, name: str, accepted: tuple[Any, ...]) -> None:
    """Require ``obj.name`` to be one of ``accepted``: :func:`trajopt.checks.one_of`."""
    checks.one_of(getattr(obj, name), name, accepted)


def non_negative_int(obj: Options, name: str) -> None:
    """Require ``obj.name`` to be an integer ``>= 0``."""
    v = getattr(obj, name)
    if isinstance(v, bool) or not isinstance(v, int):
        raise ProblemTypeError(name, f"expected an integer, got {v!r}")
    if v < 0:
        raise ProblemValueError(name, f"must be >= 0, got {v}")


def flag(obj: Options, name: str) -> None:
    """Require ``obj.name`` to be ``True`` or ``False``."""
    v = getattr(obj, name)
    if not isinstance(v, bool):
        raise ProblemTypeError(name, f"expected true or false, got {v!r}")
