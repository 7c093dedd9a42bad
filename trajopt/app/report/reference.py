"""The problem-file reference, generated from the study dataclasses (``trajopt docs problem-files``).

For every study of :data:`trajopt.problems.STUDIES` and every field of its problem dataclass (nested
tables by their dotted path, as a problem file spells them) the reference gives

* the **type** from the annotation (``float``, ``int``, one of listed strings, a grid, a list),
* the **default** (``required`` when there is none),
* the **accepted** values: what the field's own validation refuses, found by building the
  field's table with probe values and reading the one-line errors (so the range is the one the
  code enforces, not a copy of it; cross-field rules appear in the note of the field's message
  when a probe triggers them); a choice accepts ``the listed values``, a flag ``true``/``false``,
  and strings, lists and grids are ``not probed`` (their checks run when the file is built),
* the **unit** and the one-line **meaning**, from the comment beside the field in the dataclass
  source, written in one convention::

      r_max: float = 30.0  # [m] radius of maximum wind

  The bracket holds the unit as the science uses it: SI (``m``, ``m/s``, ``s``, ``rad``, ``deg``,
  ``1/s``, ...) or the model's own (``L`` and ``T``, the length and time units of the planar
  vortex models; ``wingspans`` and ``cruise speed`` of the wake model), ``count`` for a number of
  things; ``[-]`` is a dimensionless number or a value without a unit (a string, a choice, a
  flag, a seed) and is shown as ``—``. A list field may give one unit per element, in order. The rest of the comment is the
  meaning. The comment starts on the field's first line; a field written over several lines
  may carry it on any of them (the first one found counts).

  A nested table's row takes its meaning from the comment beside the field that holds it, else
  from the first sentence of the nested dataclass's docstring; its unit is ``—``.

A field without such a comment gets empty unit and meaning cells; the reference test refuses
any empty cell, so every field of every study carries its unit and meaning.
``docs/problem-files.md`` is this output; a test keeps it up to date.
"""

from __future__ import annotations

import dataclasses
import inspect
import io
import math
import re
import tokenize
import types
import typing
from collections.abc import Iterator
from typing import Any

from trajopt.errors import TrajoptError
from trajopt.app.report.toml_text import plain

__all__ = ["problem_file_reference", "field_rows", "FieldRow"]

_FLOAT_PROBES = (-1.0, 0.0, 0.5, 1e6, math.inf, math.nan)
#: the error of a NaN in any number field (:func:`trajopt.problems.spec.coerce`), without its "got nan"
NAN_REFUSAL = "must be a number"
_INT_PROBES = (-1, 0, 1, 10**6)


@dataclasses.dataclass(frozen=True)
class FieldRow:
    """One field of a problem file."""

    path: str
    type: str
    default: str
    accepted: str
    unit: str
    meaning: str


def _type_name(tp: Any) -> str:
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin is typing.Literal:
        return "one of " + ", ".join(f'`"{a}"`' if isinstance(a, str) else f"`{a}`" for a in args)
    if origin in (typing.Union, types.UnionType):
        names = [_type_name(a) for a in args if a is not type(None)]
        return " or ".join(names) + (" (optional)" if type(None) in args else "")
    if origin is tuple:
        inner = _type_name(args[0]) if args else "value"
        return f"list of {inner}"
    if dataclasses.is_dataclass(tp):
        if tp.__name__ == "GridSpec":
            return "grid `{start, stop, num}`"
        return "table"
    return getattr(tp, "__name__", str(tp))


def _default(f: dataclasses.Field) -> tuple[bool, Any]:
    if f.default is not dataclasses.MISSING:
        return True, f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return True, f.default_factory()  # type: ignore[misc]
    return False, None


def _show(value: Any) -> str:
    from trajopt.app.report.toml_text import _scalar

    v = plain(value)
    if isinstance(v, dict):
        return "`" + _scalar(v) + "`" if len(_scalar(v)) <= 60 else "(table)"
    text = _scalar(v)
    return f"`{text}`" if len(text) <= 60 else f"`{text[:57]}...`"


#: ``# [unit] meaning`` beside a field
_CONVENTION = re.compile(r"^\[([^\]]*)\]\s*(.*)$")


def _comments(cls: type) -> dict[str, str]:
    """``field -> trailing comment`` from the class's source (any line of the field's statement)."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    out: dict[str, str] = {}
    line_field: dict[int, str] = {}
    for i, line in enumerate(source.splitlines(), 1):
        m = re.match(r"^\s{4}(\w+)\s*:", line)
        if m:
            line_field[i] = m.group(1)
    current: str | None = None  # the field whose statement the tokens belong to
    try:
        for tok in tokenize.generate_tokens(io.StringIO(source).readline):
            if tok.start[0] in line_field and current is None and tok.type == tokenize.NAME:
                current = line_field[tok.start[0]]
            if tok.type == tokenize.COMMENT:
                name = current if current is not None else line_field.get(tok.start[0])
                if name is not None:
                    out.setdefault(name, tok.string.lstrip("#").strip())
            if tok.type == tokenize.NEWLINE:
                current = None
    except (tokenize.TokenError, IndentationError):
        pass
    return out


def _unit_meaning(comment: str) -> tuple[str, str]:
    """``(unit, meaning)`` of a ``[unit] meaning`` comment; ``("", "")`` when it is not one."""
    m = _CONVENTION.match(comment)
    if not m or not m.group(2).strip():
        return "", ""
    unit = m.group(1).strip()
    return ("—" if unit in ("-", "—") else unit), m.group(2).strip()


def _summary(cls: type) -> str:
    """The first sentence of ``cls``'s docstring, on one line."""
    doc = cls.__doc__ or ""
    if doc.startswith(cls.__name__ + "("):  # the signature dataclasses writes for a class without a docstring
        return ""
    para = (inspect.getdoc(cls) or "").split("\n\n")[0].replace("\n", " ").strip()
    m = re.match(r"^(.*?\.)(\s|$)", para)
    return (m.group(1) if m else para).rstrip(".").strip()


def _accepted(cls: type, name: str, tp: Any) -> str:
    """What the field's validation refuses among probe values, from its own error messages."""
    base = typing.get_args(tp) if typing.get_origin(tp) in (typing.Union, types.UnionType) else (tp,)
    if float in base:
        probes: tuple = _FLOAT_PROBES
    elif int in base and bool not in base:
        probes = _INT_PROBES
    elif typing.get_origin(tp) is typing.Literal:
        return "the listed values"
    elif bool in base:
        return "`true`, `false`"
    else:  # strings, lists, grids: not probed, checked when the file is built
        return "not probed"
    refused: list[str] = []
    accepted: list[str] = []
    for value in probes:
        try:
            cls(**{name: value})
        except TrajoptError as exc:
            msg = str(exc).split(": ", 1)[-1]
            msg = re.sub(r",? got .*$", "", msg).strip()
            other = getattr(exc, "field", name)
            if other.rsplit(".", 1)[-1] != name:  # a cross-field rule, stated by the other field's check
                msg = f"with the other defaults, `{other}`: {msg}"
            if msg == NAN_REFUSAL:  # refused in every number field when the file is read: said once, above
                continue
            if msg and msg not in refused:
                refused.append(msg)
        except Exception:  # a probe that breaks something else says nothing about the range
            continue
        else:
            accepted.append(_show(value))
    if not refused:
        return "any number" if float in base else "any integer"
    return "; ".join(refused) + (f" (accepts e.g. {', '.join(accepted[:3])})" if accepted else "")


def field_rows(cls: type, prefix: str = "") -> Iterator[FieldRow]:
    """Every field of ``cls`` and of its nested tables, in declaration order."""
    hints = typing.get_type_hints(cls)
    comments = _comments(cls)
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        path = f"{prefix}.{f.name}" if prefix else f.name
        tp = hints[f.name]
        has_default, default = _default(f)
        unit, meaning = _unit_meaning(comments.get(f.name, ""))
        if dataclasses.is_dataclass(tp) and tp.__name__ != "GridSpec":
            yield FieldRow(path, "table", "", "", "—", meaning or _summary(tp))
            yield from field_rows(tp, path)
            continue
        accepted = _accepted(cls, f.name, tp) if has_default else ""
        yield FieldRow(path, _type_name(tp), _show(default) if has_default else "required", accepted, unit, meaning)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def problem_file_reference() -> str:
    """The whole reference as markdown."""
    from trajopt.problems import STUDIES, problem_files
    from trajopt.app.report.targets import figures_of

    lines = ["# Problem-file reference", "",
             "Generated from the study dataclasses by `trajopt docs problem-files`; do not edit by hand.", "",
             "A problem file is a TOML document. Its `study` key picks the study; its tables mirror the study's",
             "dataclasses, field for field, and unknown keys are refused by name (with a \"did you mean\").",
             "Any field can be overridden on the command line: `trajopt run FILE --set table.field=value`",
             "(the value is read as TOML). A decision variable takes a single value or a grid",
             "`{ start = 0.0, stop = 80.0, num = 81 }` (`numpy.linspace`).", "",
             "**Reproductions.** A problem file whose first line is a comment naming figures —",
             "`# Fig 5.4: ...`, `# Figs 7.5–7.6: ...` — reproduces those figures of the reference:",
             "`trajopt report --reproductions` runs every such file and sets each figure's target beside the",
             "run's verdict. Give any other file an opening comment that says what it answers instead",
             "(`# Comparison (§6.5.2): ...`).", "",
             "Columns: **accepted** is what the field's own validation refuses, read from its one-line errors",
             "for probe values (−1, 0, 0.5, 10⁶, inf, nan; integers −1, 0, 1, 10⁶), with values it accepts;",
             "rules that tie several fields together are checked when the whole file is built; strings, lists",
             "and grids are not probed. A NaN is refused in every number field (`must be a number, got nan`).",
             "**unit** is the unit of the value as the science uses it: SI (m, m/s, s, rad, deg, 1/s, ...)",
             "or the model's own units — `L` and `T` are the length and time units of the planar vortex",
             "models of Chapters 3 and 5 (a vehicle flies at 1 L/T through the flow), `wingspans` and",
             "`cruise speed` those of the wake model of Chapter 6; `count` is a number of things, `cells`",
             "a number of filter-grid cells, and `—` a dimensionless number or a value without a unit (a",
             "string, a choice, a flag, a seed). A list of several units gives the unit of each element in",
             "order; \"a or b\" depends on the scenario or the measurement the meaning names.",
             "**meaning** says what the field is, in one line. Both come from the comment beside the field",
             "in the study's dataclass, written `name: type = default  # [unit] meaning` (`[-]` is shown as",
             "`—`); a nested table's row gives the table's meaning.", ""]
    files = problem_files()
    for study in STUDIES.values():
        shipped = [n for n, p in files.items() if re.search(rf'^study\s*=\s*"{study.name}"', p.read_text(encoding="utf-8",
                                                                                                       errors="replace"), re.M)]
        lines += [f"## `{study.name}`", "", study.summary or (inspect.getdoc(study.problem) or "").split("\n")[0], "",
                  f"Problem class `{study.problem.__module__}.{study.problem.__name__}`; methods: "
                  + ", ".join(f"`{m}`" for m in study.methods) + f" (default `{study.methods[0]}`).", ""]
        if shipped:
            lines += ["Shipped files: " + ", ".join(
                f"`{n}`" + (f" (Fig {', '.join(figures_of(files[n]))})" if figures_of(files[n]) else "") for n in shipped) + ".", ""]
        lines += ["| field | type | default | accepted | unit | meaning |", "|---|---|---|---|---|---|"]
        for row in field_rows(study.problem):
            if row.type == "table":
                lines.append(f"| **[{row.path}]** | table | — | — | {_cell(row.unit)} | {_cell(row.meaning)} |")
            else:
                lines.append(f"| `{row.path}` | {_cell(row.type)} | {_cell(row.default)} | {_cell(row.accepted)} "
                             f"| {_cell(row.unit)} | {_cell(row.meaning)} |")
        lines.append("")
    return "\n".join(lines)
