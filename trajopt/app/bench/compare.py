"""Compare two benchmark runs entry by entry: ``trajopt bench --compare SAVED.json``.

A saved run is the document ``trajopt bench --json`` prints (entry name -> report). The
comparison runs the saved run's entries again in this process (or, with ``--against OTHER.json``,
reads a second saved run) and gives, per entry, the two times, their ratio (new / saved), the two
load averages and a verdict:

``ok``
    the new time is at most ``1 + tolerance`` times the saved one;
``slower``
    it is more than that, at comparable load (the command then exits 1);
``not comparable``
    the two loads (or the two machines) are too different for the times to say anything;
``missing``
    the entry, or a time in it, is in one run only (or the entry failed to run).

Which time
    An entry's time is its ``seconds``; entries without one name theirs in :data:`TIME_KEYS`
    (``rhc_solve``: the median warm solve, ``warm_median_seconds``).

Comparable load (the rule)
    An entry's load is the larger of the one-minute load averages recorded before and after it
    (``entry_load_average_1min``). Two loads are comparable when both are at most ``max_load``
    (default :data:`IDLE_LOAD`, 1.0: the project's 2-core machine with one core's worth of other
    work at most), or when they differ by at most ``load_margin`` (default
    :data:`LOAD_MARGIN`, 0.5). Runs recorded on machines with a different CPU model or core count
    are not comparable.

Normalised comparison (``normalise=True``, ``--normalise``)
    Entries that time a baseline in the same run (``baseline_seconds`` in both runs) are judged
    on ``time / baseline_seconds`` instead of the time: both were measured under the same load
    on the same machine, so the quotient moves with the code, less with the machine. Loads and
    machines are then reported but not required to match. Entries without a baseline keep the
    load rule.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from trajopt.errors import ProblemValueError, caused_by_interrupt

__all__ = ["Comparison", "compare_runs", "entry_time", "entry_load", "loads_comparable", "format_comparison",
           "exit_status", "read_run", "rows_as_json", "run_like", "command", "TIME_KEYS", "DEFAULT_TOLERANCE",
           "IDLE_LOAD", "LOAD_MARGIN"]

#: entry name -> the key of its time, for entries whose time is not ``seconds``
TIME_KEYS: dict[str, str] = {"rhc_solve": "warm_median_seconds"}
#: allowed slow-down: new / saved at most 1 + tolerance
DEFAULT_TOLERANCE = 0.2
#: loads at or below this on both sides are comparable whatever their difference
IDLE_LOAD = 1.0
#: loads that differ by at most this are comparable
LOAD_MARGIN = 0.5

OK, SLOWER, NOT_COMPARABLE, MISSING = "ok", "slower", "not comparable", "missing"


@dataclass(frozen=True)
class Comparison:
    """One entry of two runs compared.

    Attributes
    ----------
    name : str
        The entry.
    status : {"ok", "slower", "not comparable", "missing"}
        The verdict (module notes).
    key : str or None
        The key of the time compared (``seconds``, ``warm_median_seconds``, ...).
    saved, new : float or None
        The entry's time in the saved and the new run, s.
    ratio : float or None
        ``new / saved`` of what was judged (the times, or the times over their baselines).
    saved_load, new_load : float or None
        The entry's load in each run (the larger of before and after).
    basis : str
        What was judged: ``"time"`` or ``"time / baseline"``.
    reason : str
        Why the entry got its status, in words.
    """

    name: str
    status: str
    key: str | None
    saved: float | None
    new: float | None
    ratio: float | None
    saved_load: float | None
    new_load: float | None
    basis: str
    reason: str


def _number(value: Any) -> float | None:
    """``value`` as a finite float, else None (booleans are not numbers here)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def entry_time(name: str, entry: Mapping[str, Any]) -> tuple[str, float | None]:
    """The key of entry ``name``'s time and its value in ``entry`` (None when absent or not finite)."""
    key = TIME_KEYS.get(name, "seconds")
    return key, _number(entry.get(key))


def entry_load(entry: Mapping[str, Any]) -> float | None:
    """The larger of the one-minute loads recorded before and after the entry (None if none was)."""
    loads = entry.get("entry_load_average_1min") or entry.get("load_average_1min") or []
    values = [v for v in (_number(x) for x in loads) if v is not None] if isinstance(loads, (list, tuple)) else []
    return max(values) if values else None


def loads_comparable(a: float | None, b: float | None, *, max_load: float = IDLE_LOAD,
                     load_margin: float = LOAD_MARGIN) -> tuple[bool, str]:
    """Whether two entry loads are comparable (module notes) and why, in words."""
    if a is None or b is None:
        return False, "no load recorded in " + ("either run" if a is None and b is None else
                                                 "the saved run" if a is None else "the new run")
    if a <= max_load and b <= max_load:
        return True, f"both loads <= {max_load:g}"
    if abs(a - b) <= load_margin:
        return True, f"loads within {load_margin:g}"
    return False, f"loads {a:.2f} and {b:.2f} differ by more than {load_margin:g} (and are not both <= {max_load:g})"


def _machine_difference(a: Mapping[str, Any], b: Mapping[str, Any]) -> str | None:
    """What differs between the machines two entries ran on (None if nothing or unknown)."""
    ma, mb = a.get("machine"), b.get("machine")
    if not isinstance(ma, Mapping) or not isinstance(mb, Mapping):
        return None
    for field in ("cpu", "cores"):
        if field in ma and field in mb and ma[field] != mb[field]:
            return f"different machines ({field} {ma[field]!r} against {mb[field]!r})"
    return None


def _compare_entry(name: str, saved: Mapping[str, Any], new: Mapping[str, Any], *, tolerance: float,
                   max_load: float, load_margin: float, normalise: bool) -> Comparison:
    key, t_saved = entry_time(name, saved)
    _, t_new = entry_time(name, new)
    l_saved, l_new = entry_load(saved), entry_load(new)
    if "error" in new and t_new is None:
        return Comparison(name, MISSING, key, t_saved, None, None, l_saved, l_new, "time",
                          f"the entry failed in the new run: {new['error']}")
    if t_saved is None or t_new is None:
        where = "either run" if t_saved is None and t_new is None else "the saved run" if t_saved is None else "the new run"
        return Comparison(name, MISSING, key, t_saved, t_new, None, l_saved, l_new, "time", f"no {key} in {where}")
    b_saved, b_new = _number(saved.get("baseline_seconds")), _number(new.get("baseline_seconds"))
    if normalise and b_saved and b_new:
        basis, ratio = "time / baseline", (t_new / b_new) / (t_saved / b_saved) if t_saved > 0 else math.inf
        reason = (f"time over the same run's baseline: {t_saved / b_saved:.4g} saved, {t_new / b_new:.4g} new "
                  "(loads not required to match)")
    else:
        basis, ratio = "time", (t_new / t_saved if t_saved > 0 else math.inf)
        machines = _machine_difference(saved, new)
        if machines:
            return Comparison(name, NOT_COMPARABLE, key, t_saved, t_new, ratio, l_saved, l_new, basis, machines)
        ok, reason = loads_comparable(l_saved, l_new, max_load=max_load, load_margin=load_margin)
        if not ok:
            return Comparison(name, NOT_COMPARABLE, key, t_saved, t_new, ratio, l_saved, l_new, basis, reason)
    if ratio > 1.0 + tolerance:
        return Comparison(name, SLOWER, key, t_saved, t_new, ratio, l_saved, l_new, basis,
                          f"{ratio:.2f}x the saved run, more than the {1.0 + tolerance:.2f}x allowed; {reason}")
    return Comparison(name, OK, key, t_saved, t_new, ratio, l_saved, l_new, basis,
                      f"within {1.0 + tolerance:.2f}x; {reason}")


def _entries(doc: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of a run document (keys starting with ``_`` are notes on the run)."""
    return {k: v for k, v in doc.items() if not k.startswith("_")}


def compare_runs(saved: Mapping[str, Mapping[str, Any]], new: Mapping[str, Mapping[str, Any]], *,
                 tolerance: float = DEFAULT_TOLERANCE, max_load: float = IDLE_LOAD, load_margin: float = LOAD_MARGIN,
                 normalise: bool = False) -> list[Comparison]:
    """Every entry of either run compared (saved run's entries first, in its order).

    Parameters
    ----------
    saved, new : mapping of entry name to report
        Two ``trajopt bench --json`` documents; a report with an ``error`` key stands for an
        entry that failed to run.
    tolerance : float
        Allowed slow-down (``new / saved <= 1 + tolerance``), >= 0.
    max_load, load_margin : float
        The comparable-load rule (module notes), >= 0.
    normalise : bool
        Judge entries with a same-run baseline on ``time / baseline_seconds`` (module notes).

    Returns
    -------
    list of Comparison
    """
    for field, value in (("tolerance", tolerance), ("max_load", max_load), ("load_margin", load_margin)):
        v = _number(value)
        if v is None or v < 0:
            raise ProblemValueError(field, f"must be a finite number >= 0, got {value!r}")
    saved, new = _entries(saved), _entries(new)
    rows = []
    for name, entry in saved.items():
        if name not in new:
            key, t = entry_time(name, entry)
            rows.append(Comparison(name, MISSING, key, t, None, None, entry_load(entry), None, "time",
                                   "not in the new run"))
            continue
        rows.append(_compare_entry(name, entry, new[name], tolerance=tolerance, max_load=max_load,
                                   load_margin=load_margin, normalise=normalise))
    for name, entry in new.items():
        if name not in saved:
            key, t = entry_time(name, entry)
            rows.append(Comparison(name, MISSING, key, None, t, None, None, entry_load(entry), "time",
                                   "not in the saved run"))
    return rows


def exit_status(rows: list[Comparison], *, strict: bool = False) -> int:
    """1 when an entry is ``slower`` (or, with ``strict``, when one could not be compared), else 0."""
    if any(r.status == SLOWER for r in rows):
        return 1
    if strict and any(r.status in (NOT_COMPARABLE, MISSING) for r in rows):
        return 1
    return 0


def _fmt(value: float | None, digits: int = 4) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def format_comparison(rows: list[Comparison], *, tolerance: float = DEFAULT_TOLERANCE,
                      saved_label: str = "saved", new_label: str = "new") -> str:
    """The comparison as a plain-text table, one line per entry, and a summary line."""
    header = ("entry", f"{saved_label} s", f"{new_label} s", "ratio", f"load {saved_label}", f"load {new_label}",
              "status", "why")
    body = [(r.name, _fmt(r.saved), _fmt(r.new), "-" if r.ratio is None else f"{r.ratio:.2f}", _fmt(r.saved_load, 3),
             _fmt(r.new_load, 3), r.status, (f"[{r.key}] " if r.key != "seconds" else "") + r.reason) for r in rows]
    widths = [max(len(str(line[i])) for line in [header, *body]) for i in range(len(header) - 1)]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(line[:-1], widths)) + "  " + line[-1] for line in [header, *body]]
    counts = {s: sum(r.status == s for r in rows) for s in (OK, SLOWER, NOT_COMPARABLE, MISSING)}
    summary = (f"{counts[OK]} ok, {counts[SLOWER]} slower than {1.0 + tolerance:.2f}x, {counts[NOT_COMPARABLE]} not "
               f"comparable, {counts[MISSING]} missing")
    slower = [r.name for r in rows if r.status == SLOWER]
    if slower:
        summary += f"; slower: {', '.join(slower)}"
    return "\n".join(lines + [summary]) + "\n"


def rows_as_json(rows: list[Comparison]) -> list[dict[str, Any]]:
    """The comparison as JSON-serialisable dicts (one per entry)."""
    return [asdict(r) for r in rows]


def read_run(path: str | Path, flag: str = "--compare") -> dict[str, dict]:
    """A saved ``trajopt bench --json`` document, refused under ``flag`` when it is not one."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ProblemValueError(flag, f"cannot read a `trajopt bench --json` document from {path}: {exc}") from None
    if not isinstance(doc, dict) or not all(isinstance(v, dict) for v in doc.values()):
        raise ProblemValueError(flag, f"{path} is not a `trajopt bench --json` document")
    return doc


def run_like(saved: Mapping[str, Any], names: list[str] | None = None) -> dict[str, dict]:
    """Run the registered entries of ``saved`` (or only ``names`` of them), each in a fresh interpreter.

    An entry that is not registered is left out (it is reported ``missing``); an entry that
    raises is recorded as ``{"error": "Type: message"}`` and the others still run.
    """
    from trajopt.app.bench.child import run_in_child
    from trajopt.app.bench.core import REGISTRY

    chosen = [n for n in _entries(saved) if not names or n in names]
    unknown = [n for n in (names or []) if n not in saved]
    if unknown:
        raise ProblemValueError("names", f"not in the saved run: {', '.join(unknown)}")
    out: dict[str, dict] = {}
    for name in chosen:
        if name not in REGISTRY:
            continue
        try:
            out[name] = run_in_child(name)
        except Exception as exc:  # noqa: BLE001 - one entry's failure is reported, the comparison goes on
            if caused_by_interrupt(exc):
                raise
            out[name] = {"error": f"{type(exc).__name__}: {exc}"}
    return out


def command(args: Any) -> int:
    """``trajopt bench --compare SAVED [--against OTHER] [NAME ...]``: print the comparison, return the exit status.

    ``args`` carries ``compare``, ``against``, ``names``, ``tolerance``, ``max_load``,
    ``load_margin``, ``normalise``, ``strict`` and ``json`` (the bench subcommand's flags).
    """
    if getattr(args, "table", None):
        raise ProblemValueError("--compare", "give either --table or --compare, not both")
    saved = _entries(read_run(args.compare))
    if args.against:
        new = _entries(read_run(args.against, "--against"))
        if args.names:
            saved = {k: v for k, v in saved.items() if k in args.names}
            new = {k: v for k, v in new.items() if k in args.names}
        new_label = "against"
    else:
        if args.names:
            saved_names = [n for n in args.names if n in saved]
            if len(saved_names) != len(args.names):
                missing = ", ".join(n for n in args.names if n not in saved)
                raise ProblemValueError("names", f"not in {args.compare}: {missing}")
            saved = {k: v for k, v in saved.items() if k in args.names}
        new = run_like(saved)
        new_label = "now"
    tolerance = DEFAULT_TOLERANCE if args.tolerance is None else args.tolerance
    max_load = IDLE_LOAD if args.max_load is None else args.max_load
    load_margin = LOAD_MARGIN if args.load_margin is None else args.load_margin
    rows = compare_runs(saved, new, tolerance=tolerance, max_load=max_load, load_margin=load_margin,
                        normalise=bool(args.normalise))
    status = exit_status(rows, strict=bool(args.strict))
    if args.json:
        print(json.dumps({"comparison": rows_as_json(rows), "tolerance": tolerance, "max_load": max_load,
                          "load_margin": load_margin, "normalise": bool(args.normalise), "exit": status,
                          **({} if args.against else {"run": new})}, indent=2))
    else:
        print(format_comparison(rows, tolerance=tolerance, new_label=new_label), end="")
    return status
