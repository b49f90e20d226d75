"""The quadratic-fit curvature on exact surfaces triangulated like the lattice: the
hexagonal lattice's (x, y) lifted onto the surface as a graph."""

import math

import numpy as np
import pytest

from comparisons.measures.curvature import triangle_curvature
from comparisons.measures.surface import Surface
from lattice.sheet import hexagon_sheet


def graph(f, Rp=20.0, a=1.0, rotate=0.0):
    sh = hexagon_sheet(Rp, a)
    X = sh.ref.copy()
    c, s = math.cos(rotate), math.sin(rotate)
    u, v = c * X[:, 0] + s * X[:, 1], -s * X[:, 0] + c * X[:, 1]
    x = X.copy()
    x[:, 2] = f(u, v)
    return Surface(x, X, sh.triangles)


def sphere(R):
    return lambda x, y: R - np.sqrt(R * R - x * x - y * y)


def test_sphere_radius_40_below_one_percent():
    R = 40.0
    c = triangle_curvature(graph(sphere(R)))
    ok = np.isfinite(c.C)
    assert ok.sum() > 2000
    # a cap bulging down towards −z... z = R − sqrt(R²−ρ²) curves up: C = −2/R (downward normal)
    assert np.max(np.abs(c.C[ok] * R / 2 + 1)) < 0.01
    assert np.max(np.abs(c.K[ok] * R * R - 1)) < 0.01
    np.testing.assert_allclose(c.k1[ok], -1 / R, rtol=0.01)
    np.testing.assert_allclose(c.k2[ok], -1 / R, rtol=0.01)


def test_error_falls_as_a_squared_under_refinement():
    R = 40.0
    errs = []
    hs = [2.0, 1.0, 0.5]
    for a in hs:
        c = triangle_curvature(graph(sphere(R), Rp=16.0, a=a))
        errs.append(np.nanmax(np.abs(c.C * R / 2 + 1)))
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert 1.8 < slope < 2.2, (errs, slope)
    assert errs[-1] < errs[0] / 10


@pytest.mark.parametrize("angle", [0.0, 0.3, math.pi / 6, math.pi / 2])
def test_cylinder_any_orientation(angle):
    Rc = 30.0
    c = triangle_curvature(graph(lambda u, v: Rc - np.sqrt(Rc * Rc - v * v), rotate=angle))
    ok = np.isfinite(c.C)
    np.testing.assert_allclose(c.C[ok], -1 / Rc, rtol=0.01)
    np.testing.assert_allclose(c.k1[ok], -1 / Rc, rtol=0.01)
    assert np.max(np.abs(c.k2[ok])) < 1e-3 / Rc
    assert np.max(np.abs(c.K[ok])) < 1e-3 / Rc ** 2


def test_saddle_against_the_graph_formulas():
    L = 25.0
    s = graph(lambda x, y: (x * x - y * y) / (2 * L))
    c = triangle_curvature(s)
    x, y = s.centroids[:, 0], s.centroids[:, 1]
    fx, fy, fxx, fyy = x / L, -y / L, 1 / L, -1 / L
    g = 1 + fx ** 2 + fy ** 2
    K = (fxx * fyy) / g ** 2
    H2 = ((1 + fy ** 2) * fxx + (1 + fx ** 2) * fyy) / g ** 1.5
    ok = np.isfinite(c.C) & (np.hypot(x, y) < 10)      # slopes below 0.4
    np.testing.assert_allclose(c.K[ok], K[ok], rtol=0.01)
    np.testing.assert_allclose(c.C[ok], -H2[ok], atol=0.025 / L)
    near = ok & (np.hypot(x, y) < 3)
    np.testing.assert_allclose(c.k1[near], -1 / L, rtol=0.02)
    np.testing.assert_allclose(c.k2[near], 1 / L, rtol=0.02)


def cone_errors(a, s_=0.15, d=5.0):
    surf = graph(lambda x, y: -d + s_ * np.hypot(x, y), a=a)
    c = triangle_curvature(surf)
    rho = np.hypot(surf.centroids[:, 0], surf.centroids[:, 1])
    exact = -s_ / (rho * math.sqrt(1 + s_ * s_))   # circular cone, downward normal
    return surf, c, rho, c.C / exact - 1


def test_cone_one_over_r():
    surf, c, rho, e = cone_errors(1.0)
    ok = np.isfinite(c.C)
    # per triangle the 6-point fit errs at first order where C varies, O(a |∇C|/C) = O(a/r)
    assert np.all(np.abs(e[ok & (rho > 6)]) < 1.0 / rho[ok & (rho > 6)])
    # ... with opposite signs on up and down triangles, so band averages are second order
    for r0 in (6.0, 10.0, 15.0):
        band = ok & (np.abs(rho - r0) < 1)
        assert abs(np.mean(e[band])) < 0.01
    assert np.max(np.abs(c.K[ok & (rho > 6)])) < 1e-4
    # C·r/ε → −1/sqrt(1+ε²) times sqrt(1+ε²) since r is the generator length: −1 exactly
    r3 = np.linalg.norm(surf.centroids - surf.positions[surf.tip], axis=1)
    band = ok & (rho > 8)
    assert np.mean((c.C * r3)[band]) / 0.15 == pytest.approx(-1.0, rel=0.01)


def test_cone_error_under_refinement():
    errs = []
    for a in (1.0, 0.5, 0.25):
        _, c, rho, e = cone_errors(a)
        band = np.isfinite(e) & (np.abs(rho - 10) < 1)
        errs.append(np.max(np.abs(e[band])))
    slope = np.polyfit(np.log([1.0, 0.5, 0.25]), np.log(errs), 1)[0]
    assert 0.85 < slope < 1.15, (errs, slope)


def test_orientation_and_boundary():
    s = graph(sphere(40.0))
    flipped = Surface(s.positions, s.reference, s.triangles[:, ::-1])
    c1, c2 = triangle_curvature(s), triangle_curvature(flipped)
    np.testing.assert_allclose(np.sort(c1.C[np.isfinite(c1.C)]), np.sort(c2.C[np.isfinite(c2.C)]), rtol=1e-10)
    # boundary triangles have a missing neighbour: NaN, never a biased number
    assert np.isnan(c1.C).sum() == (s.neighbours < 0).any(axis=1).sum() > 0
