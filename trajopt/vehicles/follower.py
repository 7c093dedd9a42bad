"""Relative kinematics of the leader with respect to a follower under velocity commands (6.9), (6.13).

The follower's frame ``B`` (``b1`` aft, ``b2`` spanwise, ``b3`` up) moves with velocity
``V_f = V_y b2 + V_z b3`` relative to the leader in steady level flight; the leader's position
relative to ``B`` therefore changes at the opposite rate. With ``u = (u_1, u_2) = (V_y, V_z)``:

* (6.9): ``Ω̇ = (ẏ_L, ż_L, Γ̇_L) = (−u_1, −u_2, 0)`` (the wake circulation is constant);
* (6.13): ``ṙ = (ẏ_L, ż_L) = (−u_1, −u_2)``.

So a follower moving along ``+b2`` (``V_y > 0``) decreases ``y_L``, and one climbing along
``+b3`` decreases ``z_L``. Units: positions in wingspans, commands in wingspans per second,
time in seconds (as in Figs 6.3–6.5). The drift is zero and the control vector fields are
constant, so a step with a command held over ``dt`` is exact: ``Ω(t + dt) = Ω(t) + Ψ`` with
``Ψ = dt (−V_y, −V_z, 0)``, the displacement of the grid filter's motion model (§6.3).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.flows.wake import real_number, real_vectors

__all__ = [
    "relative_rate",
    "relative_position_rate",
    "relative_step",
    "relative_trajectory",
    "filter_shift",
    "command_to_cruise_units",
]


def _commands(u: ArrayLike, field: str = "u") -> NDArray:
    return real_vectors(u, field, ("V_y", "V_z"))


def _step_size(dt: object) -> float:
    return real_number(dt, "dt", low=0.0, low_open=True)


def relative_position_rate(u: ArrayLike) -> NDArray:
    """``ṙ = (−V_y, −V_z)`` (6.13), shape (..., 2), wingspans/s, for commands ``u`` (..., 2)."""
    return -_commands(u)


def relative_rate(u: ArrayLike) -> NDArray:
    """``Ω̇ = (−V_y, −V_z, 0)`` (6.9), shape (..., 3), for commands ``u = (V_y, V_z)`` (..., 2), wingspans/s."""
    r = relative_position_rate(u)
    return np.concatenate([r, np.zeros(r.shape[:-1] + (1,))], axis=-1)


def relative_step(omega: ArrayLike, u: ArrayLike, dt: float) -> NDArray:
    """Exact step of (6.9) with the command held over ``dt`` s.

    Parameters
    ----------
    omega : array_like, shape (..., 3) or (..., 2)
        ``(y_L, z_L, Γ_L)`` or the relative position ``(y_L, z_L)``, wingspans.
    u : array_like, shape (..., 2)
        Commands ``(V_y, V_z)``, wingspans/s.
    dt : float
        Step, s (> 0).

    Returns
    -------
    ndarray, shape of the broadcast of ``omega`` and the rate
        ``Ω + dt Ω̇``; ``Γ_L`` unchanged.
    """
    om = np.asarray(omega, dtype=float)
    if om.ndim == 0 or om.shape[-1] not in (2, 3):
        raise ProblemValueError("omega", f"last axis must hold (y_L, z_L[, Gamma_L]), got shape {om.shape}")
    rate = relative_rate(u) if om.shape[-1] == 3 else relative_position_rate(u)
    return om + _step_size(dt) * rate


def relative_trajectory(omega0: ArrayLike, controls: ArrayLike, dt: float) -> NDArray:
    """States after each of K held commands, shape (K + 1, ...) starting with ``omega0``.

    Parameters
    ----------
    omega0 : array_like, shape (3,) or (2,) (or with leading ensemble axes)
    controls : array_like, shape (K, ..., 2)
        One command per step, wingspans/s.
    dt : float
        Step, s.
    """
    om0 = np.asarray(omega0, dtype=float)
    c = _commands(controls, "controls")
    if c.ndim < 2:
        raise ProblemValueError("controls", f"expected shape (K, ..., 2), got {c.shape}")
    rates = relative_rate(c) if om0.shape[-1:] == (3,) else relative_position_rate(c)
    path = om0 + _step_size(dt) * np.cumsum(rates, axis=0)
    start = np.broadcast_to(om0, path.shape[1:])[None]
    return np.concatenate([start, path], axis=0)


def filter_shift(u: ArrayLike, dt: float) -> dict[str, float]:
    """Displacement ``Ψ = dt diag(−V_y, −V_z, 0)`` of one motion step (§6.3), by grid-axis name.

    For :meth:`trajopt.estimation.GridFilter.motion_update` on a grid with axes
    ``("y_L", "z_L", "Gamma_L")``: ``{"y_L": −V_y dt, "z_L": −V_z dt, "Gamma_L": 0.0}``.
    """
    c = _commands(u)
    if c.shape != (2,):
        raise ProblemValueError("u", f"expected one command (V_y, V_z), got shape {c.shape}")
    d = _step_size(dt)
    return {"y_L": float(-c[0] * d), "z_L": float(-c[1] * d), "Gamma_L": 0.0}


def command_to_cruise_units(v: ArrayLike, span_m: float, cruise_speed: float) -> NDArray:
    """A velocity in wingspans/s as a fraction of the cruise speed: ``v b / Q∞``.

    Parameters
    ----------
    v : array_like
        Velocity, wingspans/s (e.g. ``V_z`` for the lifting line's normal wash (6.5)).
    span_m : float
        Follower wingspan, m (> 0); e.g. :data:`trajopt.flows.lifting_line.C17_SPAN_M`.
    cruise_speed : float
        Cruise speed, m/s (> 0); e.g. :data:`trajopt.flows.lifting_line.C17_CRUISE_SPEED`.
    """
    ratio = real_number(span_m, "span_m", low=0.0, low_open=True) / real_number(
        cruise_speed, "cruise_speed", low=0.0, low_open=True
    )
    return np.asarray(v, dtype=float) * ratio
