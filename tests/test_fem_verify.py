"""PHYSICS.md §6 plate checks on coarse meshes: closed forms, convergence rates, von Kármán."""

import json

import pytest

from dcone_fem import verify

HS = (0.2, 0.1, 0.05)


@pytest.mark.parametrize("support", ["clamped", "simply_supported"])
def test_point_load_plate_converges_at_morley_rate(support):
    rows = [verify.point_load_plate(h, support) for h in HS]
    errs = [r["rel_error"] for r in rows]
    assert errs[0] > errs[1] > errs[2]
    rate = verify.convergence_rate(HS, errs)
    assert 1.5 < rate < 2.3          # O(h²) for Morley, a little less at the point load
    assert errs[-1] < 0.025


def test_axisymmetric_reference_is_linear_at_small_load():
    assert verify.axisymmetric_vonkarman(0.01) == pytest.approx(0.01 * 0.91 / 5.333, rel=1e-3)


def test_large_deflection_converges_to_exact_axisymmetric_solution():
    coarse = verify.large_deflection_plate(0.1, loads=(10.0,))[1]
    fine = verify.large_deflection_plate(0.05, loads=(10.0,))[1]
    assert fine["rel_error"] < coarse["rel_error"] < 0.04
    assert fine["rel_error"] < 0.01


def test_large_deflection_against_roark():
    rows = verify.large_deflection_plate(0.1, loads=(1.0, 10.0))
    small, large = rows[0], rows[2]
    # small load: the linear plate; large: Roark's fit, good to a few per cent
    assert small["computed"] == pytest.approx(small["linear_w0_over_t"], rel=0.03)
    assert small["rel_error"] < 0.03
    assert large["rel_error"] < 0.05
    # membrane stiffening: far below the linear deflection at the large load
    assert large["computed"] < 0.7 * large["linear_w0_over_t"]


def test_cli_json(capsys):
    assert verify.main(["--json", "--mesh-sizes", "0.4", "0.2", "0.1", "--large-mesh-size", "0.2"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {"name", "computed", "reference", "rel_error", "mesh_size"} <= set(rows[0])
    assert any(r["name"].endswith("_rate") for r in rows)
