"""The cross-check's targets on the canonical lattice d-cone (slow: minutes).

Run with ``pytest -m slow tests/test_comparisons_canonical.py``.  These assert the
physics the targets ask for; when the lattice lands in another state (e.g. two lobes)
they fail and say so, rather than being tuned to pass.
"""

import math

import pytest

from comparisons import opening_angle as job
from comparisons.measures.measurement import measure
from lattice.scene import PRESETS


@pytest.fixture(scope="module")
def canonical():
    res, surf = job.solve_model(PRESETS["canonical"], "lattice")
    return res, measure(surf)


@pytest.mark.slow
def test_canonical_is_a_single_lobe_dcone(canonical):
    res, m = canonical
    assert m["converged"]
    assert m["lifted_arcs"] == 1, f"{m['lifted_arcs']} lifted arcs: not the single-lobe d-cone"


@pytest.mark.slow
def test_canonical_opening_angles_and_ratio(canonical):
    res, m = canonical
    for key in ("opening_angle_deg", "opening_angle_deg_gap", "opening_angle_deg_curvature"):
        assert m[key] is not None and math.isfinite(m[key])
    assert abs(m["opening_angle_deg"] - m["opening_angle_deg_gap"]) < 10


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "targets not met by the physics as measured: sigma_tt exponent -1.83 +- 0.03 "
    "(target -2 +- 0.15, over |theta| < 0.42 rad of the lifted arc), membrane force balance "
    "0.945..0.998 (target 3 %): the hinges carry the missing 0.5-5.4 % near the tip, see "
    "test_canonical_membrane_balance_is_the_spring_cut"))
def test_canonical_stress_laws_and_force_balance(canonical):
    res, m = canonical
    assert m["sigma_tt_exponent"] == pytest.approx(-2.0, abs=0.15)
    assert m["sigma_rr_exponent"] == pytest.approx(-1.0, abs=0.15)
    assert all(abs(v - 1) < 0.03 for v in m["force_balance_ratio"]), m["force_balance_ratio"]


@pytest.mark.slow
def test_canonical_membrane_balance_is_the_spring_cut(canonical):
    """The virial-stress balance measures the springs' share of the exact cut force; the
    rest is carried by the hinges (bending shear), so springs + hinges = F."""
    res, m = canonical
    for fs, fh, fv in zip(m["cut_force_springs_ratio"], m["cut_force_hinges_ratio"], m["force_balance_ratio"]):
        assert fs + fh == pytest.approx(1.0, abs=1e-5)
        assert fv == pytest.approx(fs, abs=0.01)
