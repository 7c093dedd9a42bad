"""Complex-plane helpers used across the models (inner product of the dissertation)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["inner", "sat"]


def inner(a: ArrayLike, b: ArrayLike) -> NDArray:
    """``<a, b> = Re(conj(a) b)``, the real inner product of complex numbers (Chapter 3 footnote)."""
    a = np.asarray(a)
    b = np.asarray(b)
    return a.real * b.real + a.imag * b.imag


def sat(u: ArrayLike, u_max: ArrayLike) -> NDArray:
    """Saturation (3.13): ``u`` clipped to ``[-u_max, u_max]``."""
    u_max = np.asarray(u_max)
    return np.clip(u, -u_max, u_max)
