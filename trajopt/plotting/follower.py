"""Drawing shared by the follower-guidance reports (Ch 6): the log ξ cost map in the leader's
wake and the leader's true and estimated path relative to the follower."""

from __future__ import annotations

import numpy as np

__all__ = ["draw_cost_map", "draw_leader_paths"]


def draw_cost_map(ax, fig, trace, *, label: str = "log10 ξ, unobservability index (dimensionless)", wing: str = "k-") -> None:
    """Draw ``trace.cost`` (natural log of ξ over ``cost_y`` × ``cost_z``) as log10 ξ with the
    leader's wing (the segment ``y_L ∈ [-1/2, 1/2]`` at ``z_L = 0``, in wingspans)."""
    mesh = ax.pcolormesh(trace.cost_y, trace.cost_z, trace.cost.T / np.log(10.0), shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=label)
    ax.plot([-0.5, 0.5], [0, 0], wing, lw=3, label="follower's wing")
    ax.set_xlabel("y_L, leader's lateral offset (wingspans)")
    ax.set_ylabel("z_L, leader's vertical offset (wingspans)")
    ax.set_aspect("equal")


def draw_leader_paths(ax, history) -> None:
    """Draw the leader's true path (white) and the filter's estimate of it (magenta dashed),
    starting at a square and each ending in a dot; ``history.truth`` and ``history.estimate`` hold ``(y_L, z_L, ...)``."""
    ax.plot(history.truth[:, 0], history.truth[:, 1], "w-", lw=1.6, label="leader (truth)")
    ax.plot(history.estimate[:, 0], history.estimate[:, 1], "m--", lw=1.2, label="estimate")
    ax.plot(*history.truth[0, :2], "ws", mec="k", ms=6, label="start")
    ax.plot(*history.truth[-1, :2], "wo", mec="k", ms=7, label="end (truth)")
    ax.plot(*history.estimate[-1, :2], "mo", mec="k", ms=6, label="end (estimate)")
