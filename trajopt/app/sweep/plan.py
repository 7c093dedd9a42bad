"""What a sweep runs: swept fields, seeds and the tasks they make, before any work is done.

A sweep is the product of its axes (one per swept field, in the order given) and, where the
study has a seed, of its seeds. Each task is one combination, named by a key that is a hash of
the problem's content, the overrides and the seed; the seed a task gives the study is its seed
coordinate itself. Nothing about a task depends on its position, on the worker that runs it or
on the order in which results arrive, so a sweep's results do not depend on ``n_jobs``, on the
back-end or on the order.

Every refusal is a :class:`~trajopt.errors.ProblemValueError` naming the option (``--grid
FIELD``, ``--seeds``) so that the command line prints it as one line.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from trajopt.errors import ProblemTypeError, ProblemValueError, check_budget

__all__ = ["Axis", "SweepTask", "SweepPlan", "parse_grid", "parse_seeds", "axis_values", "seed_fields",
           "choose_seed_field", "task_key", "TASK_BUDGET", "make_plan"]

#: Tasks one sweep may ask for (each is a full solve and validation).
TASK_BUDGET: int = 100_000

Value = float | int | str


@dataclass(frozen=True)
class Axis:
    """One swept field and its values, in order."""

    field: str
    values: tuple[Value, ...]


@dataclass(frozen=True)
class SweepTask:
    """One variant: the overrides (``field=value`` as TOML) and the seed, keyed by content.

    Attributes
    ----------
    key : str
        Hex SHA-256 of the problem digest, the overrides and the seed: the checkpoint's name.
    overrides : tuple of str
        ``field=value`` in the axes' order, the seed override (if any) last.
    seed : int or None
        The seed coordinate, given to the study's seed field as it is.
    """

    key: str
    overrides: tuple[str, ...]
    seed: int | None


@dataclass(frozen=True)
class SweepPlan:
    """The axes, the seeds and every task, in C order over (axes..., seed)."""

    problem_digest: str
    axes: tuple[Axis, ...]
    seed_field: str | None
    seeds: tuple[int, ...]
    tasks: tuple[SweepTask, ...]

    @property
    def shape(self) -> tuple[int, ...]:
        """Lengths of the dataset's dimensions: one per axis, then ``seed`` when seeded."""
        return tuple(len(a.values) for a in self.axes) + ((len(self.seeds),) if self.seed_field else ())

    @property
    def dims(self) -> tuple[str, ...]:
        """The dataset's dimension names: the swept fields, then ``seed`` when seeded."""
        return tuple(a.field for a in self.axes) + (("seed",) if self.seed_field else ())


def _number(token: str) -> Value:
    """An integer, a float, or (anything else) the token as a string."""
    token = token.strip()
    try:
        return int(token)
    except ValueError:
        pass
    try:
        return float(token)
    except ValueError:
        return token


def parse_grid(text: str) -> tuple[str, tuple[Value, ...]]:
    """Parse ``FIELD=START:STOP:NUM`` (evenly spaced, ends included) or ``FIELD=a,b,c`` (listed).

    Parameters
    ----------
    text : str
        The value of one ``--grid`` option.

    Returns
    -------
    (str, tuple)
        The dotted field and its values (listed tokens that are not numbers stay strings).

    Raises
    ------
    ProblemValueError
        Naming ``--grid`` (or ``--grid FIELD``) and what was expected.
    """
    if "=" not in text:
        raise ProblemValueError("--grid", f"expected FIELD=START:STOP:NUM or FIELD=a,b,c, got {text!r}")
    name, spec = (t.strip() for t in text.split("=", 1))
    if not name or any(not part for part in name.split(".")):
        raise ProblemValueError("--grid", f"bad field path {name!r}")
    if ":" in spec:
        parts = spec.split(":")
        try:
            if len(parts) != 3:
                raise ValueError
            start, stop, num = float(parts[0]), float(parts[1]), int(parts[2])
        except ValueError:
            raise ProblemValueError(f"--grid {name}", f"expected START:STOP:NUM (two numbers, an integer), got {spec!r}") from None
        return name, axis_values(name, {"start": start, "stop": stop, "num": num})
    if not spec:
        raise ProblemValueError(f"--grid {name}", "no values given")
    return name, axis_values(name, [_number(v) for v in spec.split(",")])


def axis_values(name: str, values: Any) -> tuple[Value, ...]:
    """The values of one axis from a sequence or ``{"start", "stop", "num"}``, checked.

    Parameters
    ----------
    name : str
        The swept field (for messages: ``--grid NAME``).
    values : sequence or mapping
        Numbers or strings; or a mapping ``start``, ``stop``, ``num`` for evenly spaced values
        with both ends included (``numpy.linspace``).

    Returns
    -------
    tuple
        Python ints, floats or strings (no numpy scalars: the overrides are TOML).
    """
    import numpy as np

    where = f"--grid {name}"
    if isinstance(values, Mapping):
        unknown = sorted(set(values) - {"start", "stop", "num"})
        if unknown:
            raise ProblemValueError(where, f"unknown key {unknown[0]!r}; accepted: start, stop, num")
        start, stop, num = values.get("start"), values.get("stop"), values.get("num")
        if isinstance(num, bool) or not isinstance(num, (int, np.integer)):
            raise ProblemTypeError(where, f"num must be an integer, got {num!r}")
        if num < 1:
            raise ProblemValueError(where, f"num must be >= 1, got {num}")
        check_budget(where, num, limit=TASK_BUDGET, what="values")
        for v in (start, stop):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) or not math.isfinite(v):
                raise ProblemValueError(where, f"start and stop must be finite numbers, got {v!r}")
        return tuple(float(v) for v in np.linspace(float(start), float(stop), int(num)))
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise ProblemTypeError(where, f"expected a list of values or start/stop/num, got {values!r}")
    out: list[Value] = []
    for v in values:
        if isinstance(v, (bool, np.bool_)):
            raise ProblemTypeError(where, f"values must be numbers or strings, got {v!r}")
        if isinstance(v, (int, np.integer)):
            out.append(int(v))
        elif isinstance(v, (float, np.floating)):
            if not math.isfinite(v):
                raise ProblemValueError(where, f"values must be finite, got {v!r}")
            out.append(float(v))
        elif isinstance(v, str):
            out.append(v)
        else:
            raise ProblemTypeError(where, f"values must be numbers or strings, got {v!r}")
    if not out:
        raise ProblemValueError(where, "no values given")
    if len(set(out)) != len(out):
        raise ProblemValueError(where, f"repeated value in {out!r}")
    return tuple(out)


def parse_seeds(spec: Any) -> tuple[str | None, tuple[int, ...]]:
    """Parse ``--seeds``: ``START:STOP`` (``range(START, STOP)``), ``a,b,c``, ``N`` (one seed),
    each optionally prefixed by ``FIELD=`` to name the seed field.

    A sequence of integers or a ``range`` (the Python API) is taken as the seeds themselves,
    and a mapping ``{FIELD: seeds}`` of one item names the field.

    Returns
    -------
    (str or None, tuple of int)
        The seed field if one was named, and the seeds (distinct, non-negative).
    """
    field: str | None = None
    if isinstance(spec, Mapping):
        if len(spec) != 1 or not all(isinstance(k, str) for k in spec):
            raise ProblemValueError("--seeds", f"expected one {{FIELD: seeds}}, got {spec!r}")
        (field, spec), = spec.items()
        inner_field, seeds = parse_seeds(spec)
        if inner_field is not None:
            raise ProblemValueError("--seeds", f"the field is named twice in {{{field!r}: {spec!r}}}")
        return field, seeds
    if isinstance(spec, str):
        text = spec.strip()
        if "=" in text:
            field, text = (t.strip() for t in text.split("=", 1))
            if not field or any(not part for part in field.split(".")):
                raise ProblemValueError("--seeds", f"bad field path {field!r}")
        try:
            if ":" in text:
                start, stop = (int(t) for t in text.split(":"))
                seeds = range(start, stop)
            else:
                seeds = [int(t) for t in text.split(",")]
        except ValueError:
            raise ProblemValueError("--seeds", f"expected START:STOP, a,b,c or N (integers), got {spec!r}") from None
    else:
        seeds = spec
    if isinstance(seeds, range):
        check_budget("--seeds", len(seeds), limit=TASK_BUDGET, what="seeds")
    if isinstance(seeds, (str, bytes)) or not isinstance(seeds, Iterable):
        raise ProblemTypeError("--seeds", f"expected integers, got {seeds!r}")
    import numpy as np

    out = []
    for s in seeds:
        if isinstance(s, (bool, np.bool_)) or not isinstance(s, (int, np.integer)):
            raise ProblemTypeError("--seeds", f"seeds must be integers, got {s!r}")
        if s < 0:
            raise ProblemValueError("--seeds", f"seeds must be >= 0, got {s}")
        out.append(int(s))
    if not out:
        raise ProblemValueError("--seeds", f"no seeds in {spec!r}")
    if len(set(out)) != len(out):
        raise ProblemValueError("--seeds", f"repeated seed in {spec!r}")
    return field, tuple(out)


def seed_fields(problem: Any, prefix: str = "") -> list[str]:
    """Dotted paths of the integer fields named ``seed`` in a problem's (nested) dataclasses.

    Only the fields a problem file can set are looked at (derived, non-init fields and private
    ones are not the file's).
    """
    found: list[str] = []
    if not dataclasses.is_dataclass(problem) or isinstance(problem, type):
        return found
    for f in dataclasses.fields(problem):
        if not f.init or f.name.startswith("_"):
            continue
        value = getattr(problem, f.name, None)
        path = f"{prefix}.{f.name}" if prefix else f.name
        if f.name == "seed" and isinstance(value, int) and not isinstance(value, bool):
            found.append(path)
        elif dataclasses.is_dataclass(value):
            found.extend(seed_fields(value, path))
    return found


def choose_seed_field(problem: Any, named: str | None, where: str) -> str:
    """The field the seeds go to: the named one, else the problem's one field named ``seed``.

    Parameters
    ----------
    problem : a built problem
    named : str, optional
        ``FIELD`` of ``--seeds FIELD=...``.
    where : str
        How to name the problem in a refusal (its file or study).
    """
    fields = seed_fields(problem)
    if named is not None:
        if named not in fields:
            accepted = ", ".join(fields) or "none"
            raise ProblemValueError("--seeds", f"{named!r} is not a seed field of {where}; its seed fields: {accepted}")
        return named
    if not fields:
        raise ProblemValueError("--seeds", f"{where} has no seed: nothing to sweep seeds over")
    if len(fields) > 1:
        raise ProblemValueError("--seeds", f"{where} has several seed fields ({', '.join(fields)}); "
                                f"name one, e.g. --seeds {fields[0]}=0:10")
    return fields[0]


def _override(field: str, value: Value) -> str:
    """``field=value`` with the value written as TOML (``repr`` of a Python number or string)."""
    return f"{field}={value!r}"


def task_key(problem_digest: str, overrides: Sequence[str], seed: int | None) -> str:
    """The checkpoint name of a task: a hash of the problem's content, its overrides and seed."""
    doc = json.dumps({"problem": problem_digest, "overrides": list(overrides), "seed": seed}, sort_keys=True)
    return hashlib.sha256(doc.encode("utf-8")).hexdigest()


def make_plan(problem_digest: str, axes: Sequence[Axis], seed_field: str | None, seeds: Sequence[int]) -> SweepPlan:
    """Every task of a sweep, in C order over (axes..., seeds), each keyed by its content.

    Raises
    ------
    ProblemValueError
        ``--grid`` when no axis and no seed is given, or a field is swept twice; the task count
        over :data:`TASK_BUDGET`.
    """
    names = [a.field for a in axes]
    if len(set(names)) != len(names):
        twice = next(n for n in names if names.count(n) > 1)
        raise ProblemValueError(f"--grid {twice}", "swept twice")
    if seed_field is not None and seed_field in names:
        raise ProblemValueError(f"--grid {seed_field}", "is the seed field; sweep it with --seeds")
    if "seed" in names:
        raise ProblemValueError("--grid seed", "'seed' names the seed dimension; give the field's full path")
    if not axes and seed_field is None:
        raise ProblemValueError("--grid", "give at least one FIELD=START:STOP:NUM (or --seeds)")
    seeds_axis: tuple[int | None, ...] = tuple(seeds) if seed_field is not None else (None,)
    count = math.prod(len(a.values) for a in axes) * len(seeds_axis)
    check_budget("--grid", count, limit=TASK_BUDGET, what="tasks")
    tasks = []
    for combo in itertools.product(*(a.values for a in axes), seeds_axis):
        values, seed = combo[:-1], combo[-1]
        overrides = tuple(_override(a.field, v) for a, v in zip(axes, values))
        if seed is not None:
            overrides += (_override(seed_field, seed),)
        tasks.append(SweepTask(task_key(problem_digest, overrides, seed), overrides, seed))
    return SweepPlan(problem_digest, tuple(axes), seed_field, tuple(seeds) if seed_field else (), tuple(tasks))
