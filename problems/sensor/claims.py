"""The reproduction record of a sensor placement: the reference's claims of Figs 7.3–7.9.

Each claim is read off the validation's summary (the analyses of :mod:`.analysis`), apart from
the design verdict: Figs 7.7–7.9 are claims about the §7.5.1 prototype array, measured on it
whatever the design, and Fig 7.6 about the §7.3.2 heuristic (the reference's observability-based
configuration). The tolerances and why:

* Figs 7.3–7.4 (one flow sensor): over the envelope the W(1,1)-optimal angle is a
  maximum-flowspeed candidate (within one candidate step: the two are argmaxes on the same
  lattice), and W(2,2), ξ, trace, det and trace of the inverse stay within ``NOSE_DEG = 5°`` of
  the nose (the reference's ±5°);
* Fig 7.6: the heuristic beats at least ``BEATS = 99.97 %`` of the random configurations;
* Fig 7.7: the fused one-shot posterior has a lower entropy than the flow and the pressure
  posteriors of the same array;
* Fig 7.8: the speed where the α-averaged symmetrised KL of flow and pressure passes 0.5 nat
  (redundant below, complementary above) is ``CROSSOVER_U = 0.3`` m/s within
  ``CROSSOVER_TOLERANCE = 0.05`` m/s, one step of the shipped modality map;
* Fig 7.9: with the prototype's sensors α → α_des: the final ``|α − α_des|`` within the ultimate
  bound of (7.29) from the filter's own error ζ.
"""

from __future__ import annotations

from trajopt.verdict import Claim

__all__ = ["reproduction_claims", "NOSE_DEG", "BEATS", "CROSSOVER_U", "CROSSOVER_TOLERANCE", "NOSE_METRICS"]

#: Figs 7.3–7.4: largest deviation from the nose of the nose-peaking metrics, degrees
NOSE_DEG = 5.0
#: the metrics that the reference says peak at or near the nose (W(2,2), ξ, trace, det, trace of the inverse)
NOSE_METRICS = ("diag_1", "unobservability_index", "trace", "log_det", "trace_inverse")
#: Fig 7.6: fraction of random configurations the observability-based one beats
BEATS = 0.9997
#: Fig 7.8: the speed, m/s, where flow and pressure turn from redundant to complementary
CROSSOVER_U = 0.3
#: allowed deviation of that speed, m/s
CROSSOVER_TOLERANCE = 0.05


def reproduction_claims(summary: dict, candidate_step_deg: float) -> tuple[Claim, ...]:
    """The claims the validation ``summary`` measures (module notes); () when it measures none."""
    claims: list[Claim] = []
    env = summary.get("envelope")
    if env is not None:
        speed = float(env["diag_0"]["max_deviation_deg"])
        nose = {m: float(env[m]["max_deviation_deg"]) for m in NOSE_METRICS}
        claims += [
            Claim("7.3–7.4", "W(1,1) (speed) is largest at the point of maximum flow speed over the envelope "
                             "(largest deviation, degrees)", speed <= candidate_step_deg, speed,
                  f"<= {candidate_step_deg:g} (one candidate step)"),
            Claim("7.3–7.4", "W(2,2), ξ, trace, det and trace of the inverse peak at or near the nose, within ±5° "
                             "over the envelope (largest deviation, degrees)", max(nose.values()) <= NOSE_DEG, nose,
                  f"<= {NOSE_DEG:g}"),
        ]
    mc = summary.get("montecarlo")
    if mc is not None and mc.get("heuristic_beats") is not None:
        claims.append(Claim("7.6", f"the observability-based configuration (§7.3.2, Fig 7.5) beats 99.97 % of "
                                   f"{mc['n_random']} random ones (fraction beaten)",
                            mc["heuristic_beats"] >= BEATS,
                            {"heuristic": mc["heuristic_beats"], "design": mc["design_beats"]}, f">= {BEATS:g}"))
    proto = summary.get("modalities", {}).get("prototype")
    if proto is not None:
        h = {k: float(v["entropy"]) for k, v in proto["one_shot"].items()}
        uc = proto["crossover_U_0.5nat"]
        claims += [
            Claim("7.7", "the fused posterior is tighter than either modality's (one-shot entropy, nats, prototype "
                         "array)", h["fused"] < min(h["flow"], h["pressure"]), h, "fused < flow and fused < pressure"),
            Claim("7.8", "flow and pressure are redundant below U ≈ 0.3 m/s and complementary above (speed where the "
                         "α-averaged symmetrised KL passes 0.5 nat, m/s, prototype array)",
                  uc is not None and abs(uc - CROSSOVER_U) <= CROSSOVER_TOLERANCE, uc,
                  f"in [{CROSSOVER_U - CROSSOVER_TOLERANCE:g}, {CROSSOVER_U + CROSSOVER_TOLERANCE:g}]"),
        ]
    rh = summary.get("rheotaxis_prototype")
    if rh is not None:
        final = abs(rh["final_alpha_deg"] - rh["alpha_des_deg"])
        claims.append(Claim("7.9", "with the prototype's sensors α → α_des within the ultimate bound of (7.29) "
                                   "(final |α − α_des| and the bound, degrees)", final <= rh["bound_deg"],
                            {"final": final, "bound": rh["bound_deg"]}, "final <= bound"))
    return tuple(claims)
