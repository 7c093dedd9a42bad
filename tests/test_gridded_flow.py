"""A gridded flow from NetCDF, parameterised by its leading POD-mode amplitudes (§8.2.1).

Known answers: the file's own values at its nodes and snapshots for ``a = 1``; bilinear-in-space
and linear-in-time interpolation exact on fields that are linear; the amplitudes scale their own
mode (snapshots built from known orthogonal modes); the shipped example file is the one its
writer makes; bad files are refused in one line naming the field; a vehicle leaving the grid
ends with the status ``LEFT_DOMAIN``.
"""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.errors import ProblemValueError
from trajopt.flows import GriddedFlow
from trajopt.flows.gridded import pod_fields, write_example_netcdf
from trajopt.problems.files import PROBLEM_DIR


def _write(path, x, y, time, u, v, rename=None):
    import xarray as xr

    names = {"x": "x", "y": "y", "time": "time", **(rename or {})}
    ds = xr.Dataset({"u": ((names["time"], names["y"], names["x"]), u), "v": ((names["time"], names["y"], names["x"]), v)},
                    coords={names["x"]: x, names["y"]: y, names["time"]: time})
    ds.to_netcdf(path, engine="h5netcdf")
    return str(path)


def _grid():
    x = np.linspace(-40.0, 60.0, 11)
    y = np.linspace(-30.0, 50.0, 9)
    time = np.linspace(0.0, 90.0, 7)
    return x, y, time


def test_a_linear_field_is_interpolated_exactly_in_space_and_time(tmp_path):
    x, y, time = _grid()
    tt, yy, xx = np.meshgrid(time, y, x, indexing="ij")
    u = 0.3 + 0.01 * xx - 0.02 * yy + 0.004 * tt
    v = -0.1 + 0.015 * yy + 0.003 * xx - 0.002 * tt
    flow = GriddedFlow(file=_write(tmp_path / "lin.nc", x, y, time, u, v), modes=2)
    rng = np.random.default_rng(3)
    z = rng.uniform(-40, 60, 50) + 1j * rng.uniform(-30, 50, 50)
    for t in (0.0, 17.3, 44.0, 90.0):
        expect = (0.3 + 0.01 * z.real - 0.02 * z.imag + 0.004 * t) + 1j * (-0.1 + 0.015 * z.imag + 0.003 * z.real - 0.002 * t)
        np.testing.assert_allclose(flow.velocity(z, t=t), expect, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(flow.params, [1.0, 1.0])


def test_the_amplitudes_scale_their_own_modes(tmp_path):
    """Snapshots ``mean + c1(t) φ1 + c2(t) φ2`` with orthogonal modes of different energy: with
    two modes the rest is zero, and ``a = (a1, a2)`` gives ``mean + a1 c1 φ1 + a2 c2 φ2``."""
    x, y, _ = _grid()
    time = 15.0 * np.arange(6)  # one period: the coefficients have zero mean, so the POD mean is the mean
    yy, xx = np.meshgrid(y, x, indexing="ij")
    mean_u, mean_v = 0.2 + 0 * xx, -0.1 + 0 * xx
    phi1_u, phi1_v = np.sin(np.pi * (xx + 40) / 100), 0 * xx        # u-only mode
    phi2_u, phi2_v = 0 * xx, np.cos(np.pi * (yy + 30) / 80)         # v-only mode: orthogonal
    c1 = 0.5 * np.cos(2 * np.pi * time / 90)                           # the stronger mode
    c2 = 0.1 * np.sin(2 * np.pi * time / 90)
    u = mean_u + c1[:, None, None] * phi1_u + c2[:, None, None] * phi2_u
    v = mean_v + c1[:, None, None] * phi1_v + c2[:, None, None] * phi2_v
    path = _write(tmp_path / "modes.nc", x, y, time, u, v)
    flow = GriddedFlow(file=path, modes=2)
    assert flow.pod.captured == pytest.approx(1.0, abs=1e-12) and np.abs(flow.pod.rest).max() < 1e-12
    k, node = 2, (2, 6)  # snapshot k at grid node (y[2], x[6]), where both modes are non-zero
    z = np.array([x[node[1]] + 1j * y[node[0]]])
    a = np.array([2.5, -0.7])
    f = flow.velocity(z, a, t=time[k])
    expect = (mean_u[node] + 2.5 * c1[k] * phi1_u[node]) + 1j * (mean_v[node] - 0.7 * c2[k] * phi2_v[node])
    np.testing.assert_allclose(f, [expect], rtol=1e-10)


def test_a_is_one_gives_the_files_own_values_at_nodes_and_snapshots(tmp_path):
    x, y, time = _grid()
    rng = np.random.default_rng(8)
    u, v = rng.normal(size=(2, time.size, y.size, x.size))
    flow = GriddedFlow(file=_write(tmp_path / "noise.nc", x, y, time, u, v), modes=3)
    zz = (x[None, :] + 1j * y[:, None])
    for k in (0, 3, 6):
        np.testing.assert_allclose(flow.velocity(zz, t=time[k]), u[k] + 1j * v[k], rtol=1e-10, atol=1e-12)
    assert 0 < flow.pod.captured < 1


def test_the_shipped_example_is_what_its_writer_makes(tmp_path):
    import xarray as xr

    fresh = write_example_netcdf(tmp_path / "again.nc")
    with xr.open_dataset(PROBLEM_DIR / "gridded_flow.nc", engine="h5netcdf") as shipped, \
            xr.open_dataset(fresh, engine="h5netcdf") as made:
        for name in ("u", "v", "x", "y", "time"):
            np.testing.assert_array_equal(shipped[name].values, made[name].values)
    flow = GriddedFlow(file=str(PROBLEM_DIR / "gridded_flow.nc"), modes=3)
    assert flow.pod.captured > 0.9998


def test_bad_files_are_refused_in_one_line(tmp_path):
    x, y, time = _grid()
    u = np.zeros((time.size, y.size, x.size))
    with pytest.raises(ProblemValueError, match=r"^flow\.file: .* has no x coordinate \(a variable named x"):
        GriddedFlow(file=_write(tmp_path / "lon.nc", x, y, time, u, u, rename={"x": "lon"}), modes=1)
    with pytest.raises(ProblemValueError, match=r"^flow\.modes: must be an integer in \[1, 6\]"):
        GriddedFlow(file=_write(tmp_path / "ok.nc", x, y, time, u, u + 1.0), modes=7)
    bad = u.copy()
    bad[2, 3, 4] = np.nan
    with pytest.raises(ProblemValueError, match=r"^flow\.file: u and v must be finite"):
        GriddedFlow(file=_write(tmp_path / "nan.nc", x, y, time, bad, u), modes=1)
    with pytest.raises(ProblemValueError, match=r"^flow\.file: no such file"):
        GriddedFlow(file=str(tmp_path / "missing.nc"), modes=1)
    (tmp_path / "text.nc").write_text("not netcdf")
    with pytest.raises(ProblemValueError, match=r"^flow\.file: .* is not a readable NetCDF file"):
        GriddedFlow(file=str(tmp_path / "text.nc"), modes=1)
    with pytest.raises(ProblemValueError, match=r"must have shape \(time, y, x\)"):
        pod_fields(x, y, time, u[:, :, :5], u, 1)


def test_a_problem_file_reads_its_data_beside_it_and_a_vehicle_leaving_the_grid_is_flagged(tmp_path):
    import trajopt
    from trajopt.simulate import TrajectoryStatus

    x = np.linspace(-60.0, 60.0, 13)
    y = np.linspace(-60.0, 60.0, 13)
    time = np.linspace(0.0, 60.0, 5)
    tt, yy, xx = np.meshgrid(time, y, x, indexing="ij")
    u = -0.004 * yy * (1 + 0.2 * np.sin(tt / 10))
    v = 0.004 * xx * (1 + 0.2 * np.sin(tt / 10))
    _write(tmp_path / "swirl.nc", x, y, time, u, v)
    (tmp_path / "swirl.toml").write_text('''
study = "formation_selection"
[flow]
model = "gridded"
file = "swirl.nc"
modes = 1
[decision]
center_distance = { start = 0.0, stop = 50.0, num = 3 }
radius = 8.0
[observability]
horizon = 60.0
observed = ["a1"]
[simulation]
engine = "numpy"
''')
    p = trajopt.load(tmp_path / "swirl.toml")
    assert p.flow.build().file == str(tmp_path / "swirl.nc")
    values, status = p.evaluate({"center_distance": np.array([0.0, 55.0]), "radius": np.array([8.0, 8.0])})
    assert status[0] == 0 and np.isfinite(values["unobservability_index"][0])
    assert status[1] == int(TrajectoryStatus.LEFT_DOMAIN)  # a circle reaching y = 63 leaves the box (60)


@pytest.mark.slow
def test_the_shipped_gridded_flow_map_passes_its_closed_loop_validation():
    import trajopt

    result = trajopt.run(trajopt.load("gridded_flow_map"))
    assert result.success and result.validation.verdict.passed
    assert result.x == {"center_distance": 15.0, "radius": 5.0}


def test_the_jacobian_and_time_derivative_are_those_of_the_interpolant(tmp_path):
    x, y, time = _grid()
    rng = np.random.default_rng(11)
    u, v = rng.normal(size=(2, time.size, y.size, x.size))
    flow = GriddedFlow(file=_write(tmp_path / "r.nc", x, y, time, u, v), modes=2)
    z = rng.uniform(-35, 55, 30) + 1j * rng.uniform(-25, 45, 30)  # inside cells, away from their edges
    z = z[(np.min(np.abs(z.real[:, None] - x[None]), axis=1) > 0.01) & (np.min(np.abs(z.imag[:, None] - y[None]), axis=1) > 0.01)]
    a = np.array([1.3, 0.6])
    t, h = 33.0, 1e-6
    fx, fy = flow.jacobian(z, a, t=t)
    np.testing.assert_allclose(fx, (flow.velocity(z + h, a, t=t) - flow.velocity(z - h, a, t=t)) / (2 * h), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(fy, (flow.velocity(z + 1j * h, a, t=t) - flow.velocity(z - 1j * h, a, t=t)) / (2 * h), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(flow.time_derivative(z, a, t=t),
                               (flow.velocity(z, a, t=t + h) - flow.velocity(z, a, t=t - h)) / (2 * h), rtol=1e-6, atol=1e-9)
