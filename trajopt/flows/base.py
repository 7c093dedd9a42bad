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

__all__ = ["Flow", "split_params", "central_difference_jacobian"]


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


def _guarded(flow: "Flow", name: str, method, *args):
    """``method(*args)``; an exception raised by a user's own flow (a class defined outside
    trajopt) becomes :class:`trajopt.errors.ModelError` naming the model, which a solve turns
    into a failed status with the message (a library flow's exception is a bug and propagates)."""
    try:
        return method(*args)
    except Exception as exc:
        module = type(flow).__module__
        if module == "trajopt" or module.startswith("trajopt."):
            raise
        from trajopt.errors import ModelError, TrajoptError

        if isinstance(exc, TrajoptError):
            raise
        raise ModelError("flow.model", f"{module}:{type(flow).__qualname__}.{name} raised "
                                       f"{type(exc).__name__}: {exc}") from exc


@dataclass(frozen=True)
class Flow:
    """Base class of the flow models.

    Subclasses set ``param_names`` and implement :meth:`_velocity` (and, optionally,
    :meth:`_jacobian`; a central difference otherwise) on split parameters.
    """

    param_names: ClassVar[tuple[str, ...]] = ()
    #: a flow that depends on time implements ``_velocity_t(z, t, *p)`` (and optionally
    #: ``_jacobian_t``, ``_time_derivative_t``) instead of ``_velocity``; evaluations take ``t``
    time_varying: ClassVar[bool] = False

    @property
    def params(self) -> NDArray[np.float64]:
        """Nominal parameter vector, shape (G,), in the order of ``param_names``."""
        return np.array([float(getattr(self, n)) for n in self.param_names])

    def _split(self, z: NDArray, theta: ArrayLike | None) -> list[NDArray]:
        return split_params(self.params if theta is None else theta, z, len(self.param_names))

    def velocity(self, z: ArrayLike, theta: ArrayLike | None = None, t: float | None = None) -> NDArray[np.complex128]:
        """Flow velocity ``u + i v`` at complex positions ``z``.

        Parameters
        ----------
        z : array_like of complex
            Positions.
        theta : array_like, shape (G,) or (*S, G), optional
            Parameters (default: the nominal ones).
        t : float, optional
            Time, for a time-varying flow (default 0; a steady flow ignores it).

        Returns
        -------
        ndarray of complex, broadcast shape of ``z`` and ``theta[..., 0]``
        """
        z = np.asarray(z, dtype=complex)
        split = self._split(z, theta)
        if self.time_varying:
            return _guarded(self, "_velocity_t", self._velocity_t, z, _time(t), *split)
        return _guarded(self, "_velocity", self._velocity, z, *split)

    def evaluate(self, z: ArrayLike, *components: ArrayLike, t: float | None = None) -> NDArray[np.complex128]:
        """Flow velocity with the parameters given as separate broadcastable arrays.

        ``evaluate(z, p_1, ..., p_G)`` broadcasts ``z`` against every ``p_i`` (numpy rules), the
        form a grid filter's ``predict`` needs: positions of shape ``(n, 1, 1, 1)`` against
        parameter meshes of shape ``(1, A, B, C)`` give the flow at every vehicle for every cell.
        """
        if len(components) != len(self.param_names):
            from trajopt.errors import ProblemValueError

            raise ProblemValueError("theta", f"expected {len(self.param_names)} parameter arrays, got {len(components)}")
        z = np.asarray(z, dtype=complex)
        comps = tuple(np.asarray(c, dtype=float) for c in components)
        if self.time_varying:
            return _guarded(self, "_velocity_t", self._velocity_t, z, _time(t), *comps)
        return _guarded(self, "_velocity", self._velocity, z, *comps)

    def jacobian(self, z: ArrayLike, theta: ArrayLike | None = None, t: float | None = None) -> tuple[NDArray, NDArray]:
        """Spatial Jacobian of the flow (analytic where the model gives one, else a central difference).

        Returns
        -------
        (f_x, f_y) : tuple of complex ndarrays
            ``∂f/∂x`` and ``∂f/∂y`` (each ``∂u/∂· + i ∂v/∂·``), so that the directional derivative
            along ``dz`` is ``f_x * dz.real + f_y * dz.imag``.
        """
        z = np.asarray(z, dtype=complex)
        split = self._split(z, theta)
        if self.time_varying:
            return _guarded(self, "_jacobian_t", self._jacobian_t, z, _time(t), *split)
        return _guarded(self, "_jacobian", self._jacobian, z, *split)

    def directional_derivative(self, z: ArrayLike, dz: ArrayLike, theta: ArrayLike | None = None,
                               t: float | None = None) -> NDArray:
        """``Df(z) · dz`` for complex displacement ``dz`` (spatial part only; see :meth:`rate`)."""
        fx, fy = self.jacobian(z, theta, t)
        dz = np.asarray(dz, dtype=complex)
        return fx * dz.real + fy * dz.imag

    def time_derivative(self, z: ArrayLike, theta: ArrayLike | None = None, t: float | None = None) -> NDArray:
        """``∂f/∂t`` at fixed positions: zero for a steady flow."""
        z = np.asarray(z, dtype=complex)
        split = self._split(z, theta)
        if not self.time_varying:
            return np.zeros(np.broadcast_shapes(z.shape, *(np.shape(p) for p in split)), dtype=complex)
        return _guarded(self, "_time_derivative_t", self._time_derivative_t, z, _time(t), *split)

    def rate(self, z: ArrayLike, zdot: ArrayLike, theta: ArrayLike | None = None, t: float | None = None) -> NDArray:
        """``ḟ = Df · ż + ∂f/∂t``: how fast the flow met by a vehicle moving at ``zdot`` changes."""
        d = self.directional_derivative(z, zdot, theta, t)
        return d + self.time_derivative(z, theta, t) if self.time_varying else d

    def contains(self, z: ArrayLike) -> NDArray[np.bool_]:
        """Whether positions lie in the flow's domain (the whole plane unless overridden)."""
        return np.isfinite(np.asarray(z, dtype=complex))

    def _velocity(self, z: NDArray, *p: NDArray) -> NDArray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _jacobian(self, z: NDArray, *p: NDArray) -> tuple[NDArray, NDArray]:
        """Central difference of :meth:`_velocity`, for flows without an analytic Jacobian.

        The step is ``h = 1e-5 · max(1, |z|)`` along each axis, so the truncation error is
        ``O(h²)`` times the third derivative (``trajopt.flows.user.check_flow`` compares an
        analytic Jacobian with this one before any work).
        """
        return central_difference_jacobian(self._velocity, z, *p)


    # --- time-varying flows (time_varying = True) implement these instead --------------------
    def _velocity_t(self, z: NDArray, t: float, *p: NDArray) -> NDArray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _jacobian_t(self, z: NDArray, t: float, *p: NDArray) -> tuple[NDArray, NDArray]:
        """Central difference in space of :meth:`_velocity_t` at time ``t``."""
        return central_difference_jacobian(lambda zz, *q: self._velocity_t(zz, t, *q), z, *p)

    def _time_derivative_t(self, z: NDArray, t: float, *p: NDArray) -> NDArray:
        """Central difference in time of :meth:`_velocity_t`, step ``1e-5·max(1, |t|)``."""
        h = 1e-5 * max(1.0, abs(t))
        return (self._velocity_t(z, t + h, *p) - self._velocity_t(z, t - h, *p)) / (2 * h)


def _time(t: float | None) -> float:
    """The time a time-varying flow is evaluated at (0 when not given)."""
    return 0.0 if t is None else float(t)


def central_difference_jacobian(velocity, z: NDArray, *p: NDArray) -> tuple[NDArray, NDArray]:
    """``(∂f/∂x, ∂f/∂y)`` of ``velocity(z, *p)`` by central differences with step ``1e-5·max(1, |z|)``."""
    h = 1e-5 * np.maximum(1.0, np.abs(z))
    fx = (velocity(z + h, *p) - velocity(z - h, *p)) / (2 * h)
    fy = (velocity(z + 1j * h, *p) - velocity(z - 1j * h, *p)) / (2 * h)
    return fx, fy
