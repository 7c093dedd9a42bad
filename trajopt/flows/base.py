"""The flow-model protocol shared by every flowfield in :mod:`trajopt.flows`.

A flow is frozen data holding its nominal parameter vector. It evaluates the complex flow
velocity ``f(z) = u + i v`` at any array of complex positions ``z`` and its analytic spatial
Jacobian. Every evaluation takes an optional parameter array ``theta`` so that an
observability Gramian can perturb the parameters of a whole batch at once:
``theta`` has shape ``(G,)`` or ``(*S, G)``; the leading shape ``S`` is matched to the leading
axes of ``z`` and the parameter components broadcast over the remaining axes of ``z``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Flow", "split_params"]


def split_params(theta: ArrayLike, z: NDArray, n_params: int, field: str = "theta") -> list[NDArray]:
    """Split a parameter array into components broadcastable against ``z``.

    Parameters
    ----------
    theta : array_like, shape (G,) or (*S, G)
        Parameter vectors; ``S`` must be a prefix of ``z.shape``.
    z : ndarray of complex
        Positions the parameters are evaluated with.
    n_params : int
        Expected G.

    Returns
    -------
    list of ndarray
        G arrays, each of shape ``S + (1,) * (z.ndim - len(S))``.
    """
    from trajopt.errors import ProblemValueError

    th = np.asarray(theta, dtype=float)
    if th.ndim == 0 or th.shape[-1] != n_params:
        raise ProblemValueError(field, f"last axis must have length {n_params}, got shape {th.shape}")
    lead = th.shape[:-1]
    extra = np.ndim(z) - len(lead)
    if extra < 0:
        raise ProblemValueError(field, f"leading shape {lead} has more axes than positions {np.shape(z)}")
    return [th[..., i].reshape(lead + (1,) * extra) for i in range(n_params)]


@dataclass(frozen=True)
class Flow:
    """Base class of the flow models.

    Subclasses set ``param_names`` and implement :meth:`_velocity` and :meth:`_jacobian` on
    split parameters.
    """

    param_names: ClassVar[tuple[str, ...]] = ()

    @property
    def params(self) -> NDArray[np.float64]:
        """Nominal parameter vector, shape (G,), in the order of ``param_names``."""
        return np.array([float(getattr(self, n)) for n in self.param_names])

    def _split(self, z: NDArray, theta: ArrayLike | None) -> list[NDArray]:
        return split_params(self.params if theta is None else theta, z, len(self.param_names))

    def velocity(self, z: ArrayLike, theta: ArrayLike | None = None) -> NDArray[np.complex128]:
        """Flow velocity ``u + i v`` at complex positions ``z``.

        Parameters
        ----------
        z : array_like of complex
            Positions.
        theta : array_like, shape (G,) or (*S, G), optional
            Parameters (default: the nominal ones).

        Returns
        -------
        ndarray of complex, broadcast shape of ``z`` and ``theta[..., 0]``
        """
        z = np.asarray(z, dtype=complex)
        return self._velocity(z, *self._split(z, theta))

    def evaluate(self, z: ArrayLike, *components: ArrayLike) -> NDArray[np.complex128]:
        """Flow velocity with the parameters given as separate broadcastable arrays.

        ``evaluate(z, p_1, ..., p_G)`` broadcasts ``z`` against every ``p_i`` (numpy rules), the
        form a grid filter's ``predict`` needs: positions of shape ``(n, 1, 1, 1)`` against
        parameter meshes of shape ``(1, A, B, C)`` give the flow at every vehicle for every cell.
        """
        if len(components) != len(self.param_names):
            from trajopt.errors import ProblemValueError

            raise ProblemValueError("theta", f"expected {len(self.param_names)} parameter arrays, got {len(components)}")
        return self._velocity(np.asarray(z, dtype=complex), *(np.asarray(c, dtype=float) for c in components))

    def jacobian(self, z: ArrayLike, theta: ArrayLike | None = None) -> tuple[NDArray, NDArray]:
        """Analytic spatial Jacobian of the flow.

        Returns
        -------
        (f_x, f_y) : tuple of complex ndarrays
            ``∂f/∂x`` and ``∂f/∂y`` (each ``∂u/∂· + i ∂v/∂·``), so that the directional derivative
            along ``dz`` is ``f_x * dz.real + f_y * dz.imag``.
        """
        z = np.asarray(z, dtype=complex)
        return self._jacobian(z, *self._split(z, theta))

    def directional_derivative(self, z: ArrayLike, dz: ArrayLike, theta: ArrayLike | None = None) -> NDArray:
        """``Df(z) · dz`` for complex displacement ``dz`` (the rate ``ḟ`` when ``dz = ż``)."""
        fx, fy = self.jacobian(z, theta)
        dz = np.asarray(dz, dtype=complex)
        return fx * dz.real + fy * dz.imag

    def contains(self, z: ArrayLike) -> NDArray[np.bool_]:
        """Whether positions lie in the flow's domain (the whole plane unless overridden)."""
        return np.isfinite(np.asarray(z, dtype=complex))

    def _velocity(self, z: NDArray, *p: NDArray) -> NDArray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _jacobian(self, z: NDArray, *p: NDArray) -> tuple[NDArray, NDArray]:  # pragma: no cover
        raise NotImplementedError
