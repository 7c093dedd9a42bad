"""Matplotlib figures of objective maps (headless, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["plot_map", "plot_marginals_over_time", "axis_label", "quantity_label", "AXIS_LABELS", "QUANTITY_LABELS"]

#: axis labels (name and unit) of the decisions and states the studies map over
AXIS_LABELS = {
    "center_distance": "circle-centre distance |c0| (length units)",
    "radius": "circle radius (length units)",
    "y_L": "y_L, leader's lateral offset (wingspans)",
    "z_L": "z_L, leader's vertical offset (wingspans)",
    "Gamma_L": "Γ_L, leader's circulation (model units)",
    "x": "x (cm)",
    "y": "y (cm)",
    "angle_deg": "polar angle of the sensor (deg)",
    "polar_angle_deg": "polar angle of the sensor (deg)",
    "flow_sensors_deg": "polar angle of the sensor (deg)",
    "alpha_deg": "angle of attack α (deg)",
    "U": "flow speed U (m/s)",
    "y_obs": "obstacle offset y_obs (cm)",
    "d": "obstacle diameter d (cm)",
    "gamma0": "γ0 (rad)",
    "s0": "s0 (m/s)",
}

#: names of the mapped quantities (all dimensionless)
QUANTITY_LABELS = {
    "unobservability_index": "ξ, unobservability index (dimensionless)",
    "condition_number": "condition number of the Gramian (dimensionless)",
    "sigma_min": "smallest singular value of the Gramian",
    "trace": "trace of the Gramian",
    "log_det": "log det of the Gramian",
    "trace_inverse": "trace of the inverse Gramian",
}


def axis_label(name: str) -> str:
    """The axis label (with its unit) of a mapped decision or state ``name``; ``name`` itself when unknown."""
    return AXIS_LABELS.get(name, name)


def quantity_label(name: str, log10: bool = False) -> str:
    """The label of a mapped quantity, ``log10 (...)`` when drawn on a log scale."""
    text = QUANTITY_LABELS.get(name, name)
    return f"log10 {text}" if log10 else text


def plot_map(ds, variable: str, path: Path, *, best: dict | None = None, log10: bool = True,
             title: str = "", overlays=None) -> Path | None:
    """Plot one data variable of a map Dataset: a curve over one varying decision, an image over two.

    Singleton dimensions are dropped; a map of more than two varying dimensions is not drawn
    (returns None). Infinite values (unobservable candidates) are drawn as gaps.
    ``overlays`` is an optional callable ``(ax, varying_names) -> None`` drawing extra lines.
    """
    da = ds[variable].squeeze(drop=True)
    if da.ndim > 2 or da.ndim == 0:
        return None  # nothing sensible to draw generically; studies draw their own
    vals = np.asarray(da.values, dtype=float)
    shown = np.where(np.isfinite(vals), vals, np.nan)
    if log10:
        with np.errstate(divide="ignore", invalid="ignore"):
            shown = np.log10(shown)
    label = quantity_label(variable, log10)
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=110)
    if da.ndim == 1:
        dim = da.dims[0]
        x = da[dim].values
        ax.plot(x, shown, "o-", ms=3, lw=1.2, label=label)
        infs = np.isinf(vals)
        if infs.any():
            base = np.nanmin(shown) if np.isfinite(shown).any() else 0.0
            ax.plot(x[infs], np.full(infs.sum(), base), "x", color="0.4", label="unobservable (inf)")
        if best and dim in best:
            ax.axvline(best[dim], color="C3", ls=":", label=f"best {dim} = {best[dim]:g}")
        ax.set_xlabel(axis_label(str(dim)))
        ax.set_ylabel(label)
        ax.legend(fontsize=8)
    else:
        a, b = da.dims
        mesh = ax.pcolormesh(da[a].values, da[b].values, shown.T, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=label)
        ax.set_facecolor("0.85")
        if best and a in best and b in best:
            ax.plot(best[a], best[b], "o", mfc="white", mec="k", ms=7, label="best")
            ax.legend(fontsize=8, loc="upper right")
        if overlays is not None:
            overlays(ax, (a, b))
        ax.set_xlabel(axis_label(str(a)))
        ax.set_ylabel(axis_label(str(b)))
    ax.set_title(title or variable, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_marginals_over_time(panels, history) -> None:
    """Each state's posterior marginal against time, with the truth and the MAP estimate.

    Parameters
    ----------
    panels : iterable of (axes, index, name, label)
        Where to draw the marginal of state ``name`` (column ``index`` of ``history.truth`` and
        ``history.estimate``), titled ``label``.
    history : object
        With ``times`` (T,), ``axes`` (the filter's axes per state), ``marginals`` (name →
        (T, n) posterior mass), ``truth`` and ``estimate`` (T, ≥ index + 1).
    """
    for ax, k, name, label in panels:
        marg = history.marginals[name]
        mesh = ax.pcolormesh(history.times, history.axes[k], marg.T, shading="nearest", cmap="magma",
                             vmin=0.0, vmax=max(float(marg.max()), 1e-12))
        ax.figure.colorbar(mesh, ax=ax, label="posterior mass")
        ax.plot(history.times, history.truth[:, k], "w-", lw=1.2, label="truth")
        ax.plot(history.times, history.estimate[:, k], "c--", lw=1.0, label="MAP")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(axis_label(name))
        ax.set_title(f"{label} marginal against time", fontsize=10)
        ax.legend(fontsize=7, loc="upper right")
