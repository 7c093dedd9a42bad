"""The compiled path for flows the Rankine kernels do not know (trajopt.kernels.any_flow).

Its Gramians are the numpy engine's (the same closed loop; rtol 1e-6 on W as for the Rankine
kernel's own comparison), for one vehicle and for a fleet with the prescribed-centre law and
consensus, for a flow without a Jacobian of its own (the central difference) and for a
time-varying flow (``∂f/∂t`` in the steering law); a scalar velocity numba cannot compile is
said, and the numpy engine scores that flow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from trajopt.flows import Flow, HollandVortex, TranslatingHolland
from trajopt.kernels.any_flow import compiled_flow
from trajopt.observability.formations import formation_gramians, start_on_circle


def _both(flow, centre, radius, n=1, **kw):
    r0, h0, _ = start_on_circle(flow, centre, radius, n)
    th = flow.params
    eps = 0.2 * np.abs(th) + 0.01 * (th == 0)
    fused = formation_gramians(flow, th, eps, r0, h0, radius, engine="fused", **kw)
    numpy_ = formation_gramians(flow, th, eps, r0, h0, radius, engine="numpy", **kw)
    return fused, numpy_


def _assert_same(fused, numpy_):
    (wf, sf), (wn, sn) = fused, numpy_
    np.testing.assert_array_equal(sf, sn)
    np.testing.assert_allclose(wf, wn, rtol=1e-6, atol=1e-9 * np.abs(wn).max())


def test_holland_one_vehicle_distance_law_is_the_numpy_engine():
    flow = HollandVortex(r_max=33.0, v_max=0.7, b=1.4)
    centre = 1j * np.array([10.0, 33.0, 60.0])
    radius = np.array([5.0, 12.0, 25.0])
    _assert_same(*_both(flow, centre, radius, distance=np.abs(centre), horizon=60.0))
    assert compiled_flow(flow)[0] is not None


def test_holland_fleet_with_centre_and_consensus_is_the_numpy_engine():
    flow = HollandVortex(r_max=28.0, v_max=0.5, b=1.8)
    centre = np.array([3.0 + 35.0j, -4.0 + 50.0j])
    radius = np.array([9.0, 14.0])
    _assert_same(*_both(flow, centre, radius, n=3, center=centre, informed=np.array([1.0, 0.0, 1.0]), gain=0.3,
                        horizon=40.0))


@dataclass(frozen=True)
class _Lamb(Flow):
    """A user's Lamb–Oseen vortex with a compiled scalar velocity and no Jacobian of its own."""

    gamma: float = 40.0
    core: float = 15.0
    param_names: ClassVar[tuple[str, ...]] = ("gamma", "core")

    def _velocity(self, z, gamma, core):
        r2 = (z * np.conj(z)).real
        safe = np.where(r2 > 0, r2, 1.0)
        g = np.where(r2 > 0, gamma / (2 * np.pi * safe) * -np.expm1(-r2 / core**2), gamma / (2 * np.pi * core**2))
        return 1j * z * g

    @staticmethod
    def scalar_velocity(x, y, t, p):
        r2 = x * x + y * y
        g = p[0] / (2 * math.pi * r2) * -math.expm1(-r2 / p[1] ** 2) if r2 > 0 else p[0] / (2 * math.pi * p[1] ** 2)
        return -g * y, g * x


@dataclass(frozen=True)
class _NotCompilable(_Lamb):
    @staticmethod
    def scalar_velocity(x, y, t, p):
        return complex(x, y).conjugate(), {"not": "numba"}


@pytest.mark.slow
def test_a_user_flow_without_a_jacobian_is_the_numpy_engine():
    flow = _Lamb()
    centre = 1j * np.array([0.0, 20.0])
    radius = np.array([8.0, 12.0])
    _assert_same(*_both(flow, centre, radius, distance=np.abs(centre), horizon=60.0))


@pytest.mark.slow
def test_a_time_varying_flow_is_the_numpy_engine():
    flow = TranslatingHolland(r_max=30.0, v_max=0.6, b=1.5, c_x=0.05, c_y=-0.02)
    centre = 1j * np.array([20.0, 40.0])
    radius = np.array([10.0, 15.0])
    _assert_same(*_both(flow, centre, radius, distance=np.abs(centre), horizon=60.0))


def test_a_scalar_velocity_numba_cannot_compile_is_said_and_scored_by_numpy():
    flow = _NotCompilable()
    kernel, why = compiled_flow(flow)
    assert kernel is None and why.startswith("numba could not compile _NotCompilable.scalar_velocity")
    centre = np.array([20.0j])
    (wf, sf), (wn, sn) = _both(flow, centre, np.array([8.0]), distance=np.abs(centre), horizon=20.0)
    np.testing.assert_array_equal(wf, wn)


def test_a_flow_without_a_scalar_velocity_has_no_compiled_path():
    from trajopt.flows import GriddedFlow

    assert compiled_flow(object.__new__(GriddedFlow)) == (None, "GriddedFlow defines no scalar_velocity(x, y, t, p)")


def test_holland_map_xi_agrees_with_the_numpy_engine_to_1e_9():
    """ξ of the Holland map by the any-flow kernel against the numpy engine, 24 seeded candidates of
    ``holland_circle_map`` (cond(W) from 1e4 to 6e7). Both carry the heading as a unit vector,
    renormalised after each RK4 step, so they differ by round-off: W within 1e-12 of its largest
    entry (measured 5e-15), ξ within 1e-9 (measured 6e-12). With the numpy engine integrating the
    angle instead (the old model) W differed by up to 2e-6 on the tightest circles and ξ by 2e-6
    here, 1.3e-4 on the map's worst candidates."""
    from trajopt.observability.gramian import unobservability_index
    from trajopt.problems import load_problem

    rng = np.random.default_rng(0)
    d, a = rng.choice(np.linspace(0.0, 80.0, 81), 24), rng.choice(np.linspace(1.0, 40.0, 40), 24)
    wf, sf = load_problem("holland_circle_map").gramians(d, a)
    wn, sn = load_problem("holland_circle_map", ['simulation.engine="numpy"']).gramians(d, a)
    np.testing.assert_array_equal(sf, sn)
    ok = sn == 0
    wf, wn = wf[ok], wn[ok]
    scale = np.abs(wn).max(axis=(1, 2))
    assert np.all(np.abs(wf - wn).max(axis=(1, 2)) <= 1e-12 * scale)
    xf, xn = unobservability_index(wf), unobservability_index(wn)
    finite = np.isfinite(xn)
    assert np.array_equal(finite, np.isfinite(xf)) and finite.sum() >= 16
    assert np.max(np.linalg.cond(wn[finite])) > 1e7  # ill-conditioned candidates are in the sample
    np.testing.assert_allclose(xf[finite], xn[finite], rtol=1e-9, atol=0)
