"""The HTML page of one run, rendered from the files saved in its folder.

:func:`render_run` reads only what a run folder holds — ``result.json``, ``run.json``
(:class:`~trajopt.app.report.provenance.Provenance`), ``problem.toml`` and the figure files — so the
page written after a solve and the one ``trajopt report DIR`` rebuilds later are the same page.
Every link and image is relative to the folder: the folder can be moved or copied whole.
"""

from __future__ import annotations

import html
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from trajopt.app.report.provenance import Provenance

__all__ = ["render_run", "read_run", "RunFiles", "STYLE", "verdict_word", "checks_table", "number"]

#: the stylesheet shared by run pages and index pages (inline: a page needs no other file)
STYLE = """body{font-family:sans-serif;max-width:64em;margin:2em auto;padding:0 1em;line-height:1.4}
table{border-collapse:collapse;margin:.8em 0}th,td{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top}
img{max-width:100%}figure{margin:1em 0}pre{background:#f6f6f6;padding:.8em;overflow-x:auto;font-size:90%}
.passed,.status-optimal,.status-feasible{color:#070}.failed,.status-infeasible,.status-solver_error,
.status-validation_failed,.status-iteration_limit{color:#a00}.muted{color:#666}"""

#: files of a run folder the page links to, when present
LINKED = (("result.json", "result"), ("problem.toml", "problem file"), ("run.json", "provenance"),
          ("map.nc", "objective map (NetCDF)"))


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
    """A value for a reader: floats to 6 significant digits (``inf``/``nan`` as such), the rest as JSON."""
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return "[" + ", ".join(number(v) for v in value) + "]"
    return value if isinstance(value, str) else json.dumps(value)


def _e(value: Any) -> str:
    return html.escape(number(value))


def _table(d: Mapping[str, Any]) -> str:
    if not d:
        return "<p class='muted'>none</p>"
    rows = "".join(f"<tr><th>{_e(str(k))}</th><td>{_e(v)}</td></tr>" for k, v in d.items())
    return f"<table>{rows}</table>"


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
           "source commit": p.commit or "not a git checkout", "started": p.started, "finished": p.finished}
    return _table(run) + "<h3>Software versions</h3>" + _table(p.versions)


def render_run(run: RunFiles) -> str:
    """The page of one run (``index.html`` of its folder)."""
    doc = run.result
    title = html.escape(run.title)
    status = str(doc.get("status", "?"))
    known = {"study", "title", "status", "message", "x", "objective", "stats", "validation"}
    extra = {k: v for k, v in doc.items() if k not in known}
    present = [(name, label) for name, label in LINKED if (run.folder / name).is_file()]
    imgs = "".join(f"<figure><img src='{html.escape(name)}' alt='{html.escape(caption)}'>"
                   f"<figcaption>{html.escape(caption)}</figcaption></figure>" for caption, name in run.figures)
    problem = (f"<pre>{html.escape(run.problem_toml)}</pre>" if run.problem_toml is not None
               else "<p class='muted'>not saved with this report</p>")
    files = " · ".join(f"<a href='{html.escape(n)}'>{html.escape(n)}</a> ({html.escape(label)})" for n, label in present)
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{title}</title><style>{STYLE}</style></head><body>
<h1>{title}</h1>
<p>Study <code>{_e(str(doc.get('study')))}</code> — status <b class="status-{html.escape(status)}">{html.escape(status)}</b>: {_e(str(doc.get('message', '')))}</p>
<h2>Result</h2>{_table(doc.get('x') or {})}<p>Objective: {_e(doc.get('objective'))}</p>
<h2>Validation verdict</h2>{_validation(doc.get('validation'))}
<h2>Figures</h2>{imgs or "<p class='muted'>none</p>"}
<h2>Details</h2>{_table(extra)}
<h2>Solver statistics</h2>{_table(doc.get('stats') or {})}
<h2>Problem</h2>{problem}
<h2>Provenance</h2>{_provenance(run.provenance)}
<h2>Files</h2><p>{files}</p>
</body></html>
"""
