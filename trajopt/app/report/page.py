"""The HTML page of one run, rendered from the files saved in its folder.

:func:`render_run` reads only what a run folder holds — ``result.json``, ``run.json``
(:class:`~trajopt.app.report.provenance.Provenance`), ``problem.toml`` and the figure files — so the
page written after a solve and the one ``trajopt report DIR`` rebuilds later are the same page.
Every link and image is relative to the folder: the folder can be moved or copied whole.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from trajopt.app.report.provenance import Provenance

__all__ = ["render_run", "read_run", "RunFiles", "STYLE", "verdict_word", "checks_table", "number", "value_html",
           "details_record", "objective_html", "reproduction_html", "DETAILS", "study_objective"]

#: the file beside ``result.json`` holding, in full, the records the page shows as tables
DETAILS = "details.json"
#: the top-level keys of ``result.json`` the page shows in their own sections
KNOWN = ("study", "title", "status", "message", "x", "objective", "stats", "validation", "reproduction")
#: nesting shown as tables before a value is left to ``details.json``
DEPTH = 2
#: list lengths shown in full; a longer list is summarised
SHORT_LIST = 8
#: rows of a table of records shown; more are left to ``details.json``
MAX_ROWS = 16

#: the stylesheet shared by run pages and index pages (inline: a page needs no other file)
STYLE = """body{font-family:sans-serif;max-width:64em;margin:2em auto;padding:0 1em;line-height:1.4}
table{border-collapse:collapse;margin:.8em 0}th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top}
img{max-width:100%}figure{margin:1em 0}pre{background:#f6f6f6;padding:.8em;overflow-x:auto;font-size:90%}
.passed,.status-optimal,.status-feasible{color:#070}.failed,.status-infeasible,.status-solver_error,
.status-validation_failed,.status-iteration_limit{color:#a00}.muted{color:#666}
table{display:block;overflow-x:auto;max-width:100%}table table{margin:0;font-size:92%}td.num{text-align:right;font-variant-numeric:tabular-nums}
.not-reproduced{color:#a50}.reproduced{color:#070}.objective{font-size:105%}"""

#: files of a run folder the page links to, when present
LINKED = (("result.json", "result"), (DETAILS, "full details record"), ("problem.toml", "problem file"),
          ("run.json", "provenance"), ("map.nc", "objective map (NetCDF)"))


class RunFiles:
    """What a run folder holds, read once.

    Attributes
    ----------
    folder : Path
    result : dict
        ``result.json``.
    provenance : Provenance or None
        ``run.json``, absent in a report written before it existed.
    problem_toml : str or None
        ``problem.toml``.
    figures : list of (caption, file name)
        From ``run.json``, else every ``*.png`` of the folder by name.
    """

    def __init__(self, folder: Path, result: dict, provenance: Provenance | None, problem_toml: str | None,
                 figures: list[tuple[str, str]]) -> None:
        self.folder, self.result, self.provenance = folder, result, provenance
        self.problem_toml, self.figures = problem_toml, figures

    @property
    def title(self) -> str:
        return str(self.result.get("title") or self.result.get("study") or self.folder.name)


def read_run(folder: str | Path) -> RunFiles:
    """Read a run folder.

    Raises
    ------
    trajopt.errors.ProblemValueError
        Field ``DIR``: the folder or its ``result.json`` is missing or unreadable.
    """
    from trajopt.errors import ProblemValueError

    folder = Path(folder)
    if not folder.is_dir():
        raise ProblemValueError("DIR", f"{folder} is not a report folder")
    try:
        result = json.loads((folder / "result.json").read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ProblemValueError("DIR", f"{folder} has no result.json: not a run folder of trajopt run") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ProblemValueError("DIR", f"cannot read {folder / 'result.json'}: {exc}") from None
    if not isinstance(result, dict) or "status" not in result:
        raise ProblemValueError("DIR", f"{folder / 'result.json'} is not a trajopt result")
    provenance = None
    if (folder / "run.json").is_file():
        try:
            provenance = Provenance.from_dict(json.loads((folder / "run.json").read_text(encoding="utf-8")))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError, TypeError) as exc:
            raise ProblemValueError("DIR", f"cannot read {folder / 'run.json'}: {exc}") from None
    toml_path = folder / "problem.toml"
    problem_toml = toml_path.read_text(encoding="utf-8", errors="replace") if toml_path.is_file() else None
    if provenance is not None and provenance.figures:
        figures = [(str(c), str(n)) for c, n in provenance.figures]
    else:
        figures = [(p.stem.replace("_", " "), p.name) for p in sorted(folder.glob("*.png"))]
    return RunFiles(folder, result, provenance, problem_toml, figures)


def number(value: Any) -> str:
    """A value for a reader: floats to 4 significant digits (``inf``/``nan`` as such), the rest as JSON."""
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return "[" + ", ".join(number(v) for v in value) + "]"
    return value if isinstance(value, str) else json.dumps(value)


def _e(value: Any) -> str:
    return html.escape(number(value))


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _summarise_numbers(values: Sequence[Any]) -> str:
    finite = [float(v) for v in values if _is_number(v) and math.isfinite(v)]
    if not finite:
        return f"{len(values)} values, none finite"
    return (f"{len(values)} values from {number(min(finite))} to {number(max(finite))} "
            f"(mean {number(sum(finite) / len(finite))})")


def _shape(v: Any) -> str:
    dims = []
    while isinstance(v, list) and v:
        dims.append(len(v))
        v = v[0]
    return "×".join(str(d) for d in dims)


def value_html(value: Any, depth: int = 0) -> str:
    """A value of a record for a reader, as HTML: numbers to 4 significant digits, a mapping as a
    nested table, a list of records as a table with a column per key, a long list summarised.

    Whatever is nested deeper than :data:`DEPTH`, or too long to read, is named and left to
    :data:`DETAILS` (which holds it in full).
    """
    if value is None:
        return "<span class='muted'>none</span>"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if _is_number(value) or isinstance(value, str):
        return _e(value)
    if isinstance(value, Mapping):
        if not value:
            return "<span class='muted'>none</span>"
        if depth >= DEPTH:
            return f"<span class='muted'>{len(value)} entries ({', '.join(html.escape(str(k)) for k in list(value)[:4])}" \
                   f"{', …' if len(value) > 4 else ''}): see {DETAILS}</span>"
        return _table(value, depth + 1)
    if isinstance(value, (list, tuple)):
        if not value:
            return "<span class='muted'>none</span>"
        if all(_is_number(v) for v in value):
            return _e(list(value)) if len(value) <= SHORT_LIST else html.escape(_summarise_numbers(value))
        if all(isinstance(v, str) for v in value):
            shown = ", ".join(value[:SHORT_LIST]) + (f", … ({len(value)} in all)" if len(value) > SHORT_LIST else "")
            return html.escape(shown)
        if all(isinstance(v, Mapping) for v in value):
            if depth >= DEPTH or len(value) > MAX_ROWS:
                return f"<span class='muted'>{len(value)} records: see {DETAILS}</span>"
            return _records(value, depth + 1)
        if all(isinstance(v, list) for v in value):
            return f"<span class='muted'>a {_shape(list(value))} array: see {DETAILS}</span>"
        if len(value) <= SHORT_LIST and depth < DEPTH:
            return ", ".join(value_html(v, DEPTH) for v in value)
        return f"<span class='muted'>{len(value)} items: see {DETAILS}</span>"
    return _e(value)


def _records(rows: Sequence[Mapping[str, Any]], depth: int) -> str:
    """A list of records as a table, a column per key (in first-seen order)."""
    cols: list[str] = []
    for r in rows:
        cols += [str(k) for k in r if str(k) not in cols]
    head = "".join(f"<th>{html.escape(c.replace('_', ' '))}</th>" for c in cols)
    body = "".join("<tr>" + "".join(_cell(r.get(c), depth) for c in cols) + "</tr>" for r in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def _cell(v: Any, depth: int) -> str:
    cls = " class='num'" if _is_number(v) else ""
    return f"<td{cls}>{value_html(v, depth)}</td>"


def _table(d: Mapping[str, Any], depth: int = 0) -> str:
    if not d:
        return "<p class='muted'>none</p>"
    rows = "".join(f"<tr><th>{html.escape(str(k).replace('_', ' '))}</th>{_cell(v, depth)}</tr>" for k, v in d.items())
    return f"<table>{rows}</table>"


def details_record(result: Mapping[str, Any]) -> dict[str, Any]:
    """What :data:`DETAILS` holds: the run's details and the closed-loop summary of its verdict, in full."""
    v = result.get("validation") or {}
    return {"details": {k: x for k, x in result.items() if k not in KNOWN},
            "closed_loop_summary": {k: x for k, x in v.items() if k not in ("checks", "passed")},
            "stats": result.get("stats") or {}}


def study_objective(study: Any) -> str:
    """The study's declaration of what its objective is (name, unit, sense), or ``""``."""
    try:
        from trajopt.problems import STUDIES
    except ImportError:  # pragma: no cover - the registry is part of the package
        return ""
    entry = STUDIES.get(str(study)) if isinstance(study, str) else None
    return getattr(entry, "objective", "") if entry is not None else ""


def objective_html(doc: Mapping[str, Any]) -> str:
    """The objective, named with its unit and sense; a missing or nan value explained in words."""
    what = study_objective(doc.get("study")) or "the study's objective (undeclared)"
    value = doc.get("objective")
    if value is None:
        shown = ("<b>none</b> — this run does not reduce to one objective value (a Monte Carlo, or a run that "
                 "did not finish a solve); the verdict and the details below say how it went")
    elif isinstance(value, float) and math.isnan(value):
        shown = ("<b>not a number</b> — the objective could not be evaluated for the chosen design "
                 "(for example no candidate was observable, or the closed loop did not finish)")
    elif isinstance(value, float) and math.isinf(value):
        shown = "<b>infinite</b> — the chosen design is unobservable (the Gramian is singular to tolerance)"
    else:
        shown = f"<b>{_e(value)}</b>"
    return f"<p class='objective'>Objective — {html.escape(what)}: {shown}</p>"


def reproduction_html(record: Any) -> str:
    """The reproduction record: each claim of the reference the run measures, and whether it is reproduced.

    A claim that does not hold is *not reproduced*: a statement about the reference figure, not
    a failure of the design (which the validation verdict judges).
    """
    if not isinstance(record, list):
        return "<p class='muted'>not recorded</p>"
    if not record:
        return "<p class='muted'>this run measures no claim of the reference</p>"
    head = "<tr><th>figure</th><th>claim</th><th>reproduced</th><th>measured</th><th>tolerance</th></tr>"
    rows = []
    for r in record:
        r = r if isinstance(r, Mapping) else {"claim": r}
        holds = r.get("holds")
        word, cls = (("reproduced", "reproduced") if holds is True else
                     ("not reproduced", "not-reproduced") if holds is False else ("not measured", "muted"))
        rows.append(f"<tr class='{cls}'><td>{_e(str(r.get('figure', '')))}</td><td>{_e(str(r.get('claim', '')))}</td>"
                    f"<td>{word}</td>{_cell(r.get('measured'), 1)}{_cell(r.get('tolerance'), 1)}</tr>")
    n = sum(1 for r in record if isinstance(r, Mapping) and r.get("holds") is True)
    return (f"<p>{n} of {len(record)} claims of the reference reproduced. A claim not reproduced says the run "
            "differs from the reference figure; it is not a failure of the design, which the verdict above judges.</p>"
            f"<table>{head}{''.join(rows)}</table>")


def verdict_word(validation: Mapping[str, Any] | None) -> str:
    """``passed``, ``failed`` or ``not run``."""
    if not validation:
        return "not run"
    return "passed" if validation.get("passed") else "failed"


def checks_table(checks: Sequence[Mapping[str, Any]]) -> str:
    """Every check of a verdict: name, verdict, value, tolerance and what it means."""
    head = "<tr><th>check</th><th>verdict</th><th>value</th><th>tolerance</th><th>what it means</th></tr>"
    rows = []
    for c in checks:
        word = "passed" if c.get("passed") else "failed"
        kind = str(c.get("kind", ""))
        tol = "" if kind == "holds" else _e(c.get("tolerance"))
        rows.append(f"<tr class='{word}'><th>{_e(str(c.get('name', '?')))}</th><td>{word if word == 'passed' else 'FAILED'}</td>"
                    f"<td>{_e(c.get('value'))}</td><td>{html.escape(kind.replace('_', ' '))} {tol}</td>"
                    f"<td>{_e(str(c.get('detail', '')))}</td></tr>")
    return f"<table>{head}{''.join(rows)}</table>"


def _validation(v: Mapping[str, Any] | None) -> str:
    if not v:
        return "<p>Verdict: <b>not run</b> (the run was not validated, or the solve did not succeed)</p>"
    word = verdict_word(v)
    checks = v.get("checks", [])
    rest = {k: x for k, x in v.items() if k not in ("checks", "passed")}
    n_passed = sum(1 for c in checks if c.get("passed"))
    return (f"<p>Verdict: <b class='{word}'>{word}</b> ({n_passed} of {len(checks)} checks passed)</p>"
            + checks_table(checks) + ("<h3>Closed-loop summary</h3>" + _table(rest) if rest else ""))


def _provenance(p: Provenance | None) -> str:
    if p is None:
        return "<p class='muted'>not recorded (this report predates run.json)</p>"
    run = {"problem file": p.problem_file or "built in Python", "problem file SHA-256": p.problem_sha256 or "",
           "overrides": " ".join(f"--set {o}" for o in p.overrides) or "none", "method": p.method or "",
           "seed": ", ".join(f"{k} = {v}" for k, v in p.seeds.items()) or "none in the problem",
           "source commit": p.commit or "not recorded (neither a git checkout nor a wheel built from one)", "started": p.started, "finished": p.finished}
    return _table(run) + "<h3>Software versions</h3>" + _table(p.versions)


def render_run(run: RunFiles) -> str:
    """The page of one run (``index.html`` of its folder)."""
    doc = run.result
    title = html.escape(run.title)
    status = str(doc.get("status", "?"))
    extra = {k: v for k, v in doc.items() if k not in KNOWN}
    present = [(name, label) for name, label in LINKED if (run.folder / name).is_file()]
    imgs = "".join(f"<figure><img src='{html.escape(name)}' alt='{html.escape(caption)}'>"
                   f"<figcaption>{html.escape(caption)}</figcaption></figure>" for caption, name in run.figures)
    problem = (f"<pre>{html.escape(run.problem_toml)}</pre>" if run.problem_toml is not None
               else "<p class='muted'>not saved with this report</p>")
    reproduction = ("<h2>Reproduction record</h2>" + reproduction_html(doc["reproduction"])
                    if "reproduction" in doc else "")
    details_link = (f"<p>The full record, every number unrounded: <a href='{DETAILS}'>{DETAILS}</a></p>"
                    if (run.folder / DETAILS).is_file() else "")
    files = " · ".join(f"<a href='{html.escape(n)}'>{html.escape(n)}</a> ({html.escape(label)})" for n, label in present)
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title><style>{STYLE}</style></head><body>
<h1>{title}</h1>
<p>Study <code>{_e(str(doc.get('study')))}</code> — status <b class="status-{html.escape(status)}">{html.escape(status)}</b>: {_e(str(doc.get('message', '')))}</p>
<h2>Result</h2>{_table(doc.get('x') or {})}{objective_html(doc)}
<h2>Validation verdict</h2>{_validation(doc.get('validation'))}{reproduction}
<h2>Figures</h2>{imgs or "<p class='muted'>none</p>"}
<h2>Details</h2>{_table(extra)}{details_link}
<h2>Solver statistics</h2>{_table(doc.get('stats') or {})}
<h2>Problem</h2>{problem}
<h2>Provenance</h2>{_provenance(run.provenance)}
<h2>Files</h2><p>{files}</p>
</body></html>
"""
