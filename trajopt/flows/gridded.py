"""A gridded flow read from NetCDF, parameterised by the amplitudes of its leading POD modes (§8.2.1).

A forecast or ocean model gives the velocity ``U(x, y, t)`` on a grid. Its proper orthogonal
decomposition over the time snapshots, ``U = Ū + Σ_k c_k(t) φ_k + R``, splits it into a mean
``Ū``, modes ``φ_k`` ordered by energy with coefficients ``c_k(t)``, and the rest ``R`` beyond the
leading ``K``. :class:`GriddedFlow` takes as parameters the amplitudes ``a_k`` of the leading
modes relative to the file,

    f(z, t; a) = Ū(z) + Σ_{k ≤ K} a_k c_k(t) φ_k(z) + R(z, t),

so ``a = 1`` is the file's own flow (bilinear in space, linear in time) and the Gramian scores
how well a formation observes how strong each mode really is. The domain is the grid's box;
a vehicle leaving it ends its trajectory with status ``LEFT_DOMAIN``.

The file holds variables ``u`` and ``v`` (names configurable) on dimensions ``(time, y, x)``
with CF-style coordinates: ``x``/``y`` found by name (``x``, ``y``) or by the attribute
``axis = "X"``/``"Y"`` or ``standard_name = "projection_x_coordinate"``/``"..._y_..."``, and
``time`` by name or ``axis = "T"``, numeric in the flow's time unit.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.flows.base import Flow

__all__ = ["GriddedFlow", "PODFields", "pod_fields", "read_pod", "write_example_netcdf"]

#: the names and attributes a coordinate is recognised by, per axis
_AXES = {
    "x": (("x",), "X", "projection_x_coordinate"),
    "y": (("y",), "Y", "projection_y_coordinate"),
    "time": (("time", "t"), "T", "time"),
}


@dataclass(frozen=True)
class PODFields:
    """A gridded flow's mean, leading modes, their coefficients and the rest, on its grid.

    Attributes
    ----------
    x, y : ndarray, shapes (nx,), (ny,)
        Increasing grid coordinates.
    time : ndarray, shape (nt,)
        Increasing snapshot times.
    mean : ndarray of complex, shape (ny, nx)
        ``Ū = ū + i v̄``.
    modes : ndarray of complex, shape (K, ny, nx)
        ``φ_k``, unit norm over the grid (u and v together).
    coefficients : ndarray, shape (nt, K)
        ``c_k(t)`` at the snapshots.
    rest : ndarray of complex, shape (nt, ny, nx)
        ``R``: what the leading K modes leave of each snapshot.
    energy : ndarray, shape (min(nt, 2·nx·ny),)
        Squared singular values of the fluctuations, all of them, for the fraction the modes hold.
    """

    x: NDArray
    y: NDArray
    time: NDArray
    mean: NDArray
    modes: NDArray
    coefficients: NDArray
    rest: NDArray
    energy: NDArray

    @property
    def captured(self) -> float:
        """Fraction of the fluctuation energy the leading modes hold."""
        total = float(self.energy.sum())
        return float(self.energy[: self.modes.shape[0]].sum()) / total if total > 0 else 1.0


def pod_fields(x: ArrayLike, y: ArrayLike, time: ArrayLike, u: ArrayLike, v: ArrayLike, modes: int,
               where: str = "flow.file") -> PODFields:
    """The POD of gridded snapshots ``u, v`` of shape ``(nt, ny, nx)`` with ``modes`` leading modes.

    The SVD of the fluctuation matrix ``[u − ū, v − v̄]`` (one row per snapshot) gives
    ``X = C Σ Φᵀ``: the modes are the rows of ``Φᵀ`` and ``c_k(t) = (CΣ)_{t,k}``.
    """
    x, y, time = (np.asarray(a, dtype=float) for a in (x, y, time))
    u, v = np.asarray(u, dtype=float), np.asarray(v, dtype=float)
    nt, ny, nx = time.size, y.size, x.size
    if u.shape != (nt, ny, nx) or v.shape != (nt, ny, nx):
        raise ProblemValueError(where, f"u and v must have shape (time, y, x) = {(nt, ny, nx)}, got {u.shape} and {v.shape}")
    for name, c, least in (("x", x, 2), ("y", y, 2), ("time", time, 2)):
        if c.size < least or not np.all(np.diff(c) > 0):
            raise ProblemValueError(where, f"coordinate {name} must have at least {least} increasing values, "
                                           f"got {c.size}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(v))):
        raise ProblemValueError(where, "u and v must be finite everywhere (fill the missing values first)")
    if not (isinstance(modes, int) and 1 <= modes <= nt - 1):
        raise ProblemValueError("flow.modes", f"must be an integer in [1, {nt - 1}] (the file has {nt} snapshots), "
                                              f"got {modes!r}")
    snaps = np.concatenate([u.reshape(nt, -1), v.reshape(nt, -1)], axis=1)
    mean = snaps.mean(axis=0)
    left, sing, right = np.linalg.svd(snaps - mean, full_matrices=False)
    coeff = left[:, :modes] * sing[:modes]
    phi = right[:modes]
    rest = (snaps - mean) - coeff @ phi
    m = ny * nx

    def cplx(a: NDArray) -> NDArray:
        return (a[..., :m] + 1j * a[..., m:]).reshape(a.shape[:-1] + (ny, nx))

    return PODFields(x, y, time, cplx(mean), cplx(phi), coeff, cplx(rest), sing**2)


def _coordinate(ds: Any, axis: str, path: Path) -> str:
    names, axis_attr, standard = _AXES[axis]
    for name in ds.variables:
        var = ds[name]
        if name in names or var.attrs.get("axis") == axis_attr or var.attrs.get("standard_name") == standard:
            return str(name)
    raise ProblemValueError("flow.file", f"{path} has no {axis} coordinate (a variable named {' or '.join(names)}, "
                                         f"or with axis = {axis_attr!r} or standard_name = {standard!r})")


@functools.lru_cache(maxsize=8)
def _read(path: str, mtime: float, modes: int, u_name: str, v_name: str) -> PODFields:
    import xarray as xr

    p = Path(path)
    try:
        ds = xr.open_dataset(p, engine="h5netcdf", decode_times=False)
    except FileNotFoundError:
        raise ProblemValueError("flow.file", f"no such file: {p}") from None
    except Exception as exc:
        raise ProblemValueError("flow.file", f"{p} is not a readable NetCDF file ({type(exc).__name__}: {exc})") from None
    with ds:
        names = {a: _coordinate(ds, a, p) for a in ("x", "y", "time")}
        for var in (u_name, v_name):
            if var not in ds.variables:
                raise ProblemValueError("flow.file", f"{p} has no variable {var!r} (variables: {', '.join(map(str, ds.variables))})")
        order = (names["time"], names["y"], names["x"])
        try:
            u = ds[u_name].transpose(*order).values
            v = ds[v_name].transpose(*order).values
        except ValueError:
            raise ProblemValueError("flow.file", f"{p}: {u_name} and {v_name} must have exactly the dimensions "
                                                 f"{', '.join(order)}") from None
        return pod_fields(ds[names["x"]].values, ds[names["y"]].values, ds[names["time"]].values, u, v, modes)


def read_pod(path: str | Path, modes: int, u: str = "u", v: str = "v") -> PODFields:
    """The POD of the flow in a NetCDF file (read once per file version and mode count)."""
    p = Path(path).resolve()
    if not p.is_file():
        raise ProblemValueError("flow.file", f"no such file: {p}")
    return _read(str(p), p.stat().st_mtime, modes, u, v)


def _bilinear(x: NDArray, y: NDArray, zr: NDArray, zi: NDArray) -> tuple[NDArray, NDArray, NDArray, NDArray]:
    """Cell indices and weights of positions in the grid (clamped at the edges)."""
    i = np.clip(np.searchsorted(x, zr, side="right") - 1, 0, x.size - 2)
    j = np.clip(np.searchsorted(y, zi, side="right") - 1, 0, y.size - 2)
    wx = np.clip((zr - x[i]) / (x[i + 1] - x[i]), 0.0, 1.0)
    wy = np.clip((zi - y[j]) / (y[j + 1] - y[j]), 0.0, 1.0)
    return i, j, wx, wy


@dataclass(frozen=True)
class GriddedFlow(Flow):
    """A flow from a NetCDF file, its parameters the amplitudes of its leading POD modes.

    Parameters
    ----------
    file : str
        The NetCDF file (a problem file's relative path is taken from the problem file's folder).
    modes : int
        Leading modes ``K`` whose amplitudes are the parameters ``a1 … aK``.
    amplitudes : tuple of float
        Nominal amplitudes (empty: all 1, the file's own flow).
    u, v : str
        Names of the velocity variables.

    Notes
    -----
    ``f(z, t; a) = Ū(z) + Σ a_k c_k(t) φ_k(z) + R(z, t)`` (module notes): bilinear in space,
    linear in time between snapshots, held at the first and last snapshot outside them.
    """

    file: str = ""  # [-] NetCDF file with u, v on (time, y, x)
    modes: int = 3  # [count] leading POD modes whose amplitudes are the parameters
    amplitudes: tuple[float, ...] = ()  # [-] nominal amplitudes a1..aK (empty: all 1)
    u: str = "u"  # [-] name of the x velocity variable
    v: str = "v"  # [-] name of the y velocity variable
    _pod: PODFields | None = field(default=None, init=False, repr=False, compare=False)
    time_varying = True

    def __post_init__(self) -> None:
        if not isinstance(self.file, str) or not self.file:
            raise ProblemValueError("file", "name the NetCDF file")
        if isinstance(self.modes, bool) or not isinstance(self.modes, int):
            raise ProblemTypeError("modes", f"expected an integer, got {self.modes!r}")
        pod = read_pod(self.file, self.modes, self.u, self.v)
        if self.amplitudes and len(self.amplitudes) != self.modes:
            raise ProblemValueError("amplitudes", f"must list {self.modes} values (one per mode), got {len(self.amplitudes)}")
        if not all(math.isfinite(a) for a in self.amplitudes):
            raise ProblemValueError("amplitudes", "must be finite")
        object.__setattr__(self, "_pod", pod)

    @property
    def param_names(self) -> tuple[str, ...]:  # type: ignore[override]
        return tuple(f"a{k + 1}" for k in range(self.modes))

    @property
    def params(self) -> NDArray[np.float64]:
        return np.array(self.amplitudes, dtype=float) if self.amplitudes else np.ones(self.modes)

    @property
    def pod(self) -> PODFields:
        """The decomposition the flow is built on."""
        return self._pod

    def _stack(self) -> NDArray:
        """Per snapshot, the terms the amplitudes multiply: ``[Ū + R, c_1 φ_1, …, c_K φ_K]``,
        shape (nt, K + 1, ny, nx) (built once per flow)."""
        cached = self.__dict__.get("_terms")
        if cached is None:
            pod = self._pod
            scaled = pod.coefficients[:, :, None, None] * pod.modes[None]
            cached = np.concatenate([(pod.mean[None] + pod.rest)[:, None], scaled], axis=1)
            object.__setattr__(self, "_terms", cached)
        return cached

    def _terms_at(self, z: NDArray, t: float, want: str) -> NDArray:
        """The terms at positions ``z`` and time ``t``, shape (K + 1, *z.shape): their value
        (``want = "f"``), x or y derivative (``"fx"``, ``"fy"``, of the bilinear cell) or time
        derivative (``"ft"``, of the linear time interpolation; 0 outside the file's times)."""
        pod = self._pod
        terms = self._stack()
        tt = pod.time
        k = int(np.clip(np.searchsorted(tt, t, side="right") - 1, 0, tt.size - 2))
        w = float(np.clip((t - tt[k]) / (tt[k + 1] - tt[k]), 0.0, 1.0))
        if want == "ft":
            inside = tt[0] <= t <= tt[-1]
            grid = (terms[k + 1] - terms[k]) / (tt[k + 1] - tt[k]) if inside else np.zeros_like(terms[k])
        else:
            grid = (1 - w) * terms[k] + w * terms[k + 1]
        i, j, wx, wy = _bilinear(pod.x, pod.y, z.real, z.imag)
        c00, c01 = grid[:, j, i], grid[:, j, i + 1]
        c10, c11 = grid[:, j + 1, i], grid[:, j + 1, i + 1]
        if want == "fx":
            return ((1 - wy) * (c01 - c00) + wy * (c11 - c10)) / (pod.x[i + 1] - pod.x[i])
        if want == "fy":
            return ((1 - wx) * (c10 - c00) + wx * (c11 - c01)) / (pod.y[j + 1] - pod.y[j])
        return (1 - wy) * ((1 - wx) * c00 + wx * c01) + wy * ((1 - wx) * c10 + wx * c11)

    @staticmethod
    def _combine(terms: NDArray, a: tuple[NDArray, ...]) -> NDArray:
        out = terms[0]
        for q, amplitude in enumerate(a):
            out = out + amplitude * terms[q + 1]
        return out

    def _velocity_t(self, z: NDArray, t: float, *a: NDArray) -> NDArray:
        return self._combine(self._terms_at(z, t, "f"), a)

    def _jacobian_t(self, z: NDArray, t: float, *a: NDArray) -> tuple[NDArray, NDArray]:
        """The bilinear cell's derivatives (the field is continuous, its gradient jumps at cell edges)."""
        return self._combine(self._terms_at(z, t, "fx"), a), self._combine(self._terms_at(z, t, "fy"), a)

    def _time_derivative_t(self, z: NDArray, t: float, *a: NDArray) -> NDArray:
        return self._combine(self._terms_at(z, t, "ft"), a)

    def contains(self, z: ArrayLike) -> NDArray[np.bool_]:
        """Inside the grid's box."""
        z = np.asarray(z, dtype=complex)
        pod = self._pod
        return (z.real >= pod.x[0]) & (z.real <= pod.x[-1]) & (z.imag >= pod.y[0]) & (z.imag <= pod.y[-1])


def write_example_netcdf(path: str | Path, *, n_xy: int = 33, n_time: int = 16, half_width: float = 120.0,
                         horizon: float = 150.0) -> Path:
    """Write the shipped example: a Holland vortex whose intensity and size breathe, drifting east.

    The snapshots sample :class:`~trajopt.flows.holland.HollandVortex` (R = 30, B = 1.5) with
    ``v_max = 0.6 (1 + 0.25 sin(2π t/150))``, ``r_max = 30 (1 + 0.15 cos(2π t/150))`` and its centre
    at ``(0.05 t, 0)``, on a ``n_xy × n_xy`` grid over ``[−half_width, half_width]²`` and
    ``n_time`` times spanning ``[0, horizon]``; float32, CF-style coordinates.
    """
    import xarray as xr

    from trajopt.flows.holland import HollandVortex

    x = np.linspace(-half_width, half_width, n_xy)
    y = np.linspace(-half_width, half_width, n_xy)
    time = np.linspace(0.0, horizon, n_time)
    zz = x[None, :] + 1j * y[:, None]
    u = np.empty((n_time, n_xy, n_xy))
    v = np.empty_like(u)
    for k, t in enumerate(time):
        phase = 2 * np.pi * t / horizon
        vortex = HollandVortex(r_max=30.0 * (1 + 0.15 * np.cos(phase)), v_max=0.6 * (1 + 0.25 * np.sin(phase)), b=1.5)
        f = vortex.velocity(zz - 0.05 * t)
        u[k], v[k] = f.real, f.imag
    ds = xr.Dataset(
        {"u": (("time", "y", "x"), u.astype(np.float32), {"units": "L/T", "long_name": "eastward flow velocity"}),
         "v": (("time", "y", "x"), v.astype(np.float32), {"units": "L/T", "long_name": "northward flow velocity"})},
        coords={"x": ("x", x, {"axis": "X", "units": "L"}), "y": ("y", y, {"axis": "Y", "units": "L"}),
                "time": ("time", time, {"axis": "T", "units": "T"})},
        attrs={"title": "breathing, drifting Holland vortex (trajopt.flows.gridded.write_example_netcdf)",
               "Conventions": "CF-1.8"},
    )
    out = Path(path)
    ds.to_netcdf(out, engine="h5netcdf")
    return out
