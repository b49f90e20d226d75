"""One small lattice d-cone end to end: solve, measure, the CLI's JSON, plots and files."""

import json
import math

import pytest

from comparisons import opening_angle as job
from comparisons.measures.measurement import measure
from comparisons.measures.surface import Surface
from lattice.scene import PRESETS


@pytest.fixture(scope="module")
def solved():
    res, surf = job.solve_model(PRESETS["small"], "lattice")
    return res, surf


def test_surface_from_lattice_result(solved):
    res, surf = solved
    assert surf.model == "lattice"
    assert surf.positions.shape == res.positions.shape and surf.triangles.shape == res.triangles.shape
    assert surf.positions[surf.tip, 2] == pytest.approx(-PRESETS["small"].d)
    assert surf.rim_force[:, 2].sum() == pytest.approx(surf.tip_force, rel=1e-5)


def test_small_scene_measurements(solved):
    res, surf = solved
    m = measure(surf)
    assert m["converged"] and m["lifted_arcs"] == 1
    # the three opening-angle measures are finite, and rim force and gap agree within
    # their resolution plus a few degrees on this thick, small sheet (R/h ≈ 84)
    for key in ("opening_angle_deg", "opening_angle_deg_gap", "opening_angle_deg_curvature"):
        assert 60 < m[key] < 180, (key, m[key])
    assert abs(m["opening_angle_deg"] - m["opening_angle_deg_gap"]) < 15
    # the lifted region is symmetric about the centre found from the solution
    t = m["takeoff_rad"]
    assert abs(t[0] + t[1]) < math.radians(8)
    # membrane force balance: the tip force crosses every circle (bending shear left out)
    assert all(0.85 < v < 1.1 for v in m["force_balance_ratio"])
    assert m["sigma_rr_exponent"] < 0 and m["delta_ratio"] > 0
    # the exact cut: springs + hinges carry F; the virial-stress balance is the springs' part
    for fs, fh, fv in zip(m["cut_force_springs_ratio"], m["cut_force_hinges_ratio"], m["force_balance_ratio"]):
        assert fs + fh == pytest.approx(1.0, abs=1e-5)
        assert fv == pytest.approx(fs, abs=0.05)   # canonical: within 0.6 %; this sheet is 13 a across
    # one contact height: the reproduce report's is the measurement's, and the default
    # arc (|θ| > π/2) stays within a tenth of a lattice spacing of the rim force's arc
    from comparisons.measures.profiles import contact_height
    from comparisons.measures.angles import rim_contact_height
    assert rim_contact_height(surf) == m["contact_height"]
    assert abs(contact_height(surf) - m["contact_height"]) < 0.1
    # one typed result: attributes for code, a read-only mapping and a JSON-ready dict
    from comparisons.measures.measurement import Measurement
    assert isinstance(m, Measurement) and m.opening_angle_deg == m["opening_angle_deg"]
    assert list(m) == list(m.to_dict()) and "no_such_key" not in m
    with pytest.raises(TypeError):
        m["delta_ratio"] = 0.7          # a measurement is not edited after the fact
    json.dumps(m.to_dict(), allow_nan=False)


def test_cli_json_table_and_files(solved, monkeypatch, tmp_path, capsys):
    res, surf = solved
    monkeypatch.setattr(job, "solve_model", lambda scene, model="lattice", **kw: (res, surf))
    argv = ["--Rp", "20", "--R", "13", "--J", "0.003", "--models", "lattice", "--json",
            "--vtk", str(tmp_path / "vtk")]
    assert job.main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"scene", "theory", "models", "paraview_state"}      # --vtk writes the state too
    assert (tmp_path / "vtk" / "dcone.py").is_file() and out["paraview_state"].endswith("dcone.py")
    lat = out["models"]["lattice"]
    for key in ("opening_angle_deg", "opening_angle_deg_curvature", "takeoff_rad", "delta_ratio",
                "tip_force", "converged", "time_s"):
        assert key in lat
    assert out["theory"]["opening_angle_deg"] == pytest.approx(138.985, abs=1e-3)
    assert out["theory"]["delta_ratio"] == pytest.approx(0.693093, abs=1e-6)
    assert (tmp_path / "vtk" / "dcone_lattice.vtu").exists()
    import meshio
    mesh = meshio.read(tmp_path / "vtk" / "dcone_lattice.vtu")
    assert "curvature" in mesh.cell_data and "stress_rr" in mesh.cell_data
    assert job.main(["--Rp", "20", "--R", "13", "--J", "0.003", "--models", "lattice"]) == 0
    table = capsys.readouterr().out
    assert "opening angle, rim-force peaks" in table and "138.99" in table and "130" in table


def test_cli_rejects_bad_input(capsys):
    assert job.main(["--R", "100"]) == 2
    assert "rim radius" in capsys.readouterr().err
    assert job.main(["--models", "abaqus"]) == 2


def test_plots(solved, tmp_path):
    from comparisons.plots.dcone import make_all
    res, surf = solved
    paths = make_all(surf, tmp_path, "lattice")          # the solved surface only: solves nothing
    names = {p.rsplit("/", 1)[-1] for p in paths}
    assert {"profile_lattice.png", "rim_force_lattice.png", "stress_lattice.png",
            "dcone_3d_lattice.png"} <= names
    for p in paths:
        assert (tmp_path / p.rsplit("/", 1)[-1]).stat().st_size > 1000


@pytest.mark.slow
def test_fem_small_scene_through_the_same_measurements():
    """The FEM result converts to the same surface and every measurement runs on it."""
    fem = pytest.importorskip("dcone_fem.solve")
    res = fem.solve(PRESETS["small"], mesh_size=1.0)
    surf = Surface.from_result(res, model="fem")
    m = measure(surf)
    assert m["converged"]
    assert m["rim_force_total_z"] == pytest.approx(m["tip_force"], rel=1e-4)
    assert m["opening_angle_deg"] is not None and m["sigma_rr_exponent"] is not None
    assert "curvature_model" in m["own_curvature_rel_diff"]
