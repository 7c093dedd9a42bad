"""The level-set feedback law ``u = −K ∇J(r̂)``, saturated at ``u_max`` — (2.8), (6.15)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemValueError
from trajopt.checks import positive_float
from trajopt.levelset.field import CostToGo
from trajopt.levelset.kernels import steer

__all__ = ["LevelSetFeedback", "check_motion_sign"]


def check_motion_sign(motion_sign: object) -> int:
    """``motion_sign`` as the int +1 or −1 (``ProblemValueError`` naming it otherwise)."""
    if isinstance(motion_sign, bool) or motion_sign not in (1, -1):
        raise ProblemValueError("motion_sign", f"must be +1 or -1, got {motion_sign!r}")
    return int(motion_sign)


@dataclass(frozen=True, eq=False)
class LevelSetFeedback:
    """Steering down a cost-to-go field: ``u = −σ K ∇J(r̂)``, ``|u| ≤ u_max``.

    Parameters
    ----------
    field : CostToGo
        The cost-to-go ``J`` (2.7) and its gradient.
    gain : float
        ``K > 0`` (velocity per unit of ``l``: ``|∇J| = l`` by the eikonal equation).
    u_max : float
        Saturation of ``|u|`` (> 0, velocity units).
    motion_sign : {1, -1}
        σ in the kinematics ``ṙ = σ u`` of the coordinate ``r`` the field is drawn over.
        σ = +1 (``ṙ = u``) gives (2.8) as written. The leader-relative position of (6.13)
        moves by ``ṙ = −u`` (σ = −1; ``u`` is the follower's velocity), and (6.15)'s gradient
        is then taken with respect to the follower's own position, ``−r``: ``u = +K ∇_r J``.
        Either way the closed loop is ``ṙ = −K ∇J(r)`` (saturated) and descends ``J``.
    hold : float
        How long each command is held (time units; a sampled loop's update interval), or 0 for
        the law as written. With ``hold > 0`` the command is further bounded by
        ``|u| ≤ (J(r̂) − J_disc) / (|∇J(r̂)| · hold)`` (``J_disc`` = :attr:`CostToGo.disc_value`),
        the distance left to the target disc over the hold, and ``u = 0`` in the disc: a held
        command then stops on the disc instead of crossing it and chattering about the target.

    Notes
    -----
    The gradient is looked up by a compiled bilinear kernel over precomputed gradient arrays
    (:mod:`trajopt.levelset.kernels`): about 0.5 µs per :meth:`control` call. An estimate
    outside the grid is clamped to the grid's edge; in the cell of an unreachable node the
    gradient comes from the cell's reachable corners, and ``u = 0`` when it has none.
    """

    field: CostToGo
    gain: float
    u_max: float
    motion_sign: int = 1
    hold: float = 0.0
    _scale: float = field(init=False, repr=False)
    _floor: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", positive_float(self.gain, "gain"))
        object.__setattr__(self, "u_max", positive_float(self.u_max, "u_max"))
        object.__setattr__(self, "motion_sign", check_motion_sign(self.motion_sign))
        if isinstance(self.hold, bool) or not (isinstance(self.hold, (int, float)) and math.isfinite(self.hold) and self.hold >= 0):
            raise ProblemValueError("hold", f"must be a finite number >= 0 (0: the law as written), got {self.hold!r}")
        object.__setattr__(self, "hold", float(self.hold))
        object.__setattr__(self, "_floor", self.field.disc_value if self.hold > 0 else 0.0)
        object.__setattr__(self, "_scale", -self.motion_sign * self.gain)

    def control(self, px: float, py: float) -> tuple[float, float]:
        """``u`` at the estimate ``r̂ = (px, py)``, as two floats (the fast path).

        Raises
        ------
        ProblemValueError
            ``"r_hat"`` when the estimate is not finite.
        """
        ux, uy, weight = steer(self.field.packed, *self.field.lattice, px, py, self._scale, self.u_max, self.hold, self._floor)
        if weight < 0.0:
            raise ProblemValueError("r_hat", f"the estimate must be finite, got ({px}, {py})")
        return ux, uy

    def __call__(self, r_hat: ArrayLike) -> NDArray[np.float64]:
        """``u`` at ``r̂``, shape (2,) (velocity units); see :meth:`control`."""
        return np.array(self.control(float(r_hat[0]), float(r_hat[1])))
