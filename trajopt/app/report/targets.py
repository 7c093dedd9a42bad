"""The reference's figure targets, and which figures a problem file reproduces.

A problem file is a **reproduction** when its opening comment starts with ``Fig`` or ``Figs``
followed by the figure numbers, e.g. ``# Fig 5.4: ...``, ``# Figs 7.5–7.6: ...`` or
``# Fig 6.4(d-f) (§6.5.1): ...`` (the same first line ``trajopt list`` prints). Files that
answer another question (``# Comparison (§6.5.2): ...``) are not.

The targets are read from a ``targets.md`` of the reference (one markdown table per chapter,
``| figure | setting | what must hold |``); :data:`BUILTIN` holds the reference's rows so
the report needs no file beside the package.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Target", "parse_targets", "load_targets", "figures_of", "expand_figures", "targets_for", "BUILTIN"]

_NUMBER = re.compile(r"(\d+)\.(\d+)")
_RANGE = re.compile(r"(\d+)\.(\d+)\s*[–-]\s*(?:(\d+)\.)?(\d+)")
_OPENING = re.compile(r"^#\s*Figs?\.?\s+(\d+\.\d+[^:§]*)")


@dataclass(frozen=True)
class Target:
    """One row of the reference's targets.

    Attributes
    ----------
    figure : str
        The row's figure label as written, e.g. ``"5.10–5.11"``.
    setting : str
    must_hold : str
        What a faithful reproduction shows.
    """

    figure: str
    setting: str
    must_hold: str


def expand_figures(text: str) -> list[str]:
    """Figure numbers named in ``text``, ranges expanded: ``"5.10–5.11"`` → ``["5.10", "5.11"]``,
    ``"5.9/5.11"`` → ``["5.9", "5.11"]``."""
    out: list[str] = []
    pos = 0
    while pos < len(text):
        rng = _RANGE.match(text, pos)
        if rng and (rng.group(3) is None or rng.group(3) == rng.group(1)):
            chapter, lo, hi = rng.group(1), int(rng.group(2)), int(rng.group(4))
            out.extend(f"{chapter}.{k}" for k in range(lo, max(lo, hi) + 1))
            pos = rng.end()
            continue
        num = _NUMBER.match(text, pos)
        if num:
            out.append(num.group(0))
            pos = num.end()
            continue
        pos += 1
    return list(dict.fromkeys(out))


def parse_targets(text: str) -> list[Target]:
    """The table rows of a ``targets.md`` whose first cell names a figure."""
    rows = []
    for line in text.splitlines():
        line = line.strip()
        if not (line.startswith("| ") and line.endswith(" |")):
            continue
        # cells are split on " | " only: a cell may hold |c0| (a modulus) but never a spaced pipe
        cells = [c.strip() for c in line[2:-2].split(" | ")]
        if len(cells) < 3 or not _NUMBER.match(cells[0]):
            continue
        rows.append(Target(cells[0], " | ".join(cells[1:-1]), cells[-1]))
    return rows


def load_targets(path: str | Path | None = None) -> list[Target]:
    """Targets from a ``targets.md`` file, or :data:`BUILTIN` when ``path`` is None.

    Raises
    ------
    trajopt.errors.ProblemValueError
        Field ``--targets``: the file is missing, unreadable or has no target rows.
    """
    if path is None:
        return list(BUILTIN)
    from trajopt.errors import ProblemValueError

    try:
        rows = parse_targets(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ProblemValueError("--targets", f"cannot read {path}: {exc}") from None
    if not rows:
        raise ProblemValueError("--targets", f"{path} has no '| figure | setting | what must hold |' rows")
    return rows


def figures_of(path: str | Path) -> list[str]:
    """The figures a problem file reproduces (from its opening comment); empty when it is not a reproduction."""
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            first = fh.readline()
    except OSError:
        return []
    m = _OPENING.match(first.strip())
    if not m:
        return []
    return expand_figures(m.group(1))


def targets_for(figures: list[str], targets: list[Target]) -> list[Target]:
    """The target rows that cover any of ``figures``, in table order."""
    wanted = set(figures)
    return [t for t in targets if wanted & set(expand_figures(t.figure))]


BUILTIN: tuple[Target, ...] = (
    Target('3.4',
           'random field: exponential spatial correlation, scale 0.5 % of the domain, rescaled so max speed = 1.4; uniform ψ ∈ (0,1); Rankine r_max = 30, v_max = 1.5, μ = 0.6',
           'shaded strong-flow region |f| ≥ 1 as drawn'),
    Target('3.6',
           'circle radius 20 and quadrifolium lobe 20; random strong field; Rankine v_max = 1.2',
           'feasible centres (Theorem 1) lie near the origin in the Rankine vortex'),
    Target('3.7',
           'spirograph, non-dimensional Ω̂ = 2πΩ r_max / v_max, ĉ0 = c0/r_max, ω̂0 = ω0 r_max; (a) radius 2/3, (b) |ĉ0| = 1',
           'feasibility map of Theorem 2'),
    Target('3.9',
           'n = 10, u_max = π/2; (a) circle radius 20, K = 0.1, c0 = −40+30i, random strong field; (b) quadrifolium a = 20, c0 = −50+50i; (c) Rankine r_max = 30, v_max = 1.2, μ = 0.8, c0 = 0, radius r_max; (d) quadrifolium a = 20, c0 = 0',
           'all centres c_k converge to c0'),
    Target('3.10',
           '(a) circle radius 20, |c0| = 50, K = 0.1, three informed vehicles; (b,c) spirograph Ω = 0.0125, radius 40, |c0| = 30 (Ω̂ = 1.57, ω̂0⁻¹ = 4/3, |ĉ0| = 1), n = 10',
           '(a) centres converge to one point at distance 50, azimuth free; (b,c) circle in the rotating frame = spirograph in the inertial frame'),
    Target('4.3',
           'log shear (4.4), W_ref = 25.7 m/s, h0 = 12, h_ref = 1 km, v0 = 25.7 m/s; (a) straight s0 = 30 m/s, γ0 = 7π/4 feasible; (c) circle radius 20.1 km, s_d = 1.66 v0, centre r_max/3, Rankine r_max = 20.1 km, μ = 0.6',
           'feasibility maps of Theorem 5'),
    Target('4.4',
           'n = 6, K_sp = K_γ = K_λ = 0.1, uniform ψ = 1, γ0 = π/4, s0 = 1.4 v0, v0,k drawn from [25, 28] m/s',
           'speeds reach consensus s0 with different steady altitudes'),
    Target('4.5',
           'n = 6, c0 = 6.7 km, K_γ = 1e−4, K_sp = 1, K_λ = 1.5, three informed vehicles, Aerosonde-like model (4.1)',
           'equally spaced (splay) circular formation at constant horizontal speed'),
    Target('4.6',
           'Ω = (W_ref 25.7 m/s, h0 12, r_max 20.1 km, μ 0.6), flow noise σ = 2 m/s horizontal, 1 m/s vertical, measurements every 3 min, 4-D grid Bayes from a uniform prior',
           'splay formation reached; estimates converge to truth'),
    Target('5.4',
           'single vehicle starting on its circle; radius 10; Rankine Ω = (r_max 30, v_max 0.6, μ 0.8); Gramian perturbations 20 % of each nominal',
           'ξ = ∞ (σ_min = 0: μ unobservable) for |c0| < 20 = r_max − radius; minimum at |c0|* ≈ 28; ξ grows for |c0| > 40'),
    Target('5.6',
           'χ = (|c0|, radius), normalised by r_max',
           'pattern subsets by geometry: circles crossing r_max have the lowest ξ; circles enclosing the r_max circle next; circles entirely outside worse; circles entirely inside unobservable (ξ = ∞). The text labels these PS2, PS4, PS3, PS1 in one place and swaps PS3/PS4 in another — follow the geometry. Optimum: a small circle centred near r_max'),
    Target('5.8',
           'adaptive algorithm (Table 1), n = 5, radius fixed 10, mission 1350, T_opt = 150 (nine optimisations), prior uniform r_max ∈ [0, 100], v_max ∈ [0, 1], μ ∈ [0, 1], random initial estimate',
           '|c0| settles at ≈ 0.9 r_max after about four iterations; posterior concentrates on the truth'),
    Target('5.9',
           '400 missions as 5.8, random initial positions',
           'mean optimal |c0| → r_max, spread shrinks with iteration'),
    Target('5.10–5.11',
           'as 5.8 but χ = (|c0|, radius) both free; 400 missions',
           '|c0| → r_max and radius → r_max, radius biased below r_max. Measured on the shipped code (16 seeded missions each, mean ± std over missions of |c0|*/r_max and radius*/r_max): steady score → 0.93 ± 0.00 and 0.27 ± 0.00 from iteration 3; transient score → |c0| 0.6–1.6 ± 0.4–1.0 and radius 0.36–0.71 ± 0.4 at every iteration. Neither matches the reference yet'),
    Target('5.12–5.13',
           'strong flow v_max = 1.2; candidates infeasible under the estimated flow are excluded',
           'mean centre tends to r_max; radii larger than in moderate flow; < 5 % of iterations infeasible under the true flow; many iterations choose χ = (0, r_max)'),
    Target('6.2',
           "stationary leader over the (y_L, z_L) plane; the text does not give the nominal Γ_L or the perturbation sizes — state them in the problem file. Which state is least observable depends on Γ_L's scale: with Γ_L ≈ 1 (units of wingspan × cruise speed) Γ_L is least observable over most of the map, with a physically sized Γ_L ≈ 0.05 the positions are",
           "ξ grows with distance, roughly 7 orders of magnitude larger 2 wingspans out than at the origin; symmetric; high-ξ pockets run diagonally out from the follower's wing tips; Γ_L is the least observable state over most of the map"),
    Target('6.3',
           'receding horizon, cost κ log ξ + uᵀRu, R = I, κ ∈ {0, 0.1, 0.3, 0.8}, r0 = (1.7, −1.7), r_des = (−1.7, −1.7) wingspans, |V_y| ≤ 0.7 wingspans/s',
           'V_y at its bound throughout; larger κ bends the path toward observable regions; (c) the fast-marching path between the same points descends ∇J'),
    Target('6.4',
           'formation flight r_des = (π/4, 0) wingspans, r0 = (−0.8, 1.4), T = 15 s, T_f = 5 s, T_e = 1 s, κ = 2, ΔC_p noise 1e−5, filter at 5 Hz',
           'both guidance laws reach r_des with the estimate; the level-set path deviates less'),
    Target('6.5',
           'aerial refuelling r_des = (0, 0), same r0',
           "the level-set law's filter converges about twice as fast as the receding-horizon law's; (y_L, z_L) estimates unaffected by slow Γ_L convergence"),
    Target('7.1',
           'Joukowski foil (R, ξ0) = (4.35, −1.5) cm, c0 = R − |ξ0| = 2.85 cm; U = 0.2 m/s, α = 10°; Kutta condition Γ = −4πRU sin α',
           'streamlines; stagnation at the trailing edge'),
    Target('7.3–7.4',
           'one sensor protruding 1 cm, polar angle in [π/6, 11π/6], Ω = (U 0.15 m/s, α 10°)',
           'W(1,1) (speed) is largest at the point of maximum flow speed; W(2,2), ξ, trace, det and trace of the inverse peak at or near the nose (180°); over U ∈ [0.01, 0.6], α ∈ [−15°, 15°] the speed-optimal angle follows the maximum-speed point and the others stay within ±5° of the nose'),
    Target('7.5',
           'N_f = 9: eight sensors placed symmetrically at the angles optimal for α in 15°/N_f steps, one at the nose; ξ0 ∈ {−0.75, −1.5, −2.25} cm',
           'configuration drawings'),
    Target('7.6',
           '10 000 random 9-sensor configurations, 1 cm protrusion, U = 0.3 m/s, α = 10°, one noise-free measurement each, KL divergence of the likelihood from a Kronecker delta at the truth',
           'the observability-based configuration beats 99.97 % of random ones'),
    Target('7.7',
           'Ω = (0.3 m/s, 10°); eight flow sensors σ = 0.01 m/s; four pressure sensors → six differences σ = 0.2 kPa',
           'fused posterior tighter than either modality'),
    Target('7.8',
           'symmetrised KL between flow and pressure likelihoods over U and α',
           'redundant below U ≈ 0.3 m/s, complementary above'),
    Target('7.9',
           'rheotaxis, dt = 0.1 s, K_α = 1, prototype sensors (IPMC at ±84.9°, ±105.6°, ±130.7°, ±161.0° measuring squared normal flow; pressure at ±156.3°, ±170.7°), σ_f = 0.02 m/s, σ_p = 0.08 kPa, process noise diag(0.025, 0.05), U = 0.3 m/s',
           'α → 0 within the bound ζ/K_α'),
    Target('7.10',
           'station-holding, high Re (source obstacle (7.6)), U = 0.2 m/s, K_s = 1, process noise diag(1, 1) (cm/s)², estimate (y_obs, d)',
           'y_obs → 0; d estimated accurately'),
    Target('7.11',
           'single stationary vortex near the foil',
           'ξ grows away from the foil; higher-ξ lobes toward front and rear shoulders'),
    Target('7.12',
           "station-holding, low Re: Karman street (7.7)–(7.10) with Routh's rule; particle filter with 500 particles on the reduced model (7.33); shedding at 0.75 Hz at U = 0.2 m/s (St ≈ 0.22); process noise 0.05 m/s; σ_f = 0.03 m/s, σ_p = 0.08 kPa",
           'station-holding achieved; diameter slightly over-estimated'),
    Target('7.15',
           'pressure pairs (156.3°, −156.3°), (170.7°, −156.3°), (156.3°, −170.7°) under (7.35); sensor polar angles are measured in the z plane about the origin of (7.1), sensors flush on the surface',
           'zero pressure difference at α = 0°, +5.1°, −5.1° in the potential-flow model (a direct evaluation of (7.2)–(7.4) gives ±4.95°, so ±0.3° is a fair tolerance)'),
)
