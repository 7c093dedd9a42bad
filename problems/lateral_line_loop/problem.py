"""Study: the artificial lateral line validated in closed loop (§7.4, Figs 7.9–7.10).

A foil on a kinematic gantry (7.11) carries the prototype's sensors (flow at ±84.9°, ±105.6°,
±130.7°, ±161.0° measuring the squared normal flow (7.12); pressure at ±156.3°, ±170.7°, six
differences (7.13)–(7.14)). A grid Bayesian filter fuses both modalities (7.24)–(7.26) and a
proportional law steers one coordinate on the estimate:

* ``scenario = "rheotaxis"`` (§7.4.1, Fig 7.9): uniform flow (7.2), filter over ``(U, α)`` with
  ``Ψ = Δt diag(0, u_2)``, law (7.28) steering α to ``α_des``;
* ``scenario = "station_holding_high_re"`` (§7.4.2, Fig 7.10): a source obstacle upstream (7.6),
  filter over ``(y_obs, d)`` with ``Ψ = Δt diag(0, u_1)``, law (7.30) steering ``y_obs`` to 0.

* ``scenario = "vortex_observability"`` (Fig 7.11): no loop; ξ (2.20) of one stationary vortex's
  ``(x, y, Γ)`` from one measurement of the line, over a grid of vortex positions
  (``method = "grid"``, the map in ``map.nc``).

* ``scenario = "calibration_bootstrap"`` (§7.5.3–7.5.4): synthetic flow sensors with unknown
  affine outputs; the pressure-differencing law (7.35) holds the foil at each pair's zero-difference
  angle, a pressure-only grid filter estimates U, and the fit (7.34) recovers the coefficients.

* ``scenario = "station_holding_low_re"`` (Fig 7.12): a Karman street (7.17) as the truth, a
  particle filter on the single-vortex model (7.33) (``[street]``, ``[particles]``), law (7.30).

The truth and the filter's model differ (``[truth]``: the foil's offset ``ξ0``, the flow
sensors' protrusion, a mounting error of every flow sensor, the free-stream speed), as the
experiments of §7.6 do; each problem file states its model error.

Every scenario runs the file's nominal initial condition and ``seeds.n`` seeded ones drawn
uniformly from ``seeds.q0_range`` (each with its own noise); ``method = "simulate"``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from trajopt.problems.spec import GridSpec
from trajopt.lateral_line.sensors import PROTOTYPE_FLOW_DEG, PROTOTYPE_PRESSURE_DEG
from trajopt.errors import ProblemTypeError, ProblemValueError, check_budget
from trajopt.flows.foil import FoilObstacleFlow, FoilUniformFlow, JoukowskiFoil
from trajopt.lateral_line import LateralLine
from trajopt.lateral_line.single_vortex import RENEWAL_RATE
from trajopt.checks import finite_float, positive_float

__all__ = ["FoilSpec", "SensorSpec", "FlowSpec", "TruthSpec", "LoopSpec", "FilterSpec", "SeedSpec",
           "LoopValidation", "VortexSpec", "CalibrationSpec", "StreetSpec", "ParticleSpec", "SolverSpec",
           "LateralLineLoop", "SCENARIOS"]

#: The scenarios this study flies.
SCENARIOS = ("rheotaxis", "station_holding_high_re", "vortex_observability", "calibration_bootstrap", "station_holding_low_re")


def _foil(R: float, xi0: float, r_name: str, xi0_name: str) -> JoukowskiFoil:
    """The foil (7.1), its refusals naming ``R`` or ``xi0`` as the file spells them (shape rules: ``xi0``)."""
    try:
        return JoukowskiFoil(R=R, xi0=xi0)
    except ProblemValueError as exc:
        name = r_name if exc.field == "R" else xi0_name
        raise ProblemValueError(name, str(exc).split(": ", 1)[-1]) from None


#: most seeded runs of one closed-loop study (20 in the shipped files; each keeps its time series)
MAX_SEEDED_RUNS = 10_000

@dataclass(frozen=True)
class FoilSpec:
    """The filter's foil (7.1): disk radius ``R`` and offset ``xi0``, cm."""

    R: float = 4.35  # [cm] disk radius R of the filter's Joukowski foil (7.1)
    xi0: float = -1.5  # [cm] offset ξ0 of the filter's Joukowski foil (−R < xi0 < 0)

    def __post_init__(self) -> None:
        _foil(self.R, self.xi0, "R", "xi0")

    def build(self) -> JoukowskiFoil:
        return JoukowskiFoil(R=self.R, xi0=self.xi0)


@dataclass(frozen=True)
class SensorSpec:
    """The lateral line (defaults: the §7.5.2 prototype) and its white noise.

    ``flow_deg``/``pressure_deg``: polar angles, degrees; ``length``: flow-sensor protrusion, cm;
    ``sigma_flow`` on the squared normal flow, (m/s)²; ``sigma_pressure`` on each difference, kPa.
    """

    flow_deg: tuple[float, ...] = PROTOTYPE_FLOW_DEG  # [deg] polar angles of the flow sensors (default: the §7.5.2 prototype)
    pressure_deg: tuple[float, ...] = PROTOTYPE_PRESSURE_DEG  # [deg] polar angles of the pressure sensors (default: the §7.5.2 prototype)
    length: float = 1.0  # [cm] flow-sensor protrusion along the surface normal
    sigma_flow: float = 0.02  # [(m/s)²] noise standard deviation of each squared-normal-flow measurement (7.12)
    sigma_pressure: float = 0.08  # [kPa] noise standard deviation of each pressure difference (7.14)
    rho: float = 1000.0  # [kg/m³] water density

    def __post_init__(self) -> None:
        if len(self.flow_deg) + len(self.pressure_deg) == 0:
            raise ProblemValueError("flow_deg", "the lateral line needs at least one sensor")
        if len(self.pressure_deg) == 1:
            raise ProblemValueError("pressure_deg", "give zero or at least two pressure sensors (differences)")
        for name in ("length", "sigma_flow", "sigma_pressure", "rho"):
            positive_float(getattr(self, name), name)

    def line(self, foil: JoukowskiFoil, *, offset_deg: float = 0.0, length: float | None = None) -> LateralLine:
        """The lateral line on ``foil``; ``offset_deg`` rotates every flow sensor (a mounting error)."""
        return LateralLine(foil=foil, flow_angles_deg=tuple(a + offset_deg for a in self.flow_deg),
                           pressure_angles_deg=tuple(self.pressure_deg),
                           length=self.length if length is None else length, rho=self.rho)

    def sigmas(self) -> np.ndarray:
        """Noise std of every entry of β (7.14)."""
        n_f, n_p = len(self.flow_deg), len(self.pressure_deg)
        return np.r_[np.full(n_f, self.sigma_flow), np.full(n_p * (n_p - 1) // 2, self.sigma_pressure)]


@dataclass(frozen=True)
class FlowSpec:
    """The flow as the filter knows it: speed ``U`` (m/s); the obstacle's upstream position ``x_obs`` (cm)."""

    U: float = 0.3  # [m/s] free-stream speed U of the filter's model
    x_obs: float = -15.0  # [cm] upstream position of the obstacle in the filter's model

    def __post_init__(self) -> None:
        positive_float(self.U, "U")
        finite_float(self.x_obs, "x_obs")


@dataclass(frozen=True)
class TruthSpec:
    """The simulated truth, where it differs from the filter's model (the model error).

    ``xi0`` (cm) and ``flow_length`` (cm): the true foil offset and flow-sensor protrusion;
    ``flow_offset_deg``: every flow sensor mounted this far from its nominal angle;
    ``U`` (m/s), ``x_obs`` and ``d`` (cm): the true speed, obstacle position and diameter.
    """

    xi0: float = -1.5  # [cm] true foil offset ξ0
    flow_length: float = 1.0  # [cm] true flow-sensor protrusion
    flow_offset_deg: float = 0.0  # [deg] mounting error: every flow sensor sits this far from its nominal angle
    U: float = 0.3  # [m/s] true free-stream speed
    x_obs: float = -15.0  # [cm] true upstream position of the obstacle
    d: float = 5.0  # [cm] true obstacle diameter

    def __post_init__(self) -> None:
        finite_float(self.xi0, "xi0")
        positive_float(self.flow_length, "flow_length")
        finite_float(self.flow_offset_deg, "flow_offset_deg")
        positive_float(self.U, "U")
        finite_float(self.x_obs, "x_obs")
        positive_float(self.d, "d")


@dataclass(frozen=True)
class LoopSpec:
    """The loop: step ``dt`` and ``duration`` (s), the gain (``K_α`` or ``K_s``, 1/s), the set point
    ``target`` (α_des in degrees, or the station ``y_obs`` in cm), the nominal initial value ``q0``."""

    dt: float = 0.1  # [s] step of the loop
    duration: float = 60.0  # [s] duration of each run
    gain: float = 1.0  # [1/s] gain of the proportional law: K_α (7.28) or K_s (7.30)
    target: float = 0.0  # [deg or cm] set point: α_des (rheotaxis) or the station y_obs (station holding)
    q0: float = 10.0  # [deg or cm] nominal initial value of the steered coordinate (α or y_obs)

    def __post_init__(self) -> None:
        dt = positive_float(self.dt, "dt")
        positive_float(self.duration, "duration")
        g = positive_float(self.gain, "gain")
        if not g * dt <= 1.0:
            raise ProblemValueError("gain", f"gain·dt must be <= 1 for the first-order loop, got {g * dt}")
        if self.duration < 10 * dt:
            raise ProblemValueError("duration", f"must be at least 10 steps ({10 * dt} s), got {self.duration}")
        finite_float(self.target, "target")
        finite_float(self.q0, "q0")

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))


@dataclass(frozen=True)
class FilterSpec:
    """The grid filter: the axes of each scenario and the process noise ``Σ_p`` (rates per second).

    Rheotaxis: ``U`` (m/s) × ``alpha_deg`` (degrees), ``process_var = (σ²_U (m/s)², σ²_α (rad/s)²)``;
    station-holding: ``y_obs`` × ``d`` (cm), ``process_var`` in (cm/s)². The per-step std is
    ``sqrt(Σ_p dt)``. ``boundary``: mass blurred or shifted past an edge is kept in the edge
    cells (``"clamp"``) or lost (``"drop"``).
    """

    U: GridSpec = GridSpec(0.01, 0.6, 60)  # [m/s] speed axis of the rheotaxis grid filter
    alpha_deg: GridSpec = GridSpec(-15.0, 15.0, 61)  # [deg] angle-of-attack axis of the rheotaxis grid filter
    y_obs: GridSpec = GridSpec(-10.0, 10.0, 81)  # [cm] lateral obstacle-offset axis of the station-holding grid filter
    d: GridSpec = GridSpec(1.0, 10.0, 37)  # [cm] obstacle-diameter axis of the station-holding grid filter
    process_var: tuple[float, ...] = (0.025, 0.05)  # [(m/s)²/s, rad²/s or cm²/s] process-noise variance rates Σ_p of the two axes; per-step std sqrt(Σ_p dt)
    boundary: Literal["clamp", "drop"] = "clamp"  # [-] mass pushed past a grid edge is kept in the edge cells (clamp) or lost (drop)

    def __post_init__(self) -> None:
        for name in ("U", "alpha_deg", "y_obs", "d"):
            g = getattr(self, name)
            if not isinstance(g, GridSpec) or g.num < 3:
                raise ProblemValueError(name, "needs a grid {start, stop, num} with num >= 3")
        if self.U.start <= 0 or self.d.start <= 0:
            raise ProblemValueError("U" if self.U.start <= 0 else "d", "grid must be > 0")
        pv = tuple(self.process_var)
        if len(pv) != 2 or not all(np.isfinite(v) and v >= 0 for v in pv):
            raise ProblemValueError("process_var", f"expected two variance rates >= 0, got {list(pv)}")


@dataclass(frozen=True)
class SeedSpec:
    """``n`` seeded runs with initial values drawn from ``q0_range`` (generator seeded by ``seed``)."""

    n: int = 20  # [count] seeded runs besides the nominal one
    seed: int = 0  # [-] seed of the generator the initial values are drawn with
    q0_range: tuple[float, ...] = (-12.0, 12.0)  # [deg or cm] [low, high] the seeded initial values are drawn from, uniformly

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or not isinstance(self.n, int) or self.n < 0:
            raise ProblemValueError("n", f"must be an integer >= 0, got {self.n!r}")
        check_budget("n", self.n, limit=MAX_SEEDED_RUNS, what="seeded runs")
        r = tuple(self.q0_range)
        if len(r) != 2 or not r[0] < r[1]:
            raise ProblemValueError("q0_range", f"expected [low, high] with low < high, got {list(r)}")


@dataclass(frozen=True)
class LoopValidation:
    """What the verdict holds the runs to (``validate.py`` says why).

    ``transient`` (s): the window after it is the steady state; ``steady_tol``: the largest
    accepted mean ``|q − target|`` over the steady state (degrees or cm); ``estimate_tol``: the
    largest accepted median error of the auxiliary estimate (Û in m/s, or d̂ in cm, on top of the
    model-error bias computed by the validation); ``estimate_sigmas``: that tolerance grows by this
    many of the filter's own posterior std of the auxiliary axis (median over the steady state),
    for estimates the measurements determine only loosely; ``zeta_max``: the largest accepted
    filter error ``max |ψ|`` over the steady state (``station_holding_low_re``: the worst run's
    90th percentile of ``|ψ|``, since brief hops of the particle posterior at vortex handovers make
    the maximum no test of the filter).
    """

    transient: float = 20.0  # [s] time after which a run counts as steady
    steady_tol: float = 2.0  # [deg or cm] largest accepted mean |q − target| over the steady state
    estimate_tol: float = 0.05  # [m/s or cm] largest accepted median error of the auxiliary estimate (Û or d̂), besides the model-error bias
    estimate_sigmas: float = 0.0  # [-] estimate_tol grows by this many of the filter's posterior std of the auxiliary axis
    zeta_max: float = 12.0  # [deg or cm] largest accepted filter error ζ = max |q̂ − q| over the steady state
    bias_min: float = 0.5  # [cm] smallest mean diameter bias (median d̂ − d over the runs) that counts as the text's over-estimate (station_holding_low_re)

    def __post_init__(self) -> None:
        for name in ("transient", "steady_tol", "estimate_tol", "zeta_max", "bias_min"):
            positive_float(getattr(self, name), name)
        if not (np.isfinite(self.estimate_sigmas) and self.estimate_sigmas >= 0):
            raise ProblemValueError("estimate_sigmas", f"must be >= 0, got {self.estimate_sigmas}")


@dataclass(frozen=True)
class VortexSpec:
    """The single-vortex map (Fig 7.11): candidate positions ``x``, ``y`` (cm), circulation
    ``gamma`` ((m/s)·cm), perturbations ``eps`` of (x, y, Γ) for the Gramian (2.15), and the
    clearances (cm from the surface) of the rings the verdict samples (``validate.py``)."""

    x: GridSpec = GridSpec(-20.0, 20.0, 81)  # [cm] streamwise candidate positions of the vortex
    y: GridSpec = GridSpec(-12.0, 12.0, 49)  # [cm] cross-stream candidate positions of the vortex
    gamma: float = 2.0  # [(m/s)·cm] circulation Γ of the vortex
    eps: tuple[float, ...] = (0.05, 0.05, 0.05)  # [cm, cm, (m/s)·cm] perturbations of (x, y, Γ) of the empirical Gramian (2.15)
    rings: tuple[float, ...] = (1.0, 3.0, 6.0)  # [cm] clearances from the surface of the rings the verdict samples ξ on
    far_ring: float = 8.0  # [cm] clearance of the far ring ξ must have grown to
    growth_min: float = 10.0  # [-] least ratio of median ξ on the far ring to that on the nearest ring

    def __post_init__(self) -> None:
        for name in ("x", "y"):
            if not isinstance(getattr(self, name), GridSpec):
                raise ProblemValueError(name, "needs a grid {start, stop, num}")
        positive_float(self.gamma, "gamma")
        if len(self.eps) != 3 or not all(np.isfinite(v) and v > 0 for v in self.eps):
            raise ProblemValueError("eps", f"expected three perturbations > 0, got {list(self.eps)}")
        if not self.rings or not all(np.isfinite(v) and v > 0 for v in self.rings):
            raise ProblemValueError("rings", f"expected clearances > 0 cm, got {list(self.rings)}")
        if not self.far_ring > min(self.rings):
            raise ProblemValueError("far_ring", "must be farther than the nearest ring")
        positive_float(self.growth_min, "growth_min")


@dataclass(frozen=True)
class CalibrationSpec:
    """The bootstrapping experiment (§7.5.4) on synthetic sensors.

    Sensor ``k`` outputs ``χ_k = (|f_n,k|² − b_k)/a_k + noise`` (std ``sigma_chi``), with the true
    ``a_k`` uniform in ``a_range`` and ``b_k`` in ``b_range`` ((m/s)²), drawn with ``seed``.
    At each speed of ``speeds`` (m/s) and each pressure pair of ``pairs`` (polar angles, degrees)
    the law (7.35) runs ``duration`` s from ``alpha0_deg`` with gain ``gain`` (degrees/(s·kPa)),
    the outputs are averaged over the last ``collect`` s, and the fit (7.34) uses the estimated
    speed and the pair's analytic zero-difference angle. The verdict: the angles within
    ``angle_tol`` of the targets (0°, ±4.95°), the controlled angle's mean within ``angle_tol`` of
    them, and the fitted coefficients within ``a_rtol`` (relative) and ``b_tol`` ((m/s)²).
    """

    speeds: tuple[float, ...] = (0.2, 0.3, 0.4, 0.5)  # [m/s] free-stream speeds the experiment runs at
    pairs: tuple[tuple[float, float], ...] = ((156.3, -156.3), (170.7, -156.3), (156.3, -170.7))  # [deg] pressure pairs (polar angles) whose zero-difference angles are held
    target_angles_deg: tuple[float, ...] = (0.0, 4.95, -4.95)  # [deg] analytic zero-difference angles of the pairs
    gain: float = 20.0  # [deg/(s·kPa)] gain of the pressure-differencing law (7.35)
    duration: float = 60.0  # [s] duration of each hold
    collect: float = 30.0  # [s] the outputs are averaged over the last collect seconds of each hold
    alpha0_deg: float = 6.0  # [deg] initial angle of attack of each hold
    sigma_chi: float = 0.002  # [-] noise standard deviation of each synthetic sensor output χ_k
    a_range: tuple[float, ...] = (0.5, 2.0)  # [-] range the true gains a_k are drawn from, uniformly
    b_range: tuple[float, ...] = (-0.01, 0.01)  # [(m/s)²] range the true offsets b_k are drawn from, uniformly
    seed: int = 0  # [-] seed of the true coefficients and the noise
    angle_tol: float = 0.3  # [deg] the found zero-difference angles must be within this of the targets
    hold_tol: float = 1.0  # [deg] the held angle's mean must be within this of the pair's zero-difference angle
    speed_rtol: float = 0.15  # [-] relative error allowed in the pressure-only speed estimate
    a_rtol: float = 0.05  # [-] relative error allowed in the fitted gains a_k (7.34)
    b_tol: float = 0.005  # [(m/s)²] error allowed in the fitted offsets b_k (7.34)

    def __post_init__(self) -> None:
        if len(self.speeds) < 2 or not all(np.isfinite(u) and u > 0 for u in self.speeds):
            raise ProblemValueError("speeds", f"need two or more speeds > 0, got {list(self.speeds)}")
        if not self.pairs or any(len(p) != 2 for p in self.pairs):
            raise ProblemValueError("pairs", "need pairs of two polar angles")
        if len(self.target_angles_deg) != len(self.pairs):
            raise ProblemValueError("target_angles_deg", "need one target angle per pair")
        for name in ("gain", "duration", "collect", "sigma_chi", "angle_tol", "hold_tol", "speed_rtol", "a_rtol", "b_tol"):
            positive_float(getattr(self, name), name)
        if not self.collect < self.duration:
            raise ProblemValueError("collect", "must be shorter than duration")
        for name in ("a_range", "b_range"):
            r = getattr(self, name)
            if len(r) != 2 or not r[0] < r[1]:
                raise ProblemValueError(name, f"expected [low, high] with low < high, got {list(r)}")
        if not self.a_range[0] > 0:
            raise ProblemValueError("a_range", "gains a must be > 0")


@dataclass(frozen=True)
class StreetSpec:
    """The Karman street of the low-Re truth (§7.1.3, (7.17)) and the shedding the filter assumes.

    ``strouhal`` St (ω = St U/d); ``vortices_per_cycle`` 1 or 2 vortices per cycle ``1/ω``
    (alternate edges); ``circulation`` |Γ| of each shed vortex, (m/s)·cm; ``substep`` the Routh
    advection step (s); ``warmup`` s of shedding before the loop starts (the foil held still);
    ``x_end`` (cm) where vortices leave the simulation; ``known_frequency`` (Hz, 0 = unknown) the
    shedding frequency ω the filter knows, which sets its vortex spacing ``U/(n ω)`` (else each
    particle's ``ω = St U/d``).
    """

    strouhal: float = 0.22  # [-] Strouhal number St of the shedding (ω = St U/d)
    vortices_per_cycle: int = 2  # [count] vortices shed per cycle 1/ω (1 or 2, alternate edges)
    circulation: float = 1.17  # [(m/s)·cm] circulation |Γ| of each shed vortex
    substep: float = 0.02  # [s] Routh advection step of the street
    warmup: float = 3.0  # [s] shedding before the loop starts (the foil held still)
    x_end: float = 20.0  # [cm] streamwise position where vortices leave the simulation
    known_frequency: float = 0.0  # [Hz] shedding frequency ω the filter knows (0: unknown, each particle's St U/d)

    def __post_init__(self) -> None:
        if finite_float(self.known_frequency, "street.known_frequency") < 0:
            raise ProblemValueError("street.known_frequency", f"must be >= 0 Hz (0: unknown), got {self.known_frequency}")
        for name in ("strouhal", "circulation", "substep", "warmup"):
            positive_float(getattr(self, name), f"street.{name}")
        finite_float(self.x_end, "street.x_end")
        if self.vortices_per_cycle not in (1, 2) or isinstance(self.vortices_per_cycle, bool):
            raise ProblemValueError("street.vortices_per_cycle", f"must be 1 or 2, got {self.vortices_per_cycle!r}")


@dataclass(frozen=True)
class ParticleSpec:
    """The particle filter on the reduced model (7.33): ``n`` particles drawn uniformly from the
    prior ranges ``y_obs``, ``d``, ``x_v`` (cm) and ``gamma`` (|Γ_v|, (m/s)·cm, either sign);
    ``vortex_speed_std`` the process noise of the vortex motion, m/s; ``jitter`` the roughening
    after a resampling of ``(y_obs, d, x_v, Γ_v)`` (cm, cm, cm, (m/s)·cm); resampling when the
    ESS falls below ``ess_threshold``·n; ``drift`` a random walk per step of the static
    ``(y_obs, d, Γ_v)`` (cm, cm, (m/s)·cm); ``renewal_rate`` (1/s) redraws each particle's obstacle
    hypothesis, vortex included, from the prior with probability ``1 − exp(−rate·dt)`` per step (a
    jump process on the static parameters, weights kept: the filter's way out of a wrong mode; 0
    turns it off); ``seed`` offsets every run's filter generator."""

    n: int = 500  # [count] number of particles
    vortex_speed_std: float = 0.05  # [m/s] process-noise standard deviation of the vortex motion
    y_obs: tuple[float, ...] = (-10.0, 10.0)  # [cm] prior range of the lateral obstacle offset y_obs
    d: tuple[float, ...] = (2.0, 10.0)  # [cm] prior range of the obstacle diameter d
    x_v: tuple[float, ...] = (-20.0, 3.0)  # [cm] prior range of the vortex's streamwise position x_v
    gamma: tuple[float, ...] = (0.9, 1.45)  # [(m/s)·cm] prior range of the vortex circulation |Γ_v| (either sign)
    jitter: tuple[float, ...] = (0.1, 0.05, 0.3, 0.05)  # [cm, cm, cm, (m/s)·cm] roughening of (y_obs, d, x_v, Γ_v) after a resampling
    drift: tuple[float, ...] = (0.0, 0.0, 0.0)  # [cm, cm, (m/s)·cm] random-walk std per step of the static (y_obs, d, Γ_v)
    ess_threshold: float = 0.5  # [-] resample when the effective sample size falls below this fraction of n
    renewal_rate: float = RENEWAL_RATE  # [1/s] rate at which each particle's obstacle hypothesis is redrawn from the prior (0: off)
    seed: int = 0  # [-] offset of every run's filter generator seed

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or not isinstance(self.n, int) or not 10 <= self.n <= 100_000:
            raise ProblemValueError("particles.n", f"must be an integer in [10, 100000], got {self.n!r}")
        positive_float(self.vortex_speed_std, "particles.vortex_speed_std")
        for name in ("y_obs", "d", "x_v", "gamma"):
            r = tuple(getattr(self, name))
            if len(r) != 2 or not all(isinstance(v, (int, float)) and np.isfinite(v) for v in r) or not r[0] < r[1]:
                raise ProblemValueError(f"particles.{name}", f"expected [low, high] with low < high, got {list(r)}")
        if self.d[0] <= 0 or self.gamma[0] <= 0:
            raise ProblemValueError("particles.d" if self.d[0] <= 0 else "particles.gamma", "the prior range must be > 0")
        if len(self.jitter) != 4 or not all(np.isfinite(v) and v >= 0 for v in self.jitter):
            raise ProblemValueError("particles.jitter", f"expected four stds >= 0, got {list(self.jitter)}")
        if len(self.drift) != 3 or not all(np.isfinite(v) and v >= 0 for v in self.drift):
            raise ProblemValueError("particles.drift", f"expected three stds >= 0, got {list(self.drift)}")
        if not (np.isfinite(self.ess_threshold) and 0 <= self.ess_threshold <= 1):
            raise ProblemValueError("particles.ess_threshold", f"must be in [0, 1], got {self.ess_threshold}")
        if not (isinstance(self.renewal_rate, (int, float)) and np.isfinite(self.renewal_rate)
                and 0 <= self.renewal_rate <= 100):
            raise ProblemValueError("particles.renewal_rate", f"must be in [0, 100] per second, got {self.renewal_rate!r}")


@dataclass(frozen=True)
class SolverSpec:
    """Default method of ``trajopt run``: ``simulate`` for the loops, ``grid`` for the vortex map."""

    method: Literal["simulate", "grid"] = "simulate"  # [-] default method of trajopt run: simulate the loops, or grid (the vortex map)


@dataclass(frozen=True)
class LateralLineLoop:
    """A closed-loop lateral-line scenario (module notes), frozen and self-validating."""

    study: Literal["lateral_line_closed_loop"] = "lateral_line_closed_loop"  # [-] study key of the problem file
    title: str = ""  # [-] free-text title of the problem file, shown in the report
    scenario: Literal["rheotaxis", "station_holding_high_re", "vortex_observability", "calibration_bootstrap",
                      "station_holding_low_re"] = "rheotaxis"  # [-] the loop or map run: rheotaxis (Fig 7.9), station holding (Figs 7.10, 7.12), vortex map (Fig 7.11), calibration (§7.5.4)
    foil: FoilSpec = field(default_factory=FoilSpec)
    sensors: SensorSpec = field(default_factory=SensorSpec)
    flow: FlowSpec = field(default_factory=FlowSpec)
    truth: TruthSpec = field(default_factory=TruthSpec)
    loop: LoopSpec = field(default_factory=LoopSpec)  # [-] the loop: step, duration, gain, set point and nominal initial value
    filter: FilterSpec = field(default_factory=FilterSpec)
    seeds: SeedSpec = field(default_factory=SeedSpec)
    validation: LoopValidation = field(default_factory=LoopValidation)
    vortex: VortexSpec = field(default_factory=VortexSpec)  # [-] the single-vortex observability map (Fig 7.11) and the rings its verdict samples
    calibration: CalibrationSpec = field(default_factory=CalibrationSpec)
    street: StreetSpec = field(default_factory=StreetSpec)
    particles: ParticleSpec = field(default_factory=ParticleSpec)  # [-] the particle filter on the reduced single-vortex model (7.33) (station_holding_low_re)
    solver: SolverSpec = field(default_factory=SolverSpec)

    def __post_init__(self) -> None:
        if self.study != "lateral_line_closed_loop":
            raise ProblemValueError("study", f"must be 'lateral_line_closed_loop', got {self.study!r}")
        if not isinstance(self.title, str):
            raise ProblemTypeError("title", f"expected a string, got {self.title!r}")
        if self.scenario not in SCENARIOS:
            raise ProblemValueError("scenario", f"must be one of {', '.join(SCENARIOS)}, got {self.scenario!r}")
        wanted = "grid" if self.scenario == "vortex_observability" else "simulate"
        if self.solver.method != wanted:
            raise ProblemValueError("solver.method", f"scenario {self.scenario!r} runs with method {wanted!r}, got {self.solver.method!r}")
        if self.scenario in ("vortex_observability", "calibration_bootstrap"):
            return
        if self.scenario == "station_holding_low_re":
            self._check_low_re()
            return
        _foil(self.foil.R, self.truth.xi0, "foil.R", "truth.xi0")
        ax = self.q_axis_values()
        lo, hi = self.seeds.q0_range
        if not (ax[0] <= lo and hi <= ax[-1] and ax[0] <= self.loop.q0 <= ax[-1]):
            raise ProblemValueError("seeds.q0_range", f"initial values must lie on the filter's {self.q_axis} grid "
                                                      f"[{ax[0]:g}, {ax[-1]:g}]")
        if not ax[0] < self.loop.target < ax[-1]:
            raise ProblemValueError("loop.target", f"must lie inside the {self.q_axis} grid")
        if self.scenario == "station_holding_high_re":
            d = self.filter.d.values()
            if not d[0] <= self.truth.d <= d[-1]:
                raise ProblemValueError("truth.d", f"must lie on the filter's d grid [{d[0]:g}, {d[-1]:g}] cm")
            for where, z in (("flow.x_obs", complex(self.flow.x_obs, 0.0)), ("truth.x_obs", complex(self.truth.x_obs, 0.0))):
                if not bool(self.model_foil().contains(z)) or z.real > self.model_foil().nose.real - self.filter.d.stop / 2:
                    raise ProblemValueError(where, "the obstacle must sit upstream of the nose, clear of the foil")
        else:
            u = self.filter.U.values()
            if not u[0] <= self.truth.U <= u[-1]:
                raise ProblemValueError("truth.U", f"must lie on the filter's U grid [{u[0]:g}, {u[-1]:g}] m/s")

    def _check_low_re(self) -> None:
        _foil(self.foil.R, self.truth.xi0, "foil.R", "truth.xi0")
        lo, hi = self.seeds.q0_range
        ylo, yhi = self.particles.y_obs
        if not (ylo <= lo and hi <= yhi and ylo <= self.loop.q0 <= yhi):
            raise ProblemValueError("seeds.q0_range", f"initial values must lie in the particles' y_obs prior [{ylo:g}, {yhi:g}]")
        nose = self.model_foil().nose.real
        for where, x in (("flow.x_obs", self.flow.x_obs), ("truth.x_obs", self.truth.x_obs)):
            if not x < nose - self.truth.d:
                raise ProblemValueError(where, f"the obstacle must sit upstream of the nose ({nose:.3g} cm) by more than its diameter")
        if not self.street.x_end > self.truth_foil().trailing_edge.real:
            raise ProblemValueError("street.x_end", "must lie downstream of the trailing edge")

    # --- the pieces -----------------------------------------------------------------------
    @property
    def q_axis(self) -> str:
        """The filter axis of the controlled coordinate."""
        return "alpha_deg" if self.scenario == "rheotaxis" else "y_obs"

    @property
    def aux_axis(self) -> str:
        """The filter's other axis (the speed, or the obstacle diameter)."""
        return "U" if self.scenario == "rheotaxis" else "d"

    def q_axis_values(self) -> np.ndarray:
        return getattr(self.filter, self.q_axis).values()

    def model_foil(self) -> JoukowskiFoil:
        return self.foil.build()

    def truth_foil(self) -> JoukowskiFoil:
        return JoukowskiFoil(R=self.foil.R, xi0=self.truth.xi0)

    def model_line(self) -> LateralLine:
        return self.sensors.line(self.model_foil())

    def truth_line(self) -> LateralLine:
        return self.sensors.line(self.truth_foil(), offset_deg=self.truth.flow_offset_deg, length=self.truth.flow_length)

    def model_flow(self) -> FoilUniformFlow | FoilObstacleFlow:
        if self.scenario == "rheotaxis":
            return FoilUniformFlow(foil=self.model_foil(), U=self.flow.U)
        return FoilObstacleFlow(foil=self.model_foil(), U=self.flow.U, x_obs=self.flow.x_obs)

    def truth_flow(self) -> FoilUniformFlow | FoilObstacleFlow:
        if self.scenario == "rheotaxis":
            return FoilUniformFlow(foil=self.truth_foil(), U=self.truth.U)
        return FoilObstacleFlow(foil=self.truth_foil(), U=self.truth.U, x_obs=self.truth.x_obs, d=self.truth.d)

    def truth_values(self) -> dict:
        """The true values of the filter's axes that do not move (``U`` or ``d``) and the set point."""
        aux = self.truth.U if self.scenario == "rheotaxis" else self.truth.d
        return {self.aux_axis: aux, "target": self.loop.target}

    def initial_values(self) -> np.ndarray:
        """The nominal ``q0`` followed by the ``seeds.n`` seeded draws."""
        rng = np.random.default_rng(self.seeds.seed)
        lo, hi = self.seeds.q0_range
        return np.r_[self.loop.q0, rng.uniform(lo, hi, self.seeds.n)]

    def simulate(self):
        """Fly every run (:func:`trajopt.problems.lateral_line_loop.scenarios.fly`)."""
        from trajopt.problems.lateral_line_loop.scenarios import fly

        if self.scenario == "vortex_observability":
            raise ProblemValueError("solver.method", "the vortex map is a grid problem: use method 'grid'")
        if self.scenario == "calibration_bootstrap":
            from trajopt.problems.lateral_line_loop.calibration import fly_calibration

            return fly_calibration(self)
        if self.scenario == "station_holding_low_re":
            from trajopt.problems.lateral_line_loop.low_re import fly_low_re

            return fly_low_re(self)
        return fly(self)

    # --- the vortex map (GridProblem) -------------------------------------------------------
    @property
    def objective_metric(self) -> str:
        return "unobservability_index"

    @property
    def sense(self) -> str:
        return "min"

    def decision_grid(self) -> dict[str, np.ndarray]:
        """Candidate vortex positions ``{"x": (n_x,), "y": (n_y,)}``, cm."""
        if self.scenario != "vortex_observability":
            raise ProblemValueError("solver.method", f"scenario {self.scenario!r} is a closed loop: use method 'simulate'")
        return {"x": self.vortex.x.values(), "y": self.vortex.y.values()}

    def evaluate(self, points: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
        """ξ and the condition number at vortex positions (status 1 inside or against the foil)."""
        from trajopt.lateral_line.vortex_observability import vortex_observability

        v = self.vortex
        out = vortex_observability(self.model_line(), self.flow.U, 0.0, points["x"], points["y"], v.gamma, tuple(v.eps),
                                   self.sensors.sigmas())
        status = out.pop("status")
        return out, status

    def describe(self) -> dict:
        return {"scenario": self.scenario, "truth": dict(vars(self.truth)), "seeds": self.seeds.n + 1}
