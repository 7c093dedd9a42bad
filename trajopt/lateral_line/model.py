"""The lateral line of a placement: chosen flow and pressure sensors and their measurement vector (7.14)."""

from __future__ import annotations

from dataclasses import dataclass, field
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.flows.foil import FoilFlow, JoukowskiFoil
from trajopt.lateral_line.sensors import (
    _angles,
    _batched,
    _check_length,
    _check_measurement,
    _check_rho,
    _direction,
    _measure,
    _theta,
    flow_sensor_information,
    pair_indices,
    pressure_pair_information,
    sensor_tips,
    surface_pressure,
)

__all__ = ["LateralLine"]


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
        _check_measurement(self.measurement, "measurement")
        _angles(self.flow_angles_deg, "flow_angles_deg")
        _angles(self.pressure_angles_deg, "pressure_angles_deg")
        _check_length(self.length)
        _check_rho(self.rho)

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
        return _measure(f, self.measurement, _direction(self.measurement, nrm, tan, f.shape))

    def pressures(self, flow: FoilFlow, theta: ArrayLike | None = None) -> NDArray[np.float64]:
        """``P − C = −ρ|f|²/2`` (7.13) at the pressure sensors, kPa, shape (*S, N_p)."""
        th = _theta(flow, theta)
        f = flow.velocity(_batched(self.pressure_positions(), th), th)
        return surface_pressure(f, self.rho)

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
