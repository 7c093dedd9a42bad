"""Write a solved study to a folder: result.json, run.json, problem.toml, map.nc, figures, index.html.

``result.json`` holds the design verdict under ``validation`` and, apart from it, the
reproduction record under ``reproduction``: a list of ``{"figure", "claim", "holds",
"measured", "tolerance"}``, one per claim of the reference the run measures (empty when it
measures none; absent when the run was not validated).

The folder is staged beside its target and renamed into place when complete (a failed write
leaves the previous report as it was); the page is rendered from the saved files by
:func:`trajopt.app.report.page.render_run`, the same code that ``trajopt report DIR`` rebuilds it with.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from trajopt.plotting.figures import plot_map
from trajopt.app.report.page import DETAILS, details_record, read_run, render_run
from trajopt.app.report.provenance import Provenance, file_digest, find_seeds, now, software_versions, source_commit
from trajopt.app.report.toml_text import dumps, plain

__all__ = ["write_report", "replace_dir", "problem_text", "write_page"]

Figures = Callable[[Any, Path], list[tuple[str, Path]]]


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


def problem_text(problem: Any, problem_file: str | Path | None, overrides: Sequence[str]) -> tuple[str | None, dict]:
    """The problem as TOML, and its table.

    The file's own text (comments kept) when it was solved as written; with overrides, the
    table after applying them, under a comment naming the file and the overrides; for a problem
    built in Python, its dataclass fields.
    """
    from trajopt.problems.spec import apply_overrides, read_toml

    if problem_file is not None:
        table = apply_overrides(read_toml(problem_file), list(overrides))
        if not overrides:
            return Path(problem_file).read_text(encoding="utf-8"), table
        head = f"# {Path(problem_file).name} with " + " ".join(f"--set {o}" for o in overrides) + "\n"
        return head + dumps(table), table
    if problem is None:
        return None, {}
    try:
        table = plain(problem)
    except (TypeError, ValueError):
        return None, {}
    if not isinstance(table, dict):
        return None, {}
    return "# built in Python\n" + dumps(table), table


def write_page(folder: Path) -> Path:
    """Render ``folder/index.html`` from the folder's saved files (written via a temporary file), with
    ``details.json`` beside it: the records the page shows as rounded tables, in full."""
    run = read_run(folder)
    details = folder / DETAILS
    staged_details = folder / f".{DETAILS}.tmp"
    staged_details.write_text(json.dumps(details_record(run.result), indent=2) + "\n", encoding="utf-8")
    staged_details.replace(details)
    page = render_run(run)
    target = folder / "index.html"
    staged = folder / ".index.html.tmp"
    staged.write_text(page, encoding="utf-8")
    staged.replace(target)
    return target


def write_report(result, out: str | Path, *, figures: Figures | None = None, problem_file: str | Path | None = None,
                 overrides: Sequence[str] = (), method: str | None = None, started: str | None = None) -> dict[str, Any]:
    """Write ``result`` to ``out``, atomically.

    The report is written to a temporary folder beside ``out`` and moved into place when it is
    complete: a run that fails while writing leaves ``out`` as it was, and a finished report
    replaces the previous one as a whole (no stale figures of an earlier run).

    Parameters
    ----------
    result : trajopt.solvers.Result
    out : path
        Output directory (created).
    figures : callable, optional
        ``(result, out_dir) -> list[(title, path)]`` drawing study-specific figures.
    problem_file : path, optional
        The problem file solved (saved as ``problem.toml`` with ``overrides`` applied, and
        hashed into ``run.json``).
    overrides : sequence of str
        The ``key.path=value`` overrides applied to it.
    method : str, optional
        The solver method, for the provenance record.
    started : str, optional
        When the run started (ISO 8601); default now.

    Returns
    -------
    dict
        Paths written, by kind (``result``, ``map``, ``figures``, ``html``, ``run``, ``problem``).
    """
    final = Path(out)
    final.parent.mkdir(parents=True, exist_ok=True)
    staged = Path(tempfile.mkdtemp(prefix=f".{final.name}.tmp-", dir=final.parent))
    staged.chmod(0o755)  # mkdtemp makes it private; a report is for reading
    started = started or now()
    try:
        written = _write(result, staged, figures)
        written.update(_write_provenance(result, staged, written, problem_file, overrides, method, started))
        written["html"] = write_page(staged)
        replace_dir(staged, final)
    except BaseException:
        shutil.rmtree(staged, ignore_errors=True)
        raise
    return {k: ([final / p.name for p in v] if isinstance(v, list) else final / v.name) for k, v in written.items()}


def _write_provenance(result, out: Path, written: dict, problem_file, overrides, method, started) -> dict[str, Path]:
    """``problem.toml`` and ``run.json``."""
    paths: dict[str, Path] = {}
    text, table = problem_text(getattr(result, "problem", None), problem_file, overrides)
    if text is not None:
        (out / "problem.toml").write_text(text, encoding="utf-8")
        paths["problem"] = out / "problem.toml"
    stats = getattr(result, "stats", None) or {}
    record = Provenance(
        problem_file=None if problem_file is None else str(Path(problem_file).resolve()),
        problem_sha256=None if problem_file is None else file_digest(problem_file),
        overrides=list(overrides), seeds=find_seeds(table),
        method=method or (stats.get("method") if isinstance(stats, dict) else None),
        versions=software_versions(), commit=source_commit(), started=started, finished=now(),
        figures=[[caption, p.name] for caption, p in written.pop("captions", [])])
    (out / "run.json").write_text(json.dumps(record.to_dict(), indent=2) + "\n", encoding="utf-8")
    paths["run"] = out / "run.json"
    return paths


def _write(result, out: Path, figures: Figures | None) -> dict[str, Any]:
    """Write the result, the objective map and the figures into the (empty, temporary) folder ``out``."""
    written: dict[str, Any] = {}
    figs: list[tuple[str, Path]] = []
    if result.map is not None:
        ds = result.map.copy()
        for v in ds.data_vars:
            ds[v].attrs["note"] = "inf marks an unobservable candidate (sigma_min zero to rtol)"
        ds.to_netcdf(out / "map.nc", engine="h5netcdf")
        written["map"] = out / "map.nc"
        objective = result.map.attrs.get("objective")
        if objective in result.map:
            path = plot_map(result.map, objective, out / f"{objective}.png", best=result.x or None,
                            title=getattr(result.problem, "title", "") or objective)
            if path is not None:
                figs.append((f"log10 of the objective {objective} over the decision grid (gaps: unobservable "
                             "candidates; dotted or circled: the best)", path))
    if figures is not None:
        figs.extend(figures(result, out))  # may add study summaries to result.extra
    doc = result.to_dict()
    title = getattr(getattr(result, "problem", None), "title", "")
    if title and "title" not in doc:
        doc = {"title": title, **doc}
    validation = getattr(result, "validation", None)
    if validation is not None:  # the reproduction record, apart from the design verdict under "validation"
        doc["reproduction"] = validation.reproduction_dicts()
    (out / "result.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    written["result"] = out / "result.json"
    written["figures"] = [Path(p) for _, p in figs]
    written["captions"] = [(t, Path(p)) for t, p in figs]
    return written
