"""The mirror-symmetric half sheet (``solve(..., half=True)``): it is the full sheet's
problem restricted to mirror-symmetric states, and its result describes the full sheet."""

import json
import math

import numpy as np
import pytest

from dcone_fem.__main__ import main
from dcone_fem.solve import DconeProblem, solve
from dcone_fem.space import prolong
from lattice.scene import PRESETS

SMALL = PRESETS["small"]          # Rp 20, R 13, ε 0.15: a single-lobe d-cone in seconds
MESH = 1.0


@pytest.fixture(scope="module")
def half():
    pb = DconeProblem(SMALL, MESH, half=True)
    return pb, solve(SMALL, mesh_size=MESH, half=True, problem=pb)


def test_half_result_is_a_full_sheet(half):
    pb, r = half
    assert r.converged, r.message
    assert r.half and r.summary()["half"]
    assert r.lobes == 1 and abs(r.buckle_azimuth) < 0.05   # the lobe stays on the mirror line
    # the surface is the half mesh plus its image: the whole hexagon, each point mirrored
    nh, th = len(pb.mesh.p), len(pb.mesh.t)
    assert len(r.triangles) == 2 * th
    on = np.abs(pb.mesh.p[:, 1]) < 1e-12
    assert len(r.reference) == 2 * nh - on.sum()
    P = r.reference[r.triangles]
    area = 0.5 * ((P[:, 1, 0] - P[:, 0, 0]) * (P[:, 2, 1] - P[:, 0, 1])
                  - (P[:, 1, 1] - P[:, 0, 1]) * (P[:, 2, 0] - P[:, 0, 0]))
    assert np.all(area > 0)                                   # images re-oriented
    assert area.sum() == pytest.approx(1.5 * math.sqrt(3) * SMALL.Rp ** 2, rel=1e-12)
    img = r.positions[nh:]
    src = r.positions[:nh][~on]
    assert np.allclose(img, src * [1, -1, 1])
    # the full sheet's vertical balance, with the mirror-line nodes counted once
    assert r.rim_force[:, 2].sum() == pytest.approx(r.tip_force, rel=1e-5)
    assert np.allclose(r.rim_force[:nh][on, 1], 0.0)


def test_mirrored_half_state_is_an_equilibrium_of_the_full_sheet(half):
    # The half problem's symmetry conditions and its factor 2 are right exactly when its
    # state, extended by reflection, is an equilibrium of the full-sheet problem with the
    # reported energy, tip force, rim forces and fields.  The full sheet here is the half
    # mesh plus its image, on which the extension is exact.
    pb, r = half
    full = DconeProblem(SMALL, MESH, mesh=pb.mirror.full_mesh(pb.mesh))
    U = prolong(r.state, pb.space, full.space, mirror=True)
    e = full.energy(1.0)
    E, g = e.fun_grad(e.reduce(U))
    assert E == pytest.approx(r.energy["total"], rel=1e-10)
    # the half was certified to max|force| 1e-8; a mirror-line dof sums two halves
    assert np.abs(g).max() < 2.5e-8
    assert -e.reaction(U, full.tip_w) == pytest.approx(r.tip_force, rel=1e-6)
    assert np.abs(e.rim_forces(U) - r.rim_force).max() < 1e-6 * np.abs(r.rim_force).max()
    f = e.fields(U)
    for k in ("stretch_density", "bend_density", "stress_xy", "curvature_model"):
        assert np.abs(f[k] - r.fields[k]).max() < 1e-5 * np.abs(f[k]).max(), k
    assert {k: e.terms_full(U)[k] for k in ("stretch", "bend", "rim")} == pytest.approx(
        {k: r.energy[k] for k in ("stretch", "bend", "rim")}, rel=1e-6)


def test_half_needs_the_buckle_on_the_mirror_line():
    with pytest.raises(ValueError, match="mirror line"):
        solve(SMALL.replace(buckle_azimuth=0.3), mesh_size=MESH, half=True)


def test_cli_half_json(capsys):
    rc = main(["--preset", "small", "--mesh-size", str(MESH), "--half", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["converged"] and out["half"] and out["lobes"] == 1
    for k in ("converged", "iterations", "time_s", "energy", "tip_force", "n_dofs", "lobes"):
        assert k in out


def _measure(r):
    from comparisons.measures.measurement import measure
    from comparisons.measures.surface import Surface
    return measure(Surface.from_result(r))


@pytest.mark.slow
def test_half_reproduces_the_independently_solved_full_sheet(half):
    # The full sheet is solved on its own gmsh mesh from the same start.  It is not
    # confined to symmetric states: its lobe creeps along the near-zero rotation mode off
    # the mirror line (to ~-0.6 rad on this small hexagon, whose border is close to the
    # rim), where its energy is a little lower and its take-offs see another part of the
    # border.  Tolerances: energy 0.5 %, tip force 1 %, opening angle (rim force) half
    # that measurement's stated uncertainty (σ = 6.2° here: 41 bins of 8.8° on this
    # rim).  Measured: 2.3°.
    _, h = half
    f = solve(SMALL, mesh_size=MESH, half=False)
    assert f.converged, f.message
    assert h.energy["total"] == pytest.approx(f.energy["total"], rel=5e-3)
    assert h.tip_force == pytest.approx(f.tip_force, rel=1e-2)
    mh, mf = _measure(h), _measure(f)
    assert abs(mh["opening_angle_deg"] - mf["opening_angle_deg"]) < 0.5 * mh["opening_angle_sigma_deg"]
    assert mh["lifted_arcs"] == mf["lifted_arcs"] == 1


@pytest.mark.slow
def test_canonical_half_reproduces_the_full_sheet():
    # ~1.5 min (the full sheet ~10x the half's cost).  Measured at the default mesh:
    # energy +0.1 %, tip force +0.2 %, opening angle -0.15°; the full sheet's lobe sits
    # at -0.09 rad, the half's on the mirror line.
    sc = PRESETS["canonical"]
    h, f = solve(sc, half=True), solve(sc, half=False)
    assert h.converged and f.converged
    assert h.energy["total"] == pytest.approx(f.energy["total"], rel=5e-3)
    assert h.tip_force == pytest.approx(f.tip_force, rel=1e-2)
    assert abs(_measure(h)["opening_angle_deg"] - _measure(f)["opening_angle_deg"]) < 1.5


@pytest.mark.slow
def test_canonical_half_sheet():
    # ~10-30 s: the canonical d-cone on the mirror half, lobe on the buckle direction
    r = solve(PRESETS["canonical"], half=True)
    assert r.converged, r.message
    assert r.lobes == 1 and not r.pierced and abs(r.buckle_azimuth) < 0.02
    assert r.rim_force[:, 2].sum() == pytest.approx(r.tip_force, rel=1e-5)
    m = _measure(r)
    assert m["lifted_arcs"] == 1
    # mirror symmetry of the measured take-offs (the surface is the mirrored half)
    assert m["takeoff_rad"][0] == pytest.approx(-m["takeoff_rad"][1], abs=1e-9)
