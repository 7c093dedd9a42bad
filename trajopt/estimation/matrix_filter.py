"""A two-axis grid Bayesian filter with its steps as small dense matrix products.

For a Gaussian likelihood with predictions ``P_m(Ω)`` tabulated on the grid, the log-likelihood
of a measurement ``β`` (2.24)/(7.26) is

    ``−Σ_m w_m (P_m − β_m)² = 2 βᵀ (w ∘ P) − Σ_m w_m P_m² − const``,  ``w_m = 1/(2σ_m²)``,

one ``(M,) × (M, G)`` product per update. The motion step (shift by ``Ψ Ω``, blur by ``Σ_p``) of
(2.22) is a linear-interpolation shift along one axis and a Gaussian blur per axis whose
``n × n`` kernel matrices are built once: ``p ← B_0 · shift(p) · B_1ᵀ``.

The blur kernel is the normal density sampled at the cell spacing and truncated at 6σ; with
``boundary = "clamp"`` each column is renormalised (mass near an edge stays on the grid), with
``"drop"`` it is not (mass blurred past an edge is lost). Unlike
:meth:`~trajopt.estimation.GridFilter.motion_update` the interpolation variance ``f(1 − f)h²``
of a fractional shift is not taken off the process noise.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError

__all__ = ["MatrixGridFilter"]

_TRUNCATE = 6.0


def _blur_matrix(x: NDArray, std: float, normalise: bool) -> NDArray:
    """``B[i, j]``: share of cell ``j``'s mass that lands in cell ``i`` after the blur."""
    if std <= 0:
        return np.eye(x.size)
    d = x[:, None] - x[None, :]
    b = np.exp(-0.5 * (d / std) ** 2) * (np.abs(d) <= _TRUNCATE * std)
    if normalise:
        return b / b.sum(axis=0, keepdims=True)
    h = float(x[1] - x[0])
    k = h * np.arange(-int(np.ceil(_TRUNCATE * std / h)), int(np.ceil(_TRUNCATE * std / h)) + 1)
    lattice = np.sum(np.exp(-0.5 * (k / std) ** 2) * (np.abs(k) <= _TRUNCATE * std))
    return b / lattice  # the kernel's sum over the infinite lattice: interior columns keep their mass


class MatrixGridFilter:
    """Grid filter over two uniformly spaced axes with a tabulated Gaussian likelihood (module notes).

    Parameters
    ----------
    axes : (ndarray, ndarray)
        The two uniformly spaced grid axes, shapes (n0,), (n1,).
    prediction : array_like, shape (M, n0, n1)
        Predicted measurement at every node (real).
    sigma : float or array_like, shape (M,)
        Measurement noise std.
    process_std : (float, float)
        Per-step process-noise std along each axis, axis units.
    boundary : {"clamp", "drop"}
    """

    def __init__(self, axes: tuple[NDArray, NDArray], prediction: ArrayLike, sigma: ArrayLike,
                 process_std: tuple[float, float], *, boundary: str = "clamp") -> None:
        self.axes = tuple(np.asarray(a, dtype=float) for a in axes)
        if len(self.axes) != 2 or any(a.ndim != 1 or a.size < 2 for a in self.axes):
            raise ProblemValueError("axes", "need two 1-D axes of two or more values")
        for k, a in enumerate(self.axes):
            h = np.diff(a)
            if not np.allclose(h, h[0], rtol=1e-9, atol=0):
                raise ProblemValueError(f"axes[{k}]", "must be uniformly spaced")
        p = np.asarray(prediction, dtype=float)
        shape = (self.axes[0].size, self.axes[1].size)
        if p.ndim != 3 or p.shape[1:] != shape:
            raise ProblemValueError("prediction", f"expected shape (M, {shape[0]}, {shape[1]}), got {p.shape}")
        s = np.broadcast_to(np.asarray(sigma, dtype=float), p.shape[:1])
        if not np.all(np.isfinite(s) & (s > 0)):
            raise ProblemValueError("sigma", "every std must be finite and > 0")
        if boundary not in ("clamp", "drop"):
            raise ProblemValueError("boundary", f"must be 'clamp' or 'drop', got {boundary!r}")
        w = 0.5 / s**2
        flat = p.reshape(p.shape[0], -1)
        self.shape = shape
        self.boundary = boundary
        self._wp = np.ascontiguousarray(2.0 * w[:, None] * flat)  # (M, G)
        self._a = np.einsum("m,mg,mg->g", w, flat, flat)
        q = tuple(float(v) for v in process_std)
        if len(q) != 2 or not all(np.isfinite(v) and v >= 0 for v in q):
            raise ProblemValueError("process_std", f"expected two stds >= 0, got {process_std!r}")
        self._blur = tuple(_blur_matrix(a, v, boundary == "clamp") for a, v in zip(self.axes, q))
        self.logp = np.zeros(shape)
        self.prob = np.full(shape, 1.0 / (shape[0] * shape[1]))

    # ------------------------------------------------------------------ steps
    def update(self, beta: ArrayLike) -> None:
        """Measurement update (2.22) with the tabulated Gaussian likelihood; normalises ``prob``."""
        lg = self.logp.reshape(-1) + (np.asarray(beta, dtype=float) @ self._wp) - self._a
        lg -= lg.max()
        self.logp = lg.reshape(self.shape)
        p = np.exp(self.logp)
        self.prob = p / p.sum()

    def motion(self, axis: int, shift: float) -> None:
        """Shift the density by ``shift`` (axis units) along ``axis``, then blur both axes."""
        p = self.prob
        x = self.axes[axis]
        h = float(x[1] - x[0])
        t = shift / h
        s = int(np.floor(t))
        f = t - s
        p = np.moveaxis(p, axis, 0)
        out = np.zeros_like(p)
        for k, wt in ((s, 1.0 - f), (s + 1, f)):
            if wt == 0.0:
                continue
            n = p.shape[0]
            if k >= 0:
                if k < n:
                    out[k:] += wt * p[: n - k]
                if self.boundary == "clamp":
                    out[n - 1] += wt * p[max(n - k, 0):].sum(axis=0) if k > 0 else 0.0
            else:
                kk = -k
                if kk < n:
                    out[: n - kk] += wt * p[kk:]
                if self.boundary == "clamp":
                    out[0] += wt * p[:min(kk, n)].sum(axis=0)
        p = np.moveaxis(out, 0, axis)
        p = self._blur[0] @ p @ self._blur[1].T
        total = p.sum()
        if not total > 0:
            raise ProblemValueError("motion", "every bit of probability mass left the grid")
        self.prob = p / total
        with np.errstate(divide="ignore"):
            self.logp = np.log(np.maximum(self.prob, 1e-300))

    # ------------------------------------------------------------------ estimates
    def mode(self) -> tuple[float, float]:
        """The most probable node (2.23)."""
        i, j = np.unravel_index(int(np.argmax(self.prob)), self.shape)
        return float(self.axes[0][i]), float(self.axes[1][j])

    def marginals(self) -> tuple[NDArray, NDArray]:
        """Marginal masses along each axis."""
        return self.prob.sum(axis=1), self.prob.sum(axis=0)
