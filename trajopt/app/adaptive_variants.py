"""Readings of Table 1 and §5.3–5.4, measured: which one reproduces Figs 5.8, 5.9, 5.11 and 5.13?

Each *variant* is a set of problem-file overrides (``--set`` strings) on a *figure*'s problem
file, so every row of the table can be rerun with ``trajopt run <file> --set ...``. For each
variant the script flies ``--missions`` seeded missions (seeds ``algorithm.seed, +1, ...``,
the same seeds for every variant) through :func:`trajopt.parallel.parallel_map` and reports, per
iteration, the mean ± standard deviation over missions of ``|c0|*/r_max`` and
``radius*/r_max`` (Figs 5.9, 5.11, 5.13), and whether χ* settles.

Settling (Fig 5.8: "|c0| reaches a steady-state value ... after four iterations"): a mission
*settles* when each of its last ``k`` choices χ*_{I−k+1}, ..., χ*_I lies within one node of
the candidate grid of its final choice χ*_I in both |c0| and radius (``k = 4`` by default:
iterations 6–9 of nine, i.e. settled by the fifth optimisation at the latest). A variant
*settles* when at least ``fraction`` (default 80 %) of its missions do. The table also gives
the fraction of missions whose last ``k`` choices are identical.

Run as::

    python -m trajopt.app.adaptive_variants --missions 100 --n-jobs 2 --out reports/adaptive_variants

which writes ``variants.md`` (the table) and ``variants.nc`` (every mission's χ* and the
statistics) to ``--out``. The results depend on the seeds only, not on ``--n-jobs``.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from trajopt.problems import load_problem
from trajopt.solvers.mission import mission_summary
from trajopt.adaptive.mission import Mission, MissionSummary
from trajopt.parallel import parallel_map

__all__ = ["FIGURES", "VARIANTS", "variant_problem", "run_variant", "settles", "variant_statistics", "markdown_table",
           "main"]

#: figure -> (problem file, overrides that make it that figure's Monte Carlo)
FIGURES: dict[str, tuple[str, tuple[str, ...]]] = {
    "5.11": ("adaptive_montecarlo", ()),
    "5.9": ("adaptive_montecarlo", ("decision.radius=10.0", "decision.center_distance={start=0.0, stop=80.0, num=81}",
                                    "algorithm.stride=4")),
    "5.13": ("adaptive_strong", ("algorithm.seed=0",)),
}

#: variant -> overrides of the figure's problem file (the Monte Carlo's seeds are left alone)
VARIANTS: dict[str, tuple[str, ...]] = {
    # the three scores that already existed
    "steady": ('algorithm.scoring="steady"',),
    "transient": ('algorithm.scoring="transient"',),
    "steady+transient": ('algorithm.scoring="steady+transient"',),
    # where the vehicles are placed on the candidate circle, and how many are scored
    "steady/phase": ('algorithm.scoring="steady"', 'algorithm.placement="phase"'),
    "steady+transient/phase": ('algorithm.scoring="steady+transient"', 'algorithm.placement="phase"'),
    "steady/single": ('algorithm.scoring="steady"', 'algorithm.pooling="single"'),
    "transient/single": ('algorithm.scoring="transient"', 'algorithm.pooling="single"'),
    # the Gramian's horizon relative to T_opt
    "steady/window=1/3": ('algorithm.scoring="steady"', "observability.window=0.3333333333333333"),
    "transient/window=2": ('algorithm.scoring="transient"', "observability.window=2.0"),
    "transient/window=3": ('algorithm.scoring="transient"', "observability.window=3.0"),
    # the perturbation and the estimate
    "steady/eps-of-truth": ('algorithm.scoring="steady"', 'observability.perturbation_of="truth"'),
    "steady/eps=0.05": ('algorithm.scoring="steady"', "observability.perturbation=0.05"),
    "steady/mean": ('algorithm.scoring="steady"', 'algorithm.estimate="mean"'),
    "transient/mean": ('algorithm.scoring="transient"', 'algorithm.estimate="mean"'),
    # the candidate grid's extent in radius (2..80 instead of 2..40, same spacing)
    "steady/radius<=80": ('algorithm.scoring="steady"', "decision.radius={start=2.0, stop=80.0, num=39}"),
}


def variant_problem(variant: str, figure: str = "5.11", missions: int = 100, seed: int | None = None,
                    extra: Sequence[str] = ()):
    """The problem of one variant of one figure's Monte Carlo.

    Parameters
    ----------
    variant : str
        A key of :data:`VARIANTS`.
    figure : str
        A key of :data:`FIGURES`.
    missions : int
        Missions of the Monte Carlo (seeds ``algorithm.seed`` onwards).
    seed : int, optional
        First seed (default: the file's ``algorithm.seed``).
    extra : sequence of str
        Further ``key.path=value`` overrides, applied last.
    """
    if variant not in VARIANTS:
        raise KeyError(f"unknown variant {variant!r}; known: {', '.join(VARIANTS)}")
    if figure not in FIGURES:
        raise KeyError(f"unknown figure {figure!r}; known: {', '.join(FIGURES)}")
    name, base = FIGURES[figure]
    overrides = [*base, *VARIANTS[variant], f"montecarlo.missions={int(missions)}", *extra]
    if seed is not None:
        overrides.append(f"algorithm.seed={int(seed)}")
    return load_problem(name, overrides)


def run_variant(problem, *, n_jobs: int = 1, cache_dir: str | None = None) -> list[MissionSummary]:
    """Fly the problem's missions (one per seed) and return their summaries in seed order."""
    mission = problem.mission()
    return parallel_map(mission_summary, [(mission, s) for s in problem.seeds()], n_jobs=n_jobs, cache_dir=cache_dir)


def settles(mission: Mission, chi: np.ndarray, last: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Which missions settle: their last ``last`` choices within one grid node of the final one.

    Parameters
    ----------
    mission : Mission
        For the candidate grid's node spacing.
    chi : ndarray, shape (M, I, 2)
        ``(|c0|*, radius*)`` per mission and iteration.
    last : int
        ``k``, the number of final iterations that must agree (``1 <= k <= I``).

    Returns
    -------
    (within_one_node, identical) : bool arrays of shape (M,).
    """
    chi = np.asarray(chi, dtype=float)
    if not 1 <= last <= chi.shape[1]:
        raise ValueError(f"last must be in [1, {chi.shape[1]}], got {last}")
    c = mission.candidates
    step = np.array([np.diff(c.center_distances).max(initial=0.0), np.diff(c.radii).max(initial=0.0)])
    tail = chi[:, -last:, :]
    gap = np.abs(tail - chi[:, -1:, :])
    within = np.all(gap <= step * (1 + 1e-9) + 1e-12, axis=(1, 2))
    identical = np.all(gap <= 1e-12, axis=(1, 2))
    return within, identical


def variant_statistics(mission: Mission, runs: Sequence[MissionSummary], *, last: int = 4) -> xr.Dataset:
    """Per-iteration statistics of one variant's missions.

    Returns
    -------
    xarray.Dataset
        ``chi`` (mission, iteration, quantity) normalised by the true ``r_max``; ``mean`` and
        ``std`` (iteration, quantity) over missions; ``settled`` and ``identical`` (mission) from
        :func:`settles`; ``final_error_cells`` (mission, parameter) of the final MAP estimate.
    """
    chi = np.stack([r.chi for r in runs]) / mission.truth.r_max
    within, identical = settles(mission, chi * mission.truth.r_max, last)
    cells = np.array([np.diff(a).mean() for a in mission.estimator.grid.axes])
    err = np.abs(np.stack([r.estimates[-1] for r in runs]) - np.asarray(mission.truth.params)) / cells
    coords = {"mission": [r.seed for r in runs], "iteration": np.arange(1, chi.shape[1] + 1),
              "quantity": ["center_distance_over_r_max", "radius_over_r_max"], "parameter": list(mission.estimator.grid.names)}
    return xr.Dataset(
        {"chi": (("mission", "iteration", "quantity"), chi),
         "mean": (("iteration", "quantity"), chi.mean(axis=0)),
         "std": (("iteration", "quantity"), chi.std(axis=0)),
         "settled": (("mission",), within), "identical": (("mission",), identical),
         "final_error_cells": (("mission", "parameter"), err),
         "seconds": (("mission",), np.array([r.seconds for r in runs]))},
        coords=coords, attrs={"settle_last": last})


def markdown_table(stats: dict[str, xr.Dataset], *, fraction: float = 0.8, command: str = "") -> str:
    """The per-iteration mean ± std table of every variant, with its settling verdict."""
    first = next(iter(stats.values()))
    iters = [int(i) for i in first.iteration]
    k = int(first.attrs["settle_last"])
    head = ["variant", "quantity", *[f"it {i}" for i in iters], f"settled (last {k}, ±1 node)", "identical", "settles?"]
    lines = [f"Command: `{command}`" if command else "", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, ds in stats.items():
        frac = float(ds['settled'].mean())
        for q, label in (("center_distance_over_r_max", "\\|c0\\|*/r_max"), ("radius_over_r_max", "radius*/r_max")):
            m, s = ds["mean"].sel(quantity=q).values, ds["std"].sel(quantity=q).values
            cells = [f"{a:.2f} ± {b:.2f}" for a, b in zip(m, s)]
            tail = ([f"{100 * frac:.0f} %", f"{100 * float(ds['identical'].mean()):.0f} %",
                     "yes" if frac >= fraction else "no"] if q.startswith("center") else ["", "", ""])
            lines.append("| " + " | ".join([f"{name} ({ds.sizes['mission']})" if q.startswith("center") else "", label,
                                             *cells, *tail]) + " |")
    lines.append("")
    lines.append(f"A mission settles when its last {k} choices are within one candidate-grid node of its final "
                 f"choice in both |c0| and radius; a variant settles when >= {100 * fraction:.0f} % of its missions do.")
    return "\n".join(lines).lstrip("\n") + "\n"


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trajopt.app.adaptive_variants", description=__doc__.split("\n")[0])
    parser.add_argument("--missions", type=int, default=100)
    parser.add_argument("--n-jobs", type=int, default=1)
    parser.add_argument("--out", default="reports/adaptive_variants")
    parser.add_argument("--figure", default="5.11", choices=list(FIGURES))
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), metavar="VARIANT",
                        help=f"any of: {', '.join(VARIANTS)}")
    parser.add_argument("--seed", type=int, default=None, help="first seed (default: the file's algorithm.seed)")
    parser.add_argument("--settle-last", type=int, default=4)
    parser.add_argument("--settle-fraction", type=float, default=0.8)
    parser.add_argument("--cache-dir", default="", help="resume cache (empty: none)")
    parser.add_argument("--set", dest="extra", action="append", default=[], metavar="KEY=VALUE",
                        help="further overrides applied to every variant")
    args = parser.parse_args(argv)
    unknown = [v for v in args.variants if v not in VARIANTS]
    if unknown:
        parser.error(f"unknown variant(s) {', '.join(unknown)}; known: {', '.join(VARIANTS)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stats: dict[str, xr.Dataset] = {}
    for name in args.variants:
        problem = variant_problem(name, args.figure, args.missions, args.seed, args.extra)
        t0 = time.perf_counter()
        cache = str(Path(args.cache_dir) / name.replace("/", "_")) if args.cache_dir else None
        runs = run_variant(problem, n_jobs=args.n_jobs, cache_dir=cache)
        stats[name] = variant_statistics(problem.mission(), runs, last=args.settle_last)
        ds = stats[name]
        print(f"{name}: {len(runs)} missions in {time.perf_counter() - t0:.0f} s; final |c0|/r_max "
              f"{float(ds['mean'][-1, 0]):.2f} ± {float(ds['std'][-1, 0]):.2f}, radius/r_max "
              f"{float(ds['mean'][-1, 1]):.2f} ± {float(ds['std'][-1, 1]):.2f}; settled {100 * float(ds['settled'].mean()):.0f} %",
              flush=True)
    command = " ".join(["python -m trajopt.app.adaptive_variants", *sys.argv[1:]]) if argv is None else \
        " ".join(["python -m trajopt.app.adaptive_variants", *argv])
    text = f"# Readings of Table 1, Fig {args.figure}\n\n" + markdown_table(stats, fraction=args.settle_fraction,
                                                                               command=command)
    (out / "variants.md").write_text(text)
    combined = xr.concat([ds.expand_dims(variant=[name]) for name, ds in stats.items()], dim="variant",
                         data_vars="all", coords="minimal", join="outer")
    combined.attrs.update(figure=args.figure, command=command, settle_fraction=args.settle_fraction)
    combined.to_netcdf(out / "variants.nc")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
