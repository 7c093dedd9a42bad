"""Write a solved study to a directory: result.json, map.nc, figures and index.html."""

from __future__ import annotations

import html
import json
import shutil
import tempfile
from pathlib import Path


from trajopt.report.figures import plot_map

__all__ = ["write_report", "replace_dir"]


def _table(d: dict) -> str:
    rows = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(json.dumps(v) if not isinstance(v, str) else v)}</td></tr>"
                   for k, v in d.items())
    return f"<table>{rows}</table>"


def _validation_html(v: dict | None) -> str:
    """The verdict as a table of checks, then the rest of the validation summary."""
    if not v:
        return "<p>not run</p>"
    rows = "".join(
        f"<tr class='{'passed' if c['passed'] else 'failed'}'><th>{html.escape(c['name'])}</th>"
        f"<td>{'passed' if c['passed'] else 'FAILED'}</td><td>{html.escape(json.dumps(c['value']))}</td>"
        f"<td>{html.escape(c['kind'].replace('_', ' '))} {html.escape(json.dumps(c['tolerance'])) if c['kind'] != 'holds' else ''}</td>"
        f"<td>{html.escape(c.get('detail', ''))}</td></tr>"
        for c in v.get("checks", []))
    head = "<tr><th>check</th><th>verdict</th><th>value</th><th>tolerance</th><th>what it means</th></tr>"
    verdict = "passed" if v.get("passed") else "failed"
    rest = {k: x for k, x in v.items() if k not in ("checks", "passed")}
    return (f"<p>Verdict: <b class='{verdict}'>{verdict}</b></p><table>{head}{rows}</table>"
            + (_table(rest) if rest else ""))


def replace_dir(staged: Path, out: Path) -> None:
    """Move the finished folder ``staged`` to ``out``, replacing what was there as a whole.

    ``staged`` and ``out`` share a parent, so each step is a rename: at every moment ``out`` is
    either the previous complete report or the new one, never a mix.
    """
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        out.rename(old / out.name)
    staged.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def write_report(result, out: str | Path, *, figures=None) -> dict[str, Path]:
    """Write ``result`` to ``out``, atomically.

    The report is written to a temporary folder beside ``out`` and moved into place when it is
    complete: a run that fails while writing leaves ``out`` as it was, and a finished report
    replaces the previous one as a whole (no stale figures of an earlier run).

    Parameters
    ----------
    result : solvers.Result
    out : path
        Output directory (created).
    figures : callable, optional
        ``(result, out_dir) -> list[(title, path)]`` drawing study-specific figures.

    Returns
    -------
    dict
        Paths written, by kind (``result``, ``map``, ``figures``, ``html``).
    """
    final = Path(out)
    final.parent.mkdir(parents=True, exist_ok=True)
    staged = Path(tempfile.mkdtemp(prefix=f".{final.name}.tmp-", dir=final.parent))
    staged.chmod(0o755)  # mkdtemp makes it private; a report is for reading
    try:
        written = _write(result, staged, figures)
        replace_dir(staged, final)
    except BaseException:
        shutil.rmtree(staged, ignore_errors=True)
        raise
    return {k: ([final / p.name for p in v] if isinstance(v, list) else final / v.name) for k, v in written.items()}


def _write(result, out: Path, figures) -> dict[str, object]:
    """Write every file of the report into the (empty, temporary) folder ``out``."""
    written: dict[str, object] = {}
    figs: list[tuple[str, Path]] = []
    if result.map is not None:
        ds = result.map.copy()
        for v in ds.data_vars:  # netCDF has no inf-aware attrs issue, but keep values as they are
            ds[v].attrs["note"] = "inf marks an unobservable candidate (sigma_min zero to rtol)"
        ds.to_netcdf(out / "map.nc", engine="h5netcdf")
        written["map"] = out / "map.nc"
        objective = result.map.attrs.get("objective")
        if objective in result.map:
            path = plot_map(result.map, objective, out / f"{objective}.png", best=result.x or None,
                            title=getattr(result.problem, "title", "") or objective)
            if path is not None:
                figs.append((f"{objective} map", path))
    if figures is not None:
        figs.extend(figures(result, out))  # may add study summaries to result.extra
    doc = result.to_dict()
    (out / "result.json").write_text(json.dumps(doc, indent=2) + "\n")
    written["result"] = out / "result.json"
    written["figures"] = [p for _, p in figs]
    title = html.escape(getattr(result.problem, "title", "") or str(doc.get("study")))
    imgs = "".join(f"<figure><img src='{html.escape(p.name)}' alt='{html.escape(t)}'><figcaption>{html.escape(t)}</figcaption></figure>"
                   for t, p in figs)
    extra = {k: v for k, v in doc.items() if k not in ("study", "status", "message", "x", "objective", "stats", "validation")}
    validation = _validation_html(doc.get("validation"))
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>{title}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;}}table{{border-collapse:collapse;margin:1em 0}}
th,td{{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top}}img{{max-width:100%}}
.status-optimal,.status-feasible,.passed{{color:#070}}.status-infeasible,.status-solver_error,.status-validation_failed,.failed{{color:#a00}}</style></head><body>
<h1>{title}</h1>
<p>Study <code>{html.escape(str(doc.get('study')))}</code> — status
<b class="status-{html.escape(doc['status'])}">{html.escape(doc['status'])}</b>: {html.escape(doc['message'])}</p>
<h2>Decision</h2>{_table(doc['x'])}<p>Objective: {html.escape(json.dumps(doc['objective']))}</p>
{imgs}
<h2>Closed-loop validation</h2>{validation}
<h2>Details</h2>{_table(extra) if extra else '<p>none</p>'}
<h2>Solver statistics</h2>{_table(doc['stats'])}
<p>Files: <a href="result.json">result.json</a>{' · <a href="map.nc">map.nc</a>' if 'map' in written else ''}</p>
</body></html>
"""
    (out / "index.html").write_text(page)
    written["html"] = out / "index.html"
    return written
