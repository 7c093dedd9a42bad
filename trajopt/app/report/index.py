"""``trajopt report DIR...``: rebuild run pages from their saved files, and combine runs into one index.

A combined report is a folder holding ``index.html`` and a copy of every run folder it lists,
so the whole folder is self-contained: every link is relative and stays inside it.
"""

from __future__ import annotations

import html
import shutil
import tempfile
from collections.abc import Sequence
from pathlib import Path

from trajopt.errors import ProblemValueError
from trajopt.app.report.overlay import OVERLAY, overlay_figure
from trajopt.app.report.page import STYLE, RunFiles, number, read_run, verdict_word
from trajopt.app.report.writer import replace_dir, write_page

__all__ = ["rebuild", "combine", "summary_row", "comparison_columns", "index_page", "run_labels"]


def rebuild(folder: str | Path) -> Path:
    """Rewrite ``folder/index.html`` from the run's saved files; returns the page's path."""
    read_run(folder)  # refuse a folder that is not a run before touching it
    return write_page(Path(folder))


def summary_row(run: RunFiles, href: str) -> dict[str, str]:
    """One index row of a run: link, study, status, verdict, objective, seed."""
    doc = run.result
    v = doc.get("validation")
    checks = (v or {}).get("checks", [])
    seeds = run.provenance.seeds if run.provenance is not None else {}
    return {"run": f"<a href='{html.escape(href)}'>{html.escape(run.title)}</a>",
            "study": html.escape(str(doc.get("study"))),
            "status": f"<span class='status-{html.escape(str(doc.get('status')))}'>{html.escape(str(doc.get('status')))}</span>",
            "verdict": f"<span class='{verdict_word(v).replace(' ', '-')}'>{verdict_word(v)}</span>"
                       + (f" ({sum(1 for c in checks if c.get('passed'))}/{len(checks)})" if checks else ""),
            "objective": html.escape(number(doc.get("objective"))),
            "seed": html.escape(", ".join(f"{k}={s}" for k, s in seeds.items()) or "—")}


def comparison_columns(runs: Sequence[RunFiles]) -> list[dict[str, str]]:
    """What tells the runs apart: a column per ``--set`` field and per decision variable.

    One dict per run (already escaped): ``set <field>`` holds the run's override of that field
    (``—`` where the run does not override it and has the file's value), ``x <name>`` its
    decision. A field every run overrides with the same value, and a decision every run
    reaches alike, are left out: they do not tell the runs apart.
    """
    overrides: list[dict[str, str]] = []
    for run in runs:
        given = run.provenance.overrides if run.provenance is not None else []
        overrides.append(dict(o.split("=", 1) for o in given if "=" in o))
    decisions = [run.result.get("x") or {} for run in runs]
    set_keys = list(dict.fromkeys(k for o in overrides for k in o))
    x_keys = list(dict.fromkeys(k for x in decisions for k in x))
    cols: list[tuple[str, list[str]]] = []
    for k in set_keys:
        cells = [o.get(k, "—") for o in overrides]
        cols.append((f"set {k}", cells))
    for k in x_keys:
        cells = [number(x[k]) if k in x else "—" for x in decisions]
        cols.append((f"x {k}", cells))
    keep = [(name, cells) for name, cells in cols if len(runs) < 2 or len(set(cells)) > 1]
    return [{name: html.escape(cells[i]) for name, cells in keep} for i in range(len(runs))]


def index_page(title: str, rows: Sequence[dict[str, str]], intro: str = "") -> str:
    """An index page: a table of already-escaped cells, one row per run (columns: every key, in order)."""
    cols = list(dict.fromkeys(k for r in rows for k in r)) if rows else ["run"]
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(f"<td>{r.get(c, '')}</td>" for c in cols) + "</tr>" for r in rows)
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title><style>{STYLE}</style></head><body>
<h1>{html.escape(title)}</h1>{intro}
<table><tr>{head}</tr>{body}</table>
</body></html>
"""


def _names(folders: Sequence[Path]) -> list[str]:
    """A distinct folder name per run (``name``, ``name-2``, ...)."""
    seen: dict[str, int] = {}
    out = []
    for f in folders:
        base = f.resolve().name or "run"
        seen[base] = seen.get(base, 0) + 1
        out.append(base if seen[base] == 1 else f"{base}-{seen[base]}")
    return out


def run_labels(runs: Sequence[RunFiles], names: Sequence[str]) -> list[str]:
    """Each run's name with the ``--set`` overrides that not every run shares (the overlay's legend)."""
    given = [list(r.provenance.overrides) if r.provenance is not None else [] for r in runs]
    shared = set.intersection(*(set(g) for g in given)) if given else set()
    return [f"{n} ({', '.join(o for o in g if o not in shared)})" if set(g) - shared else n
            for n, g in zip(names, given)]


def combine(folders: Sequence[str | Path], out: str | Path, *, title: str = "trajopt runs") -> Path:
    """Copy run folders into ``out`` (rebuilding each page) and write ``out/index.html`` linking them,
    with the overlay figure of the runs' main quantity (:mod:`trajopt.app.report.overlay`) above the table.

    ``out`` is replaced as a whole, staged beside it first.

    Raises
    ------
    trajopt.errors.ProblemValueError
        A folder is not a run folder (field ``DIR``), or ``out`` is one of them (``--out``).
    """
    runs = [Path(f) for f in folders]
    final = Path(out)
    for f in runs:
        read_run(f)
        if f.resolve() == final.resolve() or final.resolve() in f.resolve().parents:
            raise ProblemValueError("--out", f"{final} holds the run {f}; give another folder for the combined report")
    final.parent.mkdir(parents=True, exist_ok=True)
    staged = Path(tempfile.mkdtemp(prefix=f".{final.name}.tmp-", dir=final.parent))
    staged.chmod(0o755)
    try:
        rows, read, names = [], [], _names(runs)
        for f, name in zip(runs, names):
            shutil.copytree(f, staged / name, ignore=shutil.ignore_patterns(".*"))
            write_page(staged / name)
            read.append(read_run(staged / name))
            rows.append(summary_row(read[-1], f"{name}/index.html"))
        rows = [{**row, **extra} for row, extra in zip(rows, comparison_columns(read))]
        drawn = overlay_figure(read, [staged / n for n in names], run_labels(read, names), staged)
        intro = ""
        if drawn is not None:
            intro = (f"<figure><img src='{OVERLAY}' alt='overlay of the runs'>"
                     f"<figcaption>{html.escape(drawn[1])}</figcaption></figure>")
        (staged / "index.html").write_text(index_page(title, rows, intro), encoding="utf-8")
        replace_dir(staged, final)
    except BaseException:
        shutil.rmtree(staged, ignore_errors=True)
        raise
    return final / "index.html"
