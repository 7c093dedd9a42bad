"""The likelihood of flow velocities measured in a Rankine vortex, on a grid of its parameters.

The Rankine vortex (3.34) is ``f(z) = v_max g(|z|; r_max, mu) i z`` with a real radial profile
``g`` (:func:`~trajopt.flows.rankine.rankine_profile` at ``v_max = 1``): linear in ``v_max``, so
the Gaussian likelihood (4.32) of a batch of measurements is the quadratic of
:class:`~trajopt.estimation.linear_gaussian.LinearGaussianLikelihood`, whose statistics here take
one compiled pass over the ``(r_max, mu)`` nodes per measurement.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.estimation.grid import Grid
from trajopt.estimation.likelihood import Params, as_leading
from trajopt.estimation.linear_gaussian import LinearGaussianLikelihood
from trajopt.flows.rankine import rankine_profile
from trajopt.jit import njit

__all__ = ["RankineLikelihood", "rankine_prediction", "rankine_statistics", "RANKINE_AXES"]

#: the grid axes, in order
RANKINE_AXES = ("r_max", "v_max", "mu")


def rankine_prediction(params: Params, z: object) -> np.ndarray:
    """Flow (3.34) at the positions ``z`` (complex, shape M) for every point ``(r_max, v_max, mu)``.

    Returns
    -------
    ndarray of complex, shape ``M + points_shape``
        ``i z g(|z|; r_max, 1, mu) v_max``.
    """
    r_max, v_max, mu = params
    zz = as_leading(np.asarray(z, dtype=complex), params)
    g, _ = rankine_profile(np.abs(zz), r_max, 1.0, mu)
    return (1j * zz) * g * v_max


class RankineLikelihood(LinearGaussianLikelihood):
    """Gaussian likelihood (4.32) of the flow of a Rankine vortex measured at positions ``z``.

    Parameters
    ----------
    grid : Grid
        The filter's grid, axes ``r_max`` (nodes > 0), ``v_max``, ``mu`` in that order.
    sigma : float
        Standard deviation of each flow-velocity component (> 0).
    sigma_imag : float, optional
        Standard deviation of the imaginary (v) components; defaults to ``sigma``.

    Notes
    -----
    The basis of (3.34) at ``v_max = 1`` is ``h_k = i z_k g_k`` with the real profile
    ``g_k = g(ρ_k; r_max, μ)``, ``ρ_k = |z_k|``, so the statistics of
    :class:`~trajopt.estimation.linear_gaussian.LinearGaussianLikelihood` are

    .. math::

        A = \\sum_k a_k g_k, \\quad a_k = w_u \\mathrm{Re}(i z_k) u_k + w_v \\mathrm{Im}(i z_k) v_k,

        B = \\sum_k b_k g_k^2, \\quad b_k = w_u \\mathrm{Re}(i z_k)^2 + w_v \\mathrm{Im}(i z_k)^2,

    with the measurement ``m_k = u_k + i v_k`` and ``w = 1 / (2 sigma^2)``. Outside ``r_max`` the
    profile is ``g = (1/r_max)(ρ/r_max)^{-1-μ} = ρ^{-1-μ} r_max^{μ}``: one power per measurement
    and ``μ`` node times a table ``r_max^μ`` made once; inside it is ``1/r_max``. On points
    other than the grid's mesh the general statistics of :func:`rankine_prediction` are used.
    """

    def __init__(self, grid: Grid, sigma: object, *, sigma_imag: object | None = None) -> None:
        if not isinstance(grid, Grid):
            raise ProblemTypeError("grid", f"expected a trajopt.estimation.Grid, got {type(grid).__name__}")
        if grid.names != RANKINE_AXES:
            raise ProblemValueError("grid", f"axes must be {', '.join(RANKINE_AXES)} in that order, got "
                                            f"{', '.join(grid.names)}")
        if not grid.axes[0][0] > 0:
            raise ProblemValueError("grid", f"r_max nodes must be > 0, got {grid.axes[0][0]}")
        super().__init__(rankine_prediction, sigma, linear_in=1, sigma_imag=sigma_imag)
        self.grid = grid
        r, mu = grid.axes[0], grid.axes[2]
        self._radii = np.ascontiguousarray(r)
        self._mu = np.ascontiguousarray(mu)
        self._table = np.ascontiguousarray(r[:, None] ** mu[None, :])
        self._sub = (r.size, 1, mu.size)

    def compiled_terms(self, n: int) -> tuple[np.ndarray, ...]:
        """The arrays a compiled loop needs to add this likelihood of ``n`` measurements to the grid.

        Returns
        -------
        (half_wr, half_wi, radii, mu, table, v_max) : float64 arrays
            The weights ``1 / (2 sigma**2)`` of each measurement's real and imaginary part (n,),
            the ``r_max`` and ``mu`` nodes, the table ``r_max^mu`` and the ``v_max`` nodes. The
            update of log-masses ``L`` (grid shape) at positions ``z`` by measurements ``m`` is
            ``c = rankine_statistics(z, m, half_wr, half_wi, radii, mu, table, A, B)``, then
            ``subtract_quadratic(L, v_max, A, B, c)``: what :meth:`accumulate` does on the grid's mesh.
        """
        plan = self._plan(self.grid.mesh, (int(n),))
        if plan.layout is None:  # pragma: no cover - the grid's own mesh always has the layout
            raise ProblemValueError("grid", "the grid's mesh does not have the layout of the compiled update")
        return plan.half_wr, plan.half_wi, self._radii, self._mu, self._table, plan.layout[3]

    def reduce(self, unit: Params, m: np.ndarray, half_wr: np.ndarray, half_wi: np.ndarray, /, **inputs: Any
               ) -> tuple[float, np.ndarray, np.ndarray]:
        mesh = self.grid.mesh
        if unit[0] is not mesh[0] or unit[2] is not mesh[2] or set(inputs) != {"z"}:
            return super().reduce(unit, m, half_wr, half_wi, **inputs)
        z = np.asarray(inputs["z"], dtype=np.complex128)
        if z.shape != m.shape:
            raise ProblemValueError("z", f"expected one position per measurement, shape {m.shape}, got {z.shape}")
        k = half_wr.size
        a_out = np.empty(self._table.shape)
        b_out = np.empty(self._table.shape)
        c = rankine_statistics(np.ascontiguousarray(z).reshape(k),
                               np.ascontiguousarray(m, dtype=np.complex128).reshape(k),
                               half_wr, half_wi, self._radii, self._mu, self._table, a_out, b_out)
        return float(c), a_out.reshape(self._sub), b_out.reshape(self._sub)


@njit(cache=True, nogil=True)
def rankine_statistics(
    z: np.ndarray, meas: np.ndarray, half_wr: np.ndarray, half_wi: np.ndarray, radii: np.ndarray, mu: np.ndarray,
    table: np.ndarray, a_out: np.ndarray, b_out: np.ndarray,
) -> float:  # pragma: no cover - compiled
    """``A``, ``B`` (R, U) and ``c`` of :class:`RankineLikelihood` (Notes) for positions ``z`` (K,)."""
    n_r, n_mu = table.shape
    power = np.empty(n_mu)
    for i in range(n_r):
        for ll in range(n_mu):
            a_out[i, ll] = 0.0
            b_out[i, ll] = 0.0
    c = 0.0
    for k in range(z.size):
        ur = -z[k].imag  # i z = -y + i x
        ui = z[k].real
        mr = meas[k].real
        mi = meas[k].imag
        wr = half_wr[k]
        wi = half_wi[k]
        c += wr * mr * mr + wi * mi * mi
        ak = wr * ur * mr + wi * ui * mi
        bk = wr * ur * ur + wi * ui * ui
        rho = abs(z[k])
        if rho > 0.0:
            for ll in range(n_mu):
                power[ll] = rho ** (-1.0 - mu[ll])
        for i in range(n_r):
            if rho > radii[i]:
                for ll in range(n_mu):
                    g = power[ll] * table[i, ll]
                    a_out[i, ll] += ak * g
                    b_out[i, ll] += bk * g * g
            else:
                g = 1.0 / radii[i]
                ag = ak * g
                bg = bk * g * g
                for ll in range(n_mu):
                    a_out[i, ll] += ag
                    b_out[i, ll] += bg
    return c
