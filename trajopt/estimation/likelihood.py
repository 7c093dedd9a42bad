"""Measurement likelihoods for the grid filter and the particle filter.

A likelihood maps a set of candidate parameter values ("points") and one measurement to the
log-likelihood of that measurement at every point, up to an additive constant that does not
depend on the parameters (the constant cancels in the normalisation of (2.22) and (2.27)).

Points are passed as a tuple of G broadcastable arrays, one per parameter, in the order of
the grid axes (or of the particle columns):

* on a :class:`~trajopt.estimation.grid.Grid` they are ``grid.mesh``: axis ``g`` has shape
  ``(1, ..., n_g, ..., 1)``, so the points shape is ``grid.shape``;
* in a particle filter they are the G columns of the particle array, each of shape ``(N,)``.

A ``predict`` callable receives that tuple (and any keyword inputs given with the
measurement, e.g. the sensor positions at this time step) and returns the predicted
measurement with the *measurement axes first*: shape ``M + points_shape`` where ``M`` is the
measurement's shape, or any shape that broadcasts to it. Because the parameter arrays are
broadcastable rather than expanded, a prediction that depends on only some parameters costs
only the size of those axes. :func:`as_leading` reshapes a per-sensor array (e.g. positions
of shape ``M``) so that it broadcasts in front of the points axes.

Complex measurements (a planar flow velocity ``u + i v``) count as two real components with
their own noise, as in (4.32).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.estimation import _kernels
from trajopt.checks import fraction, positive_array

__all__ = [
    "Likelihood",
    "Observation",
    "GaussianLikelihood",
    "PrecomputedGaussian",
    "SignLikelihood",
    "CustomLikelihood",
    "as_leading",
    "points_shape",
    "collect_observations",
]

Params = tuple[np.ndarray, ...]
Predict = Callable[..., Any]


def points_shape(params: Params) -> tuple[int, ...]:
    """Broadcast shape of the parameter arrays (the shape of the log-likelihood)."""
    try:
        return tuple(np.broadcast_shapes(*(np.shape(p) for p in params)))
    except ValueError as exc:
        raise ProblemValueError(
            "params", f"parameter arrays do not broadcast: {[np.shape(p) for p in params]}"
        ) from exc


def as_leading(x: object, params: Params) -> np.ndarray:
    """Reshape ``x`` so that its axes come before the points axes of ``params``.

    Parameters
    ----------
    x : array_like, shape M
        A per-measurement quantity, e.g. sensor positions (complex, shape (K,)).
    params : tuple of ndarray
        The parameter arrays a ``predict`` callable received.

    Returns
    -------
    ndarray, shape ``M + (1,) * points_ndim``
    """
    arr = np.asarray(x)
    nd = max((np.ndim(p) for p in params), default=0)
    return arr.reshape(arr.shape + (1,) * nd)


def _measurement(value: object, field: str = "measurement") -> np.ndarray:
    try:
        m = np.asarray(value)
    except (TypeError, ValueError) as exc:  # pragma: no cover - numpy accepts nearly anything
        raise ProblemTypeError(field, "expected a number or an array of numbers") from exc
    if m.dtype.kind not in "biufc":
        raise ProblemTypeError(field, f"expected real or complex numbers, got dtype {m.dtype}")
    if not np.all(np.isfinite(m)):
        raise ProblemValueError(field, "every component must be finite (NaN or inf given)")
    return m


def _prediction(pred: object, m_shape: tuple[int, ...], p_shape: tuple[int, ...], who: str) -> np.ndarray:
    """Check a prediction and left-pad it to ``len(M) + len(P)`` dimensions."""
    arr = np.asarray(pred)
    if arr.dtype.kind not in "biufc":
        raise ProblemTypeError(f"{who}.predict", f"must return real or complex numbers, got dtype {arr.dtype}")
    want = len(m_shape) + len(p_shape)
    if arr.ndim > want:
        raise ProblemValueError(
            f"{who}.predict",
            f"returned shape {arr.shape}; expected the measurement shape {m_shape} followed by a shape "
            f"broadcastable to the points shape {p_shape}",
        )
    if arr.ndim < want:
        arr = arr.reshape((1,) * (want - arr.ndim) + arr.shape)
    try:
        np.broadcast_shapes(arr.shape, m_shape + p_shape)
    except ValueError as exc:
        raise ProblemValueError(
            f"{who}.predict",
            f"returned shape {arr.shape}, which does not broadcast to measurement shape {m_shape} + points "
            f"shape {p_shape}",
        ) from exc
    if np.broadcast_shapes(arr.shape, m_shape + p_shape) != m_shape + p_shape:
        raise ProblemValueError(
            f"{who}.predict",
            f"returned shape {arr.shape}, larger than measurement shape {m_shape} + points shape {p_shape}",
        )
    return arr


@dataclass(frozen=True)
class Observation:
    """A likelihood bound to one measurement (and the inputs its ``predict`` needs).

    Built by :meth:`Likelihood.observe`; a list of observations is fused by adding their
    log-likelihoods, which is the product of likelihoods (2.25), (6.10), (7.26).
    """

    likelihood: Likelihood
    measurement: Any
    inputs: Mapping[str, Any] = field(default_factory=dict)

    def accumulate(self, out: np.ndarray, params: Params) -> None:
        """Add this observation's log-likelihood into ``out`` (shape = points shape)."""
        self.likelihood.accumulate(out, params, self.measurement, **self.inputs)


class Likelihood:
    """Base class: the log-likelihood of a measurement at a set of points.

    Subclasses implement :meth:`accumulate`, which adds the log-likelihood into an array in
    place (so that a filter fuses several sensors without temporaries).
    """

    def accumulate(self, out: np.ndarray, params: Params, measurement: object, /, **inputs: Any) -> None:
        """Add ``log p(measurement | params)`` into ``out``.

        Parameters
        ----------
        out : ndarray of float64, shape = points shape
            Accumulator, modified in place.
        params : tuple of ndarray
            Broadcastable parameter arrays, one per parameter (see the module notes).
        measurement : array_like, shape M
            The measurement.
        **inputs
            Forwarded to the ``predict`` callable.
        """
        raise NotImplementedError

    def loglik(self, params: Params, measurement: object, /, **inputs: Any) -> np.ndarray:
        """Log-likelihood at every point, shape = points shape (float64)."""
        out = np.zeros(points_shape(params))
        self.accumulate(out, params, measurement, **inputs)
        return out

    def observe(self, measurement: object, /, **inputs: Any) -> Observation:
        """Bind a measurement (and ``predict`` inputs) for a fused update."""
        return Observation(self, measurement, dict(inputs))


class GaussianLikelihood(Likelihood):
    """Independent Gaussian noise on every measurement component.

    ``log p = -1/2 * sum_k (beta_k(Omega) - beta~_k)**2 / sigma_k**2 + const``, summed over
    every component of the measurement; a complex component contributes its real and
    imaginary parts with standard deviations ``sigma`` and ``sigma_imag``.

    Parameters
    ----------
    predict : callable ``predict(params, **inputs) -> ndarray``
        Predicted measurement, shape ``M + points_shape`` (broadcastable), real or complex.
    sigma : float or array_like broadcastable to M
        Noise standard deviation of each (real part of each) component, > 0, in the units of
        the measurement.
    sigma_imag : float or array_like broadcastable to M, optional
        Noise standard deviation of the imaginary parts; defaults to ``sigma``.

    Notes
    -----
    The multivariate Gaussian with diagonal covariance (2.24), in the complex form (4.32)
    with ``Sigma = diag(sigma_u**2, sigma_v**2)``, and the scalar forms (6.11), (7.24),
    (7.25). Where ``predict`` returns a full ``M + points_shape`` float64 or complex128
    C-contiguous array the residual, square, sum and add run in one compiled pass; other
    shapes take a numpy path that loops over the measurement components.
    """

    def __init__(self, predict: Predict, sigma: object, *, sigma_imag: object | None = None) -> None:
        if not callable(predict):
            raise ProblemTypeError(
                "predict", f"expected a callable predict(params, **inputs), got {type(predict).__name__}"
            )
        self.predict = predict
        self.sigma = positive_array(sigma, "sigma")
        self.sigma_imag = self.sigma if sigma_imag is None else positive_array(sigma_imag, "sigma_imag")

    def accumulate(self, out: np.ndarray, params: Params, measurement: object, /, **inputs: Any) -> None:
        m = _measurement(measurement)
        pred = _prediction(self.predict(params, **inputs), m.shape, out.shape, type(self).__name__)
        _gaussian_accumulate(out, pred, m, *_half_weights(self.sigma, self.sigma_imag, m.shape))

    def precompute(self, grid: Any, /, **inputs: Any) -> PrecomputedGaussian:
        """Evaluate ``predict`` once on a grid, for a measurement model that does not change.

        Parameters
        ----------
        grid : Grid
            The grid (its ``mesh`` is passed to ``predict``).
        **inputs
            Forwarded to ``predict`` (e.g. fixed sensor positions).

        Returns
        -------
        PrecomputedGaussian
        """
        pred = np.asarray(self.predict(grid.mesh, **inputs))
        return PrecomputedGaussian(pred, self.sigma, sigma_imag=self.sigma_imag, points_shape=grid.shape)


class PrecomputedGaussian(Likelihood):
    """Gaussian likelihood with the prediction tabulated on the points once.

    Parameters
    ----------
    prediction : array_like, shape ``M + points_shape`` (broadcastable)
        Predicted measurement at every point; stored expanded and C-contiguous.
    sigma, sigma_imag : float or array_like broadcastable to M
        As in :class:`GaussianLikelihood`.
    points_shape : tuple of int
        The shape of the points (``grid.shape``); the leading remaining axes are ``M``.

    Notes
    -----
    (2.24) with the prediction cached: an update is a residual, a square, a sum over the
    components and an add, one compiled pass.
    """

    def __init__(
        self,
        prediction: object,
        sigma: object,
        *,
        points_shape: tuple[int, ...],
        sigma_imag: object | None = None,
    ) -> None:
        pred = np.asarray(prediction)
        if pred.dtype.kind not in "biufc":
            raise ProblemTypeError("prediction", f"expected real or complex numbers, got dtype {pred.dtype}")
        p_shape = tuple(int(s) for s in points_shape)
        nd = len(p_shape)
        if pred.ndim < nd:
            pred = pred.reshape((1,) * (nd - pred.ndim) + pred.shape)
        m_shape = pred.shape[: pred.ndim - nd]
        try:
            full = np.broadcast_to(pred, m_shape + p_shape)
        except ValueError as exc:
            raise ProblemValueError(
                "prediction", f"shape {pred.shape} does not end in a shape broadcastable to points_shape {p_shape}"
            ) from exc
        dtype = np.complex128 if np.iscomplexobj(pred) else np.float64
        self.prediction = np.ascontiguousarray(full, dtype=dtype)
        self.prediction.setflags(write=False)
        self.measurement_shape = m_shape
        self.points_shape = p_shape
        self.sigma = positive_array(sigma, "sigma")
        self.sigma_imag = self.sigma if sigma_imag is None else positive_array(sigma_imag, "sigma_imag")
        self._half_w = _half_weights(self.sigma, self.sigma_imag, m_shape)

    def accumulate(self, out: np.ndarray, params: Params, measurement: object, /, **inputs: Any) -> None:
        if inputs:
            raise ProblemValueError("inputs", f"a precomputed likelihood takes no inputs, got {', '.join(inputs)}")
        if out.shape != self.points_shape:
            raise ProblemValueError(
                "points", f"this likelihood was precomputed for points shape {self.points_shape}, not {out.shape}"
            )
        m = _measurement(measurement)
        if m.shape != self.measurement_shape:
            raise ProblemValueError("measurement", f"expected shape {self.measurement_shape}, got {m.shape}")
        _gaussian_accumulate(out, self.prediction, m, *self._half_w)


def _half_weights(sigma: np.ndarray, sigma_imag: np.ndarray, m_shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """``1 / (2 sigma**2)`` per measurement component (real and imaginary parts), flattened."""
    try:
        wr = 0.5 / np.broadcast_to(sigma, m_shape) ** 2
        wi = 0.5 / np.broadcast_to(sigma_imag, m_shape) ** 2
    except ValueError as exc:
        raise ProblemValueError(
            "sigma", f"shape {sigma.shape} / {sigma_imag.shape} does not broadcast to the measurement shape {m_shape}"
        ) from exc
    return np.ascontiguousarray(wr).ravel(), np.ascontiguousarray(wi).ravel()


def _gaussian_accumulate(
    out: np.ndarray, pred: np.ndarray, m: np.ndarray, half_wr: np.ndarray, half_wi: np.ndarray
) -> None:
    m_shape = m.shape
    k = int(np.prod(m_shape, dtype=np.int64))
    full = m_shape + out.shape
    is_complex = np.iscomplexobj(pred) or np.iscomplexobj(m)
    fast = (
        pred.shape == full
        and pred.flags.c_contiguous
        and out.flags.c_contiguous
        and out.dtype == np.float64
        and pred.dtype == (np.complex128 if is_complex else np.float64)
        and out.size > 0
    )
    if fast:
        flat_out = out.reshape(-1)
        flat_pred = pred.reshape(k, -1)
        if is_complex:
            mm = np.ascontiguousarray(m, dtype=np.complex128).reshape(k)
            _kernels.accumulate_complex(flat_pred, mm, half_wr, half_wi, flat_out)
        else:
            mm = np.ascontiguousarray(m, dtype=np.float64).reshape(k)
            _kernels.accumulate_real(flat_pred, mm, half_wr, flat_out)
        return
    nm = len(m_shape)
    for flat_i, idx in enumerate(np.ndindex(*m_shape) if nm else [()]):
        pidx = tuple(0 if pred.shape[a] == 1 else i for a, i in enumerate(idx))
        d = pred[pidx] - m[idx]
        if np.iscomplexobj(d):
            term = np.square(d.real)
            term *= half_wr[flat_i]
            im = np.square(d.imag)
            im *= half_wi[flat_i]
            term += im
        else:
            term = np.square(d, dtype=np.float64)
            term *= half_wr[flat_i]
        out -= term


class SignLikelihood(Likelihood):
    """Likelihood of a measured sign, e.g. of the relative altitude of a leader aircraft.

    Give exactly one of ``sigma`` and ``p_correct``.

    Parameters
    ----------
    predict : callable ``predict(params, **inputs) -> ndarray``
        Real predicted quantity whose sign is measured, shape ``M + points_shape``.
    sigma : float or array_like broadcastable to M, optional
        Noise standard deviation of a real-valued sign measurement (6.12):
        ``log p = -(sgn(z(Omega)) - zeta~)**2 / (2 sigma**2) + const``.
    p_correct : float in [0.5, 1], optional
        Probability that a binary sign sensor reports the true sign: ``log p_correct`` where
        ``sgn(prediction) == sgn(measurement)`` and ``log(1 - p_correct)`` elsewhere
        (``p_correct = 1`` makes a mismatch impossible).

    Notes
    -----
    (6.12). For a measurement of exactly +-1 the two forms agree when
    ``p_correct = 1 / (1 + exp(-2 / sigma**2))``: both give a likelihood ratio
    ``exp(2 / sigma**2)`` between a matching and a mismatching sign.
    """

    def __init__(self, predict: Predict, *, sigma: object | None = None, p_correct: float | None = None) -> None:
        if not callable(predict):
            raise ProblemTypeError(
                "predict", f"expected a callable predict(params, **inputs), got {type(predict).__name__}"
            )
        if (sigma is None) == (p_correct is None):
            raise ProblemValueError("sigma/p_correct", "give exactly one of sigma (6.12) or p_correct")
        self.predict = predict
        self.sigma = None if sigma is None else positive_array(sigma, "sigma")
        if p_correct is not None:
            p = fraction(p_correct, "p_correct")
            if p < 0.5:
                raise ProblemValueError("p_correct", f"must be in [0.5, 1], got {p_correct!r}")
            self.p_correct: float | None = p
        else:
            self.p_correct = None

    def accumulate(self, out: np.ndarray, params: Params, measurement: object, /, **inputs: Any) -> None:
        m = _measurement(measurement)
        if np.iscomplexobj(m):
            raise ProblemTypeError("measurement", "a sign measurement must be real")
        pred = _prediction(self.predict(params, **inputs), m.shape, out.shape, type(self).__name__)
        if np.iscomplexobj(pred):
            raise ProblemTypeError(
                "SignLikelihood.predict", "must return real values (the sign of a complex number is undefined)"
            )
        nm = m.ndim
        lead = m.reshape(m.shape + (1,) * out.ndim)
        s = np.sign(pred)
        if self.sigma is not None:
            try:
                w = (0.5 / np.broadcast_to(self.sigma, m.shape) ** 2).reshape(m.shape + (1,) * out.ndim)
            except ValueError as exc:
                raise ProblemValueError(
                    "sigma", f"shape {self.sigma.shape} does not broadcast to the measurement shape {m.shape}"
                ) from exc
            term = np.square(s - lead) * w
        else:
            p = float(self.p_correct)  # type: ignore[arg-type]
            with np.errstate(divide="ignore"):
                log_hit, log_miss = np.log(p), np.log1p(-p)
            term = -np.where(s == np.sign(lead), log_hit, log_miss)
        if nm:
            term = term.sum(axis=tuple(range(nm)))
        out -= term


class CustomLikelihood(Likelihood):
    """Any log-likelihood given as a function, for non-Gaussian sensor models.

    Parameters
    ----------
    loglik : callable ``loglik(params, measurement, **inputs) -> ndarray``
        Log-likelihood broadcastable to the points shape (up to an additive constant).
        ``-inf`` marks points that cannot have produced the measurement.
    """

    def __init__(self, loglik: Callable[..., Any]) -> None:
        if not callable(loglik):
            raise ProblemTypeError("loglik", f"expected a callable, got {type(loglik).__name__}")
        self.func = loglik

    def accumulate(self, out: np.ndarray, params: Params, measurement: object, /, **inputs: Any) -> None:
        val = np.asarray(self.func(params, measurement, **inputs), dtype=np.float64)
        try:
            np.broadcast_shapes(val.shape, out.shape)
        except ValueError as exc:
            raise ProblemValueError(
                "loglik", f"returned shape {val.shape}, not broadcastable to points shape {out.shape}"
            ) from exc
        out += val


MISSING: Any = object()  # sentinel: no measurement given


def collect_observations(likelihood: object, measurement: object, inputs: dict[str, Any]) -> list[Observation]:
    """Normalise the accepted update arguments to a list of observations."""
    if isinstance(likelihood, Likelihood):
        if measurement is MISSING:
            raise ProblemValueError("measurement", "a likelihood needs a measurement: update(likelihood, measurement)")
        return [likelihood.observe(measurement, **inputs)]
    if measurement is not MISSING or inputs:
        raise ProblemValueError(
            "measurement", "give a measurement and inputs only with a single likelihood; observations carry their own"
        )
    if isinstance(likelihood, Observation):
        return [likelihood]
    if isinstance(likelihood, Iterable) and not isinstance(likelihood, (str, bytes)):
        obs = list(likelihood)
        if not obs or not all(isinstance(o, Observation) for o in obs):
            raise ProblemTypeError(
                "observations", "expected a non-empty sequence of Observation (likelihood.observe(...))"
            )
        return obs
    raise ProblemTypeError(
        "likelihood",
        f"expected a Likelihood, an Observation or a sequence of Observations, got {type(likelihood).__name__}",
    )
