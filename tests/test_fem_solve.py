"""The FEM d-cone solver on a tiny scene: the result contract, force balance, files, CLI."""

import dataclasses
import json
import math

import numpy as np
import pytest

from dcone_fem.__main__ import main
from lattice.result import SolveResult, load_result
from dcone_fem.solve import solve
from lattice.scene import PRESETS, Scene

# small enough that ε = 0.03 stays axisymmetric (no lobe): a quick, exact-contract check
TINY = Scene(Rp=12.0, R=8.0, J=0.003, eps=0.03)


@pytest.fixture(scope="module")
def tiny():
    return solve(TINY, mesh_size=1.0, start="flat")


def test_converged_with_force_balance(tiny):
    assert tiny.converged, tiny.message
    assert tiny.tip_force > 0
    # vertical balance: the rim carries the tip force
    assert tiny.rim_force[:, 2].sum() == pytest.approx(tiny.tip_force, rel=1e-5)
    assert not tiny.pierced
    assert tiny.positions[np.argmin(np.hypot(*tiny.reference[:, :2].T)), 2] == pytest.approx(-TINY.d)


def test_result_contract(tiny):
    assert dataclasses.is_dataclass(tiny) and isinstance(tiny, SolveResult) and tiny.model == "fem"
    with pytest.raises(dataclasses.FrozenInstanceError):
        tiny.converged = False
    N, T = len(tiny.reference), len(tiny.triangles)
    assert tiny.positions.shape == tiny.rim_force.shape == (N, 3)
    assert tiny.triangles.shape == (T, 3) and tiny.triangles.max() < N
    assert set(tiny.energy) >= {"stretch", "bend", "rim", "total"}
    assert tiny.energy["total"] == pytest.approx(tiny.energy["stretch"] + tiny.energy["bend"]
                                                 + tiny.energy["rim"] + tiny.energy["load"])
    for k in ("stretch_density", "bend_density"):
        assert tiny.fields[k].shape == (T,)
    s = tiny.summary()
    for k in ("converged", "iterations", "time_s", "energy", "tip_force", "n_dofs", "lobes"):
        assert k in s
    json.dumps(s)


def test_energy_densities_integrate_to_energies(tiny):
    from dcone_fem.mesh import _signed_areas
    A = _signed_areas(tiny.reference[:, :2], tiny.triangles)
    assert np.sum(tiny.fields["stretch_density"] * A) == pytest.approx(tiny.energy["stretch"], rel=1e-10)
    assert np.sum(tiny.fields["bend_density"] * A) == pytest.approx(tiny.energy["bend"], rel=1e-10)


def test_save_round_trip(tiny, tmp_path):
    import meshio
    paths = tiny.save(tmp_path)
    back = load_result(tmp_path, "fem")
    assert np.allclose(back["arrays"]["positions"], tiny.positions)
    assert back["scene"] == TINY
    # the one result type reads back what it wrote: arrays, fields, diagnostics, dofs
    r = SolveResult.load(tmp_path, "fem")
    assert r.model == "fem" and r.converged == tiny.converged and r.lobes == tiny.lobes
    np.testing.assert_array_equal(r.state, tiny.state)
    np.testing.assert_array_equal(r.fields["stress_xx"], tiny.fields["stress_xx"])
    assert r.diagnostics["n_dofs"] == tiny.diagnostics["n_dofs"] and r.tip_force == tiny.tip_force
    m = meshio.read(paths["vtu"])
    assert {"displacement", "rim_force"} <= set(m.point_data)
    assert "stretch_density" in m.cell_data


def test_cli_json(capsys, tmp_path):
    rc = main(["--Rp", "12", "--R", "8", "--J", "0.003", "--eps", "0.03", "--mesh-size", "1.0",
               "--start", "flat", "--json", "--out", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["converged"]
    assert (tmp_path / "fem.vtu").exists()


def test_cli_bad_scene(capsys):
    assert main(["--R", "100"]) == 2       # bad input (1: ran but not converged)
    assert "rim radius" in capsys.readouterr().err


@pytest.mark.slow
def test_canonical_single_lobe():
    # The whole hexagon (the default is the half sheet).  The lobe is seeded at +x; on
    # the hexagon it may drift along the near-zero pattern-rotation mode before it is
    # certified (by -5° at the default mesh; by ~25° with the locking 6-point membrane
    # rule); the half sheet has no such mode: tests/test_fem_half.py.
    r = solve(PRESETS["canonical"], half=False)
    assert r.converged, r.message
    assert r.lobes == 1 and not r.pierced
    assert abs(math.remainder(r.buckle_azimuth, 2 * math.pi)) < math.pi / 3
    assert r.rim_force[:, 2].sum() == pytest.approx(r.tip_force, rel=1e-5)
