"""Random, spatially correlated flowfield (§3.1.3, Fig 3.4(a))."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import ClassVar

import numpy as np
from numpy.typing import NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.base import Flow

__all__ = ["RandomField", "correlated_gaussian_field"]


def correlated_gaussian_field(n: int, spacing: float, scale: float, rng: np.random.Generator) -> NDArray:
    """Sample a homogeneous Gaussian field with exponential correlation on an ``n × n`` grid.

    Uses circulant embedding: the covariance ``exp(-d/scale)`` on a periodic ``2n × 2n`` torus
    is diagonalised by the 2-D FFT; negative eigenvalues (small, from the embedding) are clipped
    to zero. The field has zero mean and unit variance up to that clipping.

    Parameters
    ----------
    n : int
        Nodes per side.
    spacing : float
        Grid spacing.
    scale : float
        Correlation length (> 0).
    rng : numpy.random.Generator
        Source of randomness.

    Returns
    -------
    ndarray, shape (n, n)
    """
    m = 2 * n
    k = np.arange(m)
    d1 = np.minimum(k, m - k) * spacing
    dist = np.hypot(d1[:, None], d1[None, :])
    eig = np.fft.fft2(np.exp(-dist / scale)).real
    eig = np.clip(eig, 0.0, None)
    noise = rng.standard_normal((m, m)) + 1j * rng.standard_normal((m, m))
    sample = np.fft.ifft2(np.sqrt(eig) * noise) * m  # unit variance: ifft2 divides by m^2
    return sample.real[:n, :n]


@dataclass(frozen=True)
class RandomField(Flow):
    """Seeded random flow with exponential spatial correlation, smoothly interpolated.

    Parameters
    ----------
    seed : int
        Seed of the field (same seed, same field).
    extent : float
        Half-width of the square domain ``[-extent, extent]²``.
    nodes : int
        Grid nodes per side.
    correlation : float
        Correlation length as a fraction of the domain width (0.005 in §3.1.3).
    max_speed : float
        The sampled field is rescaled so its maximum speed on the grid equals this (1.4 in
        §3.1.3).
    scale : float
        Multiplier of the whole field: the flow's one observable parameter (default 1).

    Notes
    -----
    The two velocity components are independent Gaussian fields with covariance
    ``exp(-d/ℓ)``, ``ℓ = correlation · 2 extent``. Between nodes the field is a bicubic spline,
    so the flow and its analytic Jacobian (the spline's derivatives) are continuous. Outside the
    domain the flow is undefined: :meth:`contains` is false there and the velocity is NaN, which
    the simulator flags.
    """

    seed: int = 0
    extent: float = 100.0
    nodes: int = 201
    correlation: float = 0.005
    max_speed: float = 1.4
    scale: float = 1.0
    param_names: ClassVar[tuple[str, ...]] = ("scale",)
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False, hash=False)

    def __post_init__(self) -> None:
        if not self.extent > 0:
            raise ProblemValueError("extent", f"must be > 0, got {self.extent}")
        if not (isinstance(self.nodes, (int, np.integer)) and self.nodes >= 8):
            raise ProblemValueError("nodes", f"must be an integer >= 8, got {self.nodes}")
        if not 0 < self.correlation <= 1:
            raise ProblemValueError("correlation", f"must be in (0, 1], got {self.correlation}")
        if not self.max_speed > 0:
            raise ProblemValueError("max_speed", f"must be > 0, got {self.max_speed}")

    @cached_property
    def grid(self) -> NDArray:
        """Node coordinates along each axis, shape (nodes,)."""
        return np.linspace(-self.extent, self.extent, self.nodes)

    @cached_property
    def _splines(self) -> tuple:
        rng = np.random.default_rng(self.seed)
        h = self.grid[1] - self.grid[0]
        ell = self.correlation * 2 * self.extent
        u = correlated_gaussian_field(self.nodes, h, ell, rng)
        v = correlated_gaussian_field(self.nodes, h, ell, rng)
        peak = np.sqrt(u**2 + v**2).max()
        u, v = u * (self.max_speed / peak), v * (self.max_speed / peak)
        # arrays indexed [ix, iy]
        from scipy.interpolate import RectBivariateSpline  # scipy.interpolate is slow to import

        return (RectBivariateSpline(self.grid, self.grid, u, kx=3, ky=3),
                RectBivariateSpline(self.grid, self.grid, v, kx=3, ky=3))

    def nodal_speed(self) -> NDArray:
        """Flow speed at the grid nodes, shape (nodes, nodes), indexed ``[ix, iy]``."""
        su, sv = self._splines
        return np.hypot(su(self.grid, self.grid), sv(self.grid, self.grid))

    def contains(self, z) -> NDArray[np.bool_]:
        z = np.asarray(z, dtype=complex)
        return (np.abs(z.real) <= self.extent) & (np.abs(z.imag) <= self.extent)

    def _eval(self, z: NDArray, dx: int, dy: int) -> NDArray:
        su, sv = self._splines
        x, y = z.real.ravel(), z.imag.ravel()
        inside = (np.abs(x) <= self.extent) & (np.abs(y) <= self.extent)
        out = np.full(x.shape, np.nan + 1j * np.nan)
        if inside.any():
            out[inside] = (su.ev(x[inside], y[inside], dx=dx, dy=dy)
                           + 1j * sv.ev(x[inside], y[inside], dx=dx, dy=dy))
        return out.reshape(z.shape)

    def _velocity(self, z: NDArray, scale: NDArray) -> NDArray:
        return scale * self._eval(z, 0, 0)

    def _jacobian(self, z: NDArray, scale: NDArray) -> tuple[NDArray, NDArray]:
        return scale * self._eval(z, 1, 0), scale * self._eval(z, 0, 1)
