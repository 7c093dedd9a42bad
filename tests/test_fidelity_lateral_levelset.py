"""Fidelity checks that the closed loops steer on what the model says they steer on.

* Lateral line (§7.4, (7.28)–(7.31)): the rheotaxis and the high- and low-Re station-holding loops must
  close through the filter's estimate, not the truth. A filter whose reported mode is offset by
  a known ``δ`` moves the loop's equilibrium by ``−δ`` (the law drives the *estimate* to the set
  point); a loop fed the truth would not move at all. The recorded commands must also follow
  from the recorded estimates through the law, computed here from (7.28)/(7.30), and the truth
  must move by ``sign · u · dt`` ((7.29), (7.16)/(7.31)).
* Level set (Ch. 6, (2.7)–(2.8)/(6.15)): on a uniform cost ``l = c ≠ 1`` the eikonal equation
  gives ``J = c |r − r_des|`` and ``|∇J| = c``. The unheld command is ``K c`` saturated at
  ``u_max``, and the held command's bound ``(J − J_disc)/(|∇J| hold)`` is the distance to the
  target disc over the hold, independent of ``c``; a bound without the ``|∇J|`` factor is ``c``
  times too large.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from trajopt.estimation import GridFilter
from trajopt.lateral_line.estimation_loop import run_estimation_loop
from trajopt.lateral_line.rheotaxis import simulate_rheotaxis
from trajopt.levelset import LevelSetFeedback, cost_to_go
from trajopt.problems import load_problem
from trajopt.problems.lateral_line_loop.scenarios import setup

#: steps of each short loop (dt = 0.1 s: 20 s, 20 time constants of K ≈ 1)
STEPS = 200
#: start of the window over which the steady state is averaged, s
SETTLED = 8.0
#: seeds averaged for the equilibrium shift
SEEDS = (0, 1, 2)


class OffsetFilter(GridFilter):
    """A grid filter whose reported mode of ``axis`` is the true mode plus ``delta``.

    The posterior itself is untouched (updates and motion updates are the parent's), so the
    filter keeps tracking the truth; only the estimate handed to the controller is wrong.
    """

    def __init__(self, grid, axis: str, delta: float):
        super().__init__(grid)
        self._axis = axis
        self._delta = float(delta)

    def map_estimate(self):
        est = dict(super().map_estimate())
        est[self._axis] = est[self._axis] + self._delta
        return est


def _settled_mean(t: np.ndarray, q: np.ndarray) -> float:
    return float(np.mean(q[t >= SETTLED]))


# ---------------------------------------------------------------------- rheotaxis (7.28)–(7.29)
def _rheotaxis_sim(delta: float, seed: int, gain: float, alpha_des: float):
    """``simulate_rheotaxis`` on the Fig 7.9 model line and grid, estimate offset by ``delta``."""
    p = load_problem("problems/rheotaxis.toml")
    s = setup(p)
    flow = p.model_flow()
    flow = type(flow)(foil=flow.foil, U=flow.U, alpha=math.radians(8.0))
    return simulate_rheotaxis(p.model_line(), flow, OffsetFilter(s.grid, "alpha_deg", delta), steps=STEPS,
                              dt=p.loop.dt, gain=gain, measurement_std=p.sensors.sigmas(),
                              process_std=s.process_std, rng=np.random.default_rng(seed), alpha_des_deg=alpha_des)


def test_simulate_rheotaxis_steers_on_the_estimate_not_the_truth():
    """``simulate_rheotaxis`` (truth and filter share the Fig 7.9 model line and flow, no model
    error) with the filter's α̂ offset by δ = +4°: the law (7.28) drives α̂ to
    α_des, so the true α settles δ below where the unbiased loop settles; a controller reading
    the truth would give the same α trajectory in both runs (the truth does not depend on the
    filter). Also the recorded rates equal ``K (α_des − α̂)`` from the recorded α̂ and the truth
    integrates them, ``α_{k+1} = α_k + u_2 dt`` ((7.29), first order), with K = 0.8, α_des = 1.5°
    (non-unit, non-zero, so a law dropping either fails).

    Tolerances: the reproduction is arithmetic (1e-12). The shift is averaged over three seeds
    and the last 12 s; the steady-state spread of α is ≈ 0.6° with ≈ 1 s correlation, so the
    mean of the difference is known to ≈ 0.2°; and the filter's own error grows with |α|
    (its mode overstates |α| by ≈ 8 % in steady state: the MAP of the nonlinear likelihood
    under the 4°-per-step process blur; a one-shot MAP at α = 4° averages 4.9°), so the shift
    is ≈ 0.92 δ (measured 3.5°–4.0° over six seeds); asserted within 0.3 δ = 1.2°. A
    truth-fed controller gives a shift of exactly 0.
    """
    gain, alpha_des, delta = 0.8, 1.5, 4.0
    shifts = []
    for seed in SEEDS:
        base = _rheotaxis_sim(0.0, seed, gain, alpha_des)
        off = _rheotaxis_sim(delta, seed, gain, alpha_des)
        for tr in (base, off):
            np.testing.assert_allclose(tr.rate_deg_s, gain * (alpha_des - tr.alpha_hat_deg), rtol=0, atol=1e-12)
            np.testing.assert_allclose(np.diff(np.r_[tr.alpha_deg, tr.final_alpha_deg]), tr.rate_deg_s * tr.dt,
                                       rtol=0, atol=1e-12)
        # the offset run's recorded estimate carries the offset: it sits δ above its truth on average
        w = off.t >= SETTLED
        assert np.mean(off.alpha_hat_deg[w] - off.alpha_deg[w]) - np.mean(base.alpha_hat_deg[w] - base.alpha_deg[w]) \
            == pytest.approx(delta, abs=0.3 * delta)
        shifts.append(_settled_mean(off.t, off.alpha_deg) - _settled_mean(base.t, base.alpha_deg))
    assert np.mean(shifts) == pytest.approx(-delta, abs=0.3 * delta)
    assert max(shifts) < -0.5 * delta  # every seed moved, not only the average


def _fly(problem_file: str, overrides: list[str], axis: str, delta: float, q0: float, seed: int):
    """One run of the study's loop (``run_estimation_loop`` with the file's truth, likelihood,
    law and process noise) on a filter whose ``axis`` estimate is offset by ``delta``."""
    p = load_problem(problem_file, overrides=overrides)
    s = setup(p)
    tr = run_estimation_loop(lambda q: s.probe.measure(s.truth_flow, s.truth_theta(q)), s.likelihood,
                             OffsetFilter(s.grid, axis, delta), axis=axis, q0=q0, law=s.law, sign=s.sign, steps=STEPS,
                             dt=p.loop.dt, measurement_std=p.sensors.sigmas(), process_std=s.process_std,
                             rng=np.random.default_rng(seed), command_axis=s.command_axis, boundary=p.filter.boundary)
    return p, tr


def _equilibrium_shifts(problem_file: str, overrides: list[str], axis: str, delta: float, q0: float, law,
                        sign: float) -> list[float]:
    """Per seed, the settled truth of the loop with the estimate offset by ``delta`` minus that of
    the unbiased loop, each run checked to follow ``law`` (:func:`_check_loop_follows_law`)."""
    shifts = []
    for seed in SEEDS:
        _, base = _fly(problem_file, overrides, axis, 0.0, q0, seed)
        _, off = _fly(problem_file, overrides, axis, delta, q0, seed)
        for tr in (base, off):
            _check_loop_follows_law(tr, axis, law, sign)
        shifts.append(_settled_mean(off.t, off.q) - _settled_mean(base.t, base.q))
    return shifts


def _check_loop_follows_law(tr, axis: str, law, sign: float) -> None:
    """Commands from the recorded estimates through ``law`` (computed by the caller from the
    text), and the truth moved by ``sign · u · dt`` each step."""
    np.testing.assert_allclose(tr.command, law(tr.estimate[axis]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.diff(np.r_[tr.q, tr.final_q]), sign * tr.command * tr.dt, rtol=0, atol=1e-12)


def test_study_rheotaxis_loop_steers_on_the_estimate_not_the_truth():
    """The shipped rheotaxis study's loop (model error on; K_α = 0.8, α_des = 1.5° by override)
    with α̂ offset by δ = +4°: every command is ``K_α (α_des − α̂)`` from the recorded α̂ and
    ``α̇ = u_2`` (7.29); the equilibrium moves by −δ. Tolerances as in
    :func:`test_simulate_rheotaxis_steers_on_the_estimate_not_the_truth` (the model error of
    the file adds a bias that changes little with α; measured shifts 3.4°–3.9° over eight
    seeds for δ = 4°)."""
    gain, target, delta = 0.8, 1.5, 4.0
    shifts = _equilibrium_shifts("problems/rheotaxis.toml", ["loop.gain=0.8", "loop.target=1.5"], "alpha_deg",
                                 delta, 8.0, lambda a_hat: gain * (target - a_hat), +1.0)
    assert np.mean(shifts) == pytest.approx(-delta, abs=0.3 * delta)
    assert max(shifts) < -0.5 * delta


# ---------------------------------------------------------------------- station-holding (7.30)–(7.31)
def test_high_re_station_holding_steers_on_the_estimate_not_the_truth():
    """The shipped high-Re station-holding study's loop (source obstacle (7.6), model error on;
    K_s = 0.7, station y_obs = 1 cm by override) with ŷ_obs offset by δ = +3 cm: every command
    is ``u_1 = K_s (ŷ_obs − station)`` (7.30) from the recorded estimate, the obstacle's offset
    moves by ``−u_1 dt`` (7.16)/(7.31), and the equilibrium moves by −δ (the law drives ŷ_obs,
    not y_obs, to the station); a truth-fed law would not move it.

    Tolerance: the filter has weak per-step information here (Cramér–Rao std of y_obs ≈ 10 cm
    per step, the file's notes), steady-state spread of y_obs ≈ 0.4–0.9 cm with correlation time
    ≈ 1/K_s, and the filter's bias depends on where the foil sits; single-seed shifts measured
    2.3–4.7 cm over eight seeds (3.4 cm mean over the three used); asserted within
    0.35 δ ≈ 1.05 cm for the mean and beyond 0.4 δ = 1.2 cm for every seed. A truth-fed law
    gives exactly 0.
    """
    gain, target, delta = 0.7, 1.0, 3.0
    shifts = _equilibrium_shifts("problems/station_holding_high_re.toml", ["loop.gain=0.7", "loop.target=1.0"],
                                 "y_obs", delta, 5.0, lambda y_hat: gain * (y_hat - target), -1.0)
    assert np.mean(shifts) == pytest.approx(-delta, abs=0.35 * delta)
    assert max(shifts) < -0.4 * delta


def test_low_re_station_holding_steers_on_the_particle_filter_estimate():
    """The shipped low-Re loop (Karman street, particle filter on the reduced model (7.33), model
    error on; K_s = 0.7, station y_obs = 1 cm by override) with the filter's reported mean ŷ_obs
    offset by δ = +2 cm (its particles untouched): every command is ``u_1 = K_s (ŷ_obs − station)``
    (7.30) from the recorded estimate, and the equilibrium moves by −δ; a law reading the truth
    would not move it. Tolerance: the steady-state spread of y_obs over the last 10 s is ≈ 0.2 cm
    per seed (settled means 0.94–1.55 cm unbiased, −1.07 to −0.87 cm offset, over six seeds);
    the mean shift over three seeds within 0.3 δ, every seed beyond 0.5 δ."""
    import dataclasses

    import trajopt.problems.lateral_line_loop.low_re as low_re
    from trajopt.estimation.particle import ParticleFilter

    gain, target, delta = 0.7, 1.0, 2.0

    class OffsetParticleFilter(ParticleFilter):
        offset = 0.0

        def update(self, *args, **kwargs):
            e = super().update(*args, **kwargs)
            return dataclasses.replace(e, mean={**e.mean, "y_obs": e.mean["y_obs"] + self.offset})

    p = load_problem("station_holding_low_re", overrides=[f"loop.gain={gain}", f"loop.target={target}"])
    settled = {}
    for offset in (0.0, delta):
        OffsetParticleFilter.offset = offset
        for seed in SEEDS:
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(low_re, "ParticleFilter", OffsetParticleFilter)
                tr = low_re.fly_one_low_re(p, 3.0, seed).loop
            np.testing.assert_allclose(tr.command, gain * (tr.estimate["y_obs"] - target), rtol=0, atol=1e-12)
            settled[offset, seed] = float(np.mean(tr.q[tr.t >= 10.0]))
    shifts = [settled[delta, s] - settled[0.0, s] for s in SEEDS]
    assert np.mean(shifts) == pytest.approx(-delta, abs=0.3 * delta)
    assert max(shifts) < -0.5 * delta


# ---------------------------------------------------------------------- level set (2.8)/(6.15)
C = 3.7  # uniform running cost l: |∇J| = C by the eikonal equation
TARGET = np.array([0.3, -0.2])
N = 81  # nodes per axis on [-2, 2]²: h = 0.05


@pytest.fixture(scope="module")
def scaled_field():
    x = np.linspace(-2.0, 2.0, N)
    return cost_to_go((x, x.copy()), np.full((N, N), C), TARGET)


def _ring(radii, n_angles: int = 16) -> np.ndarray:
    ang = np.linspace(0.0, 2 * np.pi, n_angles, endpoint=False) + 0.1
    return np.array([TARGET + r * np.array([np.cos(a), np.sin(a)]) for r in radii for a in ang])


def _disc_node_radius(field) -> float:
    """Largest distance from the target of a grid node inside the target disc (from the axes)."""
    xx, yy = np.meshgrid(field.x, field.y, indexing="ij")
    d = np.hypot(xx - TARGET[0], yy - TARGET[1])
    return float(d[d <= field.target_radius].max())


def test_unheld_command_is_gain_times_cost_saturated(scaled_field):
    """Unheld law ``u = −K ∇J``: with l = C = 3.7 its magnitude is ``K C``, not ``K`` (a law on
    the unit gradient) nor ``K C²``. K = 0.6 (K C = 2.22 < u_max = 3: unsaturated) and
    K = 2.3 (K C = 8.51 > u_max = 3: saturated to exactly u_max), and u points at the target.

    Tolerances: the march's gradient is first-order accurate; on h = 0.05 at 0.5–1.4 from the
    target (no one-sided difference enters) its norm was measured within 1.2 % of C and its
    direction within 3° of the target (the stencil's anisotropy, largest nearest the disc), so
    the unsaturated magnitude is asserted to 3 % and the direction to 5°; a law missing the
    factor C is off by 73 %. The saturated magnitude is exact arithmetic.
    """
    f = scaled_field
    pts = _ring([0.5, 0.8, 1.1, 1.4])
    assert all(f.contains(p) for p in pts)
    low = LevelSetFeedback(f, gain=0.6, u_max=3.0)
    high = LevelSetFeedback(f, gain=2.3, u_max=3.0)
    for p in pts:
        u = low(p)
        assert np.linalg.norm(u) == pytest.approx(0.6 * C, rel=0.03)
        toward = (TARGET - p) / np.linalg.norm(TARGET - p)
        assert np.dot(u, toward) / np.linalg.norm(u) > math.cos(math.radians(5.0))
        assert np.linalg.norm(high(p)) == pytest.approx(3.0, rel=1e-12)


def test_held_command_bound_carries_the_gradient_norm(scaled_field):
    """Held law, hold = 0.2, K = 2.3, u_max = 6 on l = C = 3.7. Within a held step's reach of
    the disc the command is bounded by ``(J(r̂) − J_disc)/(|∇J(r̂)| hold)``:

    * against that formula from the field's own ``value_at``, ``gradient_at`` and
      ``disc_value`` (the documented bound, 1e-9: the same bilinear look-ups);
    * against the closed form: ``J = C |r − r_des|`` and ``|∇J| = C`` give
      ``|u| hold = |r − r_des| − ρ_n`` (ρ_n the farthest disc node from the target, computed
      from the axes), the distance to the disc whatever C is. A bound without the ``|∇J|``
      factor is C times larger (here it would leave ``u_max`` or ``K C`` in charge).
      Tolerance 0.03 in ``|u| hold`` (length): the march's J is within ≈ 0.15 h C of C·distance
      (h = 0.05), two such errors over C plus ≤ 3.5 % in |∇J| on distances ≤ 0.7 give ≲ 0.03
      (measured ≤ 0.006); the bound without |∇J| is off by (C − 1)·distance ≥ 0.4 here;
    * far from the disc the bound is inactive and ``|u| = u_max``; in the disc ``u = 0``.
    """
    f = scaled_field
    hold, gain, u_max = 0.2, 2.3, 6.0
    law = LevelSetFeedback(f, gain=gain, u_max=u_max, hold=hold)
    rho_n = _disc_node_radius(f)
    assert f.disc_value == pytest.approx(C * rho_n, rel=0.05)  # J = C·distance on the disc's nodes
    near = _ring([0.25, 0.4, 0.55, 0.7])
    for p in near:
        u = np.linalg.norm(law(p))
        g = np.linalg.norm(f.gradient_at(p))
        documented = (f.value_at(p) - f.disc_value) / (g * hold)
        assert documented < min(gain * g, u_max)  # the hold bound is the active one here
        assert u == pytest.approx(documented, rel=1e-9)
        distance_left = np.linalg.norm(p - TARGET) - rho_n
        assert u * hold == pytest.approx(distance_left, abs=0.03)
        assert u * hold < 0.5 * C * distance_left  # not the bound without |∇J| (C times this)
    far = _ring([1.6])  # (1.6 − ρ_n)/hold = 7.5 > u_max
    assert all(f.contains(p) for p in far)
    for p in far:
        assert np.linalg.norm(law(p)) == pytest.approx(u_max, rel=1e-12)
    assert np.allclose(law(TARGET + np.array([0.3 * f.target_radius, 0.0])), 0.0)


# ---------------------------------------------------------------------- wake loops (6.13)–(6.15)
class OffsetLoop:
    """A wake sensing loop whose estimate, as the guidance law reads it, is the filter's plus
    ``delta`` (2,); the plant, the filter and its record are the wrapped loop's."""

    def __init__(self, loop, delta):
        self._loop, self._delta = loop, np.asarray(delta, dtype=float)
        self.step = loop.step

    @property
    def time(self):
        return self._loop.time

    def estimate(self):
        return np.asarray(self._loop.estimate(), dtype=float) + self._delta

    def fly(self, times, controls):
        return self._loop.fly(times, controls)

    def history(self):
        return self._loop.history()


@pytest.mark.parametrize("law", ["levelset", "receding_horizon"])
def test_wake_loops_steer_on_the_estimate_not_the_truth(law):
    """Fig 6.5's refuelling loop (ΔC_p filter at 5 Hz) flown by the level-set law (6.15) and by
    the receding-horizon law (6.14) on an estimate offset by δ = (0.15, −0.1) wingspans: both
    laws drive the *estimate* to the slot, so the true final position moves by −δ; a law that
    read the truth would end where the unbiased loop ends. Each law's commands must also be its
    law applied to the estimate it was handed: the level-set commands are recomputed here from
    the recorded (offset) estimate at every sensor instant.

    Tolerance: the unbiased loops end 0.025 (level set) and 0.023 (receding horizon) wingspans
    from the slot (the filter's final error, about a cell), the offset ones 0.008 and 0.011 from
    slot − δ; both asserted within 0.05 wingspans, under a third of |δ| = 0.18 (a truth-reading
    law would end 0.18 from slot − δ)."""
    from trajopt.guidance import HorizonPlanner
    from trajopt.guidance.closed_loop import CommandLaw, RecedingHorizonLaw, run_closed_loop

    p = load_problem("refuelling_levelset")
    rp = p.receding_problem()
    _, r_des = rp.endpoints()
    delta = np.array([0.15, -0.1])
    ends = {}
    for offset in (np.zeros(2), delta):
        loop = OffsetLoop(p.closed_loop(), offset)
        if law == "levelset":
            feedback = p.feedback()
            handed = []

            def command(t, est, feedback=feedback, handed=handed):
                handed.append(np.array(est))
                return feedback.control(float(est[0]), float(est[1]))

            record = run_closed_loop(CommandLaw(command, name="levelset"), loop, p.t_final).record
            h = loop.history()
            np.testing.assert_allclose(np.array(handed), h.estimate[:len(handed), :2] + offset, rtol=0, atol=1e-12)
            np.testing.assert_allclose(record.commands, [feedback.control(e[0], e[1]) for e in handed], rtol=0, atol=1e-12)
        else:
            planner = HorizonPlanner(rp.cost_map(), rp.horizon_options())
            run_closed_loop(RecedingHorizonLaw(planner, r_des, rp.t_execute, rp.kappas()[0]), loop, rp.t_final)
        ends[float(offset[0])] = np.asarray(loop.history().final_position, dtype=float)
    assert np.linalg.norm(ends[0.0] - r_des) < 0.05
    assert np.linalg.norm(ends[float(delta[0])] - (r_des - delta)) < 0.05
