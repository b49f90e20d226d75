r"""The continuum constants measured from the lattice (``lattice.calibrate``).

What is asserted, and against what:

* κ, Yh, ν against the Seung–Nelson mapping of PHYSICS.md §2 (κ = √3J/2, Yh = 2k/√3,
  ν = 1/3), which holds.  Tolerances are far tighter than the 1 % asked for, because
  the measurement has no modelling error left: the only approximations are the
  extrapolation ρ → ∞ (κ, estimated uncertainty < 1e-9) and the strain amplitude
  (Yh, ν: Richardson from s = 1e-3 and 2s leaves O(s⁴) = 1e-12).  A 1e-6 (κ) or
  1e-8 (Yh, ν) tolerance still leaves a margin of about 1000× over rounding, and any
  wrong normalisation (per node vs per triangle, θ at the centroid, a factor 2 in
  1 − cos θ) would miss by tens of per cent.
* κ_G against its closed form −2J/√3 = −(4/3)κ (derived in the module docstring
  from the exact hinge angle of a quadratic surface, θ_e = a(3C_ss − C_ee)/(2√3)).
  Here the literature expectation κ_G = −κ does *not* hold; the test says so.
  Tolerance 2e-5: the apex disc (r₀ = 2a) adds O((r₀/ρ)²) terms that the
  extrapolation removes to about 1e-7; the extrapolation's own uncertainty estimate
  is ≤ 6e-6.
* The sign convention of PHYSICS.md §3, f = (κ/2)(Δw)² + κ_G det∇∇w, on a generic
  (rotated, anisotropic) quadratic surface, with the measured κ and κ_G.
* That the measurement is boundary-free: on a cylinder every hinge of one lattice
  direction has the same energy, and a homogeneous strain leaves the interior of a
  finite patch in equilibrium (the triangular lattice is affine).
"""

import json
import math

import numpy as np
import pytest

from lattice import calibrate as cal
from lattice.energy import stretch_energy, stretch_gradient
from lattice.sheet import hexagon_sheet

SQRT3 = math.sqrt(3.0)


@pytest.fixture(scope="module")
def c():
    return cal.measure()


def rel(x, ref):
    return abs(x / ref - 1.0)


# ------------------------------------------------------------------ literature
def test_kappa_matches_seung_nelson(c):
    assert rel(c.kappa, SQRT3 / 2) < 1e-6
    assert max(v for k, v in c.uncertainty.items() if k.startswith("kappa_axis")) < 1e-6


def test_kappa_is_isotropic(c):
    """Axis along a bond, perpendicular to a bond, and at 15°: the same κ."""
    vals = np.array(list(c.kappa_by_orientation.values()))
    assert {"axis_along_bond", "axis_perpendicular_to_bond"} <= set(c.kappa_by_orientation)
    assert vals.max() / vals.min() - 1.0 < 1e-8


def test_stretching_matches_seung_nelson(c):
    assert rel(c.Yh, 2.0 / SQRT3) < 1e-8
    assert rel(c.nu, 1.0 / 3.0) < 1e-8
    # the biaxial test is independent: W = Yh s²/(1 − ν) with the uniaxial Yh
    assert rel(c.nu_biaxial, 1.0 / 3.0) < 1e-8
    for d in (c.Yh_by_orientation, c.nu_by_orientation):
        v = np.array(list(d.values()))
        assert v.max() / v.min() - 1.0 < 1e-8


# ---------------------------------------------------------------------- κ_G
def test_kappa_G_closed_form_not_literature(c):
    """κ_G = −2J/√3 = −(4/3)κ from the saddle and, independently, the sphere.
    The expectation κ_G = −κ does not hold for this discretisation."""
    assert rel(c.kappa_G, -2.0 / SQRT3) < 2e-5
    assert rel(c.kappa_G_sphere, -2.0 / SQRT3) < 2e-5
    assert rel(c.kappa_G / c.kappa, -4.0 / 3.0) < 2e-5
    assert abs(c.kappa_G / c.kappa + 1.0) > 0.3


def test_spec_sign_convention_on_generic_surface(c):
    """ρ² f_b at the apex of z = ½XᵀĈX/ρ equals (κ/2)(tr Ĉ)² + κ_G det Ĉ, PHYSICS.md §3, for a
    rotated anisotropic Ĉ; a saddle (det < 0) costs positive energy, so κ_G < 0."""
    C = np.array([[0.7, 0.3], [0.3, -0.2]])
    got = cal.bending_coefficient(C)["value"]
    want = 0.5 * c.kappa * np.trace(C) ** 2 + c.kappa_G * np.linalg.det(C)
    assert rel(got, want) < 2e-5
    assert cal.bending_coefficient("saddle")["value"] > 0 and c.kappa_G < 0


# ------------------------------------------------------- no boundary effects
def test_cylinder_exact_at_finite_radius():
    """Axis along a bond: the strips between generators stay flat, the edges along
    the axis bend by exactly h/ρ (h = √3a/2), so f_b = J(1 − cos(h/ρ))/A₀ per area."""
    sheet = hexagon_sheet(4.0)
    for rho in (3.0, 12.0):
        f, spread = cal.bending_density(sheet, cal.cylinder_wrap(sheet.ref, rho, 0.0), 1.0)
        want = (1.0 - math.cos(SQRT3 / 2 / rho)) / (SQRT3 / 2)
        assert rel(f, want) < 1e-10
        assert spread.max() < 1e-8


def test_cylinder_hinges_congruent():
    """A lattice translation is a rigid motion of the cylinder, for any axis."""
    for deg in (0.0, 15.0, 90.0):
        assert cal.cylinder_kappa(deg)["max_spread"] < 1e-8


def test_homogeneous_strain_is_affine_equilibrium():
    """Interior nodes feel no force under a homogeneous strain (so no relaxation is
    missed), boundary nodes do; the interior energy per area is the unit cell's."""
    sheet = hexagon_sheet(6.0)
    eps = np.array([[2e-3, 7e-4], [7e-4, -1e-3]])
    x = sheet.ref.copy()
    x[:, :2] += sheet.ref[:, :2] @ eps.T
    _, g = stretch_gradient(x, sheet.bonds, 1.0, 1.0)
    deg = np.bincount(sheet.bonds.ravel(), minlength=sheet.n_nodes)
    interior = deg == 6
    assert np.abs(g[interior]).max() < 1e-13
    assert np.abs(g[~interior]).max() > 1e-4
    e = stretch_energy(x, sheet.bonds, 1.0, 1.0)
    cls = cal._edge_direction_class(sheet.ref, sheet.bonds)
    W_patch = sum(e[cls == d].mean() for d in range(3)) / (SQRT3 / 2)
    W_cell, _ = cal.cell_energy_density(eps)
    assert rel(W_patch, W_cell) < 1e-12


def test_uniaxial_relaxation_reaches_zero_stress():
    r = cal.uniaxial_stress(1e-3, 30.0)
    assert r["residual"] < 1e-13
    assert abs(r["eps_mp"]) < 1e-12          # no shear for an isotropic lattice
    assert r["eps_pp"] == pytest.approx(-1e-3 / 3, rel=2e-3)


# --------------------------------------------------------------- the interface
def test_scaling_and_validation(c):
    got = cal.continuum_constants(k=2.0, J=0.0013, a=0.5)
    # the FEM's constants are the measured ones to the bit (taken from the part of the
    # measurement they need, without the isotropy checks)
    assert got == {"kappa": 0.0013 * c.kappa, "kappa_G": 0.0013 * c.kappa_G, "Yh": 2.0 * c.Yh, "nu": c.nu}
    assert cal.measure() is c                # measured once, cached
    with pytest.raises(ValueError, match="J must be"):
        cal.continuum_constants(J=-1.0)


def test_cli_json(capsys):
    assert cal.main(["--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("kappa", "kappa_G", "Yh", "nu"):
        assert key in out and key in out["literature"] and key in out["units"]
    assert out["units"]["kappa"] == "J" and out["units"]["Yh"] == "k"
    assert len(out["kappa_by_orientation"]) >= 2
    assert out["kappa"] == pytest.approx(SQRT3 / 2, rel=1e-6)


def test_cli_table(capsys):
    assert cal.main([]) == 0
    out = capsys.readouterr().out
    assert "kappa_G" in out and "literature" in out
