"""Vortices whose centre translates at a constant velocity: a time-varying flow (§8.2.1).

A hurricane drifts with the steering wind. The flow of a vortex ``g`` whose centre starts at the
origin and moves at ``c = c_x + i c_y`` is

    f(z, t) = g(z − c t),

so its spatial Jacobian is ``Dg(z − c t)`` and its time derivative at a fixed point is
``∂f/∂t = −Dg(z − c t) · c``. The translation velocity ``(c_x, c_y)`` is among the parameters,
so the empirical Gramian (2.15) scores how well a formation observes the drift as well as the
vortex itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from numpy.typing import NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.holland import HollandVortex, holland_at, holland_jacobian_at
from trajopt.flows.rankine import RankineVortex

__all__ = ["TranslatingRankine", "TranslatingHolland"]


class _Translating:
    """The time dependence shared by the translating vortices: the steady profile ``_steady``
    evaluated at ``z − c t``; the last two parameters are ``(c_x, c_y)``."""

    time_varying: ClassVar[bool] = True
    _steady: ClassVar[type]

    def _check_translation(self) -> None:
        for name in ("c_x", "c_y"):
            if not math.isfinite(getattr(self, name)):
                raise ProblemValueError(name, f"must be finite, got {getattr(self, name)!r}")

    @staticmethod
    def _moved(z: NDArray, t: float, cx: NDArray, cy: NDArray) -> NDArray:
        return z - (cx + 1j * cy) * t

    def _velocity_t(self, z: NDArray, t: float, *p: NDArray) -> NDArray:
        *q, cx, cy = p
        return self._steady._velocity(self, self._moved(z, t, cx, cy), *q)

    def _jacobian_t(self, z: NDArray, t: float, *p: NDArray) -> tuple[NDArray, NDArray]:
        *q, cx, cy = p
        return self._steady._jacobian(self, self._moved(z, t, cx, cy), *q)

    def _time_derivative_t(self, z: NDArray, t: float, *p: NDArray) -> NDArray:
        fx, fy = self._jacobian_t(z, t, *p)
        cx, cy = p[-2], p[-1]
        return -(fx * cx + fy * cy)

    def center(self, t: float) -> complex:
        """Position of the vortex centre at time ``t``."""
        return complex(self.c_x, self.c_y) * t


@dataclass(frozen=True)
class TranslatingRankine(_Translating, RankineVortex):
    """Rankine vortex (3.34) whose centre moves from the origin at ``(c_x, c_y)``.

    Parameters
    ----------
    r_max, v_max, mu : float
        As :class:`~trajopt.flows.rankine.RankineVortex`.
    c_x, c_y : float
        Translation velocity of the centre.
    """

    c_x: float = 0.0  # [L/T] translation velocity of the centre along the real axis
    c_y: float = 0.0  # [L/T] translation velocity of the centre along the imaginary axis
    param_names: ClassVar[tuple[str, ...]] = ("r_max", "v_max", "mu", "c_x", "c_y")
    _steady: ClassVar[type] = RankineVortex

    def __post_init__(self) -> None:
        RankineVortex.__post_init__(self)
        self._check_translation()


@dataclass(frozen=True)
class TranslatingHolland(_Translating, HollandVortex):
    """Holland (1980) profile whose centre moves from the origin at ``(c_x, c_y)``.

    Parameters
    ----------
    r_max, v_max, b : float
        As :class:`~trajopt.flows.holland.HollandVortex`.
    c_x, c_y : float
        Translation velocity of the centre.
    """

    c_x: float = 0.0  # [L/T] translation velocity of the centre along the real axis
    c_y: float = 0.0  # [L/T] translation velocity of the centre along the imaginary axis
    param_names: ClassVar[tuple[str, ...]] = ("r_max", "v_max", "b", "c_x", "c_y")
    _steady: ClassVar[type] = HollandVortex

    def __post_init__(self) -> None:
        HollandVortex.__post_init__(self)
        self._check_translation()

    @staticmethod
    def scalar_velocity(x: float, y: float, t: float, p) -> tuple[float, float]:
        """``(u, v)`` at one point and time, ``p = (r_max, v_max, b, c_x, c_y)`` (the compiled path)."""
        return holland_at(x - p[3] * t, y - p[4] * t, p[0], p[1], p[2])

    @staticmethod
    def scalar_jacobian(x: float, y: float, t: float, p) -> tuple[float, float, float, float]:
        """``(u_x, u_y, v_x, v_y)`` at one point and time (the compiled path)."""
        return holland_jacobian_at(x - p[3] * t, y - p[4] * t, p[0], p[1], p[2])
