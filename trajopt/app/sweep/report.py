"""The report of a sweep: figures of the swept quantities and a page that reads them.

Figures (PNG, matplotlib's Agg backend):

* the objective and each scalar decision against each swept field: the median over the other
  swept fields and the seeds, with the range between their minimum and maximum shaded (and,
  with one swept field and seeds, every seed's value as a dot; with one swept field and no
  seeds, the variants whose closed-loop validation failed marked with a red cross);
* a map of the objective over the first two swept fields (median over seeds), when there are
  two or more, drawn by :func:`trajopt.plotting.figures.plot_map`;
* the count of each status, and the fraction of validated variants that passed against each
  swept field.

The folder is written to a temporary place and moved into place when complete
(:func:`trajopt.app.report.writer.replace_dir`); it holds a copy of the dataset, so its links are
relative and it can be moved as a whole.
"""

from __future__ import annotations

import html
import json
import shutil
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from trajopt.plotting.figures import plot_map  # noqa: E402
from trajopt.app.report.writer import replace_dir  # noqa: E402

__all__ = ["write_sweep_report", "sweep_figures", "failed_checks_table"]


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def _log_scale(values: np.ndarray) -> bool:
    finite = values[np.isfinite(values)]
    return finite.size > 1 and bool((finite > 0).all()) and finite.max() / finite.min() > 100.0


def _against(ds: Any, variable: str, dim: str, path: Path) -> Path | None:
    """``variable`` against ``dim``: median over the other dimensions, min-max shaded."""
    da = ds[variable].astype(float)
    others = [d for d in da.dims if d != dim]
    values = np.asarray(da.transpose(dim, *others).values, dtype=float).reshape(da.sizes[dim], -1)
    values = np.where(np.isfinite(values), values, np.nan)
    if not np.isfinite(values).any():
        return None
    x = ds[dim].values
    categorical = x.dtype == object
    pos = np.arange(len(x)) if categorical else x.astype(float)
    with np.errstate(all="ignore"), _quiet_nan_warnings():
        med, lo, hi = np.nanmedian(values, axis=1), np.nanmin(values, axis=1), np.nanmax(values, axis=1)
    fig, ax = plt.subplots(figsize=(6.0, 3.8), dpi=110)
    if values.shape[1] > 1:
        ax.fill_between(pos, lo, hi, color="C0", alpha=0.2, label=f"min-max over {', '.join(others)}")
        if others == ["seed"] and values.shape[1] <= 400:
            ax.plot(np.repeat(pos, values.shape[1]), values.ravel(), ".", color="C0", ms=2, alpha=0.4)
    ax.plot(pos, med, "o-", color="C0", ms=3, lw=1.2, label="median" if values.shape[1] > 1 else variable)
    if values.shape[1] == 1 and "passed" in ds:
        failed = np.asarray(ds["passed"].astype(float).values).ravel() == 0.0
        if failed.any():
            ax.plot(pos[failed], med[failed], "x", color="C3", ms=7, mew=1.5, label="validation failed")
    if categorical:
        ax.set_xticks(pos, [str(v) for v in x])
    if _log_scale(values):
        ax.set_yscale("log")
    ax.set_xlabel(dim)
    ax.set_ylabel(variable)
    ax.set_title(f"{variable} against {dim}", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


class _quiet_nan_warnings:
    """Silence numpy's all-NaN-slice warnings (a column of failed tasks is drawn as a gap)."""

    def __enter__(self):
        import warnings

        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


def _status_counts(ds: Any, path: Path) -> Path:
    counts = Counter(str(s) for s in np.asarray(ds["status"].values).ravel())
    names = sorted(counts)
    fig, ax = plt.subplots(figsize=(5.0, 3.2), dpi=110)
    colours = ["C2" if n in ("optimal", "feasible") else "C3" for n in names]
    bars = ax.bar(names, [counts[n] for n in names], color=colours)
    ax.bar_label(bars)
    ax.set_ylabel("variants")
    ax.set_title("status of the variants", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _passed_fraction(ds: Any, dim: str, path: Path) -> Path | None:
    passed = ds["passed"].astype(float)
    if not np.isfinite(passed.values).any():
        return None
    with _quiet_nan_warnings():
        frac = passed.mean(dim=[d for d in passed.dims if d != dim], skipna=True)
    x = ds[dim].values
    pos = np.arange(len(x)) if x.dtype == object else x.astype(float)
    fig, ax = plt.subplots(figsize=(6.0, 3.2), dpi=110)
    ax.plot(pos, frac.values, "o-", color="C2", ms=3)
    if x.dtype == object:
        ax.set_xticks(pos, [str(v) for v in x])
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(dim)
    ax.set_ylabel("fraction passed")
    ax.set_title(f"closed-loop validation passed, against {dim}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def sweep_figures(ds: Any, folder: Path) -> list[tuple[str, Path]]:
    """Draw a sweep's figures into ``folder``; returns ``[(caption, path), ...]``."""
    folder = Path(folder)
    swept = [d for d in ds["objective"].dims if d != "seed"]
    axes = swept or ["seed"]
    quantities = ["objective"] + [v for v in ds.data_vars if str(v).startswith("x_")]
    figs: list[tuple[str, Path]] = []
    for dim in axes:
        for q in quantities:
            path = _against(ds, q, dim, folder / f"{_safe(q)}_vs_{_safe(dim)}.png")
            if path is not None:
                figs.append((f"{q} against {dim}", path))
    numeric = [d for d in swept if ds[d].dtype != object]
    if len(numeric) >= 2:
        a, b = numeric[:2]
        with _quiet_nan_warnings():
            med = ds[["objective"]].astype(float).median(dim=[d for d in ds["objective"].dims if d not in (a, b)])
        path = plot_map(med.transpose(a, b), "objective", folder / "objective_map.png",
                        log10=_log_scale(np.asarray(med["objective"].values, dtype=float)),
                        title=f"objective over {a} and {b} (median over the rest)")
        if path is not None:
            figs.append((f"objective over {a} and {b}", path))
    figs.append(("status of the variants", _status_counts(ds, folder / "status_counts.png")))
    for dim in axes:
        path = _passed_fraction(ds, dim, folder / f"passed_vs_{_safe(dim)}.png")
        if path is not None:
            figs.append((f"validation passed against {dim}", path))
    return figs


def _table(rows: list[tuple[str, Any]]) -> str:
    body = "".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


#: variants listed in the table of failed checks; the rest are counted
MAX_VARIANTS = 200


def _fmt(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def failed_checks_table(outcome: Any) -> str:
    """A row per variant that did not pass: its overrides, status, each failed check with its value,
    and the workers of the run that computed it."""
    head = "<tr><th>variant</th><th>status</th><th>failed checks</th><th>workers</th></tr>"
    rows = []
    for task, row in zip(outcome.plan.tasks, outcome.rows):
        if row.get("status") != "error" and row.get("passed") != 0:
            continue
        names = row.get("failed_checks")
        if row.get("status") == "error":
            what = html.escape(str(row.get("message", "")))
        elif names is None:
            what = "<span class='muted'>not recorded (an older checkpoint)</span>"
        else:
            what = ", ".join(f"{html.escape(n)} = {html.escape(_fmt(row.get('checks', {}).get(n)))}" for n in names)
        rows.append(f"<tr><td><code>{html.escape(' '.join(task.overrides) or '(as written)')}</code></td>"
                    f"<td>{html.escape(str(row.get('status')))}</td><td>{what}</td>"
                    f"<td>{html.escape(str(row.get('workers', 'not recorded')))}</td></tr>")
    if not rows:
        return "<p>every variant passed its checks</p>"
    more = f"<p>… and {len(rows) - MAX_VARIANTS} more variants</p>" if len(rows) > MAX_VARIANTS else ""
    return f"<table>{head}{''.join(rows[:MAX_VARIANTS])}</table>{more}"


def _page(outcome: Any, figs: list[tuple[str, Path]], dataset_name: str) -> str:
    ds, plan = outcome.dataset, outcome.plan
    counts = Counter(str(s) for s in np.asarray(ds["status"].values).ravel())
    title = f"Sweep of {Path(str(ds.attrs.get('problem', 'a problem'))).name}"
    axes = [(a.field, f"{len(a.values)} values, {a.values[0]!r} … {a.values[-1]!r}") for a in plan.axes]
    if plan.seed_field:
        axes.append((f"seed ({plan.seed_field})", f"{len(plan.seeds)} seeds, {plan.seeds[0]} … {plan.seeds[-1]}"))
    seconds = [r.get("seconds", float("nan")) for r in outcome.rows]
    stats = [("tasks", len(plan.tasks)), ("from checkpoints", outcome.resumed), ("back-end", outcome.backend),
             ("workers of this run", outcome.workers),
             ("workers per computed variant", ", ".join(f"{n} ({k} variants)" for n, k in
                                                        sorted(Counter(str(r.get("workers", "not recorded"))
                                                                       for r in outcome.rows).items()))),
             ("wall time (s)", f"{outcome.seconds:.3g}"),
             ("median task time (s)", f"{float(np.nanmedian(seconds)):.3g}" if seconds else "-")]
    failed = outcome.failed
    failures = ("<ul>" + "".join(f"<li><code>{html.escape(' '.join(o))}</code>: {html.escape(m)}</li>" for o, m in failed[:50])
                + (f"<li>… and {len(failed) - 50} more</li>" if len(failed) > 50 else "") + "</ul>") if failed else "<p>none</p>"
    imgs = "".join(f"<figure><img src='{html.escape(p.name)}' alt='{html.escape(c)}'><figcaption>{html.escape(c)}</figcaption></figure>"
                   for c, p in figs)
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;}}table{{border-collapse:collapse;margin:1em 0}}
th,td{{border:1px solid #ccc;padding:.25em .6em;text-align:left;vertical-align:top}}img{{max-width:100%}}</style></head><body>
<h1>{html.escape(title)}</h1>
<p>Problem: <code>{html.escape(str(ds.attrs.get('problem', '')))}</code></p>
<h2>Swept</h2>{_table(axes)}
<h2>Status</h2>{_table(sorted(counts.items()))}
<h2>Failed tasks</h2>{failures}
<h2>Failed checks per variant</h2>{failed_checks_table(outcome)}
<h2>Figures</h2>{imgs}
<h2>Run</h2>{_table(stats)}
<p>Data: <a href="{html.escape(dataset_name)}">{html.escape(dataset_name)}</a> (NetCDF, one coordinate per swept field) ·
<a href="summary.json">summary.json</a></p>
</body></html>
"""


def write_sweep_report(outcome: Any, out: str | Path) -> Path:
    """Write a sweep's report folder (figures, ``sweep.nc``, ``summary.json``, ``index.html``).

    Parameters
    ----------
    outcome : trajopt.app.sweep.run.SweepOutcome
    out : path
        The folder; written to a temporary folder beside it and moved into place when complete.

    Returns
    -------
    Path
        The page, ``out/index.html``.
    """
    final = Path(out)
    final.parent.mkdir(parents=True, exist_ok=True)
    staged = Path(tempfile.mkdtemp(prefix=f".{final.name}.tmp-", dir=final.parent))
    staged.chmod(0o755)
    try:
        figs = sweep_figures(outcome.dataset, staged)
        outcome.dataset.to_netcdf(staged / "sweep.nc", engine="h5netcdf")
        counts = Counter(str(s) for s in np.asarray(outcome.dataset["status"].values).ravel())
        summary = {"problem": outcome.dataset.attrs.get("problem"), "dims": dict(outcome.dataset.sizes),
                   "status": dict(counts), "failed": [{"overrides": list(o), "message": m} for o, m in outcome.failed],
                   "resumed": outcome.resumed, "workers": outcome.workers, "backend": outcome.backend,
                   "seconds": outcome.seconds, "figures": [p.name for _, p in figs]}
        (staged / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        (staged / "index.html").write_text(_page(outcome, figs, "sweep.nc"))
        replace_dir(staged, final)
    except BaseException:
        shutil.rmtree(staged, ignore_errors=True)
        raise
    return final / "index.html"
