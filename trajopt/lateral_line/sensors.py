"""A multi-modal artificial lateral line on a Joukowski foil: measurements and their information.

* :class:`LateralLine` — flow sensors protruding ``length`` cm along the outward surface
  normal and pressure sensors flush with the surface, at polar angles (degrees) about the
  origin of (7.1); the measurement vector (7.14) and its parameter Jacobian.
* :func:`flow_sensor_jacobians`, :func:`pressure_jacobians` — sensitivities of candidate
  sensors' measurements to the flow parameters, batched over operating points.
* :func:`flow_sensor_information`, :func:`pressure_pair_information`,
  :func:`empirical_flow_sensor_information` — one Gramian per candidate sensor (and per
  candidate pressure pair), computed once, so a configuration's Gramian is a sum (7.18).
* :class:`SensorGroup`, :class:`DesignGramians` — that information in the form the subset
  solvers take (``solvers.subset``, ``solvers.greedy``, ``solvers.convex``, ``solvers.milp``).
* :class:`Angles` — a tuple of polar angles in degrees (the decision of a placement).

Measurement kinds of a flow sensor at its tip ``z_tip`` (the flow ``f = u + iv`` in m/s):

``"total"``
    the flow ``f`` itself, two real components (Re, Im) — the §7.3 analysis and (7.22);
``"speed_sq"``
    ``|f|²``, (m/s)²;
``"normal_sq"``
    ``⟨f, e_n⟩²`` with ``e_n`` the unit normal of the body surface at the mount point —
    (7.12) as written, (m/s)²;
``"tangential_sq"``
    ``⟨f, e_t⟩²`` with ``e_t`` the surface tangent, i.e. the flow across a beam that stands
    along the normal (§7.5.2: the IPMC responds to the flow tangential to the body), (m/s)².

Pressure (7.13) is ``P − C = −ρ|f|²/2`` on the surface, reported in kPa; the measurements are
all pairwise differences ``ΔP_ij = P_i − P_j``, i < j, in the order of (7.14).

Parameters of the uniform flow are ``θ = (U, α)`` (m/s, rad). With
``parameterisation="log_speed"`` (the default of the placement study) the Gramian is taken in
``(ln U, α)``: a relative perturbation of the speed, so that every element scales as U² and
the metrics do not depend on the unit of speed; ``"raw"`` keeps ``(U, α)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.foil import FoilFlow, JoukowskiFoil
from trajopt.gramian import fisher_information, gramian_from_differences, metric, metric_sense, perturbation_batch

__all__ = [
    "MEASUREMENTS",
    "PARAMETERISATIONS",
    "KPA_PER_PA",
    "Angles",
    "LateralLine",
    "sensor_tips",
    "flow_sensor_jacobians",
    "pressure_jacobians",
    "flow_sensor_information",
    "pressure_pair_information",
    "empirical_flow_sensor_information",
    "pair_indices",
    "SensorGroup",
    "DesignGramians",
    "AGGREGATES",
]

MEASUREMENTS = ("total", "speed_sq", "normal_sq", "tangential_sq")
PARAMETERISATIONS = ("log_speed", "raw")
AGGREGATES = ("nominal", "worst", "sum")
#: kPa per Pa: pressures are reported in kPa, the unit of the noise levels of Chapter 7.
KPA_PER_PA = 1e-3


class Angles(tuple):
    """Polar angles in degrees, a tuple of floats that formats element-wise.

    ``f"{Angles((84.9, 105.6)):g}"`` gives ``"[84.9, 105.6]"``, so a one-line summary of a
    decision prints the same way whether a value is one number or a list of angles.
    """

    def __new__(cls, values: ArrayLike = ()) -> Angles:
        return super().__new__(cls, (float(v) for v in np.asarray(values, dtype=float).reshape(-1)))

    def __format__(self, spec: str) -> str:
        return "[" + ", ".join(format(v, spec) for v in self) + "]"


def _check_measurement(kind: str, field_name: str = "measurement") -> str:
    if kind not in MEASUREMENTS:
        raise ProblemValueError(field_name, f"unknown measurement {kind!r}; accepted: {', '.join(MEASUREMENTS)}")
    return kind


def _check_param(kind: str, field_name: str = "parameterisation") -> str:
    if kind not in PARAMETERISATIONS:
        raise ProblemValueError(field_name, f"unknown parameterisation {kind!r}; accepted: {', '.join(PARAMETERISATIONS)}")
    return kind


def _angles(values: ArrayLike, field_name: str) -> NDArray[np.float64]:
    a = np.asarray(values, dtype=float).reshape(-1)
    if not np.all(np.isfinite(a)):
        raise ProblemValueError(field_name, "every polar angle must be finite (degrees)")
    return a


def sensor_tips(foil: JoukowskiFoil, polar_deg: ArrayLike, length: float) -> tuple[NDArray, NDArray, NDArray]:
    """Tip positions, surface normals and tangents of sensors protruding ``length`` cm.

    Parameters
    ----------
    foil : JoukowskiFoil
    polar_deg : array_like, shape (n,)
        Polar angles of the mount points about the origin of (7.1), degrees.
    length : float
        Protrusion along the outward normal, cm (≥ 0; 0 is flush).

    Returns
    -------
    (tips, normals, tangents) : complex ndarrays of shape (n,)
    """
    if not (np.isfinite(length) and length >= 0):
        raise ProblemValueError("length", f"must be >= 0 cm, got {length}")
    a = _angles(polar_deg, "polar_deg")
    n = foil.normal(a)
    return foil.surface_point(a) + float(length) * n, n, 1j * n


def _batched(z: NDArray, theta: NDArray) -> NDArray:
    """Positions broadcast behind the leading batch of ``theta`` (the Flow protocol)."""
    return np.broadcast_to(z, theta.shape[:-1] + z.shape)


def _theta(flow: FoilFlow, theta: ArrayLike | None) -> NDArray:
    th = np.asarray(flow.params if theta is None else theta, dtype=float)
    if th.ndim == 0 or th.shape[-1] != len(flow.param_names):
        raise ProblemValueError("theta", f"last axis must have length {len(flow.param_names)}, got shape {th.shape}")
    return th


def _measure(f: NDArray, kind: str, direction: NDArray | None) -> NDArray:
    if kind == "total":
        return f
    if kind == "speed_sq":
        return f.real**2 + f.imag**2
    c = np.real(np.conj(direction) * f)
    return c * c


def _measure_sensitivity(f: NDArray, df: NDArray, kind: str, direction: NDArray | None) -> NDArray:
    """Real Jacobian rows of one measurement kind: shape f.shape + (Q, G), Q = 2 for total."""
    if kind == "total":
        return np.stack([df.real, df.imag], axis=-2)
    if kind == "speed_sq":
        return (2.0 * np.real(np.conj(f)[..., None] * df))[..., None, :]
    e = np.conj(direction)[..., None]
    c = np.real(np.conj(direction) * f)[..., None]
    return (2.0 * c * np.real(e * df))[..., None, :]


def _reparameterise(jac: NDArray, u: NDArray, parameterisation: str) -> NDArray:
    """Chain rule to ``(ln U, α, ...)``: the U column times U (``u`` of the leading batch shape)."""
    if parameterisation == "raw":
        return jac
    out = jac.copy()
    out[..., 0] = jac[..., 0] * u.reshape(u.shape + (1,) * (jac.ndim - 1 - u.ndim))
    return out


def flow_sensor_jacobians(
    flow: FoilFlow,
    polar_deg: ArrayLike,
    *,
    length: float = 1.0,
    measurement: str = "total",
    theta: ArrayLike | None = None,
    parameterisation: str = "raw",
) -> NDArray[np.float64]:
    """Sensitivities of flow-sensor measurements to the flow parameters.

    Parameters
    ----------
    flow : foil flow (e.g. :class:`~trajopt.flows.foil.FoilUniformFlow`)
    polar_deg : array_like, shape (n,)
        Mount-point polar angles, degrees.
    length : float
        Protrusion, cm.
    measurement : {"total", "speed_sq", "normal_sq", "tangential_sq"}
    theta : array_like, shape (G,) or (*S, G), optional
        Operating points (default: the flow's own parameters).
    parameterisation : {"raw", "log_speed"}

    Returns
    -------
    ndarray, shape (*S, n, Q, G)
        ``∂β/∂θ`` with ``Q = 2`` real components for ``"total"`` and 1 otherwise.
    """
    kind = _check_measurement(measurement)
    _check_param(parameterisation)
    th = _theta(flow, theta)
    tips, nrm, tan = sensor_tips(flow.foil, polar_deg, length)
    zb = _batched(tips, th)
    f = flow.velocity(zb, th)
    df = flow.param_sensitivity(zb, th)
    direction = None if kind in ("total", "speed_sq") else np.broadcast_to(nrm if kind == "normal_sq" else tan, f.shape)
    jac = _measure_sensitivity(f, df, kind, direction)
    return _reparameterise(jac, th[..., 0], parameterisation)


def pressure_jacobians(
    flow: FoilFlow,
    polar_deg: ArrayLike,
    *,
    theta: ArrayLike | None = None,
    rho: float = 1000.0,
    parameterisation: str = "raw",
) -> NDArray[np.float64]:
    """Sensitivities of surface pressures (7.13) to the flow parameters, kPa per unit parameter.

    Returns
    -------
    ndarray, shape (*S, n, G)
        ``∂P/∂θ = −ρ Re(f̄ ∂f/∂θ) · 10⁻³``.
    """
    _check_param(parameterisation)
    if not (np.isfinite(rho) and rho > 0):
        raise ProblemValueError("rho", f"must be > 0 kg/m³, got {rho}")
    th = _theta(flow, theta)
    zs = flow.foil.surface_point(_angles(polar_deg, "polar_deg"))
    zb = _batched(zs, th)
    f = flow.velocity(zb, th)
    df = flow.param_sensitivity(zb, th)
    jac = -rho * KPA_PER_PA * np.real(np.conj(f)[..., None] * df)
    return _reparameterise(jac, th[..., 0], parameterisation)


def _noise_weights(sigma: float | tuple[float, float], q: int, field_name: str) -> NDArray:
    s = np.atleast_1d(np.asarray(sigma, dtype=float))
    if s.size == 1:
        s = np.repeat(s, q)
    if s.size != q or not np.all(np.isfinite(s)) or np.any(s <= 0):
        raise ProblemValueError(field_name, f"must be > 0 (one value, or one per component: {q}), got {sigma!r}")
    return 1.0 / s**2


def flow_sensor_information(
    flow: FoilFlow,
    polar_deg: ArrayLike,
    *,
    sigma: float | tuple[float, float] = 1.0,
    length: float = 1.0,
    measurement: str = "total",
    theta: ArrayLike | None = None,
    parameterisation: str = "raw",
) -> NDArray[np.float64]:
    """Exact local Gramian (2.17) of each candidate flow sensor, weighted by its noise (2.19).

    Parameters
    ----------
    sigma : float or (float, float)
        Noise standard deviation of the measurement (in its units); for ``"total"`` one value
        or ``(σ_u, σ_v)`` as in (7.22). ``sigma=1`` gives the unweighted Gramian.

    Returns
    -------
    ndarray, shape (*S, n, G, G)

    Notes
    -----
    ``W_k = J_kᵀ R⁻¹ J_k`` from the analytic sensitivities; any configuration's information
    is the sum (7.18) over its sensors.
    """
    jac = flow_sensor_jacobians(flow, polar_deg, length=length, measurement=measurement, theta=theta,
                                parameterisation=parameterisation)
    w = _noise_weights(sigma, jac.shape[-2], "sigma")
    return fisher_information(jac, 1.0 / w)


def empirical_flow_sensor_information(
    flow: FoilFlow,
    polar_deg: ArrayLike,
    *,
    eps: ArrayLike,
    sigma: float | tuple[float, float] = 1.0,
    length: float = 1.0,
    measurement: str = "total",
    theta: ArrayLike | None = None,
    parameterisation: str = "raw",
) -> NDArray[np.float64]:
    """Empirical Gramian (2.15) of each candidate flow sensor from ``θ ± ε_i e_i``.

    Parameters
    ----------
    eps : array_like, shape (G,)
        Perturbation of each parameter in the chosen parameterisation (for
        ``"log_speed"`` the first is a relative step of U: ``U e^{±ε}``).

    Returns
    -------
    ndarray, shape (*S, n, G, G)

    Notes
    -----
    A static measurement: the integral of (2.15) is a single evaluation. For the total flow
    the speed part is exact for any ε (the flow is linear in U) and the angle part carries the
    factor ``sin²ε_α/ε_α²`` of (7.19).
    """
    kind = _check_measurement(measurement)
    _check_param(parameterisation)
    th = _theta(flow, theta)
    lead = th.shape[:-1]
    g = th.shape[-1]
    tips, nrm, tan = sensor_tips(flow.foil, polar_deg, length)
    flat = th.reshape(-1, g)
    base = flat.copy()
    if parameterisation == "log_speed":
        if np.any(base[:, 0] <= 0):
            raise ProblemValueError("theta", "a log-speed parameterisation needs U > 0")
        base[:, 0] = np.log(base[:, 0])
    pts, ep = perturbation_batch(base, np.broadcast_to(np.asarray(eps, dtype=float), base.shape))
    phys = pts.copy()
    if parameterisation == "log_speed":
        phys[..., 0] = np.exp(phys[..., 0])
    b = flat.shape[0]
    pts2 = phys.reshape(b * g * 2, g)
    zb = _batched(tips, pts2)
    f = flow.velocity(zb, pts2)
    direction = None if kind in ("total", "speed_sq") else np.broadcast_to(nrm if kind == "normal_sq" else tan, f.shape)
    y = _measure(f, kind, direction)
    if np.iscomplexobj(y):
        y = np.stack([y.real, y.imag], axis=-1)
    else:
        y = y[..., None]
    w = _noise_weights(sigma, y.shape[-1], "sigma")
    y = y * np.sqrt(w)
    n = tips.size
    y = y.reshape(b, g, 2, n, y.shape[-1])
    dy = np.moveaxis(y[:, :, 0] - y[:, :, 1], 2, 1)  # (b, n, g, q)
    dy = dy.reshape(b * n, g, 1, dy.shape[-1])
    eps_bn = np.repeat(ep, n, axis=0)
    out = gramian_from_differences(dy, eps_bn, np.ones(1))
    return out.reshape(lead + (n, g, g))


def pair_indices(n: int) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Index pairs ``(i, j)``, ``i < j``, of the pressure differences in the order of (7.14)."""
    return np.triu_indices(int(n), 1)


def pressure_pair_information(
    flow: FoilFlow,
    polar_deg: ArrayLike,
    *,
    sigma: float = 1.0,
    theta: ArrayLike | None = None,
    rho: float = 1000.0,
    parameterisation: str = "raw",
) -> NDArray[np.float64]:
    """Gramian of every candidate pressure difference ``ΔP_ij``, weighted by its noise.

    Returns
    -------
    ndarray, shape (*S, n, n, G, G)
        ``D_ij = (a_i − a_j)(a_i − a_j)ᵀ/σ_p²`` with ``a_i = ∂P_i/∂θ`` (kPa); zero on the
        diagonal. A set of pressure sensors measures every pairwise difference (7.14), so its
        information is ``Σ_{i<j} D_ij`` over the chosen sensors — additive over pairs.
    """
    if not (np.isfinite(sigma) and sigma > 0):
        raise ProblemValueError("sigma", f"must be > 0 kPa, got {sigma}")
    a = pressure_jacobians(flow, polar_deg, theta=theta, rho=rho, parameterisation=parameterisation)
    d = a[..., :, None, :] - a[..., None, :, :]
    out = d[..., :, None] * d[..., None, :] / float(sigma) ** 2
    return out


@dataclass(frozen=True)
class LateralLine:
    """Flow and pressure sensors on a foil and the measurement vector (7.14).

    Parameters
    ----------
    foil : JoukowskiFoil
    flow_angles_deg : tuple of float
        Polar angles of the flow sensors' mount points, degrees.
    pressure_angles_deg : tuple of float
        Polar angles of the (flush) pressure sensors, degrees.
    length : float
        Flow-sensor protrusion along the outward normal, cm.
    measurement : str
        Flow-sensor measurement kind (module notes).
    rho : float
        Water density, kg/m³.

    Notes
    -----
    (7.12)–(7.14): ``β = [flow measurements; ΔP_12, ΔP_13, ..., ΔP_{Np−1,Np}]``.
    """

    foil: JoukowskiFoil = field(default_factory=JoukowskiFoil)
    flow_angles_deg: tuple = ()
    pressure_angles_deg: tuple = ()
    length: float = 1.0
    measurement: str = "normal_sq"
    rho: float = 1000.0

    def __post_init__(self) -> None:
        _check_measurement(self.measurement, "lateral_line.measurement")
        _angles(self.flow_angles_deg, "lateral_line.flow_angles_deg")
        _angles(self.pressure_angles_deg, "lateral_line.pressure_angles_deg")
        if not (np.isfinite(self.length) and self.length >= 0):
            raise ProblemValueError("lateral_line.length", f"must be >= 0 cm, got {self.length}")
        if not (np.isfinite(self.rho) and self.rho > 0):
            raise ProblemValueError("lateral_line.rho", f"must be > 0 kg/m³, got {self.rho}")

    @property
    def n_flow(self) -> int:
        return len(self.flow_angles_deg)

    @property
    def n_pressure(self) -> int:
        return len(self.pressure_angles_deg)

    @property
    def n_differences(self) -> int:
        """``N_m = N_p (N_p − 1)/2``."""
        return comb(self.n_pressure, 2)

    def flow_geometry(self) -> tuple[NDArray, NDArray, NDArray]:
        """Tips, normals and tangents of the flow sensors (complex, cm)."""
        return sensor_tips(self.foil, self.flow_angles_deg, self.length)

    def pressure_positions(self) -> NDArray[np.complex128]:
        """Surface points of the pressure sensors (complex, cm)."""
        return self.foil.surface_point(_angles(self.pressure_angles_deg, "pressure_angles_deg"))

    def flow_measurements(self, flow: FoilFlow, theta: ArrayLike | None = None) -> NDArray:
        """Flow-sensor measurements, shape (*S, N_f); complex for ``"total"``."""
        th = _theta(flow, theta)
        tips, nrm, tan = self.flow_geometry()
        f = flow.velocity(_batched(tips, th), th)
        d = None if self.measurement in ("total", "speed_sq") else np.broadcast_to(
            nrm if self.measurement == "normal_sq" else tan, f.shape)
        return _measure(f, self.measurement, d)

    def pressures(self, flow: FoilFlow, theta: ArrayLike | None = None) -> NDArray[np.float64]:
        """``P − C = −ρ|f|²/2`` (7.13) at the pressure sensors, kPa, shape (*S, N_p)."""
        th = _theta(flow, theta)
        f = flow.velocity(_batched(self.pressure_positions(), th), th)
        return -0.5 * self.rho * KPA_PER_PA * (f.real**2 + f.imag**2)

    def pressure_differences(self, flow: FoilFlow, theta: ArrayLike | None = None) -> NDArray[np.float64]:
        """All ``ΔP_ij = P_i − P_j``, i < j, kPa, shape (*S, N_m), in the order of (7.14)."""
        p = self.pressures(flow, theta)
        i, j = pair_indices(self.n_pressure)
        return p[..., i] - p[..., j]

    def measurements(self, flow: FoilFlow, theta: ArrayLike | None = None) -> NDArray:
        """The measurement vector β (7.14), shape (*S, N_f + N_m) (complex when ``"total"``)."""
        return np.concatenate([self.flow_measurements(flow, theta), self.pressure_differences(flow, theta)], axis=-1)

    def information(
        self,
        flow: FoilFlow,
        theta: ArrayLike | None = None,
        *,
        sigma_flow: float | tuple[float, float] = 1.0,
        sigma_pressure: float = 1.0,
        parameterisation: str = "raw",
    ) -> NDArray[np.float64]:
        """Noise-weighted Gramian (2.19) of the whole array, shape (*S, G, G)."""
        th = _theta(flow, theta)
        w = np.zeros(th.shape[:-1] + (th.shape[-1],) * 2)
        if self.n_flow:
            w = w + flow_sensor_information(flow, self.flow_angles_deg, sigma=sigma_flow, length=self.length,
                                            measurement=self.measurement, theta=th,
                                            parameterisation=parameterisation).sum(axis=-3)
        if self.n_pressure > 1:
            d = pressure_pair_information(flow, self.pressure_angles_deg, sigma=sigma_pressure, theta=th, rho=self.rho,
                                          parameterisation=parameterisation)
            w = w + 0.5 * d.sum(axis=(-4, -3))
        return w


# ====================================================================== design information
@dataclass(frozen=True, eq=False)
class SensorGroup:
    """Candidate sensors of one kind, of which ``n_select`` are chosen.

    Parameters
    ----------
    name : str
        Key of the decision in ``Result.x`` (e.g. ``"flow_sensors_deg"``).
    labels : ndarray, shape (S,)
        Candidate polar angles, degrees.
    n_select : int
        Sensors to choose, 1 ≤ n ≤ S.
    linear : ndarray, shape (K, S, G, G), optional
        Information each candidate adds on its own, at each of K operating points.
    pairwise : ndarray, shape (K, S, S, G, G), optional
        Information each chosen pair adds (symmetric in the pair, zero diagonal).
    """

    name: str
    labels: NDArray
    n_select: int
    linear: NDArray | None = None
    pairwise: NDArray | None = None

    def __post_init__(self) -> None:
        s = len(self.labels)
        if not 1 <= self.n_select <= s:
            raise ProblemValueError(f"{self.name}.n", f"must be in [1, {s}] (the number of candidates), got {self.n_select}")
        if self.linear is None and self.pairwise is None:
            raise ProblemValueError(self.name, "a group needs linear or pairwise information")
        if self.linear is not None and self.linear.shape[1] != s:
            raise ProblemValueError(self.name, f"linear information must have {s} candidates, got shape {self.linear.shape}")
        if self.pairwise is not None and self.pairwise.shape[1:3] != (s, s):
            raise ProblemValueError(self.name, f"pairwise information must be ({s}, {s}) per point, got {self.pairwise.shape}")

    @property
    def size(self) -> int:
        return len(self.labels)

    @property
    def n_configurations(self) -> int:
        return comb(self.size, self.n_select)

    def shape(self) -> tuple[int, int]:
        a = self.linear if self.linear is not None else self.pairwise
        return a.shape[0], a.shape[-1]

    def gramian(self, selection: NDArray) -> NDArray:
        """Information of 0/1 (or fractional) selections, shape (..., S) → (..., K, G, G)."""
        z = np.asarray(selection, dtype=float)
        k, g = self.shape()
        out = np.zeros(z.shape[:-1] + (k, g, g))
        if self.linear is not None:
            out = out + np.einsum("...s,ksij->...kij", z, self.linear, optimize=True)
        if self.pairwise is not None:
            out = out + 0.5 * np.einsum("...s,...t,kstij->...kij", z, z, self.pairwise, optimize=True)
        return out

    def gramian_of_indices(self, idx: NDArray) -> NDArray:
        """Information of index sets, shape (..., n) → (..., K, G, G)."""
        idx = np.asarray(idx, dtype=np.intp)
        k, g = self.shape()
        out = np.zeros(idx.shape[:-1] + (k, g, g))
        if self.linear is not None:
            lin = np.moveaxis(self.linear, 1, 0)  # (S, K, G, G)
            out = out + lin[idx].sum(axis=-4)
        if self.pairwise is not None:
            pw = np.moveaxis(self.pairwise, (1, 2), (0, 1))  # (S, S, K, G, G)
            n = idx.shape[-1]
            for a in range(n):
                for b in range(a + 1, n):
                    out = out + pw[idx[..., a], idx[..., b]]
        return out

    def scaled(self, factor: float) -> SensorGroup:
        return SensorGroup(self.name, self.labels, self.n_select,
                           None if self.linear is None else self.linear * factor,
                           None if self.pairwise is None else self.pairwise * factor)


@dataclass(frozen=True, eq=False)
class DesignGramians:
    """Per-sensor information of a placement problem and its objective.

    Parameters
    ----------
    groups : tuple of SensorGroup
        One group per sensor kind (flow, pressure), each with its own count.
    metric : str
        A metric of :func:`trajopt.gramian.metric` (``log_det``, ``sigma_min``,
        ``unobservability_index``, ``trace``, ``trace_inverse``, ``diag_<i>``, ...).
    aggregate : {"nominal", "worst", "sum"}
        Over the K operating points: the single one, the worst case, or the sum.
    operating_points : ndarray, shape (K, G)
        ``(U, α)`` of each point (m/s, rad), for reports.
    parameter_names : tuple of str
    rtol : float
        Rank tolerance of the metrics.

    Notes
    -----
    A configuration's Gramian is ``W_k(z) = Σ_i z_i F_ki + Σ_{i<j} z_i z_j D_kij`` (7.18);
    the *utility* is the aggregated metric with its sign chosen so that larger is better.
    """

    groups: tuple
    metric: str
    aggregate: str = "nominal"
    operating_points: NDArray | None = None
    parameter_names: tuple = ("ln_U", "alpha")
    rtol: float = 1e-10

    def __post_init__(self) -> None:
        metric(np.eye(2), self.metric)  # validates the name
        if self.aggregate not in AGGREGATES:
            raise ProblemValueError("objective.robust", f"must be one of {', '.join(AGGREGATES)}, got {self.aggregate!r}")
        if not self.groups:
            raise ProblemValueError("groups", "a design needs at least one sensor group")
        shapes = {g.shape() for g in self.groups}
        if len(shapes) != 1:
            raise ProblemValueError("groups", f"every group must share (operating points, parameters), got {shapes}")
        k, _ = shapes.pop()
        if self.aggregate == "nominal" and k != 1:
            raise ProblemValueError("objective.robust", f"'nominal' needs one operating point, got {k}")

    @property
    def sense(self) -> str:
        return metric_sense(self.metric)

    @property
    def n_points(self) -> int:
        return self.groups[0].shape()[0]

    @property
    def n_params(self) -> int:
        return self.groups[0].shape()[1]

    @property
    def n_configurations(self) -> int:
        out = 1
        for g in self.groups:
            out *= g.n_configurations
        return out

    def gramian_of_indices(self, indices: list | tuple) -> NDArray:
        """Gramians ``(..., K, G, G)`` of index sets, one array ``(..., n_g)`` per group."""
        out = 0.0
        for g, idx in zip(self.groups, indices):
            out = out + g.gramian_of_indices(idx)
        return np.asarray(out)

    def metric_values(self, w: NDArray) -> NDArray:
        """The metric at every operating point, shape (..., K)."""
        return np.asarray(metric(w, self.metric, self.rtol), dtype=float)

    def aggregate_values(self, values: NDArray) -> NDArray:
        """Aggregate metric values over the operating points (in the metric's own units)."""
        if self.aggregate == "sum":
            return values.sum(axis=-1)
        if self.sense == "max":
            return values.min(axis=-1)
        return values.max(axis=-1)

    def objective(self, w: NDArray) -> NDArray:
        """Aggregated metric of Gramians ``(..., K, G, G)``, shape (...)."""
        return self.aggregate_values(self.metric_values(w))

    def utility(self, w: NDArray) -> NDArray:
        """Objective with the sign that makes larger better, shape (...)."""
        v = self.objective(w)
        return v if self.sense == "max" else -v

    def objective_from_utility(self, u: float) -> float:
        return float(u) if self.sense == "max" else float(-u)

    def decision(self, indices: list | tuple) -> dict[str, Angles]:
        """``{group name: sorted chosen polar angles (deg)}`` of one configuration."""
        return {g.name: Angles(np.sort(np.asarray(g.labels, dtype=float)[np.asarray(idx, dtype=np.intp)]))
                for g, idx in zip(self.groups, indices)}

    def scaled(self, factor: float) -> DesignGramians:
        """The same design with every Gramian multiplied by ``factor`` (> 0)."""
        return DesignGramians(tuple(g.scaled(factor) for g in self.groups), self.metric, self.aggregate,
                              self.operating_points, self.parameter_names, self.rtol)

    def reference_scale(self) -> float:
        """A typical Gramian size: ``trace/G`` of the uniform fractional design.

        Averaged over the operating points, or — for the worst case, where the smallest point
        binds — the smallest of them.
        """
        w = 0.0
        for g in self.groups:
            z = np.full(g.size, g.n_select / g.size)
            w = w + g.gramian(z)
        per_point = np.trace(np.asarray(w), axis1=-2, axis2=-1) / self.n_params
        per_point = per_point[np.isfinite(per_point) & (per_point > 0)]
        if per_point.size == 0:
            return 1.0
        return float(per_point.min() if self.aggregate == "worst" else per_point.mean())


# ====================================================================== one-shot likelihoods on a grid
def uniform_flow_table(
    foil: JoukowskiFoil,
    polar_deg: ArrayLike,
    U_axis: ArrayLike,
    alpha_axis: ArrayLike,
    *,
    kind: str = "total",
    length: float = 1.0,
    rho: float = 1000.0,
) -> NDArray:
    """Measurements of candidate sensors in the uniform flow (7.2) over a ``(U, α)`` grid.

    Parameters
    ----------
    foil : JoukowskiFoil
    polar_deg : array_like, shape (S,)
        Candidate polar angles, degrees.
    U_axis, alpha_axis : array_like, shapes (nU,), (nα,)
        Grid axes, m/s and rad.
    kind : str
        A flow-sensor measurement kind, or ``"pressure"`` for flush pressure sensors (kPa).
    length : float
        Flow-sensor protrusion, cm.
    rho : float
        Water density, kg/m³.

    Returns
    -------
    ndarray, shape (S, nU, nα)
        Complex for ``"total"``, real otherwise.

    Notes
    -----
    The flow (7.2)–(7.4) is linear in U, so the table is the ``U = 1`` values on the α axis
    times ``U`` (the flow) or ``U²`` (squared components and pressures): one flow evaluation
    per (candidate, α) instead of per grid node.
    """
    from trajopt.flows.foil import FoilUniformFlow

    a = np.asarray(alpha_axis, dtype=float).reshape(-1)
    u = np.asarray(U_axis, dtype=float).reshape(-1)
    th = np.stack([np.ones_like(a), a], axis=-1)  # (nα, 2)
    flow = FoilUniformFlow(foil=foil)
    if kind == "pressure":
        z = foil.surface_point(_angles(polar_deg, "polar_deg"))
        f = flow.velocity(_batched(z, th), th)  # (nα, S)
        unit = -0.5 * rho * KPA_PER_PA * (f.real**2 + f.imag**2)
        power = 2
    else:
        _check_measurement(kind, "kind")
        tips, nrm, tan = sensor_tips(foil, polar_deg, length)
        f = flow.velocity(_batched(tips, th), th)
        d = None if kind in ("total", "speed_sq") else np.broadcast_to(nrm if kind == "normal_sq" else tan, f.shape)
        unit = _measure(f, kind, d)
        power = 1 if kind == "total" else 2
    unit = unit.T  # (S, nα)
    return unit[:, None, :] * (u**power)[None, :, None]


def half_chi2_table(predictions: NDArray, truth_index: tuple[int, ...], sigma: float | tuple[float, float]) -> NDArray[np.float64]:
    """``r[s, m] = |β_s(Ω_m) − β_s(Ω*)|² / (2σ²)`` for noise-free measurements at the truth node.

    Parameters
    ----------
    predictions : ndarray, shape (S, *grid)
        Candidate measurements over the grid (complex: independent σ_u, σ_v as in (7.22)).
    truth_index : tuple of int
        Grid multi-index of the truth Ω*.
    sigma : float or (float, float)

    Returns
    -------
    ndarray, shape (S, prod(grid))
        Minus each candidate's log-likelihood (7.22)/(7.24) up to a constant, zero at the truth.
    """
    s = np.atleast_1d(np.asarray(sigma, dtype=float))
    if not np.all(np.isfinite(s)) or np.any(s <= 0) or s.size not in (1, 2):
        raise ProblemValueError("sigma", f"must be > 0 (one value, or (σ_u, σ_v)), got {sigma!r}")
    su, sv = (s[0], s[-1])
    p = np.asarray(predictions)
    ref = p[(slice(None),) + tuple(truth_index)]
    d = p - ref.reshape(ref.shape + (1,) * (p.ndim - 1))
    if np.iscomplexobj(d):
        r = d.real**2 / (2 * su**2) + d.imag**2 / (2 * sv**2)
    else:
        r = d**2 / (2 * su**2)
    return np.ascontiguousarray(r.reshape(p.shape[0], -1), dtype=np.float64)


def _kl_kernel_factory():
    import numba

    @numba.njit(parallel=True, cache=True)
    def kernel(table, configs, truth, out):  # pragma: no cover - compiled
        n_conf, n = configs.shape
        m = table.shape[1]
        for c in numba.prange(n_conf):
            acc = np.zeros(m)
            for i in range(n):
                row = configs[c, i]
                for j in range(m):
                    acc[j] += table[row, j]
            lo = acc[0]
            for j in range(m):
                if acc[j] < lo:
                    lo = acc[j]
            s = 0.0
            for j in range(m):
                s += np.exp(lo - acc[j])
            out[c] = acc[truth] + np.log(s) - lo

    return kernel


_KL_KERNEL = None


def one_shot_kl(table: NDArray, configurations: ArrayLike, truth: int) -> NDArray[np.float64]:
    """KL divergence of each configuration's one-shot posterior from a Kronecker delta at the truth.

    Parameters
    ----------
    table : ndarray, shape (S, M)
        Per-candidate minus log-likelihoods on the M grid nodes (:func:`half_chi2_table`).
    configurations : array_like of int, shape (C, n)
        Candidate indices of each configuration.
    truth : int
        Flat grid index of the truth.

    Returns
    -------
    ndarray, shape (C,)
        ``KL(δ || p) = −ln p(Ω*)`` in nats, with ``p`` the likelihood product normalised over
        the grid (uniform prior).

    Notes
    -----
    (7.23) with ``φ = δ_{Ω*}``: only the truth cell contributes, ``KL = −ln p_*``; the
    likelihood is the product (7.22) over the configuration's sensors, i.e. the sum of their
    table rows, normalised with a log-sum-exp. One compiled pass per configuration over the
    grid (numba, parallel over configurations).
    """
    global _KL_KERNEL
    tab = np.ascontiguousarray(table, dtype=np.float64)
    cfg = np.ascontiguousarray(np.asarray(configurations, dtype=np.int64))
    if cfg.ndim != 2 or cfg.size == 0:
        raise ProblemValueError("configurations", f"expected shape (C, n) of candidate indices, got {cfg.shape}")
    if cfg.min() < 0 or cfg.max() >= tab.shape[0]:
        raise ProblemValueError("configurations", f"indices must be in [0, {tab.shape[0] - 1}]")
    if not 0 <= int(truth) < tab.shape[1]:
        raise ProblemValueError("truth", f"must be a flat grid index in [0, {tab.shape[1] - 1}], got {truth}")
    if _KL_KERNEL is None:
        _KL_KERNEL = _kl_kernel_factory()
    out = np.empty(cfg.shape[0])
    _KL_KERNEL(tab, cfg, int(truth), out)
    return out


__all__ += ["uniform_flow_table", "half_chi2_table", "one_shot_kl"]
