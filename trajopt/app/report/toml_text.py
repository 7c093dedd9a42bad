"""Write a problem table back out as TOML text (the subset problem files use).

The standard library reads TOML (:mod:`tomllib`) but does not write it; a report shows the
problem it solved as a TOML document, so this module writes one: tables, inline tables inside
arrays, arrays, strings, booleans, integers and floats (``inf``/``nan`` included). ``None``
values (no TOML spelling) are left out.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Mapping
from typing import Any

import numpy as np

__all__ = ["dumps", "plain"]

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def plain(value: Any) -> Any:
    """``value`` as plain dicts, lists and scalars: dataclasses become tables, numpy values
    Python numbers, complex numbers ``[re, im]``, enums their value; an object with a
    ``to_table()`` method (a flow spec: the model and its own fields) is that table."""
    to_table = getattr(value, "to_table", None)
    if callable(to_table) and not isinstance(value, type):
        return plain(to_table())
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value) if f.init}
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, complex):
        return [value.real, value.imag]
    if hasattr(value, "value") and isinstance(getattr(value, "value"), (str, int, float)):
        return value.value
    return value


def _key(name: str) -> str:
    return name if _BARE_KEY.match(name) else json.dumps(name)


def _scalar(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, Mapping):
        items = ", ".join(f"{_key(k)} = {_scalar(v)}" for k, v in value.items() if v is not None)
        return "{ " + items + " }" if items else "{}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_scalar(v) for v in value if v is not None) + "]"
    return json.dumps(str(value))


def dumps(table: Mapping[str, Any]) -> str:
    """TOML text of a nested table.

    Parameters
    ----------
    table : mapping
        Keys are strings; values are scalars, sequences, mappings or dataclasses.

    Returns
    -------
    str
        A document :func:`tomllib.loads` reads back to ``plain(table)`` (less ``None`` values).
    """
    lines: list[str] = []
    _emit(plain(table), [], lines)
    return "\n".join(lines).strip() + "\n"


def _emit(table: dict, path: list[str], lines: list[str]) -> None:
    scalars = {k: v for k, v in table.items() if not isinstance(v, dict) and v is not None}
    tables = {k: v for k, v in table.items() if isinstance(v, dict)}
    if path and (scalars or not tables):
        lines.append("")
        lines.append("[" + ".".join(_key(p) for p in path) + "]")
    for k, v in scalars.items():
        lines.append(f"{_key(k)} = {_scalar(v)}")
    for k, v in tables.items():
        _emit(v, [*path, k], lines)
