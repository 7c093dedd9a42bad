"""Trajectory feasibility in a strong flow, §3.2: Theorem 1 (3.35), Lemma 3 (3.36), Theorem 2 (3.42), and maps.

A unit-speed vehicle can hold a course ``e^{iγ}`` in flow ``f`` exactly when some heading gives
``e^{iθ} + f = s e^{iγ}`` with ``s > 0``, i.e. ``s = <e^{iγ}, f> ± sqrt(1 - <ie^{iγ}, f>²) > 0``;
that is Theorem 1's U-shaped envelope. A curve is feasible when every sampled point with its
tangent is. In a frame rotating at Ω the same test applies to the rotating-frame flow
``f̃ = f e^{-iα} - iΩ r̃`` (3.40) (Theorem 2); with zero flow it is Lemma 3.

Maps are returned as :class:`xarray.DataArray` of booleans (True = feasible) whose dimensions
are the swept quantities, with those as coordinates and the fixed settings in ``attrs``. Every
candidate curve of a map is evaluated in one array of shape ``(candidates, samples)``, split
into chunks of at most ``max_points`` flow evaluations to bound memory. Points where the flow
is undefined (outside a :class:`~trajopt.flows.RandomField`'s domain, NaN flow) are infeasible.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.control.folium import PolarRose
from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.flows.base import Flow
from trajopt.flows.rankine import RankineVortex
from trajopt.geometry import inner
from trajopt.checks import positive_float

if TYPE_CHECKING:  # xarray is imported by the maps that return one
    import xarray as xr

__all__ = [
    "theorem1",
    "theorem2",
    "lemma3",
    "curve_feasible",
    "rotating_curve_feasible",
    "circle_curve",
    "folium_curve",
    "centre_feasibility_map",
    "circle_feasibility_map",
    "folium_feasibility_map",
    "spirograph_feasible",
    "spirograph_feasibility_map",
    "spirograph_parameters",
]


def theorem1(e_gamma: ArrayLike, f: ArrayLike) -> NDArray[np.bool_]:
    """Pointwise Theorem 1 (3.35): can a unit-speed vehicle travel along ``e^{iγ}`` in flow ``f``.

    Parameters
    ----------
    e_gamma : array_like of complex
        Unit tangent ``e^{iγ}`` of the desired trajectory.
    f : array_like of complex
        Flow at the point (broadcast against ``e_gamma``).

    Returns
    -------
    ndarray of bool
        ``(<e^{iγ}, f> ≤ 0 and |f| < 1) or (<e^{iγ}, f> > 0 and |<ie^{iγ}, f>| ≤ 1)``.
        NaN flow gives False.

    Notes
    -----
    (3.35) is exact: the forward speed ``s = <e, f> + sqrt(1 - <ie, f>²)`` is real and positive
    iff the condition holds.
    """
    e = np.asarray(e_gamma)
    f = np.asarray(f)
    along = inner(e, f)
    normal = inner(1j * e, f)
    return ((along <= 0) & (np.abs(f) < 1)) | ((along > 0) & (np.abs(normal) <= 1))


def theorem2(e_gamma_tilde: ArrayLike, f_tilde: ArrayLike) -> NDArray[np.bool_]:
    """Pointwise Theorem 2 (3.42): Theorem 1's envelope for the rotating-frame course and flow.

    Parameters
    ----------
    e_gamma_tilde : array_like of complex
        Unit tangent ``e^{iγ̃}`` of the trajectory in the rotating frame.
    f_tilde : array_like of complex
        Rotating-frame flow ``f̃ = f e^{-iα} - iΩr̃`` (3.40), see
        :func:`trajopt.vehicles.rotating_flow`.
    """
    return theorem1(e_gamma_tilde, f_tilde)


def lemma3(r_tilde: ArrayLike, e_theta_tilde: ArrayLike, omega: float) -> NDArray[np.bool_]:
    """Pointwise Lemma 3 (3.36): feasibility in a frame rotating at Ω without flow.

    Returns
    -------
    ndarray of bool
        ``|r̃| < 1/|Ω|``, or ``Ω<r̃, ie^{iθ̃}> > 0`` and ``|Ω<r̃, e^{iθ̃}>| ≤ 1``.

    Notes
    -----
    This is Theorem 2 with ``f̃ = -iΩr̃``: ``<e, -iΩr̃> = Ω<r̃, ie>`` and
    ``|<ie, -iΩr̃>| = |Ω<r̃, e>|``; the speed is (3.37).
    """
    rt = np.asarray(r_tilde)
    e = np.asarray(e_theta_tilde)
    inside = np.abs(omega * rt) < 1
    return inside | ((omega * inner(rt, 1j * e) > 0) & (np.abs(omega * inner(rt, e)) <= 1))


def _flow_values(flow: Flow, z: NDArray, theta: ArrayLike | None) -> NDArray:
    f = flow.velocity(z, theta)
    return np.where(flow.contains(z), f, np.nan + 1j * np.nan)


def curve_feasible(flow: Flow, points: ArrayLike, tangents: ArrayLike, *, theta: ArrayLike | None = None,
                   axis: int = -1) -> NDArray[np.bool_]:
    """Theorem 1 for whole sampled curves: every sample feasible.

    Parameters
    ----------
    flow : Flow
        Inertial flow.
    points : array_like of complex, shape (..., M)
        Samples of the curve(s).
    tangents : array_like of complex, shape (..., M)
        Unit tangents in the direction of travel at the samples.
    theta : array_like, optional
        Flow parameters (default nominal).
    axis : int
        Axis along the curve.

    Returns
    -------
    ndarray of bool, shape (...)
    """
    z = np.asarray(points, dtype=complex)
    return np.all(theorem1(tangents, _flow_values(flow, z, theta)), axis=axis)


def rotating_curve_feasible(flow: Flow, points_tilde: ArrayLike, tangents_tilde: ArrayLike, omega: ArrayLike, *,
                            alpha: float = 0.0, theta: ArrayLike | None = None, axis: int = -1) -> NDArray[np.bool_]:
    """Theorem 2 for whole curves given in the rotating frame.

    Parameters
    ----------
    flow : Flow
        Inertial flow; for a flow symmetric about the origin (Rankine) the rotating-frame flow
        is time-invariant and the answer does not depend on ``alpha``; otherwise it is the
        snapshot at frame orientation ``alpha``.
    points_tilde, tangents_tilde : array_like of complex, shape (..., M)
        Rotating-frame samples and unit tangents.
    omega : float or array broadcastable to ``points_tilde``
        Frame rate Ω.
    """
    rt = np.asarray(points_tilde, dtype=complex)
    z = rt * np.exp(1j * alpha)
    ft = _flow_values(flow, z, theta) * np.exp(-1j * alpha) - 1j * np.asarray(omega) * rt
    return np.all(theorem2(tangents_tilde, ft), axis=axis)


def circle_curve(radius: float, *, direction: int = 1, samples: int = 256) -> tuple[NDArray, NDArray]:
    """Offsets from the centre and unit tangents of a circle, sampled uniformly.

    Returns
    -------
    (offsets, tangents) : complex arrays of shape (samples,), ``R e^{iφ}`` and ``±i e^{iφ}``.
    """
    positive_float(radius, "radius")
    _check_direction(direction)
    _check_samples(samples)
    phi = np.linspace(0.0, 2 * np.pi, int(samples), endpoint=False)
    e = np.exp(1j * phi)
    return radius * e, direction * 1j * e


def folium_curve(lobe: float, *, petals: int = 4, direction: int = 1, orientation: float = 0.0,
                 samples: int = 512) -> tuple[NDArray, NDArray]:
    """Offsets and unit tangents of a b-petalled folium (see :class:`trajopt.control.PolarRose`)."""
    _check_samples(samples)
    return PolarRose(lobe=lobe, petals=petals, direction=direction, orientation=orientation).curve(samples)


def _check_direction(d: int) -> None:
    if d not in (1, -1):
        raise ProblemValueError("direction", f"must be +1 or -1, got {d}")


def _check_samples(m: int) -> None:
    if not (isinstance(m, (int, np.integer)) and m >= 8):
        raise ProblemValueError("samples", f"must be an integer >= 8, got {m}")


def _grid_axis(name: str, v: ArrayLike) -> NDArray:
    a = np.asarray(v, dtype=float)
    if a.ndim != 1 or a.size < 1 or not np.all(np.isfinite(a)):
        raise ProblemValueError(name, "must be a non-empty 1-D array of finite values")
    return a


def _chunked_all(shape: tuple[int, ...], samples: int, test, max_points: int) -> NDArray[np.bool_]:
    """Whole-curve verdicts for ``prod(shape)`` candidates of ``samples`` points each.

    ``test(sl)`` returns the pointwise verdicts, shape ``(len(sl), samples)``, of the flattened
    candidates ``sl``; candidates are taken ``max_points // samples`` at a time.
    """
    if not (isinstance(max_points, (int, np.integer)) and max_points >= samples):
        raise ProblemValueError("max_points", f"must be an integer >= samples ({samples}), got {max_points}")
    total = int(np.prod(shape))
    out = np.empty(total, dtype=bool)
    step = max(1, int(max_points) // samples)
    for i in range(0, total, step):
        sl = slice(i, min(i + step, total))
        out[sl] = np.all(test(sl), axis=-1)
    return out.reshape(shape)


def centre_feasibility_map(flow: Flow, offsets: ArrayLike, tangents: ArrayLike, x: ArrayLike, y: ArrayLike, *,
                           theta: ArrayLike | None = None, max_points: int = 2**21, name: str = "feasible",
                           attrs: dict | None = None) -> xr.DataArray:
    """Theorem 1 for a fixed-shape curve translated over a grid of centres (Fig 3.6).

    Parameters
    ----------
    flow : Flow
        Inertial flow.
    offsets, tangents : array_like of complex, shape (M,)
        The curve relative to its centre and its unit tangents.
    x, y : array_like, shape (nx,), (ny,)
        Candidate centre coordinates.
    theta : array_like, optional
        Flow parameters.
    max_points : int
        Flow evaluations per chunk.

    Returns
    -------
    xarray.DataArray of bool, dims ``("y", "x")``
        True where the curve centred at ``x + iy`` is feasible.
    """
    xa, ya = _grid_axis("x", x), _grid_axis("y", y)
    off = np.asarray(offsets, dtype=complex).ravel()
    tan = np.asarray(tangents, dtype=complex).ravel()
    if off.shape != tan.shape:
        raise ProblemValueError("tangents", f"must match offsets in shape {off.shape}, got {tan.shape}")
    centres = (xa[None, :] + 1j * ya[:, None]).ravel()

    def test(sl: slice) -> NDArray:
        z = centres[sl, None] + off[None, :]
        return theorem1(tan[None, :], _flow_values(flow, z, theta))

    import xarray as xr

    feas = _chunked_all((ya.size, xa.size), off.size, test, max_points)
    return xr.DataArray(feas, dims=("y", "x"), coords={"x": xa, "y": ya}, name=name,
                        attrs={"theorem": "1 (3.35)", "samples": off.size, **(attrs or {})})


def circle_feasibility_map(flow: Flow, radius: float, x: ArrayLike, y: ArrayLike, *, direction: int = 1,
                           samples: int = 256, theta: ArrayLike | None = None, max_points: int = 2**21) -> xr.DataArray:
    """Feasible centres of circles of a given radius (Theorem 1, Fig 3.6(a,c)).

    Parameters
    ----------
    flow : Flow
        Inertial flow.
    radius : float
        Circle radius ``|ω0|⁻¹`` (> 0).
    x, y : array_like
        Candidate centre coordinates.
    direction : {+1, -1}
        +1 counter-clockwise.
    samples : int
        Points per circle.

    Returns
    -------
    xarray.DataArray of bool, dims ``("y", "x")`` (True = feasible), attrs ``radius``, ``direction``.
    """
    off, tan = circle_curve(radius, direction=direction, samples=samples)
    return centre_feasibility_map(flow, off, tan, x, y, theta=theta, max_points=max_points,
                                  attrs={"curve": "circle", "radius": float(radius), "direction": int(direction)})


def folium_feasibility_map(flow: Flow, lobe: float, x: ArrayLike, y: ArrayLike, *, petals: int = 4,
                           direction: int = 1, orientation: float = 0.0, samples: int = 512,
                           theta: ArrayLike | None = None, max_points: int = 2**21) -> xr.DataArray:
    """Feasible centres of b-petalled folia of a given lobe length (Theorem 1, Fig 3.6(b,d)).

    Returns
    -------
    xarray.DataArray of bool, dims ``("y", "x")`` (True = feasible).
    """
    off, tan = folium_curve(lobe, petals=petals, direction=direction, orientation=orientation, samples=samples)
    return centre_feasibility_map(flow, off, tan, x, y, theta=theta, max_points=max_points,
                                  attrs={"curve": "folium", "lobe": float(lobe), "petals": int(petals),
                                         "direction": int(direction), "orientation": float(orientation)})


def spirograph_feasible(flow: Flow, omega: ArrayLike, center: ArrayLike, radius: ArrayLike, *, direction: int = 1,
                        samples: int = 256, theta: ArrayLike | None = None, max_points: int = 2**21) -> NDArray[np.bool_]:
    """Theorem 2 for spirographs: circles of radius ``R`` centred at ``c0`` in a frame rotating at Ω.

    Parameters
    ----------
    flow : Flow
        Inertial flow, symmetric about the origin for the rotating-frame flow to be
        time-invariant (the Rankine vortex); otherwise the snapshot at ``α = 0``.
    omega, center, radius : array_like, broadcast together
        Frame rate Ω, centre ``c0`` in the rotating frame (complex, or real for a centre on the
        real axis) and radius (> 0).
    direction : {+1, -1}
        Direction of travel around the circle in the rotating frame.
    samples : int
        Points per circle.

    Returns
    -------
    ndarray of bool, the broadcast shape of the inputs.
    """
    _check_direction(direction)
    om, c, rad = np.broadcast_arrays(np.asarray(omega, dtype=float), np.asarray(center, dtype=complex),
                                     np.asarray(radius, dtype=float))
    if np.any(~(rad > 0)):
        raise ProblemValueError("radius", "must be > 0")
    if not np.all(np.isfinite(om)):
        raise ProblemValueError("omega", "must be finite")
    _check_samples(samples)
    phi = np.linspace(0.0, 2 * np.pi, int(samples), endpoint=False)
    unit = np.exp(1j * phi)
    tan = direction * 1j * unit
    omf, cf, radf = om.ravel(), c.ravel(), rad.ravel()

    def test(sl: slice) -> NDArray:
        pts = cf[sl, None] + radf[sl, None] * unit[None, :]
        ft = _flow_values(flow, pts, theta) - 1j * omf[sl, None] * pts  # (3.40) at α = 0
        return theorem2(tan[None, :], ft)

    return _chunked_all(c.shape, unit.size, test, max_points)


def spirograph_parameters(vortex: RankineVortex, *, omega_hat: ArrayLike, center_hat: ArrayLike,
                          radius_hat: ArrayLike) -> tuple[NDArray, NDArray, NDArray]:
    """Dimensional ``(Ω, |c0|, |ω0|⁻¹)`` of non-dimensional spirograph parameters (§3.2.2).

    ``Ω̂ = 2πΩ r_max / v_max``, ``|ĉ0| = |c0| / r_max``, ``ω̂0 = ω0 r_max`` (so the radius is
    ``ω̂0⁻¹ r_max``).
    """
    rm, vm = float(vortex.r_max), float(vortex.v_max)
    if not vm > 0:
        raise ProblemValueError("vortex.v_max", "must be > 0 for the non-dimensional spirograph parameters")
    return (np.asarray(omega_hat, dtype=float) * vm / (2 * np.pi * rm),
            np.asarray(center_hat, dtype=float) * rm, np.asarray(radius_hat, dtype=float) * rm)


def spirograph_feasibility_map(vortex: RankineVortex, *, omega_hat: ArrayLike, center_hat: ArrayLike,
                               radius_hat: ArrayLike, direction: int = 1, samples: int = 256,
                               max_points: int = 2**21) -> xr.DataArray:
    """Spirograph feasibility (Theorem 2) over non-dimensional parameters (Fig 3.7).

    Parameters
    ----------
    vortex : RankineVortex
        The flow; its ``r_max`` and ``v_max`` scale the parameters, and ``v_max`` and ``mu``
        still shape the map (Theorem 2 compares the flow with the unit vehicle speed).
    omega_hat : float or 1-D array
        ``Ω̂ = 2πΩ r_max / v_max``.
    center_hat : float or 1-D array
        ``|ĉ0| = |c0| / r_max`` (≥ 0; the azimuth does not matter in an axisymmetric flow).
    radius_hat : float or 1-D array
        ``ω̂0⁻¹ = 1/(ω0 r_max)``, the circle radius over ``r_max`` (> 0).
    direction : {+1, -1}
        Direction of travel in the rotating frame (+1 counter-clockwise, as in Fig 3.7).

    Returns
    -------
    xarray.DataArray of bool (True = feasible)
        One dimension per argument given as a 1-D array, in the order ``omega_hat``,
        ``center_hat``, ``radius_hat``; scalar arguments are stored in ``attrs``. Fig 3.7(a) is
        ``omega_hat`` × ``center_hat`` at ``radius_hat = 2/3``; Fig 3.7(b) is ``omega_hat`` ×
        ``radius_hat`` at ``center_hat = 1``.
    """
    if not isinstance(vortex, RankineVortex):
        raise ProblemTypeError("vortex", f"must be a RankineVortex, got {type(vortex).__name__}")
    named = {"omega_hat": omega_hat, "center_hat": center_hat, "radius_hat": radius_hat}
    dims, coords, attrs, arrays = [], {}, {}, {}
    for key, val in named.items():
        a = np.asarray(val, dtype=float)
        if a.ndim > 1 or a.size < 1 or not np.all(np.isfinite(a)):
            raise ProblemValueError(key, "must be a finite scalar or a non-empty 1-D array")
        if a.ndim == 1:
            dims.append(key)
            coords[key] = a
        else:
            attrs[key] = float(a)
        arrays[key] = a
    if np.any(arrays["center_hat"] < 0):
        raise ProblemValueError("center_hat", "must be >= 0")
    if np.any(~(arrays["radius_hat"] > 0)):
        raise ProblemValueError("radius_hat", "must be > 0")
    shaped = {}
    for key, a in arrays.items():
        if a.ndim == 1:
            shape = [1] * len(dims)
            shape[dims.index(key)] = a.size
            shaped[key] = a.reshape(shape)
        else:
            shaped[key] = a
    om, c, rad = spirograph_parameters(vortex, omega_hat=shaped["omega_hat"], center_hat=shaped["center_hat"],
                                       radius_hat=shaped["radius_hat"])
    feas = spirograph_feasible(vortex, om, c, rad, direction=direction, samples=samples, max_points=max_points)
    feas = np.broadcast_to(feas, tuple(coords[d].size for d in dims))
    attrs.update({"theorem": "2 (3.42)", "direction": int(direction), "r_max": float(vortex.r_max),
                  "v_max": float(vortex.v_max), "mu": float(vortex.mu), "samples": int(samples)})
    import xarray as xr

    return xr.DataArray(np.array(feas), dims=tuple(dims), coords=coords, name="feasible", attrs=attrs)
