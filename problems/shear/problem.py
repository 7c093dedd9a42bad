"""Study: altitude-induced speed regulation in shear flow (Chapter 4; Figs 4.3–4.6).

Vehicles that hold their flow-relative speed regulate their ground speed by changing altitude
in the log wind profile (4.4). Four scenarios, one problem file each:

* ``feasibility`` (``shear_feasibility.toml``, Fig 4.3): the Theorem 5 map of straight
  trajectories over (γ0, s0) in a uniform shear flow, solved by ``method="grid"`` (map.nc);
  the circle map of Fig 4.3(c) and closed-loop checks are the validation;
* ``parallel`` (``speed_regulation_parallel.toml``, Fig 4.4): Corollary 3 / Proposition 1;
* ``splay`` (``splay_aerosonde.toml``, Fig 4.5; ``splay_estimated_flow.toml``, Fig 4.6):
  Corollary 4 / Proposition 2, on the Aerosonde-like model (4.1), with the grid Bayes filter
  in the loop when ``estimation.enabled``.

Bad input fails on construction with the field named: altitudes at or below ``flow.h0``,
climb-rate limits ≤ 0, and speed targets Theorem 5 rules out (``control.speed``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from trajopt.problems.spec import GridSpec, decision_values
from trajopt.solvers.protocols import ScenarioOutcome
from trajopt.control.parallel import ParallelFormation
from trajopt.control.speed_regulation import ClimbRateControl, SpeedConsensus
from trajopt.control.splay import PhasePotential, SplaySteering, phase_spacing_error
from trajopt.errors import ProblemValueError, check_budget
from trajopt.shear.feasibility import circle_feasibility, straight_feasibility
from trajopt.flows import RankineVortex, UniformFlow
from trajopt.flows.shear import LogShearFlow
from trajopt.shear.estimation import SHEAR_PARAMETERS, ShearFlowEstimator
from trajopt.shear.loop import ShearController, ShearStart, ShearTrace, fly_shear
from trajopt.vehicles.aerosonde import Aerosonde
from trajopt.vehicles.shear3d import ShearParticles

__all__ = ["ShearFlowSpec", "VehicleSpec", "ControlSpec", "StartSpec", "SimulationSpec", "EstimationSpec",
           "MapSpec", "ValidationSpec", "SolverSpec", "ShearStudy"]


#: arrays of the grid filter's size it keeps while it updates (log posterior, likelihood, work copies)
_FILTER_ARRAYS = 4
#: most vehicles of one fleet (6 in the shipped files; each one's trajectory is recorded)
MAX_VEHICLES = 1_000

@dataclass(frozen=True)
class ShearFlowSpec:
    """The flow (4.3): log profile (4.4) times a uniform flow or a unit-peak Rankine vortex."""

    horizontal: Literal["uniform", "rankine"] = "uniform"  # [-] horizontal flow the log profile (4.4) scales: uniform (3.33) or unit-peak Rankine vortex (3.34)
    w_ref: float = 25.7  # [m/s] reference wind speed W_ref at h_ref (4.4)
    h0: float = 12.0  # [m] roughness height h0 shaping the vertical gradient of (4.4)
    h_ref: float = 1000.0  # [m] reference altitude h_ref of (4.4)
    psi: float = 1.0  # [-] speed of the uniform horizontal flow, as a multiple of the log-profile wind speed (4.4)
    heading: float = 0.0  # [rad] direction of the uniform horizontal flow from the x axis
    r_max: float = 20_100.0  # [m] radius of maximum wind of the Rankine horizontal flow
    mu: float = 0.6  # [-] decay exponent μ of the Rankine flow outside r_max

    def __post_init__(self) -> None:
        if not (math.isfinite(self.w_ref) and self.w_ref > 0):
            raise ProblemValueError("flow.w_ref", f"must be finite and > 0, got {self.w_ref}")
        try:
            self.build()
        except ProblemValueError as exc:
            raise ProblemValueError(f"flow.{exc.field}", str(exc).split(": ", 1)[-1]) from None

    def build(self) -> LogShearFlow:
        hor = (UniformFlow(psi=self.psi, heading=self.heading) if self.horizontal == "uniform"
               else RankineVortex(r_max=self.r_max, v_max=1.0, mu=self.mu))
        return LogShearFlow(w_ref=self.w_ref, h0=self.h0, h_ref=self.h_ref, horizontal=hor)

    def truth(self) -> dict[str, float]:
        return {"W_ref": self.w_ref, "h0": self.h0, "r_max": self.r_max, "mu": self.mu}


@dataclass(frozen=True)
class VehicleSpec:
    """``n`` vehicles; flow-relative speeds ``speed`` or drawn from ``speed_range`` (m/s)."""

    n: int = 6  # [count] number of vehicles
    model: Literal["kinematic", "aerosonde"] = "kinematic"  # [-] vehicle model: kinematic, constant flow-relative speed (4.5), or Aerosonde-like airspeed dynamics (4.1)
    speed: float = 25.7  # [m/s] flow-relative speed v0 of every vehicle (the Aerosonde's cruise speed)
    speed_range: tuple[float, float] | None = None  # [m/s] [low, high] to draw each vehicle's flow-relative speed from (unset: speed)
    climb_rate_max: float = 5.0  # [m/s] climb-rate bound z2_max
    turn_rate_max: float = 0.5  # [rad/s] turn-rate bound (also the course-rate saturation ν_max)
    speed_hold_gain: float = 0.2  # [1/s] airspeed-hold throttle gain K_T of the Aerosonde model

    def __post_init__(self) -> None:
        if self.n < 1:
            raise ProblemValueError("vehicles.n", f"must be >= 1, got {self.n}")
        check_budget("vehicles.n", self.n, limit=MAX_VEHICLES, what="vehicles")
        if not self.climb_rate_max > 0:
            raise ProblemValueError("vehicles.climb_rate_max", f"must be > 0, got {self.climb_rate_max}")
        if not self.turn_rate_max > 0:
            raise ProblemValueError("vehicles.turn_rate_max", f"must be > 0, got {self.turn_rate_max}")
        if not self.speed > 0:
            raise ProblemValueError("vehicles.speed", f"must be > 0, got {self.speed}")
        if self.speed_range is not None and not 0 < self.speed_range[0] <= self.speed_range[1]:
            raise ProblemValueError("vehicles.speed_range", f"need 0 < low <= high, got {self.speed_range}")

    def speeds(self, rng: np.random.Generator) -> np.ndarray:
        if self.speed_range is None:
            return np.full(self.n, float(self.speed))
        return rng.uniform(self.speed_range[0], self.speed_range[1], self.n)


@dataclass(frozen=True)
class ControlSpec:
    """Laws: (3.55) or (4.29) steering, (4.22) speed consensus, (4.25) climb-rate control.

    ``course_gain`` is ``K_γ`` of (3.55) (1/s) or of (4.29) (s/m²; dimensionless value
    ``K_γ · speed · radius``); ``phase_weight`` is the dimensionless weight of ``U`` in (4.27)
    (see :class:`trajopt.control.splay.SplaySteering`).
    """

    speed: float = 35.98  # [m/s] common ground speed s0 of the speed consensus (4.22)
    speed_gain: float = 0.1  # [1/s] speed-consensus gain K_sp of (4.22)
    course_gain: float = 0.1  # [1/s or s/m²] steering gain K_γ of (3.55) (parallel) or (4.29) (splay)
    climb_gain: float = 0.1  # [1/s] climb-rate control gain K_λ of (4.25)
    informed: int = 3  # [count] vehicles informed of the reference (a_k0 = 1)
    course: float = 0.7853981633974483  # [rad] common course γ0 of the parallel formation
    radius: float = 20_100.0  # [m] radius |ω0|⁻¹ of the splay circular formation
    center_x: float = 6_700.0  # [m] x coordinate of the splay formation's centre c0
    center_y: float = 0.0  # [m] y coordinate of the splay formation's centre c0
    phase_weight: float = 1.0  # [-] weight of the phase potential U in the composite potential (4.27)
    altitude_band: tuple[float, float] = (100.0, 5000.0)  # [m] [low, high] altitudes the climb demand keeps the vehicles within

    def __post_init__(self) -> None:
        for name in ("speed", "speed_gain", "course_gain", "climb_gain", "radius"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ProblemValueError(f"control.{name}", f"must be finite and > 0, got {v}")
        if self.informed < 1:
            raise ProblemValueError("control.informed", "at least one vehicle must be informed (Corollaries 3, 4)")
        if not (math.isfinite(self.phase_weight) and self.phase_weight >= 0):
            raise ProblemValueError("control.phase_weight", f"must be finite and >= 0, got {self.phase_weight}")
        if not 0 < self.altitude_band[0] < self.altitude_band[1]:
            raise ProblemValueError("control.altitude_band", f"need 0 < low < high, got {self.altitude_band}")

    @property
    def center(self) -> complex:
        return complex(self.center_x, self.center_y)


@dataclass(frozen=True)
class StartSpec:
    """Initial state: altitude (m), position spread (m) about the formation, seed."""

    altitude: float = 300.0  # [m] initial altitude of every vehicle
    spread: float = 2000.0  # [m] standard deviation of the initial positions about the formation
    seed: int = 1  # [-] seed of the initial positions, headings, speeds and the measurement noise


@dataclass(frozen=True)
class SimulationSpec:
    """RK4 step and duration (s)."""

    t_final: float = 3000.0  # [s] duration of the run
    dt: float = 0.5  # [s] RK4 step
    record_every: int = 10  # [count] steps between recorded samples

    def __post_init__(self) -> None:
        if not 0 < self.t_final < float("inf"):
            raise ProblemValueError("simulation.t_final", f"must be finite and > 0 s, got {self.t_final}")
        if not (self.dt > 0 and self.dt <= self.t_final):
            raise ProblemValueError("simulation.dt", f"need 0 < dt <= t_final, got dt={self.dt}, t_final={self.t_final}")
        if self.record_every < 1:
            raise ProblemValueError("simulation.record_every", "must be >= 1")


@dataclass(frozen=True)
class EstimationSpec:
    """The 4-D grid Bayes filter over (W_ref, h0, r_max, μ) and the flow noise (Fig 4.6)."""

    enabled: bool = False  # [-] fly with the grid Bayes filter in the loop (Fig 4.6)
    points: int = 25  # [count] filter grid nodes per parameter axis
    every: float = 180.0  # [s] interval between filter updates
    sigma_horizontal: float = 2.0  # [m/s] noise standard deviation of each measured horizontal flow component
    sigma_vertical: float = 1.0  # [m/s] noise standard deviation of the vertical flow measurement
    w_ref: tuple[float, float] = (10.0, 40.0)  # [m/s] prior bounds [low, high] of W_ref
    h0: tuple[float, float] = (2.0, 30.0)  # [m] prior bounds [low, high] of h0
    r_max: tuple[float, float] = (5_000.0, 40_000.0)  # [m] prior bounds [low, high] of r_max
    mu: tuple[float, float] = (0.2, 1.0)  # [-] prior bounds [low, high] of μ

    def __post_init__(self) -> None:
        if not self.every > 0:
            raise ProblemValueError("estimation.every", f"must be > 0, got {self.every}")
        if not 0 < self.sigma_horizontal < float("inf"):
            raise ProblemValueError("estimation.sigma_horizontal", f"must be finite and > 0 m/s, got {self.sigma_horizontal}")
        if not 0 <= self.sigma_vertical < float("inf"):
            raise ProblemValueError("estimation.sigma_vertical", f"must be finite and >= 0 m/s, got {self.sigma_vertical}")
        if self.points < 2:
            raise ProblemValueError("estimation.points", f"must be >= 2, got {self.points}")
        check_budget("estimation.points", self.points**4, item_bytes=_FILTER_ARRAYS * 8,
                     what="filter grid nodes (points⁴ over W_ref, h0, r_max, μ)")
        for name in ("w_ref", "h0", "r_max", "mu"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ProblemValueError(f"estimation.{name}", f"need low < high, got {(lo, hi)}")
        if not self.h0[0] > 0:
            raise ProblemValueError("estimation.h0", "roughness heights must be > 0")

    def build(self, h_ref: float) -> ShearFlowEstimator:
        bounds = dict(zip(SHEAR_PARAMETERS, (self.w_ref, self.h0, self.r_max, self.mu)))
        return ShearFlowEstimator(bounds, self.points, (self.sigma_horizontal, self.sigma_horizontal), h_ref)


@dataclass(frozen=True)
class MapSpec:
    """Fig 4.3 grids: straight (γ0, s0) and circle centres (x, y) at speed ``circle_speed``."""

    gamma0: GridSpec = field(default_factory=lambda: GridSpec(0.0, 2 * math.pi, 73))  # [rad] course axis γ0 of the straight-trajectory feasibility map (Fig 4.3a)
    s0: GridSpec = field(default_factory=lambda: GridSpec(5.0, 55.0, 51))  # [m/s] ground-speed axis s0 of the straight-trajectory feasibility map
    v0: float = 25.7  # [m/s] flow-relative speed v0 of the maps' vehicle
    altitude_max: float = 5000.0  # [m] highest altitude the maps admit
    circle_speed: float = 42.662  # [m/s] ground speed s_d of the circles of the circle-centre map (Fig 4.3c)
    circle_x: GridSpec = field(default_factory=lambda: GridSpec(-40_000.0, 40_000.0, 41))  # [m] x axis of the circle-centre map
    circle_y: GridSpec = field(default_factory=lambda: GridSpec(-40_000.0, 40_000.0, 41))  # [m] y axis of the circle-centre map
    check_feasible: tuple[float, float] = (5.497787143782138, 30.0)  # [rad, m/s] (γ0, s0) of a straight trajectory the validation flies and expects feasible
    check_infeasible: tuple[float, float] = (3.141592653589793, 30.0)  # [rad, m/s] (γ0, s0) of a straight trajectory the validation flies and expects infeasible

    def __post_init__(self) -> None:
        if not self.v0 > 0:
            raise ProblemValueError("map.v0", f"must be > 0, got {self.v0}")
        if np.any(decision_values(self.s0) <= 0):
            raise ProblemValueError("map.s0", "speeds must be > 0")


@dataclass(frozen=True)
class ValidationSpec:
    """Tolerances of the verdict (see :mod:`trajopt.problems.shear.validate`)."""

    speed_tol: float = 0.05  # [m/s] bound on max_k |s_k − s0| at the end
    course_tol: float = 0.01  # [rad] bound on max_k |γ_k − γ0| at the end (parallel)
    phase_tol: float = 0.1  # [rad] bound on the sorted phase gaps' deviation from 2π/n (splay)
    center_tol: float = 1000.0  # [m] bound on each circle centre's distance from c0 (splay)
    estimate_rtol: float = 0.1  # [-] relative error allowed in the MAP estimates of W_ref and r_max
    h0_rtol: float = 0.1  # [-] relative error allowed in the MAP estimate of h0 against the truth (with estimation)
    mu_rtol: float = 0.1  # [-] relative error allowed in the MAP estimate of μ against the truth (with estimation)
    settle_fraction: float = 0.5  # [-] fraction of the run after which the climb-rate bound is checked


@dataclass(frozen=True)
class SolverSpec:
    method: Literal["simulate", "grid"] = "simulate"  # [-] default method of trajopt run: simulate the loop, or grid (the feasibility map)


@dataclass(frozen=True)
class ShearStudy:
    """A Chapter 4 scenario (see the module docstring)."""

    study: str = "shear_speed_regulation"  # [-] study key of the problem file
    scenario: Literal["feasibility", "parallel", "splay"] = "parallel"  # [-] feasibility map (Fig 4.3), parallel formation (Fig 4.4) or splay formation (Figs 4.5–4.6)
    flow: ShearFlowSpec = field(default_factory=ShearFlowSpec)
    vehicles: VehicleSpec = field(default_factory=VehicleSpec)
    control: ControlSpec = field(default_factory=ControlSpec)
    start: StartSpec = field(default_factory=StartSpec)
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    estimation: EstimationSpec = field(default_factory=EstimationSpec)
    map: MapSpec = field(default_factory=MapSpec)
    validation: ValidationSpec = field(default_factory=ValidationSpec)
    solver: SolverSpec = field(default_factory=SolverSpec)  # [-] default method of trajopt run
    title: str = ""  # [-] free-text title of the problem file, shown in the report

    def __post_init__(self) -> None:
        flow = self.flow.build()
        if not self.start.altitude > flow.h0:
            raise ProblemValueError("start.altitude", f"must be above the roughness height flow.h0 = {flow.h0} m "
                                                      f"(the log profile (4.4) is undefined there), got {self.start.altitude}")
        if not self.control.altitude_band[0] > flow.h0:
            raise ProblemValueError("control.altitude_band", f"low end must be above flow.h0 = {flow.h0} m")
        if self.scenario == "feasibility":
            if self.solver.method != "grid":
                raise ProblemValueError("solver.method", "the feasibility scenario is a map: use 'grid'")
            return
        if self.solver.method != "simulate":
            raise ProblemValueError("solver.method", f"the {self.scenario} scenario is a closed loop: use 'simulate'")
        if self.control.informed > self.vehicles.n:
            raise ProblemValueError("control.informed", f"at most vehicles.n = {self.vehicles.n}")
        self._check_theorem5(flow)

    # ------------------------------------------------------------------ Theorem 5 on the target
    def _speeds_bounds(self) -> tuple[float, float]:
        v = self.vehicles
        return (v.speed, v.speed) if v.speed_range is None else v.speed_range

    def _check_theorem5(self, flow: LogShearFlow) -> None:
        band = self.control.altitude_band
        for v0 in self._speeds_bounds():
            if self.scenario == "parallel":
                res = straight_feasibility(flow, self.control.speed, self.control.course, v0, band)
                ok = bool(np.all(res.feasible))
            else:
                ok = bool(circle_feasibility(flow, self.control.center, self.control.radius, self.control.speed, v0,
                                             altitude_band=band))
                res = None
            if not ok:
                what = "straight course control.course" if self.scenario == "parallel" else "circle control.center/radius"
                raise ProblemValueError("control.speed", f"{self.control.speed:g} m/s is infeasible on the {what} for "
                                                         f"flow-relative speed {v0:g} m/s (Theorem 5: no altitude in "
                                                         f"{band} gives a flow speed of (4.16) that is real, positive "
                                                         f"and below v0)")

    # ------------------------------------------------------------------ grid (Fig 4.3 map)
    @property
    def objective_metric(self) -> str:
        return "altitude"

    @property
    def sense(self) -> str:
        return "min"

    def decision_grid(self) -> dict[str, np.ndarray]:
        return {"gamma0": decision_values(self.map.gamma0), "s0": decision_values(self.map.s0)}

    def evaluate(self, points: dict[str, np.ndarray]) -> tuple[dict[str, np.ndarray], np.ndarray]:
        res = straight_feasibility(self.flow.build(), points["s0"], points["gamma0"], self.map.v0, self.map_band())
        alt = np.where(res.feasible, res.altitude, np.inf)
        return {"altitude": alt, "feasible": res.feasible.astype(float)}, np.zeros(alt.shape, dtype=int)

    def map_band(self) -> tuple[float, float]:
        """Altitudes the maps admit: ``control.altitude_band[0]`` to ``map.altitude_max`` (m)."""
        return (self.control.altitude_band[0], self.map.altitude_max)

    def circle_map(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fig 4.3(c): circles of radius ``control.radius`` at ``map.circle_speed`` in the sheared Rankine
        vortex of ``flow`` (``flow.r_max``, ``flow.mu``, whatever ``flow.horizontal`` is)."""
        xs, ys = decision_values(self.map.circle_x), decision_values(self.map.circle_y)
        cen = xs[None, :] + 1j * ys[:, None]
        f = self.flow
        rankine = LogShearFlow(w_ref=f.w_ref, h0=f.h0, h_ref=f.h_ref, horizontal=RankineVortex(r_max=f.r_max, v_max=1.0, mu=f.mu))
        ok = circle_feasibility(rankine, cen, self.control.radius, self.map.circle_speed, self.map.v0,
                                altitude_band=self.map_band())
        return xs, ys, ok

    # ------------------------------------------------------------------ closed loop
    def build_loop(self, n: int | None = None, speeds: np.ndarray | None = None, course: float | None = None,
                   speed: float | None = None):
        """Vehicles, controller and start of the scenario (optionally overridden, for the validation)."""
        rng = np.random.default_rng(self.start.seed)
        n = self.vehicles.n if n is None else n
        v0 = self.vehicles.speeds(rng)[:n] if speeds is None else np.asarray(speeds, float)
        flow = self.flow.build()
        veh = ShearParticles(flow, speed=v0, climb_rate_max=self.vehicles.climb_rate_max,
                             turn_rate_max=self.vehicles.turn_rate_max)
        c = self.control
        informed = np.arange(n) < min(c.informed, n)
        s_ref = c.speed if speed is None else speed
        if self.scenario == "splay":
            steer = SplaySteering(radius=c.radius, center=c.center, gain=c.course_gain, phase=PhasePotential(n),
                                  phase_weight=c.phase_weight, informed=informed, nu_max=self.vehicles.turn_rate_max)
            ang = rng.uniform(0, 2 * np.pi, n)
            r0 = c.center + c.radius * np.exp(1j * ang) + rng.normal(0, self.start.spread, n)
            th0 = ang + np.pi / 2
        else:
            steer = ParallelFormation(course=c.course if course is None else course, gain=c.course_gain,
                                      informed=informed, nu_max=self.vehicles.turn_rate_max)
            r0 = rng.normal(0, self.start.spread, n) + 1j * rng.normal(0, self.start.spread, n)
            th0 = rng.uniform(0, 2 * np.pi, n)
        ctl = ShearController(steer, SpeedConsensus(s_ref, c.speed_gain, informed), ClimbRateControl(c.climb_gain),
                              c.altitude_band)
        start = ShearStart(r=r0, theta=th0, z1=np.full(n, self.start.altitude), z2=np.zeros(n))
        return veh, ctl, start

    def aerosonde(self) -> Aerosonde | None:
        if self.vehicles.model != "aerosonde":
            return None
        return Aerosonde(cruise_speed=self.vehicles.speed, speed_hold_gain=self.vehicles.speed_hold_gain)

    def fly(self, **overrides) -> ShearTrace:
        veh, ctl, start = self.build_loop(**overrides)
        e = self.estimation
        return fly_shear(veh, ctl, start, t_final=self.simulation.t_final, dt=self.simulation.dt,
                         record_every=self.simulation.record_every, aerosonde=self.aerosonde(),
                         estimator=e.build(self.flow.h_ref) if e.enabled else None, estimate_every=e.every,
                         vertical_noise=e.sigma_vertical if e.enabled else 0.0, seed=self.start.seed)

    def simulate(self) -> ScenarioOutcome:
        """Fly the scenario (``method="simulate"``)."""
        tr = self.fly()
        s0 = self.control.speed
        speed_err = float(np.max(np.abs(tr.speed[-1] - s0)))
        extra: dict = {"final_speed_consensus_error": speed_err,
                       "truth": self.flow.truth() if self.flow.horizontal == "rankine" else
                       {"W_ref": self.flow.w_ref, "h0": self.flow.h0, "psi": self.flow.psi},
                       "final_estimate": ({p: float(tr.estimates[p][-1]) for p in SHEAR_PARAMETERS}
                                          if tr.estimates else None),
                       "final_altitudes": tr.z1[-1].tolist()}
        if self.scenario == "splay":
            extra["final_phase_spacing_error"] = float(phase_spacing_error(tr.course[-1]))
        x = {"final_speed": tr.speed[-1].tolist(), "final_altitude": tr.z1[-1].tolist()}
        msg = f"{self.scenario} flown for {self.simulation.t_final:g} s: speed consensus error {speed_err:.3g} m/s"
        return ScenarioOutcome(x=x, objective=speed_err, message=msg, extra=extra, details=tr)
