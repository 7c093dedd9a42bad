"""The verdict of the single-vortex observability map (Fig 7.11), recomputed on rings around the foil.

ξ is recomputed directly (:func:`vortex_observability`, not read from the map) at points a fixed
clearance out along the surface normal, every 5° of polar angle, for each ring of the file:

* ``map_recomputed`` — the map agrees with the direct evaluation at a strided subset of nodes;
* ``grows_away_from_the_foil`` — the median ξ on the far ring over the median on the nearest
  ring, at least ``growth_min`` (the vortex's induced flow decays with distance);
* ``rear_shoulder_lobes`` — on every ring, the mean log10 ξ over the rear shoulders (polar
  angles 30°–60° and 300°–330°) exceeds that over the flanks (75°–105°, 255°–285°);
* ``front_shoulder_lobes`` — on every ring, the mean log10 ξ over the front shoulders
  (120°–150°, 210°–240°) exceeds that over the nose (165°–195°).

The last two are the "symmetric areas of higher unobservability [that] protrude diagonally
toward the front and rear shoulders" of Fig 7.11, each against its neighbouring sector.
"""

from __future__ import annotations

import numpy as np

from trajopt.lateral_line.vortex_observability import vortex_observability
from trajopt.verdict import Validation, Verdict, at_least, at_most, claim_from

__all__ = ["validate_map", "ring_profile", "SECTORS"]

#: polar-angle sectors (degrees, on [0, 360)) compared by the lobe checks
SECTORS = {"rear_shoulders": ((30, 60), (300, 330)), "flanks": ((75, 105), (255, 285)),
           "front_shoulders": ((120, 150), (210, 240)), "nose": ((165, 195),)}


def ring_profile(problem, clearance: float, step_deg: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """``(polar angles, log10 ξ)`` at ``clearance`` cm out along the normal (the cusp ±10° skipped)."""
    ang = np.arange(10.0, 350.0 + 1e-9, step_deg)
    foil = problem.model_foil()
    z = foil.offset_point(ang, clearance)
    v = problem.vortex
    out = vortex_observability(problem.model_line(), problem.flow.U, 0.0, z.real, z.imag, v.gamma, tuple(v.eps),
                               problem.sensors.sigmas(), clearance=min(v.eps[0], clearance / 2))
    return ang, np.log10(out["unobservability_index"])


def _sector_mean(ang: np.ndarray, val: np.ndarray, name: str) -> float:
    m = np.zeros(ang.shape, dtype=bool)
    for lo, hi in SECTORS[name]:
        m |= (ang >= lo) & (ang <= hi)
    return float(np.mean(val[m]))


def validate_map(result) -> Validation:
    p = result.problem
    ds = result.map
    v = p.vortex
    xi_map = np.asarray(ds["unobservability_index"].values)
    xs, ys = np.asarray(ds["x"].values), np.asarray(ds["y"].values)
    ii, jj = np.meshgrid(np.arange(0, xs.size, 7), np.arange(0, ys.size, 5), indexing="ij")
    direct = vortex_observability(p.model_line(), p.flow.U, 0.0, xs[ii.ravel()], ys[jj.ravel()], v.gamma, tuple(v.eps),
                                  p.sensors.sigmas())["unobservability_index"]
    ref = xi_map[ii.ravel(), jj.ravel()]
    fin = np.isfinite(ref) & np.isfinite(direct)
    agree = bool(np.array_equal(np.isfinite(ref), np.isfinite(direct)))
    rel = float(np.max(np.abs(ref[fin] - direct[fin]) / direct[fin])) if fin.any() else float("inf")
    profiles = {c: ring_profile(p, c) for c in (*v.rings, v.far_ring)}
    near = min(v.rings)
    growth = float(10 ** (np.median(profiles[v.far_ring][1]) - np.median(profiles[near][1])))
    rear = min(_sector_mean(*profiles[c], "rear_shoulders") - _sector_mean(*profiles[c], "flanks") for c in v.rings)
    front = min(_sector_mean(*profiles[c], "front_shoulders") - _sector_mean(*profiles[c], "nose") for c in v.rings)
    checks = [
        at_most("map_recomputed", rel if agree else float("inf"), 1e-9, "max relative difference of ξ, map vs direct, strided nodes"),
        at_least("grows_away_from_the_foil", growth, v.growth_min,
                 f"median ξ at {v.far_ring} cm over median ξ at {near} cm from the surface"),
        at_least("rear_shoulder_lobes", rear, 0.0, "min over rings of mean log10 ξ (rear shoulders − flanks)"),
        at_least("front_shoulder_lobes", front, 0.0, "min over rings of mean log10 ξ (front shoulders − nose)"),
    ]
    summary = {"growth": growth, "rear_minus_flanks": rear, "front_minus_nose": front,
               "rings": {str(c): {"polar_deg": a.tolist(), "log10_xi": l.tolist()} for c, (a, l) in profiles.items()},
               "final_state": None, "min_xi_position": result.x}
    claims = (claim_from("7.11", f"ξ grows away from the foil (median ξ at {v.far_ring} cm over {near} cm)", checks[1]),
              claim_from("7.11", "higher-ξ lobes toward the rear shoulders (decades over the flanks)", checks[2]),
              claim_from("7.11", "higher-ξ lobes toward the front shoulders (decades over the nose)", checks[3]))
    return Validation(Verdict(tuple(checks)), summary=summary, traces={"profiles": profiles}, reproduction=claims)
