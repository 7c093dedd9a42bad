"""The reproduction record of a formation-selection map: the reference's claims of Figs 5.4 and 5.6.

Each claim is read off the scored map (never off the closed loop, which is the design verdict's)
and is stated relative to the vortex core, so that a variant of the shipped file (another
``r_max``, say) is held to the same geometry. The claims apply to one vehicle on circles in a
Rankine vortex (the figures' setting); any other problem has no record.

Fig 5.4 (one radius ``a``, centre distance ``|c0|`` swept):

* ``ξ = ∞`` (μ unobservable) for every ``|c0| < r_max − a``, and finite for every ``|c0|`` more
  than one grid step beyond it;
* the minimum at ``|c0|* ≈ 28 = 0.933 r_max``, within ``MINIMUM_TOLERANCE = 0.07 r_max``
  (2.1 length units at ``r_max = 30``: the map is flat to 3 % between 25 and 28, so a minimum at
  25 — the first local minimum — fails);
* ξ grows for ``|c0| > r_max + a``: every step of the map beyond it increases ξ.

Fig 5.6 (centre distance and radius swept), pattern subsets by geometry
(:func:`~trajopt.problems.formation.problem.pattern_subset`):

* circles strictly inside ``r_max`` (``|c0| + a < r_max``) are unobservable;
* circles crossing ``r_max`` have the lowest median ξ, circles enclosing the ``r_max`` circle the
  next, circles entirely outside the highest;
* the optimum is a small circle centred near ``r_max``: ``||c0|*/r_max − 1| ≤ 0.15`` and
  ``a* ≤ r_max / 3`` (the reference's "small circle centred near r_max").
"""

from __future__ import annotations

import numpy as np

from trajopt.verdict import Claim

__all__ = ["reproduction_claims", "MINIMUM_AT", "MINIMUM_TOLERANCE", "CENTRE_NEAR_R_MAX", "SMALL_RADIUS"]

#: Fig 5.4's minimum, ``|c0|* / r_max`` (28 / 30)
MINIMUM_AT = 28.0 / 30.0
#: allowed ``||c0|*/r_max − MINIMUM_AT|``
MINIMUM_TOLERANCE = 0.07
#: Fig 5.6: allowed ``||c0|*/r_max − 1|`` of the optimum
CENTRE_NEAR_R_MAX = 0.15
#: Fig 5.6: largest ``a* / r_max`` of a "small" optimal circle
SMALL_RADIUS = 1.0 / 3.0


def reproduction_claims(result) -> tuple[Claim, ...]:
    """The claims of Fig 5.4 or Fig 5.6 that the solved map measures (module notes); () otherwise."""
    p, ds = result.problem, result.map
    if (ds is None or p.flow.model != "rankine" or p.formation.family != "circle" or p.vehicles.n != 1
            or p.objective_metric != "unobservability_index" or not result.x):
        return ()
    d, a = ds.center_distance.values, ds.radius.values
    xi = ds[p.objective_metric].values
    r_max = float(p.flow.r_max)
    if d.size > 1 and a.size == 1:
        return _fig_5_4(d, float(a[0]), xi[:, 0], r_max, result.x["center_distance"])
    if d.size > 1 and a.size > 1:
        return _fig_5_6(d, a, xi, r_max, result.x)
    return ()


def _fig_5_4(d: np.ndarray, a: float, xi: np.ndarray, r_max: float, best: float) -> tuple[Claim, ...]:
    edge = r_max - a
    step = float(np.min(np.diff(d)))
    infinite = ~np.isfinite(xi)
    below, beyond = d < edge, d > edge + step + 1e-9
    unobservable = bool(infinite[below].all() and not infinite[beyond].any())
    largest_inf = float(d[infinite].max()) if infinite.any() else float("nan")
    smallest_fin = float(d[~infinite].min()) if (~infinite).any() else float("nan")
    at = best / r_max
    out = d >= r_max + a
    with np.errstate(invalid="ignore", divide="ignore"):
        ratios = xi[out][1:] / xi[out][:-1]
    ratios = np.where(np.isnan(ratios), 1.0, ratios)  # ∞ after ∞ (or 0/0) is a plateau, not growth
    min_ratio = float(ratios.min()) if ratios.size else float("nan")
    return (
        Claim("5.4", f"ξ = ∞ (μ unobservable) for |c0| < r_max − radius = {edge:g}, finite beyond it",
              unobservable, {"largest_infinite": largest_inf, "smallest_finite": smallest_fin},
              f"∞ for every |c0| < {edge:g}, finite for every |c0| > {edge + step:g} (one grid step)"),
        Claim("5.4", "minimum at |c0|* ≈ 28 = 0.933 r_max (|c0|* / r_max)", abs(at - MINIMUM_AT) <= MINIMUM_TOLERANCE,
              at, f"in [{MINIMUM_AT - MINIMUM_TOLERANCE:.3f}, {MINIMUM_AT + MINIMUM_TOLERANCE:.3f}]"),
        Claim("5.4", f"ξ grows for |c0| > r_max + radius = {r_max + a:g} (smallest ratio of neighbouring ξ)",
              bool(np.isfinite(min_ratio) and min_ratio > 1.0), min_ratio, "> 1"),
    )


def _fig_5_6(d: np.ndarray, a: np.ndarray, xi: np.ndarray, r_max: float, x: dict) -> tuple[Claim, ...]:
    from trajopt.problems.formation.problem import pattern_subset

    dd, aa = np.meshgrid(d, a, indexing="ij")
    sub = pattern_subset(dd, aa, r_max)
    strictly_inside = dd + aa < r_max
    finite_inside = int(np.isfinite(xi[strictly_inside]).sum())
    medians = {}
    for name in ("crossing", "enclosing", "outside"):
        v = xi[sub == name]
        v = v[np.isfinite(v)]
        medians[name] = float(np.median(np.log10(v))) if v.size else float("nan")
    ordered = medians["crossing"] < medians["enclosing"] < medians["outside"]
    centre, radius = x["center_distance"] / r_max, x["radius"] / r_max
    return (
        Claim("5.6", "circles entirely inside r_max are unobservable (finite ξ among them)",
              bool(strictly_inside.any() and finite_inside == 0), finite_inside, "0"),
        Claim("5.6", "crossing r_max lowest ξ, enclosing it next, entirely outside worst (median log10 ξ)",
              bool(ordered), medians, "crossing < enclosing < outside"),
        Claim("5.6", "the optimum is a small circle centred near r_max (|c0|* / r_max, radius* / r_max)",
              bool(abs(centre - 1.0) <= CENTRE_NEAR_R_MAX and radius <= SMALL_RADIUS),
              {"center": centre, "radius": radius},
              f"centre in [{1 - CENTRE_NEAR_R_MAX:g}, {1 + CENTRE_NEAR_R_MAX:g}], radius <= {SMALL_RADIUS:.3g}"),
    )
