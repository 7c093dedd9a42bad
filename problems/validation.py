"""Closed-loop validation of solved designs and the study-specific report figures.

Every optimiser result is re-simulated: the chosen formation is flown by the batched numpy
model (independent of the compiled kernel that scored it), its Gramian recomputed, and the
trajectory summarised (formation error, control effort, simulation status).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from solvers.result import Result

__all__ = ["validate", "figures_for", "fly_formation"]


def fly_formation(problem, center_distance: float, radius: float, *, store_every: int = 5):
    """Simulate the formation ``(center_distance, radius)`` of a formation-selection problem.

    Returns
    -------
    (sim, steering, model) : the :class:`trajopt.simulate.Simulation` (states stored every
        ``store_every`` steps), the steering law and the closed-loop model.
    """
    from trajopt.control import CircleFormation
    from trajopt.formations import start_on_circle
    from trajopt.simulate import integrate
    from trajopt.vehicles import PlanarParticles

    flow = problem.flow.build()
    c0 = center_distance * np.exp(1j * np.deg2rad(problem.formation.center_azimuth))
    r0, h0, _ = start_on_circle(flow, c0, radius, problem.vehicles.n, problem.formation.sign)
    law = dict(distance=center_distance) if problem.steering.law == "distance" else dict(center=c0)
    steer = CircleFormation(radius=radius, direction=problem.formation.sign, gain=problem.steering.gain,
                            nu_max=problem.steering.nu_max, **law)
    model = PlanarParticles(flow, steer, u_max=problem.vehicles.u_max)
    sim = integrate(model.rhs, (r0, h0), problem.observability.horizon, problem.simulation.dt,
                    monitor=model.monitor, store=True, store_every=store_every)
    return sim, steer, model


def pattern_subset_summary(result: Result) -> dict | None:
    """Candidates, unobservable count and median log10 objective per pattern subset (Fig 5.5)."""
    from problems.formation_selection import pattern_subset

    p, ds = result.problem, result.map
    if ds is None or p.flow.model != "rankine" or not all(ds.sizes[k] > 1 for k in ("center_distance", "radius")):
        return None
    sub = pattern_subset(*np.meshgrid(ds.center_distance.values, ds.radius.values, indexing="ij"), p.flow.r_max)
    obj = ds[p.objective_metric].values
    summary = {}
    for name in ("inside", "crossing", "enclosing", "outside"):
        sel = sub == name
        if sel.any():
            v = obj[sel]
            fin = v[np.isfinite(v)]
            summary[name] = {"candidates": int(sel.sum()), "unobservable": int((~np.isfinite(v)).sum()),
                             "median_log10": float(np.median(np.log10(fin))) if fin.size else None}
    return summary


def _validate_formation(result: Result) -> dict:
    from trajopt.gramian import metric
    from trajopt.vehicles import course_speed

    p = result.problem
    d, a = result.x["center_distance"], result.x["radius"]
    sim, steer, model = fly_formation(p, d, a)
    r, th = sim.states
    f = p.flow.build().velocity(r)
    e, s = course_speed(th, f)
    c = steer.centers(r, e)
    if p.steering.law == "distance":
        err = np.abs(np.abs(c) - d)
    else:
        err = np.abs(c - d * np.exp(1j * np.deg2rad(p.formation.center_azimuth)))
    w, status = p.gramians(np.array([d]), np.array([a]), engine="numpy")
    recomputed = float(metric(w, p.observability.metric, p.observability.rtol)[0])
    rel = abs(recomputed - result.objective) / abs(result.objective) if np.isfinite(result.objective) and result.objective else 0.0
    # control effort: the turn rate actually commanded, from the stored headings
    dth = np.diff(np.unwrap(th, axis=0), axis=0) / (sim.t[1] - sim.t[0])
    out = {}
    subsets = pattern_subset_summary(result)
    if subsets is not None:
        out["pattern_subsets"] = subsets
    out["validation"] = {
        "engine": "numpy (independent of the compiled scoring kernel)",
        "status": "ok" if int(sim.status.max()) == 0 else f"flagged ({int(sim.status.max())})",
        "objective_recomputed": recomputed,
        "objective_relative_difference": rel,
        "max_formation_error": float(err.max()),
        "final_formation_error": float(err[-1].max()),
        "mean_turn_rate_squared": float(np.mean(dth**2)),
    }
    return out


#: study -> "module:function" of its validation and of its figure writer (other studies' modules)
_VALIDATORS = {"sensor_placement": "problems.sensor_report:validate",
               "adaptive_sampling": "problems.adaptive_report:validate"}
_FIGURES = {"sensor_placement": "problems.sensor_report:figures",
            "adaptive_sampling": "problems.adaptive_report:figures"}


def _load(path: str):
    import importlib

    mod, fn = path.split(":")
    return getattr(importlib.import_module(mod), fn)


def validate(result: Result) -> Result:
    """Re-simulate a solved design in closed loop and attach the summary under ``validation``."""
    study = getattr(result.problem, "study", None)
    if study == "formation_selection":
        extra = dict(result.extra)
        extra.update(_validate_formation(result))
        return dataclasses.replace(result, extra=extra)
    if study in _VALIDATORS:
        return _load(_VALIDATORS[study])(result)
    return result


def _formation_figures(result: Result, out: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from trajopt.report.figures import plot_map

    figs = []
    p = result.problem
    r_max = p.flow.r_max if p.flow.model == "rankine" else None
    if result.map is not None and r_max is not None:
        ds = result.map
        varying = [k for k in ("center_distance", "radius") if ds.sizes[k] > 1]
        if len(varying) == 2:
            def overlay(ax, dims):
                d = np.linspace(0, float(ds.center_distance.max()), 200)
                for line, lab in ((r_max - d, "d + a = r_max"), (d + r_max, "a − d = r_max"), (d - r_max, "d − a = r_max")):
                    ax.plot(d, line, "w--", lw=0.8)
                ax.set_ylim(float(ds.radius.min()), float(ds.radius.max()))
                ax.text(0.02, 0.02, "dashed: pattern-subset boundaries", color="w", transform=ax.transAxes, fontsize=7)
            path = plot_map(ds, p.objective_metric, out / "map_with_subsets.png", best=result.x,
                            title="pattern subsets: inside / crossing / enclosing / outside r_max", overlays=overlay)
            figs.append(("map with pattern-subset boundaries", path))
    if result.x:
        sim, steer, model = fly_formation(p, result.x["center_distance"], result.x["radius"])
        fig, ax = plt.subplots(figsize=(5, 5), dpi=110)
        r = sim.states[0]
        for k in range(r.shape[2]):
            ax.plot(r[:, 0, k].real, r[:, 0, k].imag, lw=1)
        if r_max is not None:
            t = np.linspace(0, 2 * np.pi, 300)
            ax.plot(r_max * np.cos(t), r_max * np.sin(t), "k--", lw=0.8, label="r_max")
        ax.plot(0, 0, "k+")
        ax.set_aspect("equal")
        ax.set_title(f"best formation: |c0| = {result.x['center_distance']:g}, radius = {result.x['radius']:g}", fontsize=9)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "trajectory.png")
        plt.close(fig)
        figs.append(("closed-loop trajectory of the best formation", out / "trajectory.png"))
    return figs


def figures_for(problem):
    """The study-specific figure writer for ``problem`` (or None)."""
    study = getattr(problem, "study", None)
    if study == "formation_selection":
        return _formation_figures
    if study in _FIGURES:
        return _load(_FIGURES[study])
    return None
