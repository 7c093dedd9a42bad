"""Matplotlib figures of objective maps (headless, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_map"]


def plot_map(ds, variable: str, path: Path, *, best: dict | None = None, log10: bool = True,
             title: str = "", overlays=None) -> Path:
    """Plot one data variable of a map Dataset: a curve over one varying decision, an image over two.

    Infinite values (unobservable candidates) are drawn as gaps and marked in the legend.
    ``overlays`` is an optional callable ``(ax, varying_names) -> None`` drawing extra lines.
    """
    da = ds[variable]
    varying = [d for d in da.dims if da.sizes[d] > 1]
    vals = np.asarray(da.values, dtype=float)
    shown = np.where(np.isfinite(vals), vals, np.nan)
    if log10:
        with np.errstate(divide="ignore", invalid="ignore"):
            shown = np.log10(shown)
    label = f"log10 {variable}" if log10 else variable
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=110)
    if len(varying) <= 1:
        dim = varying[0] if varying else da.dims[0]
        x = ds[dim].values
        y = shown.reshape(-1)
        ax.plot(x, y, "o-", ms=3, lw=1.2, label=label)
        infs = ~np.isfinite(vals.reshape(-1))
        if infs.any():
            ax.plot(x[infs], np.full(infs.sum(), np.nanmin(y) if np.isfinite(y).any() else 0.0), "x", color="0.4",
                    label=f"{variable} = inf")
        if best:
            ax.axvline(best.get(dim, np.nan), color="C3", ls=":", label=f"best {dim} = {best.get(dim, np.nan):g}")
        ax.set_xlabel(dim)
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    else:
        a, b = varying[:2]
        img = shown.reshape(da.sizes[a], da.sizes[b]) if da.dims == (a, b) else np.asarray(da.transpose(a, b).values, dtype=float)
        if img is not shown and log10 and da.dims != (a, b):
            with np.errstate(divide="ignore", invalid="ignore"):
                img = np.log10(np.where(np.isfinite(img), img, np.nan))
        xa, xb = ds[a].values, ds[b].values
        mesh = ax.pcolormesh(xa, xb, img.T, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set_facecolor("0.85")
        if best:
            ax.plot(best[a], best[b], "o", mfc="white", mec="k", ms=7, label="best")
            ax.legend(fontsize=8, loc="upper right")
        if overlays is not None:
            overlays(ax, (a, b))
        ax.set_xlabel(a)
        ax.set_ylabel(b)
    ax.set_title(title or variable, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path
