"""Gaussian likelihood of a measurement model linear in one parameter, by sufficient statistics.

Many flowfield models scale with one of their parameters: the Rankine vortex (3.34) is
``f = v_max g(|r|; r_max, mu) i r``, linear in ``v_max``. For such a model the Gaussian
log-likelihood (2.24), (4.32) of K measurement components on a grid is a quadratic in the linear
parameter whose coefficients need the model only on the grid of the *other* parameters: the
prediction is evaluated on that sub-grid (once per measurement, not once per node of the linear
axis), reduced to two statistics, and the quadratic is evaluated on the full grid in one compiled
pass. The answer is that of :class:`~trajopt.estimation.likelihood.GaussianLikelihood` with the
same ``predict``, up to round-off.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.estimation import linear_kernels
from trajopt.checks import positive_array
from trajopt.estimation.likelihood import (
    Likelihood,
    Params,
    Predict,
    _half_weights,
    _measurement,
    _prediction,
    points_shape,
)

__all__ = ["LinearGaussianLikelihood"]


class LinearGaussianLikelihood(Likelihood):
    """Independent Gaussian noise on a prediction linear in one parameter, ``beta(Omega) = theta h(phi)``.

    Parameters
    ----------
    predict : callable ``predict(params, **inputs) -> ndarray``
        As for :class:`~trajopt.estimation.likelihood.GaussianLikelihood`: the predicted
        measurement, shape ``M + points_shape`` (broadcastable), real or complex. It must be
        homogeneous of degree one in the parameter ``linear_in``,
        ``predict(..., s theta, ...) = s predict(..., theta, ...)``; it is called with that
        parameter set to 1 (an array of shape ``(1, ..., 1)``), which gives the basis ``h``.
    sigma : float or array_like broadcastable to M
        Noise standard deviation of each (real part of each) component, > 0.
    linear_in : int
        Position of the linear parameter ``theta`` in the parameter tuple (the grid axis).
    sigma_imag : float or array_like broadcastable to M, optional
        Noise standard deviation of the imaginary parts; defaults to ``sigma``.

    Notes
    -----
    With the weights ``w_k = 1 / (2 sigma_k**2)`` of (2.24) (for a complex component (4.32),
    one for each of the real and imaginary parts), the log-likelihood is, up to a constant,

    .. math::

        -\\sum_k w_k (\\theta h_k(\\phi) - \\tilde\\beta_k)^2
        = -\\left(c - 2 \\theta A(\\phi) + \\theta^2 B(\\phi)\\right),

        c = \\sum_k w_k \\tilde\\beta_k^2, \\quad
        A(\\phi) = \\sum_k w_k h_k(\\phi) \\tilde\\beta_k, \\quad
        B(\\phi) = \\sum_k w_k h_k(\\phi)^2,

    (real and imaginary parts summed separately). ``A`` and ``B`` live on the grid of the
    other parameters ``phi``; on a grid of ``n_theta`` nodes of ``theta`` the prediction costs
    ``1 / n_theta`` of the full one and the update is a few multiply-adds per node. The constant
    ``c`` is kept, so :meth:`loglik` equals the Gaussian one, not only up to a constant.

    Examples
    --------
    >>> import numpy as np
    >>> from trajopt.estimation import GaussianLikelihood, Grid, GridFilter, LinearGaussianLikelihood, as_leading
    >>> from trajopt.flows.rankine import rankine_profile
    >>> def predict(params, z):           # a vortex, linear in v_max (axis 1)
    ...     r_max, v_max, mu = params
    ...     zz = as_leading(z, params)
    ...     return 1j * zz * rankine_profile(np.abs(zz), r_max, 1.0, mu)[0] * v_max
    >>> grid = Grid.from_bounds({"r_max": (10, 60), "v_max": (0.2, 1.2), "mu": (0.5, 1.0)}, (51, 51, 6))
    >>> positions = np.array([20.0, 35j, -45.0])
    >>> measured = predict((np.array(30.0), np.array(0.6), np.array(0.8)), positions)
    >>> lik = LinearGaussianLikelihood(predict, 0.05, linear_in=1)
    >>> filt = GridFilter(grid).update(lik, measured, z=positions)
    >>> {name: round(value, 6) for name, value in filt.map_estimate().items()}
    {'r_max': 30.0, 'v_max': 0.6, 'mu': 0.8}
    >>> direct = GridFilter(grid).update(GaussianLikelihood(predict, 0.05), measured, z=positions)
    >>> bool(np.allclose(filt.posterior, direct.posterior, rtol=1e-9, atol=0))   # the same posterior
    True
    """

    def __init__(self, predict: Predict, sigma: object, *, linear_in: int, sigma_imag: object | None = None) -> None:
        if not callable(predict):
            raise ProblemTypeError(
                "predict", f"expected a callable predict(params, **inputs), got {type(predict).__name__}"
            )
        if isinstance(linear_in, bool) or not isinstance(linear_in, numbers.Integral) or linear_in < 0:
            raise ProblemValueError("linear_in", f"must be a parameter position (an integer >= 0), got {linear_in!r}")
        self.predict = predict
        self.linear_in = int(linear_in)
        self.sigma = positive_array(sigma, "sigma")
        self.sigma_imag = self.sigma if sigma_imag is None else positive_array(sigma_imag, "sigma_imag")
        self._plans: list[_Plan] = []

    def statistics(self, params: Params, measurement: object, /, **inputs: Any
                   ) -> tuple[float, np.ndarray, np.ndarray]:
        """The sufficient statistics ``(c, A, B)`` of one measurement (see Notes).

        Returns
        -------
        c : float
        A, B : ndarray of float64
            Shape: the points shape with 1 on the ``linear_in`` axis, or broadcastable to it.
        """
        m = _measurement(measurement)
        plan = self._plan(params, m.shape)
        return self.reduce(plan.unit, m, plan.half_wr, plan.half_wi, **inputs)

    def reduce(self, unit: Params, m: np.ndarray, half_wr: np.ndarray, half_wi: np.ndarray, /, **inputs: Any
               ) -> tuple[float, np.ndarray, np.ndarray]:
        """The statistics ``(c, A, B)`` from the basis ``h = predict(unit, **inputs)``.

        A model with a faster way to ``A`` and ``B`` than evaluating ``h`` overrides this.

        Parameters
        ----------
        unit : tuple of ndarray
            The points with the linear parameter set to 1 (shape ``(1, ..., 1)``).
        m : ndarray, shape M
            The measurement (checked finite).
        half_wr, half_wi : ndarray, shape (K,)
            ``1 / (2 sigma**2)`` of the real and imaginary part of each component (C order).

        Returns
        -------
        (c, A, B) : float and two float64 arrays of the broadcast shape of ``unit``.
        """
        h = _prediction(self.predict(unit, **inputs), m.shape, points_shape(unit), type(self).__name__)
        h_sub = h.shape[m.ndim:]
        k = half_wr.size
        is_complex = np.iscomplexobj(h) or np.iscomplexobj(m)
        dtype = np.complex128 if is_complex else np.float64
        if h.shape != m.shape + h_sub or h.dtype != dtype or not h.flags.c_contiguous:
            h = np.ascontiguousarray(np.broadcast_to(h, m.shape + h_sub), dtype=dtype)
        flat = h.reshape(k, -1)
        a_out = np.empty(flat.shape[1])
        b_out = np.empty(flat.shape[1])
        if is_complex:
            mm = np.ascontiguousarray(m, dtype=np.complex128).reshape(k)
            c = linear_kernels.statistics_complex(flat, mm, half_wr, half_wi, a_out, b_out)
        else:
            mm = np.ascontiguousarray(m, dtype=np.float64).reshape(k)
            c = linear_kernels.statistics_real(flat, mm, half_wr, a_out, b_out)
        return float(c), a_out.reshape(h_sub), b_out.reshape(h_sub)

    def accumulate(self, out: np.ndarray, params: Params, measurement: object, /, **inputs: Any) -> None:
        m = _measurement(measurement)
        plan = self._plan(params, m.shape)
        c, a_stat, b_stat = self.reduce(plan.unit, m, plan.half_wr, plan.half_wi, **inputs)
        if plan.layout is not None and out.shape == plan.layout[0] and out.dtype == np.float64 \
                and out.flags.c_contiguous:
            _, pre, post, theta = plan.layout
            if a_stat.shape != plan.off_axis:
                a_stat = np.broadcast_to(a_stat, plan.off_axis)
                b_stat = np.broadcast_to(b_stat, plan.off_axis)
            a_flat = np.ascontiguousarray(a_stat).reshape(pre, post)
            b_flat = np.ascontiguousarray(b_stat).reshape(pre, post)
            linear_kernels.subtract_quadratic(out.reshape(pre, theta.size, post), theta, a_flat, b_flat, c)
            return
        theta = np.asarray(params[self.linear_in], dtype=np.float64)
        out -= c - 2.0 * theta * a_stat + theta * theta * b_stat

    def _plan(self, params: Params, m_shape: tuple[int, ...]) -> _Plan:
        """What depends only on the points and the measurement shape, made once for each."""
        for plan in self._plans:
            if plan.m_shape == m_shape and len(plan.params) == len(params) \
                    and all(p is q for p, q in zip(plan.params, params)):
                self._plans.remove(plan)
                self._plans.append(plan)  # the last plan used is at the end
                return plan
        plan = _Plan.make(params, self.linear_in, m_shape, self.sigma, self.sigma_imag)
        self._plans.append(plan)
        del self._plans[:-4]
        return plan


@dataclass(frozen=True, eq=False)
class _Plan:
    """The points (kept, so their identity stays valid), the basis call's points, the weights and
    the layout of the compiled update, for one set of points and one measurement shape."""

    params: Params
    m_shape: tuple[int, ...]
    k: int
    unit: Params
    off_axis: tuple[int, ...]
    half_wr: np.ndarray
    half_wi: np.ndarray
    layout: tuple[tuple[int, ...], int, int, np.ndarray] | None

    @staticmethod
    def make(params: Params, axis: int, m_shape: tuple[int, ...], sigma: np.ndarray, sigma_imag: np.ndarray) -> _Plan:
        if axis >= len(params):
            raise ProblemValueError(
                "linear_in", f"parameter position {axis} given, but the points have {len(params)} parameters"
            )
        nd = max((np.ndim(p) for p in params), default=0)
        unit = list(params)
        unit[axis] = np.ones((1,) * nd)
        full = points_shape(params)
        full = (1,) * (nd - len(full)) + full
        off_axis = full[:axis] + (1,) + full[axis + 1:]
        theta = np.asarray(params[axis], dtype=np.float64)
        theta = theta.reshape((1,) * (nd - theta.ndim) + theta.shape)
        on_axis = tuple(full[i] if i == axis else 1 for i in range(nd))
        layout = None
        if theta.shape == on_axis and int(np.prod(full, dtype=np.int64)) > 0:
            pre = int(np.prod(full[:axis], dtype=np.int64))
            post = int(np.prod(full[axis + 1:], dtype=np.int64))
            layout = (full, pre, post, np.ascontiguousarray(theta.reshape(-1)))
        half_wr, half_wi = _half_weights(sigma, sigma_imag, m_shape)
        return _Plan(tuple(params), m_shape, int(np.prod(m_shape, dtype=np.int64)), tuple(unit), off_axis,
                     half_wr, half_wi, layout)
