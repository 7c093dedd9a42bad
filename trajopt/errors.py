"""Typed errors raised by trajopt.

Every error raised on bad user input names the offending field and, where it applies, the
accepted range, so that the command line can print it as one line.
"""

from __future__ import annotations

__all__ = [
    "TrajoptError",
    "ProblemValueError",
    "ProblemTypeError",
    "UnknownOptionError",
    "SolverFailure",
    "BackendError",
    "ModelError",
    "MEMORY_BUDGET",
    "CANDIDATE_BUDGET",
    "check_budget",
    "check_options",
    "caused_by_interrupt",
]

#: Bytes one array built from user input may take; sizes are checked against it before allocating.
MEMORY_BUDGET: int = 2 * 1024**3
#: Candidates one grid search (``grid``/``parallel``) may evaluate.
CANDIDATE_BUDGET: int = 1_000_000


class TrajoptError(Exception):
    """Base class of every error trajopt raises on purpose."""


class ProblemValueError(TrajoptError, ValueError):
    """A field holds a value outside its accepted range.

    Parameters
    ----------
    field : str
        Dotted path of the field, e.g. ``"flow.r_max"``.
    message : str
        What is wrong and what is accepted.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


class ProblemTypeError(TrajoptError, TypeError):
    """A field holds a value of the wrong type."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(f"{field}: {message}")


class UnknownOptionError(TrajoptError, TypeError):
    """A keyword option is not one the function accepts."""

    def __init__(self, where: str, unknown: list[str] | tuple[str, ...], accepted: list[str] | tuple[str, ...]) -> None:
        self.unknown = tuple(unknown)
        self.accepted = tuple(accepted)
        super().__init__(
            f"{where}: unknown option(s) {', '.join(sorted(self.unknown))}; "
            f"accepted: {', '.join(sorted(self.accepted)) or '(none)'}"
        )


class SolverFailure(TrajoptError, RuntimeError):
    """Raised by ``solve(..., raise_on_failure=True)`` when the result is not a success."""

    def __init__(self, status: str, message: str) -> None:
        self.status = status
        super().__init__(f"{status}: {message}")


class BackendError(TrajoptError, RuntimeError):
    """A solver back-end (IPOPT, HiGHS, a cvxpy solver, ...) failed on its own terms.

    Back-ends raise it with the back-end's words; ``trajopt.solvers.solve`` turns it into a Result with
    status ``solver_error`` and the message. Programming errors are never wrapped in it.
    """


class ModelError(BackendError):
    """A user's own model (a :class:`trajopt.flows.Flow` subclass defined outside trajopt) raised
    while a solve evaluated it: the solve ends with status ``solver_error`` and this message."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.detail = message
        super().__init__(f"{field}: {message}")

    def __reduce__(self):  # rebuilt from its two parts in the parent when raised in a worker
        return (type(self), (self.field, self.detail))


def check_budget(field: str, count: int, *, item_bytes: int = 8, limit: int | None = None,
                 what: str = "elements") -> int:
    """Refuse a size before anything of that size is allocated.

    Parameters
    ----------
    field : str
        The field as the problem file spells it, e.g. ``"estimator.cells"``.
    count : int
        Number of items the field asks for (Python integers: no overflow).
    item_bytes : int
        Bytes per item; ``count * item_bytes`` must not exceed :data:`MEMORY_BUDGET`.
    limit : int, optional
        A count limit of its own (e.g. :data:`CANDIDATE_BUDGET`), checked as well.
    what : str
        What is counted, for the message.

    Returns
    -------
    int
        ``count``.

    Raises
    ------
    ProblemValueError
        Naming ``field``, the size asked for and the budget.
    """
    count = int(count)
    if limit is not None and count > limit:
        raise ProblemValueError(field, f"asks for {count:,} {what}; the budget is {limit:,}")
    if count * item_bytes > MEMORY_BUDGET:
        raise ProblemValueError(field, f"asks for {count:,} {what} ({count * item_bytes / 1024**3:.3g} GiB); "
                                f"the memory budget is {MEMORY_BUDGET / 1024**3:g} GiB")
    return count


def check_options(where: str, given: dict, accepted: tuple[str, ...] | list[str]) -> None:
    """Reject keyword options that are not in ``accepted``.

    Raises
    ------
    UnknownOptionError
        Listing the unknown and the accepted names.
    """
    unknown = [k for k in given if k not in accepted]
    if unknown:
        raise UnknownOptionError(where, unknown, accepted)


def caused_by_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is, or was raised because of, a KeyboardInterrupt.

    An interrupt that arrives while a compiled function runs surfaces as the SystemError
    "returned a result with an exception set", caused by the KeyboardInterrupt.
    """
    seen = 0
    while exc is not None and seen < 20:
        if isinstance(exc, KeyboardInterrupt):
            return True
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return False
