"""Building frozen problem data from TOML tables, with typed, field-naming errors.

A problem file is a TOML document whose tables mirror the problem's dataclass fields; the
``study`` key picks the study. ``--set a.b=value`` overrides any field before validation.
"""

from __future__ import annotations

import dataclasses
import math
import difflib
import tomllib
import types
import typing
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trajopt.errors import CANDIDATE_BUDGET, ProblemTypeError, ProblemValueError, check_budget

__all__ = ["GridSpec", "decision_values", "build", "build_fields", "unknown_field", "coerce", "type_hints", "check_field_types", "file_fields", "with_file_folder", "apply_overrides", "parse_override", "read_toml"]


@dataclass(frozen=True)
class GridSpec:
    """An evenly spaced grid of a decision variable: ``numpy.linspace(start, stop, num)``.

    ``start`` and ``stop`` are finite numbers with ``start <= stop``; ``num`` is an integer in
    ``[1, trajopt.errors.CANDIDATE_BUDGET]``.

    Gradient back-ends (``ipopt``) treat ``[start, stop]`` as the bounds of a continuous decision
    and ``num`` as the resolution of their first surrogate grid.
    """

    start: float
    stop: float
    num: int = 2

    def __post_init__(self) -> None:
        for name in ("start", "stop"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise ProblemTypeError(name, f"expected a number, got {v!r}")
            if not np.isfinite(v):
                raise ProblemValueError(name, f"must be finite, got {v!r}")
        if self.stop < self.start:
            raise ProblemValueError("stop", f"must be >= start ({self.start}), got {self.stop}")
        if isinstance(self.num, bool) or not isinstance(self.num, (int, np.integer)):
            raise ProblemTypeError("num", f"expected an integer >= 1, got {self.num!r}")
        if self.num < 1:
            raise ProblemValueError("num", f"must be an integer >= 1, got {self.num!r}")
        check_budget("num", self.num, limit=CANDIDATE_BUDGET, what="grid points")

    def values(self) -> np.ndarray:
        return np.linspace(self.start, self.stop, self.num)


def decision_values(spec: float | GridSpec) -> np.ndarray:
    """Grid values of a decision variable (a single value is a grid of one)."""
    if isinstance(spec, GridSpec):
        return spec.values()
    return np.array([float(spec)])


def _type_name(tp: Any) -> str:
    """How an error names an accepted type: ``float``, ``"posterior"`` for a literal, ``GridSpec``."""
    if typing.get_origin(tp) is typing.Literal:
        return " or ".join(f'"{a}"' if isinstance(a, str) else repr(a) for a in typing.get_args(tp))
    return getattr(tp, "__name__", str(tp))


def _coerce(value: Any, tp: Any, field: str) -> Any:
    """Coerce a TOML value to the annotated type ``tp``, raising typed errors naming ``field``."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        errors = []
        for a in args:
            if a is type(None):
                if value is None:
                    return None
                continue
            try:
                return _coerce(value, a, field)
            except (ProblemTypeError, ProblemValueError) as exc:
                errors.append(exc)
        if errors and isinstance(value, dict):  # a table was meant for the dataclass member: its own error
            raise errors[-1]
        if isinstance(value, float) and math.isnan(value):  # a number, but none of the members takes nan
            raise ProblemValueError(field, "must be a number, got nan")
        names = " or ".join(_type_name(a) for a in args if a is not type(None))
        raise ProblemTypeError(field, f"expected {names}, got {value!r}")
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ProblemTypeError(field, f"expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis or not args:
            inner = args[0] if args else Any
            return tuple(_coerce(v, inner, f"{field}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ProblemTypeError(field, f"expected a list of {len(args)}, got {value!r}")
        return tuple(_coerce(v, a, f"{field}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if origin is typing.Literal:
        if value not in args:
            raise ProblemValueError(field, f"must be one of {', '.join(map(repr, args))}, got {value!r}")
        return value
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, dict):
            raise ProblemTypeError(field, f"expected a table of {', '.join(f.name for f in dataclasses.fields(tp) if f.init)}, got {value!r}")
        return build(tp, value, field)
    if tp is bool:
        if not isinstance(value, bool):
            raise ProblemTypeError(field, f"expected true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ProblemTypeError(field, f"expected an integer, got {value!r}")
        return int(value)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ProblemTypeError(field, f"expected a number, got {value!r}")
        if math.isnan(value):
            raise ProblemValueError(field, "must be a number, got nan")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ProblemTypeError(field, f"expected a string, got {value!r}")
        return value
    return value


def unknown_field(prefix: str, name: str, accepted: list[str]) -> ProblemValueError:
    """The error for an unknown key, with the closest accepted name when one is close (a key
    holding unprintable characters is shown quoted, so the error stays on one line)."""
    shown = name if name.isprintable() else repr(name)
    where = f"{prefix}.{shown}" if prefix else shown
    close = difflib.get_close_matches(name, accepted, n=1, cutoff=0.6)
    hint = f"did you mean {close[0]!r}? " if close else ""
    return ProblemValueError(where, f"unknown field; {hint}accepted: {', '.join(accepted)}")


def coerce(value: Any, tp: Any, field: str) -> Any:
    """A file's value as the annotated type ``tp`` (``int``, ``float``, ``Literal``, unions,
    tuples, dataclasses), or a typed error naming ``field``."""
    return _coerce(value, tp, field)


def type_hints(cls: type) -> dict[str, Any]:
    """The resolved annotations of ``cls``; a name that cannot be resolved (a user's class
    annotating with a type its module does not import at run time) is taken as ``Any``."""
    try:
        return typing.get_type_hints(cls)
    except Exception:
        return {name: Any for name in getattr(cls, "__annotations__", {})}


def check_field_types(obj: Any, prefix: str) -> None:
    """Hold a dataclass built directly in Python to the same typed errors as one built from a file.

    Every field is checked against its annotation (``int``, ``float``, ``Literal``, unions, nested
    dataclasses, tuples) with the file's field path ``prefix.name``; an integer given for a
    ``float`` field is stored as a float. Call it first in ``__post_init__``.
    """
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        if not f.init:
            continue
        value = getattr(obj, f.name)
        path = f"{prefix}.{f.name}" if prefix else f.name
        coerced = _coerce(value, hints[f.name], path)
        if coerced is not value and type(coerced) is not type(value):
            object.__setattr__(obj, f.name, coerced)


def build(cls: type, table: dict, prefix: str = "") -> Any:
    """Build dataclass ``cls`` from a (nested) table; unknown keys are rejected by name.

    A class with a ``from_table(table, prefix)`` classmethod builds itself (a flow table whose
    keys depend on the model it names); the others are built field by field (:func:`build_fields`).
    """
    if not isinstance(table, dict):
        raise ProblemTypeError(prefix or "file", f"expected a table, got {table!r}")
    from_table = getattr(cls, "from_table", None)
    if from_table is not None:
        return _renamed(lambda: from_table(table, prefix), prefix)
    return build_fields(cls, table, prefix)


def build_fields(cls: type, table: dict, prefix: str = "") -> Any:
    """Build dataclass ``cls`` from a table whose keys are its fields."""
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    if not isinstance(table, dict):
        raise ProblemTypeError(prefix or "file", f"expected a table, got {table!r}")
    unknown = sorted(set(table) - set(fields), key=str)
    if unknown:
        raise unknown_field(prefix, str(unknown[0]), sorted(fields))
    missing = [n for n, f in fields.items() if n not in table and f.default is dataclasses.MISSING
               and f.default_factory is dataclasses.MISSING]
    if missing:
        where = f"{prefix}.{missing[0]}" if prefix else missing[0]
        raise ProblemValueError(where, f"missing; this table needs {', '.join(missing)}")
    kwargs = {}
    for name, value in table.items():
        path = f"{prefix}.{name}" if prefix else name
        kwargs[name] = _coerce(value, hints[name], path)
    return _renamed(lambda: cls(**kwargs), prefix)


def _renamed(make: Callable[[], Any], prefix: str) -> Any:
    """``make()``, with a value error's field put under ``prefix`` when it is not already."""
    try:
        return make()
    except ProblemValueError as exc:
        if prefix and not exc.field.startswith(prefix):
            raise ProblemValueError(f"{prefix}.{exc.field.split('.')[-1]}", str(exc).split(": ", 1)[-1]) from None
        raise


@contextmanager
def file_fields(names: Mapping[str, str]) -> Iterator[None]:
    """Re-raise a library error under the problem file's name of the field.

    Parameters
    ----------
    names : mapping
        Library parameter name (the error's ``field``) to the file's field name; names not in
        it are kept.
    """
    try:
        yield
    except (ProblemValueError, ProblemTypeError) as exc:
        where = names.get(exc.field, exc.field)
        if where == exc.field:
            raise
        raise type(exc)(where, str(exc)[len(exc.field) + 2:]) from None


def parse_override(text: str) -> tuple[list[str], Any]:
    """Parse ``a.b.c=value``; the value is read as TOML (number, bool, string, table, array),
    else taken as a plain string."""
    if "=" not in text:
        raise ProblemValueError("--set", f"expected key.path=value, got {text!r}")
    key, raw = text.split("=", 1)
    key = key.strip()
    if not key or any(not part for part in key.split(".")):
        raise ProblemValueError("--set", f"bad key path {key!r}")
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return key.split("."), value


def apply_overrides(table: dict, overrides: list[str] | tuple[str, ...]) -> dict:
    """Return a copy of ``table`` with every ``key.path=value`` override applied."""
    import copy

    out = copy.deepcopy(table)
    for text in overrides:
        path, value = parse_override(text)
        node = out
        for i, part in enumerate(path[:-1]):
            nxt = node.get(part)
            if nxt is None:
                nxt = node[part] = {}
            elif not isinstance(nxt, dict):
                raise ProblemValueError(".".join(path[: i + 1]), "is a value, not a table")
            node = nxt
        node[path[-1]] = value
    return out


def with_file_folder(table: dict, path: str | Path) -> dict:
    """``table`` with ``flow.folder`` set to the problem file's folder where ``flow.model`` names a
    user's ``"module:Class"`` and the file gives no folder (the module is imported from beside
    the file first, :func:`trajopt.flows.user.resolve_flow_class`), and a relative ``flow.file``
    (a gridded flow's data) taken from that folder."""
    flow = table.get("flow")
    if not isinstance(flow, dict):
        return table
    here = Path(path).resolve().parent
    flow = dict(flow)
    if isinstance(flow.get("model"), str) and ":" in flow["model"] and "folder" not in flow:
        flow["folder"] = str(here)
    if isinstance(flow.get("file"), str) and flow["file"] and not Path(flow["file"]).is_absolute():
        flow["file"] = str(here / flow["file"])  # a gridded flow's data file, beside the problem file
    return {**table, "flow": flow}


def read_toml(path: str | Path) -> dict:
    """Read a problem file, turning every way it can be unreadable into a one-line error.

    Raises
    ------
    ProblemValueError
        Field ``file``: missing, a directory, unreadable, not UTF-8, or not valid TOML.
    """
    p = Path(path)
    if p.is_dir():
        raise ProblemValueError("file", f"{p} is a directory, not a problem file (*.toml)")
    try:
        text = p.read_bytes().decode("utf-8")
        return tomllib.loads(text)
    except FileNotFoundError:
        raise ProblemValueError("file", f"no such problem file: {p}") from None
    except PermissionError:
        raise ProblemValueError("file", f"cannot read {p}: permission denied") from None
    except UnicodeDecodeError as exc:
        raise ProblemValueError("file", f"{p} is not UTF-8 text (byte {exc.start}: {exc.object[exc.start:exc.start + 1]!r})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProblemValueError("file", f"{p} is not valid TOML: {exc}") from None
    except OSError as exc:
        raise ProblemValueError("file", f"cannot read {p}: {exc.strerror or exc}") from None
