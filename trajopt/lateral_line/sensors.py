"""Lateral-line sensors on a Joukowski foil: measurements, their Jacobians and their information.

* :func:`sensor_tips` — where a flow sensor protruding ``length`` cm along the outward surface
  normal measures, and the surface normal and tangent at its mount point.
* :func:`flow_sensor_jacobians`, :func:`pressure_jacobians` — sensitivities of candidate
  sensors' measurements to the flow parameters, batched over operating points.
* :func:`flow_sensor_information`, :func:`pressure_pair_information`,
  :func:`empirical_flow_sensor_information` — one Gramian per candidate sensor (and per
  candidate pressure pair), computed once, so a configuration's Gramian is a sum (7.18).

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

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.foil import FoilFlow, JoukowskiFoil
from trajopt.observability.gramian import fisher_information, gramian_from_differences, perturbation_batch

__all__ = [
    "PROTOTYPE_FLOW_DEG",
    "PROTOTYPE_PRESSURE_DEG",
    "MEASUREMENTS",
    "PARAMETERISATIONS",
    "KPA_PER_PA",
    "sensor_tips",
    "surface_pressure",
    "flow_sensor_jacobians",
    "pressure_jacobians",
    "flow_sensor_information",
    "pressure_pair_information",
    "empirical_flow_sensor_information",
    "pair_indices",
]

#: §7.5.2: the eight IPMC sensors and four pressure sensors of the prototype, degrees.
PROTOTYPE_FLOW_DEG = (84.9, 105.6, 130.7, 161.0, -84.9, -105.6, -130.7, -161.0)
PROTOTYPE_PRESSURE_DEG = (156.3, 170.7, -156.3, -170.7)

MEASUREMENTS = ("total", "speed_sq", "normal_sq", "tangential_sq")
PARAMETERISATIONS = ("log_speed", "raw")
#: kPa per Pa: pressures are reported in kPa, the unit of the noise levels of Chapter 7.
KPA_PER_PA = 1e-3

def _check_measurement(kind: str, field_name: str = "measurement") -> str:
    if kind not in MEASUREMENTS:
        raise ProblemValueError(field_name, f"unknown measurement {kind!r}; accepted: {', '.join(MEASUREMENTS)}")
    return kind


def _check_param(kind: str, field_name: str = "parameterisation") -> str:
    if kind not in PARAMETERISATIONS:
        raise ProblemValueError(field_name, f"unknown parameterisation {kind!r}; accepted: {', '.join(PARAMETERISATIONS)}")
    return kind


def _check_length(length: float) -> None:
    if not (np.isfinite(length) and length >= 0):
        raise ProblemValueError("length", f"must be >= 0 cm, got {length}")


def _check_rho(rho: float) -> None:
    if not (np.isfinite(rho) and rho > 0):
        raise ProblemValueError("rho", f"must be > 0 kg/m³, got {rho}")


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
    _check_length(length)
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


def _direction(kind: str, normals: NDArray, tangents: NDArray, shape: tuple[int, ...]) -> NDArray | None:
    """The unit direction a squared-component measurement projects on (None for ``total``, ``speed_sq``)."""
    if kind in ("total", "speed_sq"):
        return None
    return np.broadcast_to(normals if kind == "normal_sq" else tangents, shape)


def surface_pressure(f: NDArray, rho: float) -> NDArray[np.float64]:
    """``P − C = −ρ|f|²/2`` (7.13), kPa, of flows ``f`` (complex, m/s) at surface points."""
    return -0.5 * rho * KPA_PER_PA * (f.real**2 + f.imag**2)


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
    direction = _direction(kind, nrm, tan, f.shape)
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
    _check_rho(rho)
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
    direction = _direction(kind, nrm, tan, f.shape)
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
