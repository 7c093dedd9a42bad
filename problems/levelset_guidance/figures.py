"""Report figures of the level-set study, drawn from the validation's traces (never simulating again):

* a cost-to-go run — Fig 6.3(c)-like: contours of ``J`` over the log ξ map with the followed path;
* a closed loop — Figs 6.4/6.5(d–f)-like: (d) the true and estimated paths over log ξ with the
  contours of ``J``, (e)–(f) the posterior marginals of ``y_L`` and ``z_L`` against time
  (and ``Γ_L``'s);
* a comparison — the table (medians per law, paired ratio, the claim and whether it holds) and a
  figure: the paired filter convergence times per seed and the true paths of both laws.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["figures"]


def _map(ax, trace, fig, contours: bool = True):
    from trajopt.plotting.follower import draw_cost_map

    draw_cost_map(ax, fig, trace)
    if contours:
        f = trace.field
        ax.contour(f.x, f.y, np.where(f.reachable, f.J, np.nan).T, levels=20, colors="w", linewidths=0.5, alpha=0.7)
    ax.plot(*trace.target, "w*", mec="k", ms=12, label="target")


def _cost_to_go(plt, trace, out: Path) -> list[tuple[str, Path]]:
    path = trace.run
    fig, ax = plt.subplots(figsize=(6.4, 5.4), dpi=110)
    _map(ax, trace, fig)
    ax.plot(path.path[:, 0], path.path[:, 1], "k-", lw=2, label="path down grad J")
    ax.plot(*path.path[0], "wo", mec="k", ms=8, label="start")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("Fig 6.3(c): cost-to-go J (contours) and the optimal path", fontsize=10)
    fig.tight_layout()
    file = out / "fig6_3c_cost_to_go.png"
    fig.savefig(file)
    plt.close(fig)
    return [("Fig 6.3(c): contours of the cost-to-go J (white) over log10 ξ of the wake, and the path that "
             "descends its gradient from the start (open circle) to the target (star)", file)]


def _closed_loop(plt, trace, out: Path) -> list[tuple[str, Path]]:
    from trajopt.plotting.figures import plot_marginals_over_time
    from trajopt.plotting.follower import draw_leader_paths

    h = trace.run.history
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.4), dpi=110)
    ax = axes[0, 0]
    _map(ax, trace, fig)
    draw_leader_paths(ax, h)
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("(d) trajectory over log xi and J", fontsize=10)
    plot_marginals_over_time(((axes[0, 1], 0, "y_L", "(e) y_L"), (axes[1, 0], 1, "z_L", "(f) z_L"),
                               (axes[1, 1], 2, "Gamma_L", "Gamma_L")), h)
    fig.tight_layout()
    file = out / "closed_loop_levelset.png"
    fig.savefig(file)
    plt.close(fig)
    return [("Figs 6.4/6.5(d–f): (d) the leader's true and estimated path under level-set guidance over log10 ξ "
             "and the contours of J; (e)–(f) and Γ_L: the posterior marginals against time, with the truth (white) "
             "and the MAP estimate (cyan dashed)", file)]


def _fmt(v) -> str:
    return f"{v:.3g}" if isinstance(v, float) and math.isfinite(v) else str(v)


def _comparison(plt, trace, result, out: Path) -> list[tuple[str, Path]]:
    runs = trace.run
    table = result.extra["comparison_table"]
    keys = [k for k in table["levelset"] if k != "cycle"]
    fig, ax = plt.subplots(figsize=(8.5, 0.42 * (len(keys) + 6)), dpi=110)
    ax.axis("off")
    cells = [[k, _fmt(table["levelset"][k]), _fmt(table["receding_horizon"][k])] for k in keys]
    cells += [[k, _fmt(v), ""] for k, v in table["paired_ratio"].items()]
    summary = result.validation.summary
    cells.append(["claim holds (reported, not checked)", str(summary["claim_holds"]), ""])
    tab = ax.table(cellText=cells, colLabels=["metric", "level set", "receding horizon"], loc="center")
    tab.auto_set_font_size(False)
    tab.set_fontsize(8)
    tab.scale(1.0, 1.3)
    ax.set_title(f"{len(runs) // 2} seeds per law; claim: {summary['claim']}", fontsize=8)
    fig.tight_layout()
    table_file = out / "comparison_table.png"
    fig.savefig(table_file)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(12, 5), dpi=110)
    by = {(r["seed"], r["law"]): r for r in runs}
    seeds = sorted({r["seed"] for r in runs})
    cap = float(result.problem.t_final)
    for law, colour, shift in (("levelset", "C0", -0.15), ("receding_horizon", "C3", 0.15)):
        t = [by[(s, law)]["filter_convergence_time"] for s in seeds]
        shown = [min(v, cap) if math.isfinite(v) else cap for v in t]
        axes[0].bar(np.arange(len(seeds)) + shift, shown, width=0.3, color=colour, label=law)
        for r in (by[(s, law)] for s in seeds):
            axes[1].plot(r["truth"][:, 0], r["truth"][:, 1], color=colour, lw=0.7, alpha=0.6,
                         label=law.replace("_", " ") if r["seed"] == seeds[0] else None)
    axes[0].set_xticks(np.arange(len(seeds)), [str(s) for s in seeds], fontsize=6)
    axes[0].set_xlabel("seed of the paired runs")
    axes[0].set_ylabel(f"filter convergence time (s; {cap:g} = never)")
    axes[0].legend(fontsize=8)
    axes[0].set_title("filter convergence time per seed", fontsize=10)
    _map(axes[1], trace, fig, contours=False)
    axes[1].set_title("true paths (blue: level set, red: receding horizon)", fontsize=10)
    axes[1].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig_file = out / "comparison.png"
    fig.savefig(fig_file)
    plt.close(fig)
    return [("Comparison table: medians per law over the seeds and the paired convergence ratio", table_file),
            ("Comparison: filter convergence time per seed and the true paths of both laws", fig_file)]


def figures(result, out: Path) -> list[tuple[str, Path]]:
    """Draw the study's figures into ``out``; returns ``[(caption, path), ...]``."""
    trace = getattr(result.validation, "traces", None)
    if trace is None:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    kind = result.problem.run_kind
    if kind == "cost_to_go":
        return _cost_to_go(plt, trace, out)
    if kind == "closed_loop":
        return _closed_loop(plt, trace, out)
    return _comparison(plt, trace, result, out)
