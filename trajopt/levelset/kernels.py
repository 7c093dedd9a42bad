"""Compiled scalar kernels: bilinear look-ups of the cost-to-go and of its gradient.

The feedback law (2.8)/(6.15) is evaluated once per control cycle at an arbitrary estimate
``r̂``; a call through :class:`scipy.interpolate.RegularGridInterpolator` costs about 30 µs,
these kernels well under 1 µs. They read one packed array of shape ``(nx, ny, 4)`` holding,
per node, ``[∂J/∂x, ∂J/∂y, valid, J]`` (``valid`` is 1.0 at reachable nodes and 0.0
elsewhere), and a regular grid described by its first node ``(x0, y0)`` and spacing
``(dx, dy)``.

Interpolation is bilinear over the cell holding the point, with the corner weights of
invalid nodes set to zero and the rest renormalised, so values from unreachable or masked
nodes never enter. A point outside the grid is clamped to the nearest point of the grid's
rectangle. Each kernel returns the total valid weight as well; zero means that no corner of
the cell is valid and the returned values are zero.
"""

from __future__ import annotations

import math

from trajopt.jit import njit


__all__ = ["PACK_GRAD_X", "PACK_GRAD_Y", "PACK_VALID", "PACK_VALUE", "interpolate", "steer"]

#: layers of the packed array
PACK_GRAD_X, PACK_GRAD_Y, PACK_VALID, PACK_VALUE = 0, 1, 2, 3


@njit(cache=True)
def _cell(f: float, n: int) -> tuple[int, float]:
    """Cell index ``i`` in ``[0, n - 2]`` and local coordinate ``t`` in ``[0, 1]`` of the
    fractional node coordinate ``f`` (clamped to the grid)."""
    if f < 0.0:
        f = 0.0
    elif f > n - 1.0:
        f = n - 1.0
    i = int(f)
    if i > n - 2:
        i = n - 2
    return i, f - i


@njit(cache=True)
def interpolate(packed, x0: float, y0: float, dx: float, dy: float, px: float, py: float, layer: int):
    """Bilinear value of ``packed[..., layer]`` at ``(px, py)``, masked-node weights zeroed.

    Returns
    -------
    (a, b, weight) : float
        For ``layer = PACK_GRAD_X`` the two gradient components, for ``layer = PACK_VALUE``
        the cost-to-go and 0.0; and the valid weight in ``[0, 1]``.
    """
    nx, ny = packed.shape[0], packed.shape[1]
    i, tx = _cell((px - x0) / dx, nx)
    j, ty = _cell((py - y0) / dy, ny)
    w00 = (1.0 - tx) * (1.0 - ty) * packed[i, j, PACK_VALID]
    w10 = tx * (1.0 - ty) * packed[i + 1, j, PACK_VALID]
    w01 = (1.0 - tx) * ty * packed[i, j + 1, PACK_VALID]
    w11 = tx * ty * packed[i + 1, j + 1, PACK_VALID]
    weight = w00 + w10 + w01 + w11
    if weight <= 0.0:
        return 0.0, 0.0, 0.0
    a = (w00 * packed[i, j, layer] + w10 * packed[i + 1, j, layer]
         + w01 * packed[i, j + 1, layer] + w11 * packed[i + 1, j + 1, layer]) / weight
    b = 0.0
    if layer == PACK_GRAD_X:
        k = PACK_GRAD_Y
        b = (w00 * packed[i, j, k] + w10 * packed[i + 1, j, k]
             + w01 * packed[i, j + 1, k] + w11 * packed[i + 1, j + 1, k]) / weight
    return a, b, weight


@njit(cache=True)
def steer(packed, x0: float, y0: float, dx: float, dy: float, px: float, py: float, scale: float, u_max: float,
          hold: float, floor: float):
    """The saturated steering ``u = scale · ∇J(p)``, ``|u| ≤ u_max`` — (2.8)/(6.15) with
    ``scale = −σ K`` — and, when ``hold > 0``, ``|u| ≤ (J(p) − floor)⁺ / (|∇J(p)| · hold)``.

    The second bound is for a command held constant over ``hold`` time units (a sampled
    loop), ``floor`` being ``J`` on the target disc: ``(J − floor)/|∇J|`` is, by the eikonal
    equation, the distance left to the disc along the descent where ``l`` is locally
    constant, so the held step ends on the disc instead of overshooting it, and ``u = 0`` in
    the disc; the continuous law never overshoots, and this keeps its sampled copy from doing
    so. ``hold = 0`` gives (6.15) as written.

    Returns
    -------
    (ux, uy, weight) : float
        The control and the valid weight of the gradient look-up (0.0: no valid corner,
        ``u = 0``); ``weight = −1.0`` flags a non-finite point (``u = 0``).
    """
    if not (math.isfinite(px) and math.isfinite(py)):
        return 0.0, 0.0, -1.0
    gx, gy, weight = interpolate(packed, x0, y0, dx, dy, px, py, PACK_GRAD_X)
    ux = scale * gx
    uy = scale * gy
    norm = math.sqrt(ux * ux + uy * uy)
    bound = u_max
    if hold > 0.0 and weight > 0.0:
        grad = math.sqrt(gx * gx + gy * gy)
        value, _, _ = interpolate(packed, x0, y0, dx, dy, px, py, PACK_VALUE)
        if grad > 0.0:
            bound = min(bound, max(value - floor, 0.0) / (grad * hold))
    if norm > bound:
        ux *= bound / norm
        uy *= bound / norm
    return ux, uy, weight
