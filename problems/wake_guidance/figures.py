"""Report figures of the guidance study, drawn from the validation's traces (never simulating again):

* a plan run — Fig 6.3-like: (a) the optimal paths for each κ over the log ξ map, (b) their
  ``V_z`` against time;
* a closed loop — Figs 6.4/6.5-like: (a) the true and estimated paths over the log ξ map,
  (b)–(d) the posterior marginals of ``y_L``, ``z_L`` and ``Γ_L`` against time with the truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["figures"]


def _map(ax, trace, fig):
    from trajopt.plotting.follower import draw_cost_map

    draw_cost_map(ax, fig, trace, label="log10 ξ, the cost map (dimensionless)", wing="w-")


def _plans(plt, trace, out: Path) -> list[tuple[str, Path]]:
    run = trace.run
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), dpi=110)
    _map(axes[0], trace, fig)
    for k, (kappa, plan) in enumerate(zip(run.kappas, run.plans)):
        axes[0].plot(plan.positions[:, 0], plan.positions[:, 1], color=f"C{k + 1}", lw=1.6, label=f"kappa = {kappa:g}")
        times = np.repeat(plan.times, 2)[1:-1]
        axes[1].plot(times, np.repeat(plan.controls[:, 1], 2), color=f"C{k + 1}", lw=1.4, label=f"kappa = {kappa:g}")
    axes[0].plot(*run.plans[0].positions[0], "wo", mec="k", label="start")
    axes[0].plot(*trace.target, "w*", mec="k", ms=11, label="target slot")
    axes[0].legend(fontsize=7, loc="upper right")
    axes[0].set_title("(a) optimal paths of (2.6)/(6.14)", fontsize=10)
    axes[1].set_xlabel("t (s)")
    axes[1].set_ylabel("vertical speed command V_z (wingspans/s)")
    axes[1].set_title("(b) V_z of the optimal control", fontsize=10)
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    path = out / "fig6_3_plans.png"
    fig.savefig(path)
    plt.close(fig)
    return [("Fig 6.3: (a) the optimal path of the leader relative to the follower for each weight κ, over "
             "log10 ξ of the wake; (b) the vertical speed command V_z of each optimal control against time", path)]


def _closed_loop(plt, trace, out: Path) -> list[tuple[str, Path]]:
    from trajopt.plotting.figures import plot_marginals_over_time
    from trajopt.plotting.follower import draw_leader_paths

    h = trace.run.history
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.4), dpi=110)
    ax = axes[0, 0]
    _map(ax, trace, fig)
    draw_leader_paths(ax, h)
    ax.plot(*trace.target, "w*", mec="k", ms=11, label="slot")
    ax.legend(fontsize=7, loc="upper right")
    ax.set_title("(a) trajectory of the leader relative to the follower", fontsize=10)
    plot_marginals_over_time(((axes[0, 1], 0, "y_L", "(b) y_L"), (axes[1, 0], 1, "z_L", "(c) z_L"),
                               (axes[1, 1], 2, "Gamma_L", "(d) Gamma_L")), h)
    fig.tight_layout()
    path = out / "closed_loop.png"
    fig.savefig(path)
    plt.close(fig)
    return [("Figs 6.4/6.5: (a) the leader's true and estimated path relative to the follower over log10 ξ; "
             "(b)–(d) the posterior marginal of y_L, z_L and Γ_L against time, with the truth (white) and the MAP "
             "estimate (cyan dashed)", path)]


def figures(result, out: Path) -> list[tuple[str, Path]]:
    """Draw the study's figures into ``out``; returns ``[(caption, path), ...]``."""
    trace = getattr(result.validation, "traces", None)
    if trace is None:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    if result.problem.run_kind == "plan":
        return _plans(plt, trace, out)
    return _closed_loop(plt, trace, out)
