"""The combined report's overlay figure: the runs' main quantity on one set of axes.

When every run holds an objective map (``map.nc``) of the same quantity over the same single
varying decision, the figure overlays the runs' curves (log10 when the values span more than a
decade), each run's chosen decision marked on its curve. Otherwise it plots each run's objective
value: against the one numeric ``--set`` field that differs between the runs when there is one,
else one point per run. A run without a finite objective is left out and said so in the caption.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from trajopt.app.report.page import RunFiles, study_objective

__all__ = ["overlay_figure", "draw_overlay", "OVERLAY"]

#: the overlay figure's file name in a combined report
OVERLAY = "overlay.png"


def _curve(folder: Path):
    """``(objective variable, dimension, x, values)`` of a run's 1-D objective map, or None."""
    path = folder / "map.nc"
    if not path.is_file():
        return None
    import xarray as xr

    with xr.open_dataset(path, engine="h5netcdf") as ds:
        name = ds.attrs.get("objective")
        if not isinstance(name, str) or name not in ds:
            return None
        da = ds[name].squeeze(drop=True).load()
    if da.ndim != 1:
        return None
    dim = str(da.dims[0])
    return name, dim, np.asarray(da[dim].values, dtype=float), np.asarray(da.values, dtype=float)


def _objective(run: RunFiles) -> float:
    value = run.result.get("objective")
    try:
        value = float(value)
    except (TypeError, ValueError):
        return math.nan
    return value if math.isfinite(value) else math.nan


def _numeric_override(runs: Sequence[RunFiles]) -> tuple[str, list[float]] | None:
    """The one ``--set`` field whose numeric value differs between the runs (every run setting it)."""
    given = [dict(o.split("=", 1) for o in (r.provenance.overrides if r.provenance else []) if "=" in o)
             for r in runs]
    keys = [k for k in dict.fromkeys(k for g in given for k in g)
            if all(k in g for g in given) and len({g[k] for g in given}) > 1]
    if len(keys) != 1:
        return None
    try:
        return keys[0], [float(g[keys[0]]) for g in given]
    except ValueError:
        return None


def _spans_decades(values: np.ndarray) -> bool:
    v = values[np.isfinite(values)]
    return bool(v.size and v.min() > 0 and v.max() / v.min() > 10.0)


def draw_overlay(runs: Sequence[RunFiles], folders: Sequence[Path], labels: Sequence[str]):
    """The overlay figure of the module notes, or None when no run has anything to draw.

    Parameters
    ----------
    runs : sequence of RunFiles
        The runs, as read from ``folders``.
    folders : sequence of Path
        Each run's folder (for its ``map.nc``).
    labels : sequence of str
        Each run's legend label.

    Returns
    -------
    (figure, caption) or None
        A matplotlib figure (not yet saved) and the caption that says what it draws.
    """
    from trajopt.plotting.figures import axis_label, quantity_label  # selects the Agg backend first

    import matplotlib.pyplot as plt

    curves = [_curve(Path(f)) for f in folders]
    same = (all(c is not None for c in curves) and len({(c[0], c[1]) for c in curves}) == 1)
    if same:
        name, dim = curves[0][0], curves[0][1]
        log10 = all(_spans_decades(c[3]) for c in curves)
        fig, ax = plt.subplots(figsize=(6.8, 4.4), dpi=110)
        for i, (c, label, run) in enumerate(zip(curves, labels, runs)):
            with np.errstate(divide="ignore", invalid="ignore"):
                y = np.where(np.isfinite(c[3]), c[3], np.nan)
                y = np.log10(y) if log10 else y
            line, = ax.plot(c[2], y, "-", lw=1.3, alpha=0.8, label=label)
            chosen = (run.result.get("x") or {}).get(dim)
            if isinstance(chosen, (int, float)) and np.isfinite(y).any():
                k = int(np.argmin(np.abs(c[2] - float(chosen))))
                ax.plot([c[2][k]], [y[k]], "o", color=line.get_color(), ms=6)
        ax.set_xlabel(axis_label(dim))
        ax.set_ylabel(quantity_label(name, log10))
        ax.legend(fontsize=8, title="run (dot: its chosen design)", title_fontsize=8)
        caption = (f"The runs' objective maps on one axis: {quantity_label(name, log10)} against "
                   f"{axis_label(dim)}, one curve per run; the dot is the design each run chose.")
        fig.tight_layout()
        return fig, caption
    values = np.array([_objective(r) for r in runs])
    if not np.isfinite(values).any():
        return None
    what = study_objective(runs[0].result.get("study")) or "objective"
    by = _numeric_override(runs)
    fig, ax = plt.subplots(figsize=(6.8, 4.4), dpi=110)
    ok = np.isfinite(values)
    if by is not None:
        field, xs = by
        xs = np.asarray(xs)
        order = np.argsort(xs[ok])
        ax.plot(xs[ok][order], values[ok][order], "o-", lw=1.2, label="objective of each run")
        ax.set_xlabel(f"--set {field}")
    else:
        idx = np.arange(len(runs))
        ax.plot(idx[ok], values[ok], "o", ms=7, label="objective of each run")
        ax.set_xticks(idx, list(labels), rotation=20, fontsize=8)
        ax.set_xlabel("run")
    ax.set_ylabel(what if len(what) <= 60 else "objective (see caption)")
    ax.legend(fontsize=8)
    left_out = [label for label, good in zip(labels, ok) if not good]
    caption = f"Each run's objective — {what}" + (f" — against --set {by[0]}" if by else "") + "."
    if left_out:
        caption += f" Left out (no finite objective): {', '.join(left_out)}."
    fig.tight_layout()
    return fig, caption


def overlay_figure(runs: Sequence[RunFiles], folders: Sequence[Path], labels: Sequence[str], out: Path
                   ) -> tuple[Path, str] | None:
    """Draw :func:`draw_overlay` into ``out / OVERLAY``; ``(path, caption)``, or None when nothing is drawn."""
    drawn = draw_overlay(runs, folders, labels)
    if drawn is None:
        return None
    import matplotlib.pyplot as plt

    fig, caption = drawn
    path = Path(out) / OVERLAY
    fig.savefig(path)
    plt.close(fig)
    return path, caption
