"""Profiles, take-off points and the rim-force ratio on a synthetic d-cone built from
the exact solution, rotated so that θ = 0 must be found from the surface."""

import math

import numpy as np
import pytest

from comparisons.measures.angles import (contact_lookup, delta_ratio, lifted_arcs, rim_force_profile,
                                takeoff_from_curvature, takeoff_from_gap, takeoff_from_rim_force)
from comparisons.measures.profiles import Profile, azimuthal_profile, collapsed_profile, lifted_centre
from comparisons.measures.surface import Surface
from comparisons.theory.dcone import exact_dcone
from lattice.scene import Scene

from exact_sheet import exact_dcone_sheet

DC = exact_dcone()
THETA0 = 0.7


def synthetic(eps=0.02, R=38.0, Rp=60.0):
    """z = −d + ε ρ ψ(θ − θ₀); rim force: n² per unit angle on contact, n² tan θ_c at
    each take-off, on the nodes nearest the rim."""
    sc = Scene(Rp=Rp, R=R, eps=eps)
    sh, x, f = exact_dcone_sheet(sc, THETA0)
    X = sh.ref
    F = f[:, 2].sum()
    return Surface(x, X, sh.triangles, tip_force=F, rim_force=f, scene=sc)


@pytest.fixture(scope="module")
def surf():
    return synthetic()


def test_lifted_centre_found(surf):
    assert lifted_centre(surf) == pytest.approx(THETA0, abs=math.radians(1.0))


def test_lifted_centre_is_the_solvers_buckle_azimuth(surf):
    # one definition of the main lobe (lattice.rim.contact_pattern) for the solvers and
    # the measurements
    from lattice.rim import contact_pattern
    cp = contact_pattern(surf.positions, surf.scene.R, surf.scene.a)
    assert cp.lobes == 1 and cp.buckle_azimuth == cp.centre == lifted_centre(surf)
    assert 0 < cp.lifted_width < math.pi


def test_profile_matches_exact_solution_and_collapses(surf):
    th0 = lifted_centre(surf)
    profs = [azimuthal_profile(surf, r, th0) for r in (15.0, 25.0, 35.0)]
    exact = DC.curvature_profile(profs[0].theta)
    # away from the kinks at ±θ_c (the bins straddle them)
    away = np.abs(np.abs(profs[0].theta) - DC.theta_c) > 0.1
    for p in profs:
        ok = away & np.isfinite(p.Cr_eps)
        assert np.median(np.abs(p.Cr_eps[ok] - exact[ok])) < 0.05
        assert np.max(np.abs(p.Cr_eps[ok] - exact[ok])) < 0.1 * np.max(np.abs(exact))
    assert np.nanmedian(profs[1].Cr_eps[np.abs(profs[1].theta) > 2]) == pytest.approx(-1.0, abs=0.01)


def test_takeoff_three_ways(surf):
    th0 = lifted_centre(surf)
    rf = rim_force_profile(surf, th0)
    assert rf.total_z == pytest.approx(surf.tip_force)
    assert lifted_arcs(rf) == 1
    tf = takeoff_from_rim_force(rf)
    assert tf.minus == pytest.approx(-DC.theta_c, abs=rf.dtheta)
    assert tf.plus == pytest.approx(DC.theta_c, abs=rf.dtheta)
    assert tf.opening == pytest.approx(2 * DC.theta_c, abs=tf.sigma * 2.5)
    ic = contact_lookup(rf)
    tg = takeoff_from_gap(surf, th0, in_contact=ic)
    assert tg.opening_deg == pytest.approx(DC.opening_angle_deg, abs=max(2.0, 2.5 * tg.sigma_deg))
    prof = collapsed_profile(surf, 15.0, 35.0, th0)
    tc = takeoff_from_curvature(prof, in_contact=ic)
    assert tc.opening_deg == pytest.approx(DC.opening_angle_deg, abs=max(3.0, 2.5 * tc.sigma_deg))


def test_delta_ratio_of_exact_pressure(surf):
    rf = rim_force_profile(surf, lifted_centre(surf))
    tf = takeoff_from_rim_force(rf)
    r = delta_ratio(rf, tf)
    # the measured opening is the peaks' bin positions: within a bin of the exact one
    assert r["ratio"] == pytest.approx(DC.delta_ratio, rel=0.05)
    assert r["uniform_level"] == pytest.approx(DC.uniform_pressure, rel=0.1)


def test_curvature_takeoff_on_the_exact_profile():
    th = -math.pi + (np.arange(240) + 0.5) * 2 * math.pi / 240
    y = DC.curvature_profile(th)
    p = Profile(1.0, th, y, y, np.ones(240, int), 1.0)
    t = takeoff_from_curvature(p)
    assert t.plus == pytest.approx(DC.theta_c, abs=p.dtheta / 2)
    assert t.minus == pytest.approx(-DC.theta_c, abs=p.dtheta / 2)
