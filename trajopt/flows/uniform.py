"""Uniform flow (3.33)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.base import Flow

__all__ = ["UniformFlow"]


@dataclass(frozen=True)
class UniformFlow(Flow):
    """Uniform flow of speed ``psi`` along direction ``heading``.

    Parameters
    ----------
    psi : float
        Flow speed relative to the vehicle's flow-relative speed (non-dimensional).
    heading : float
        Direction of the flow, rad from the real axis (default 0, as in (3.33)).

    Notes
    -----
    (3.33): ``f(r) = psi`` (aligned with the real axis without loss of generality). The
    parameter vector is ``(psi, heading)``.
    """

    psi: float = 0.5
    heading: float = 0.0
    param_names: ClassVar[tuple[str, ...]] = ("psi", "heading")

    def __post_init__(self) -> None:
        if not np.isfinite(self.psi):
            raise ProblemValueError("psi", "must be finite")
        if not np.isfinite(self.heading):
            raise ProblemValueError("heading", "must be finite")

    def _velocity(self, z: NDArray, psi: NDArray, heading: NDArray) -> NDArray:
        return np.broadcast_to(psi * np.exp(1j * heading), np.broadcast_shapes(z.shape, np.shape(psi))).copy()

    def _jacobian(self, z: NDArray, psi: NDArray, heading: NDArray) -> tuple[NDArray, NDArray]:
        shape = np.broadcast_shapes(z.shape, np.shape(psi))
        zero = np.zeros(shape, dtype=complex)
        return zero, zero.copy()
