"""Feasibility in strong flow: Theorem 1 (3.35), Lemma 3 (3.36), Theorem 2 (3.42) and the maps
of Figs 3.6 and 3.7."""

from __future__ import annotations

import numpy as np
import pytest

from trajopt.errors import ProblemTypeError, ProblemValueError
from trajopt.control.feasibility import (
    circle_curve,
    circle_feasibility_map,
    curve_feasible,
    folium_curve,
    folium_feasibility_map,
    lemma3,
    rotating_curve_feasible,
    spirograph_feasibility_map,
    spirograph_feasible,
    theorem1,
    theorem2,
)
from trajopt.flows import RandomField, RankineVortex, UniformFlow
from trajopt.vehicles import heading_for_course

# Fig 3.6 (c,d): strong Rankine vortex; μ is not printed for Fig 3.6, the Fig 3.9 value is used
FIG36 = {"r_max": 30.0, "v_max": 1.2, "mu": 0.8, "radius": 20.0, "lobe": 20.0}
# Fig 3.7: the vortex of Figs 3.4 and 3.10 (v_max = 1.5 is what Ω̂ = 1.57 at Ω = 0.0125 implies)
FIG37 = {"r_max": 30.0, "v_max": 1.5, "mu": 0.6, "radius_hat_a": 2 / 3, "center_hat_b": 1.0,
         "fig310_point": {"omega_hat": 1.57, "radius_hat": 4 / 3, "center_hat": 1.0}}
# Fig 3.6 (a,b) / 3.9 (a,b): the random strong field used in tests/test_chapter3.py
RANDOM = {"seed": 73, "extent": 500.0, "circle_center": -40 + 30j, "folium_center": -50 + 50j}


def _random_pairs(n: int, scale: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    e = np.exp(1j * rng.uniform(0, 2 * np.pi, n))
    f = scale * (rng.standard_normal(n) + 1j * rng.standard_normal(n))
    return e, f


def test_theorem1_is_exact():
    # Feasible exactly when a heading with positive speed along the course exists.
    e, f = _random_pairs(20000, 1.0)
    _, s, reachable = heading_for_course(np.angle(e), f)
    np.testing.assert_array_equal(theorem1(e, f), reachable)
    # the U-shaped envelope: strong flow along the course is fine, against it is not
    assert theorem1(1.0, 1.5) and not theorem1(1.0, -1.5) and not theorem1(1.0, 1.5j)
    assert theorem1(1.0, -0.9) and theorem1(1.0, 3.0 + 0.99j)
    assert not theorem1(1.0, np.nan + 0j)


def test_lemma3_is_theorem2_without_flow():
    rng = np.random.default_rng(1)
    rt = 80 * (rng.standard_normal(20000) + 1j * rng.standard_normal(20000))
    e = np.exp(1j * rng.uniform(0, 2 * np.pi, 20000))
    for omega in (0.0125, -0.03):
        np.testing.assert_array_equal(lemma3(rt, e, omega), theorem2(e, -1j * omega * rt))


def test_whole_curves_in_uniform_flow():
    off, tan = circle_curve(10.0, samples=64)
    assert curve_feasible(UniformFlow(psi=0.9), off, tan)
    assert not curve_feasible(UniformFlow(psi=1.1), off, tan)  # part of any circle opposes a strong flow
    # a straight line across a strong flow: feasible while the normal component 3 sin γ <= 1
    for gamma, ok in ((0.3, True), (0.5, False)):
        line = np.linspace(0, 50, 20) * np.exp(1j * gamma)
        assert curve_feasible(UniformFlow(psi=3.0), line, np.full(20, np.exp(1j * gamma))) == ok
    # several curves at once: leading axes are candidates
    line = np.linspace(0, 50, 20) * np.exp(0.3j)
    both = curve_feasible(UniformFlow(psi=3.0), np.stack([line, off[:20]]), np.stack([np.full(20, np.exp(0.3j)), tan[:20]]))
    np.testing.assert_array_equal(both, [True, False])


def _fig36_circle_disc(r_max: float, v_max: float, radius: float) -> float:
    """Largest distance of the centre of a feasible counter-clockwise circle from the vortex centre.

    For ``d < R`` the circle never opposes the flow, so Theorem 1 reduces to the normal
    component ``g(ρ) d |sin φ|`` (``f = i z g(|z|)``), which grows with ``ρ`` inside the eyewall
    and falls outside it: it peaks where the circle crosses ``ρ = r_max``, where
    ``cos φ = (r_max² - d² - R²)/(2dR)``. Setting it to 1 gives
    ``(v/r_max)² [d² - (r_max² - R² - d²)²/(4R²)] = 1``, a quadratic in ``d²``.
    """
    a = (v_max / r_max) ** 2
    q = r_max**2 - radius**2
    b = 4 * radius**2 + 2 * q
    c = q**2 + 4 * radius**2 / a
    return float(np.sqrt((b - np.sqrt(b * b - 4 * c)) / 2))


def test_fig36_circle_feasible_centres_form_a_disc_about_the_origin():
    """Fig 3.6(c): feasible centres of radius-20 circles lie near the origin of the vortex."""
    p = FIG36
    flow = RankineVortex(r_max=p["r_max"], v_max=p["v_max"], mu=p["mu"])
    d_in = _fig36_circle_disc(p["r_max"], p["v_max"], p["radius"])
    # beyond d_out the circle lies wholly outside the strong annulus |f| >= 1 (r <= r_max v^(1/mu))
    d_out = p["radius"] + p["r_max"] * p["v_max"] ** (1 / p["mu"])
    assert d_in == pytest.approx(25.23, abs=0.01) and d_out == pytest.approx(57.68, abs=0.01)
    x = np.arange(-80.0, 80.5, 2.0)
    fmap = circle_feasibility_map(flow, p["radius"], x, x, samples=512)
    assert fmap.dims == ("y", "x") and fmap.attrs["radius"] == p["radius"]
    d = np.abs(fmap.x.values[None, :] + 1j * fmap.y.values[:, None])
    feas = fmap.values
    tol = 1.0
    assert feas[d < d_in - tol].all()
    assert not feas[(d > d_in + tol) & (d < d_out - tol)].any()
    assert feas[d > d_out + tol].all()
    # a circle clockwise against the vortex at its eyewall is infeasible, counter-clockwise feasible
    off, tan = circle_curve(p["r_max"], direction=-1)
    assert not curve_feasible(flow, off, tan)
    off, tan = circle_curve(p["r_max"], direction=1)
    assert curve_feasible(flow, off, tan)


def test_fig36_quadrifolium_feasible_near_the_origin():
    """Fig 3.6(d): quadrifolia of lobe 20 are feasible only near the centre (and far away)."""
    p = FIG36
    flow = RankineVortex(r_max=p["r_max"], v_max=p["v_max"], mu=p["mu"])
    x = np.arange(-80.0, 80.5, 2.5)
    fmap = folium_feasibility_map(flow, p["lobe"], x, x)
    d = np.abs(fmap.x.values[None, :] + 1j * fmap.y.values[:, None])
    feas = fmap.values
    # centred within 5 of the origin the folium stays inside |z| < 25 where |f| < 1: feasible
    assert feas[d < 5].all()
    # its near feasible set is smaller than the circle's disc
    d_in = _fig36_circle_disc(p["r_max"], p["v_max"], p["radius"])
    assert not feas[(d > d_in) & (d < 50)].any()


def test_fig36_random_field_map_agrees_with_direct_evaluation():
    """Fig 3.6(a,b): the chosen formation centres are feasible in the random strong field."""
    p = RANDOM
    flow = RandomField(seed=p["seed"], extent=p["extent"])
    x = np.arange(-100.0, 1.0, 5.0)
    y = np.arange(0.0, 101.0, 5.0)
    cmap = circle_feasibility_map(flow, 20.0, x, y)
    fmap = folium_feasibility_map(flow, 20.0, x, y)
    assert bool(cmap.sel(x=-40.0, y=30.0)) and bool(fmap.sel(x=-50.0, y=50.0))
    assert not cmap.values.all() and not fmap.values.all()  # the field is strong somewhere here
    off, tan = circle_curve(20.0)
    foff, ftan = folium_curve(20.0)
    for yi in (0, 7, 20):
        for xi in (0, 9, 16):
            c = x[xi] + 1j * y[yi]
            assert cmap.values[yi, xi] == curve_feasible(flow, c + off, tan)
            assert fmap.values[yi, xi] == curve_feasible(flow, c + foff, ftan)
    # chunking does not change the answer
    small = circle_feasibility_map(flow, 20.0, x, y, max_points=1000)
    np.testing.assert_array_equal(small.values, cmap.values)


def test_map_outside_a_bounded_field_is_infeasible():
    flow = RandomField(seed=1, extent=50.0, nodes=51)
    m = circle_feasibility_map(flow, 10.0, [0.0, 45.0], [0.0])
    assert not bool(m.sel(x=45.0, y=0.0))  # the circle leaves the domain


def test_fig37_spirograph_maps():
    """Fig 3.7 (a) Ω̂ × |ĉ0| at ω̂0⁻¹ = 2/3, (b) Ω̂ × ω̂0⁻¹ at |ĉ0| = 1; the Fig 3.10 point is feasible."""
    p = FIG37
    flow = RankineVortex(r_max=p["r_max"], v_max=p["v_max"], mu=p["mu"])
    omega_hat = np.linspace(0.0, 4.0, 41)
    a = spirograph_feasibility_map(flow, omega_hat=omega_hat, center_hat=np.linspace(0, 3, 31),
                                   radius_hat=p["radius_hat_a"])
    b = spirograph_feasibility_map(flow, omega_hat=omega_hat, center_hat=p["center_hat_b"],
                                   radius_hat=np.linspace(0.1, 3.0, 30))
    assert a.dims == ("omega_hat", "center_hat") and a.attrs["radius_hat"] == pytest.approx(2 / 3)
    assert b.dims == ("omega_hat", "radius_hat") and b.attrs["center_hat"] == 1.0
    assert 0.2 < a.values.mean() < 0.9 and 0.2 < b.values.mean() < 0.9  # both regimes present
    pt = p["fig310_point"]
    assert bool(spirograph_feasibility_map(flow, **pt))
    # Ω̂ = 0 is the inertial circle map along the real axis
    centres = np.linspace(0, 3, 31)
    inertial = circle_feasibility_map(flow, p["radius_hat_a"] * p["r_max"], centres * p["r_max"], [0.0])
    np.testing.assert_array_equal(a.sel(omega_hat=0.0).values, inertial.values[0])
    # Ω̂ = 2π: solid-body rotation cancels the flow inside the eyewall, so circles inside it are feasible
    inside = spirograph_feasibility_map(flow, omega_hat=2 * np.pi, center_hat=np.array([0.0, 0.2, 0.4]), radius_hat=0.55)
    assert inside.values.all()


def test_spirograph_without_flow_is_lemma3():
    flow = RankineVortex(r_max=30.0, v_max=0.0, mu=0.6)
    omega = 0.02
    centres = np.linspace(0.0, 80.0, 41)[:, None]
    radius = np.linspace(5.0, 60.0, 12)[None, :]
    got = spirograph_feasible(flow, omega, centres, radius, samples=256)
    phi = np.linspace(0, 2 * np.pi, 256, endpoint=False)
    pts = centres[..., None] + radius[..., None] * np.exp(1j * phi)
    tan = 1j * np.exp(1j * phi) * np.ones_like(pts)
    np.testing.assert_array_equal(got, lemma3(pts, tan, omega).all(axis=-1))
    np.testing.assert_array_equal(got, rotating_curve_feasible(flow, pts, tan, omega))


@pytest.mark.parametrize("call, field", [
    (lambda: circle_feasibility_map(UniformFlow(), -1.0, [0.0], [0.0]), "radius"),
    (lambda: circle_feasibility_map(UniformFlow(), 1.0, [[0.0]], [0.0]), "x"),
    (lambda: circle_curve(1.0, direction=2), "direction"),
    (lambda: circle_curve(1.0, samples=3), "samples"),
    (lambda: folium_curve(1.0, petals=6), "petals"),
    (lambda: spirograph_feasibility_map(RankineVortex(), omega_hat=[0.0, 1.0], center_hat=-1.0, radius_hat=1.0),
     "center_hat"),
])
def test_bad_input_names_the_field(call, field):
    with pytest.raises(ProblemValueError) as err:
        call()
    assert err.value.field == field


def test_spirograph_map_needs_a_rankine_vortex():
    with pytest.raises(ProblemTypeError):
        spirograph_feasibility_map(UniformFlow(), omega_hat=1.0, center_hat=1.0, radius_hat=1.0)
