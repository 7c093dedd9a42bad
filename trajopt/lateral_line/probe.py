"""A lateral line's measurement vector (7.14) at one flow state, with the sensor geometry fixed once.

:meth:`LateralLine.measurements` finds the sensor tips and normals on every call (a Newton
inversion of the polar angle), which suits tabulating a grid once; a closed loop measures one
state per step, so :class:`SensorProbe` keeps the tips, normals and pressure points and
evaluates the flow there in one call per step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.flows.foil import FoilFlow
from trajopt.lateral_line.model import LateralLine
from trajopt.lateral_line.sensors import KPA_PER_PA, pair_indices

__all__ = ["SensorProbe"]


@dataclass(frozen=True)
class SensorProbe:
    """Fixed-geometry evaluator of (7.12)–(7.14) for flow sensors measuring ``|⟨f, e_n⟩|²``.

    Parameters
    ----------
    line : LateralLine
        Its ``measurement`` must be ``"normal_sq"`` (the squared normal flow of (7.12)).

    Notes
    -----
    ``β = [⟨f(z_fi), e_n,i⟩² ..., P_i − P_j ...]`` with ``P = −ρ|f|²/2`` (7.13) in kPa, pairs
    ``i < j`` in the order of (7.14).
    """

    line: LateralLine
    _z: NDArray = field(init=False, repr=False, compare=False)
    _n: NDArray = field(init=False, repr=False, compare=False)
    _pairs: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.line, LateralLine):
            raise TypeError(f"line: expected a LateralLine, got {type(self.line).__name__}")
        if self.line.measurement != "normal_sq":
            from trajopt.errors import ProblemValueError

            raise ProblemValueError("measurement", f"SensorProbe takes 'normal_sq' flow sensors, got {self.line.measurement!r}")
        tips, nrm, _ = self.line.flow_geometry()
        z = np.concatenate([tips, self.line.pressure_positions()]) if self.line.n_pressure else tips
        object.__setattr__(self, "_z", np.ascontiguousarray(z))
        object.__setattr__(self, "_n", np.ascontiguousarray(nrm))
        object.__setattr__(self, "_pairs", pair_indices(self.line.n_pressure))

    @property
    def size(self) -> int:
        """``N_f + N_m``."""
        return self.line.n_flow + self.line.n_differences

    def measure(self, flow: FoilFlow, theta: ArrayLike) -> NDArray[np.float64]:
        """β (7.14) at one parameter vector ``theta`` of ``flow``, shape (N_f + N_m,)."""
        return self.measure_many(flow, np.asarray(theta, dtype=float)[None, :])[0]

    def measure_many(self, flow: FoilFlow, thetas: ArrayLike) -> NDArray[np.float64]:
        """β (7.14) at ``R`` parameter vectors at once, shape (R, N_f + N_m).

        Parameters
        ----------
        flow : FoilFlow
        thetas : array_like, shape (R, G)
            One parameter vector of ``flow`` per row (e.g. one per closed-loop run).
        """
        th = np.asarray(thetas, dtype=float)
        f = flow.velocity(self._z[None, :], th[:, None, :])  # (R, S)
        nf = self.line.n_flow
        c = np.real(np.conj(self._n) * f[:, :nf])
        p = -0.5 * self.line.rho * KPA_PER_PA * (f[:, nf:].real ** 2 + f[:, nf:].imag ** 2)
        i, j = self._pairs
        return np.concatenate([c * c, p[:, i] - p[:, j]], axis=1)
