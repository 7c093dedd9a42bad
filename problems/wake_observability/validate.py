"""Verdict on a wake observability map (Fig 6.2), by recomputation along independent paths.

The map comes from the compiled single-vortex response table with closed-form 3 × 3
eigenproblems (:func:`trajopt.wake.observability.observability_map`). The verdict holds it to:

* ``loop_baseline`` — ξ and the condition number at a strided sample of the candidates
  (``validation.loop_samples`` per axis), recomputed by the loop baseline (a Python loop, six
  fresh dense lifting-line solves per position, SVD-based metrics), within ``loop_rtol``
  (1e-6: the two differ by round-off in an ill-conditioned 3 × 3 problem, condition numbers up
  to ~1e12, where the closed-form eigenvalues track an SVD to about 1e-8);
* ``least_observable_agrees`` — the baseline names the same least observable state at every
  sampled position;
* ``symmetry_z`` — ξ(y_L, −z_L) = ξ(y_L, z_L) (ΔC_p is even in z_L and the sign output odd,
  so the Gramian is the same), the mirrored positions scored afresh, within ``symmetry_rtol``;
* ``growth_with_distance`` — the median of log10 ξ on the ring |r| = 2 wingspans (720 points,
  scored per point, not from the map) minus its median over the disc |r| <= 0.1 lies within
  ``growth_orders``: targets.md reads "roughly 7 orders of magnitude" off the colour map of
  Fig 6.2, whose Γ_L and ε are not stated, so ±1.5 orders is the stated tolerance (measured:
  6.1 for Γ_L = 1, 6.7 for Γ_L = 0.05);
* ``least_observable_state`` — the fraction of the map on which the least observable state is
  one of ``validation.least_observable`` is at least ``least_observable_fraction`` (targets.md:
  Γ_L over most of the map for Γ_L ≈ 1, the positions for Γ_L ≈ 0.05);
* ``finite`` — no NaN in the map.

Reproduction records: the growth, the symmetry and the least observable state as checked above,
and "high-ξ pockets run diagonally out from the follower's wing tips" — on the rings |r| = 1
and 1.5 wingspans (360 points each, scored afresh), the median log10 ξ over the four diagonal
sectors (45° ± 15° in each quadrant) exceeds the median over the four axis sectors (±15° about
the y_L and z_L axes) by more than ``POCKET_ORDERS`` = 0.25 orders on both rings (a quarter
order: the resolution of reading a colour map). A ξ that depends on |r| alone gives 0, pockets
along the axes a negative excess. Measured: 0.96 and 0.65 orders at Γ_L = 1, 0.89 and 0.39 at
Γ_L = 0.05.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trajopt.flows.lifting_line import STATE_NAMES
from trajopt.verdict import Claim, Validation, Verdict, at_least, at_most, claim_from, holds
from trajopt.wake.observability import observability_map_loop

__all__ = ["validate", "WakeMapTrace", "RING_POINTS", "sample_indices", "relative_differences", "diagonal_excess",
           "POCKET_RINGS", "POCKET_ORDERS"]

#: Points on the ring |r| = 2 wingspans for the growth check.
RING_POINTS = 720
_DISC_RADIUS = 0.1
_RING_RADIUS = 2.0
#: rings (wingspans) on which the diagonal pockets are measured, and the excess they need (orders)
POCKET_RINGS = (1.0, 1.5)
POCKET_ORDERS = 0.25
_SECTOR_DEG = 15.0


@dataclass(frozen=True)
class WakeMapTrace:
    """What the Fig 6.2 figures and a reader can check: the sampled positions and ring values."""

    sample_y: np.ndarray
    sample_z: np.ndarray
    loop_xi: np.ndarray
    ring_angles: np.ndarray
    ring_log10_xi: np.ndarray
    disc_log10_xi: np.ndarray


def sample_indices(n: int, k: int) -> np.ndarray:
    """``min(n, k)`` indices spread evenly over ``0 .. n−1`` (ends included)."""
    return np.unique(np.round(np.linspace(0, n - 1, min(n, k))).astype(int))


def relative_differences(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Elementwise ``|a − b| / max(|a|, |b|)``; 0 where both are equal (both infinite included)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    same = a == b
    with np.errstate(invalid="ignore"):
        scale = np.maximum(np.abs(a), np.abs(b))
        out = np.abs(a - b) / np.where(scale > 0, scale, 1.0)
    return np.where(same, 0.0, np.where(np.isfinite(a) & np.isfinite(b), out, np.inf))


def _disc_points() -> tuple[np.ndarray, np.ndarray]:
    """A polar sample of the disc |r| <= 0.1 (radii 0.02 .. 0.1, 36 angles each, and the origin)."""
    rr, th = np.meshgrid(np.linspace(0.02, _DISC_RADIUS, 5), np.linspace(0, 2 * np.pi, 37)[:-1], indexing="ij")
    return np.append(rr * np.cos(th), 0.0), np.append(rr * np.sin(th), 0.0)


def diagonal_excess(angles: np.ndarray, log10_xi: np.ndarray) -> float:
    """Median log10 ξ over the diagonal sectors minus the median over the axis sectors (module notes).

    Parameters
    ----------
    angles : ndarray
        Polar angles of the ring's points, radians from the +y_L axis.
    log10_xi : ndarray
        log10 ξ at those points.
    """
    deg = np.rad2deg(np.asarray(angles, dtype=float)) % 90.0
    lx = np.asarray(log10_xi, dtype=float)
    diagonal = np.abs(deg - 45.0) < _SECTOR_DEG
    axis = (deg < _SECTOR_DEG) | (deg > 90.0 - _SECTOR_DEG)
    return float(np.median(lx[diagonal]) - np.median(lx[axis]))


def validate(result) -> Validation:
    """Recompute the map at samples by independent paths and return the verdict (module notes)."""
    p = result.problem
    v = p.validation
    ds = result.map
    line = p.model.line()
    obs = p.observability
    y, z = ds.y_L.values, ds.z_L.values
    xi = np.asarray(ds.unobservability_index.values, dtype=float)
    cond = np.asarray(ds.condition_number.values, dtype=float)
    los = np.asarray(ds.least_observable_state.values, dtype=float)

    iy, iz = sample_indices(y.size, v.loop_samples), sample_indices(z.size, v.loop_samples)
    loop = observability_map_loop(line, y_l=y[iy], z_l=z[iz], gamma_l=obs.gamma_l, eps=obs.eps, noise_std=obs.noise_std,
                                  sign_noise_std=obs.sign_noise_std, sign_sensor=obs.sign_sensor, rtol=obs.rtol)
    sub = np.ix_(iy, iz)
    loop_rel = max(float(relative_differences(xi[sub], loop.unobservability_index.values).max()),
                   float(relative_differences(cond[sub], loop.condition_number.values).max()))
    agree = float(np.mean(los[sub] == loop.least_observable_state.values))

    yy, zz = np.meshgrid(y, z, indexing="ij")
    mirrored, _ = p.evaluate({"y_L": yy.ravel(), "z_L": -zz.ravel()})
    sym = float(relative_differences(xi.ravel(), mirrored["unobservability_index"]).max())

    th = np.linspace(0.0, 2 * np.pi, RING_POINTS + 1)[:-1]
    ring = obs.at_points(line, _RING_RADIUS * np.cos(th), _RING_RADIUS * np.sin(th))["unobservability_index"]
    disc = obs.at_points(line, *_disc_points())["unobservability_index"]
    with np.errstate(divide="ignore"):
        ring_log, disc_log = np.log10(ring), np.log10(disc)
    growth = float(np.median(ring_log) - np.median(disc_log))

    pocket_th = np.linspace(0.0, 2 * np.pi, 361)[:-1]
    excess = []
    for radius in POCKET_RINGS:
        ring_xi = obs.at_points(line, radius * np.cos(pocket_th), radius * np.sin(pocket_th))["unobservability_index"]
        with np.errstate(divide="ignore"):
            excess.append(diagonal_excess(pocket_th, np.log10(ring_xi)))

    wanted = [STATE_NAMES.index(s) for s in v.least_observable]
    fraction = float(np.mean(np.isin(los, wanted)))
    lo, hi = v.growth_orders
    names = " or ".join(v.least_observable)
    checks = (
        at_most("loop_baseline", loop_rel, v.loop_rtol,
                f"largest relative difference of xi and condition number at {iy.size} x {iz.size} sampled positions, "
                "loop baseline against the table map"),
        at_least("least_observable_agrees", agree, 1.0, "fraction of sampled positions where the loop baseline names "
                 "the same least observable state"),
        at_most("symmetry_z", sym, v.symmetry_rtol, "largest |xi(y, z) - xi(y, -z)| / xi over the map, mirrored "
                "positions scored afresh"),
        at_least("growth_with_distance", growth, lo, f"orders of magnitude of xi from |r| <= {_DISC_RADIUS:g} to "
                 f"|r| = {_RING_RADIUS:g} (medians); targets.md: roughly 7"),
        at_most("growth_not_overstated", growth, hi, "the same growth, upper end of the stated tolerance"),
        at_least("least_observable_state", fraction, v.least_observable_fraction,
                 f"fraction of the map where {names} is the least observable state"),
        holds("finite", bool(not np.any(np.isnan(xi)) and not np.any(np.isnan(cond))), "no NaN in the map"),
    )
    counts = {s: float(np.mean(los == i)) for i, s in enumerate(STATE_NAMES)}
    summary = {
        "loop_baseline_max_relative_difference": loop_rel,
        "loop_sample_positions": int(iy.size * iz.size),
        "symmetry_max_relative_difference": sym,
        "log10_xi_disc_median": float(np.median(disc_log)),
        "log10_xi_ring_median": float(np.median(ring_log)),
        "growth_orders": growth,
        "least_observable_fractions": counts,
        "diagonal_excess_orders": dict(zip((f"{r:g}" for r in POCKET_RINGS), excess)),
        "log10_xi_range": [float(np.log10(np.nanmin(xi))), float(np.log10(np.nanmax(xi[np.isfinite(xi)])))],
    }
    trace = WakeMapTrace(y[iy], z[iz], loop.unobservability_index.values, th, ring_log, disc_log)
    claims = (Claim("6.2", "ξ grows with distance, roughly 7 orders of magnitude 2 wingspans out (orders, medians)",
                    bool(checks[3].passed and checks[4].passed), growth, f"in [{lo:g}, {hi:g}]"),
              claim_from("6.2", "symmetric (largest relative |ξ(y, z) − ξ(y, −z)|)", checks[2]),
              claim_from("6.2", f"{names} is the least observable state over most of the map (fraction)", checks[5]),
              Claim("6.2", "high-ξ pockets run diagonally out from the wing tips (median log10 ξ of the diagonal sectors "
                           "minus the axis sectors' on rings |r| = " + ", ".join(f"{r:g}" for r in POCKET_RINGS) + ", orders)",
                    bool(all(np.isfinite(e) and e > POCKET_ORDERS for e in excess)),
                    dict(zip((f"r={r:g}" for r in POCKET_RINGS), excess)), f"> {POCKET_ORDERS:g} on every ring"))
    return Validation(Verdict(checks), summary, trace, claims)
