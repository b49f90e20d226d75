"""Virial stress against the continuum value, and the vertical force balance on
surfaces with a known stress, through both the 3-D (lattice) and the 2-D (FEM) paths."""

import math

import numpy as np
import pytest

from comparisons.stress import force_balance, polar_stress, power_law_fit, radial_profile, virial_stress
from comparisons.surface import Surface
from lattice.scene import Scene
from lattice.sheet import hexagon_sheet


@pytest.mark.parametrize("lam", [1.01, 0.98])
def test_virial_stress_of_uniform_stretch(lam):
    sh = hexagon_sheet(6)
    k = 2.0
    x = sh.ref * lam
    sig = virial_stress(x, sh.triangles, k, 1.0)
    t = k * (lam - 1.0)
    expect = math.sqrt(3.0) * t / lam       # σ = √3 t / (λ a): force per deformed length
    np.testing.assert_allclose(sig[:, :2, :2], np.broadcast_to(expect * np.eye(2), (len(sig), 2, 2)), atol=1e-14)
    assert np.abs(sig[:, 2, :]).max() < 1e-15


def cone_with_radial_stress(F=0.3, s=0.15, dim=2):
    """A cone z = −d + sρ carrying σ_rr = F/(2π ρ s) (2-D, reference frame; the FvK
    vertical traction is σ_rr·s) or, in 3-D, σ_rr = F/(2π r sin β) along the generator."""
    sc = Scene(Rp=30, R=20, eps=0.1)
    sh = hexagon_sheet(30)
    X = sh.ref
    rho = np.hypot(X[:, 0], X[:, 1])
    x = X.copy()
    x[:, 2] = -sc.d + s * rho
    surf = Surface(x, X, sh.triangles, tip_force=F, scene=sc, model="fem")
    c = X[sh.triangles].mean(axis=1)
    rc = np.hypot(c[:, 0], c[:, 1])
    if dim == 2:
        rh = c[:, :2] / rc[:, None]
        sig = (F / (2 * math.pi * rc * s))[:, None, None] * rh[:, :, None] * rh[:, None, :]
    else:
        cc = surf.centroids - x[surf.tip]
        r3 = np.linalg.norm(cc, axis=1)
        g = cc / r3[:, None]
        sinb = s / math.sqrt(1 + s * s)
        sig = (F / (2 * math.pi * r3 * sinb))[:, None, None] * g[:, :, None] * g[:, None, :]
    return Surface(x, X, sh.triangles, tip_force=F, scene=sc, model="fem", fields={"stress": sig})


@pytest.mark.parametrize("dim", [2, 3])
def test_force_balance_and_exponent_on_a_cone(dim):
    surf = cone_with_radial_stress(dim=dim)
    fb = force_balance(surf, [6.0, 10.0, 14.0, 18.0])
    np.testing.assert_allclose(fb["ratio"], 1.0, atol=0.02)
    ps = polar_stress(surf)
    rp = radial_profile(ps, np.arange(4.0, 20.0, 1.0))
    fit = power_law_fit(rp["r"], rp["srr"])
    assert fit["exponent"] == pytest.approx(-1.0, abs=0.02)
    assert fit["sign"] == 1
    assert np.nanmax(np.abs(rp["stt"])) < 1e-3 * np.nanmax(rp["srr"])


def test_power_law_fit_exact():
    r = np.linspace(2, 20, 10)
    f = power_law_fit(r, -3.0 * r ** -2)
    assert f["exponent"] == pytest.approx(-2.0) and f["prefactor"] == pytest.approx(3.0) and f["sign"] == -1
