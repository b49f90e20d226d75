"""The stability map (:mod:`comparisons.stability`): each failure regime of the cross-check is
detected and reported.

The detectors are checked on exact surfaces (a cone, whose curvature is s/r and slope
s); each regime's probe runs on a tiny scene (Rp = 12, R = 8: a second per solve) with
one or two points either side of its threshold.  The whole map on the small preset is
slow (``pytest -m slow tests/test_stability.py``).
"""

import math

import numpy as np
import pytest

from comparisons import stability as st
from comparisons.measures import checks
from comparisons.plots.stability import plot_regime
from comparisons.measures.surface import Surface
from lattice.scene import PRESETS, Scene
from lattice.sheet import hexagon_sheet

TINY = Scene(Rp=12.0, R=8.0, J=0.003, eps=0.12)
SMALL = PRESETS["small"]
BIG = Scene(Rp=40.0, R=30.0)          # only its geometry: the core region r < R/2 = 15


def _cone(slope, a=1.0, scene=SMALL):
    sh = hexagon_sheet(scene.Rp, a)
    X = sh.ref.copy()
    X[:, 2] = slope * np.hypot(X[:, 0], X[:, 1])
    return Surface(X, sh.ref, sh.triangles, scene=scene)


# ------------------------------------------------------------------ detectors on exact surfaces
@pytest.mark.parametrize("s", [1.5, 3.0])
def test_core_check_finds_where_a_cone_exceeds_the_curvature_limit(s):
    """On the cone z = sρ, C = s/r (r the distance from the apex): |C|·a > 0.3 inside
    r = s/0.3.  The quadratic fit spans about ±a, hence the 1 a tolerance."""
    c = checks.core_curvature_check(_cone(s, scene=BIG))
    assert c["r_warn"] == pytest.approx(s / checks.CORE_WARN, abs=1.0)
    assert c["status"] == "fail" and c["max_curvature_a"] > checks.CORE_LIMIT
    gentle = checks.core_curvature_check(_cone(0.02))
    assert gentle["status"] == "ok" and gentle["r_warn"] == 0.0


def test_slope_check_reads_the_cone_slope_outside_the_core():
    for s in (0.1, 0.6):
        c = checks.slope_check(_cone(s))
        assert c["max_slope_outside_core"] == pytest.approx(s, rel=0.05)
        assert c["small_slope"] == (s <= 0.3)


def test_rim_resolution_compares_the_rim_band_elements_with_xi():
    fine = checks.rim_resolution(_cone(0.0, a=1.0))            # the lattice: a = 2ξ
    coarse = checks.rim_resolution(_cone(0.0, a=3.0))          # elements of 6ξ
    assert fine["ratio"] == pytest.approx(2.0) and fine["resolved"]
    assert coarse["ratio"] == pytest.approx(6.0) and not coarse["resolved"]
    assert "not resolved" in coarse["message"]


def test_first_crossing_interpolates_and_reports_none_when_never_reached():
    assert checks.first_crossing([1, 2, 3], [0.1, 0.3, 0.7], 0.5) == pytest.approx(2.5)
    assert checks.first_crossing([1, 2, 3], [0.6, 0.7, 0.8], 0.5) == 1.0
    assert checks.first_crossing([1, 2, 3], [0.1, 0.2, 0.3], 0.5) is None


# ------------------------------------------------------------------ regimes on a tiny scene
def test_core_regime_thinner_sheet_curves_more_and_is_reported(tmp_path):
    rep = st.probe_core(TINY, hs=(0.3, 0.08), epss=())
    thick, thin = sorted(rep["rows"], key=lambda r: r["R_over_h"])
    assert thin["max_curvature_a"] > thick["max_curvature_a"]
    for r in rep["rows"]:
        assert r["converged"]
        # the solver warns exactly when its own max |C|·a is above 0.3
        assert r["solver_warned"] == (r["max_curvature_a_solver"] > 0.3)
        assert r["status"] == ("fail" if r["max_curvature_a"] > 0.5 else "warn" if r["max_curvature_a"] > 0.3 else "ok")
    assert thin["status"] == "fail" and thin["r_warn"] >= thick["r_warn"]
    assert "R/h" in rep["threshold"]["text"] or "below" in rep["threshold"]["text"]
    assert plot_regime(rep, tmp_path).endswith("stability_core.png")


def test_rim_regime_too_soft_a_rim_is_pierced_and_not_converged():
    rep = st.probe_rim(TINY, cps=(1e-5, 1e-8), h_rims=())
    held, soft = rep["rows"]
    assert held["converged"] and not held["pierced"]
    assert soft["pierced"] and not soft["converged"]
    assert rep["threshold"]["Cp_pierced"] == 1e-8 and rep["threshold"]["Cp_held"] == 1e-5
    # the barrier's largest force per node falls below what the held sheet needs
    assert soft["barrier_max_force"] < held["max_node_rim_force"] < held["barrier_max_force"]


def _cg_row_says_why(row):
    """CG does not certify this scene (alone, it stalls in its line search at the full
    load after about 3 s); under a wall-time cap it stops where the host's speed lets it:
    at the time limit short of the full load (this host, 1 s: load fraction 0.83), or,
    faster, at the full load, timed out or stalled.  Either way the row says why, and
    its energy is compared only at the full load."""
    assert not row["cg_converged"]
    if row["cg_load_fraction"] < 1.0:
        assert "time limit" in row["cg_message"] and math.isnan(row["cg_energy_rel"])
    else:
        assert ("time limit" in row["cg_message"] or "stalled" in row["cg_message"]) and math.isfinite(row["cg_energy_rel"])


def test_minimiser_regime_cg_stall_and_multi_lobe_landing_are_reported(tmp_path):
    rep = st.probe_minimiser(TINY, cap=1.0, js=(0.003,), with_fem=False)
    (row,) = rep["rows"]
    assert row["newton_converged"]
    _cg_row_says_why(row)
    default, unseeded = rep["rows_lobes"]
    assert default["lobes"] == 1 and not default["warned"]
    # Without a seed the load path sits on the axisymmetric bifurcation and round-off
    # picks the branch (seen on this sheet: two lobes, +0.84 % in energy, or the single
    # lobe, depending on BLAS threads and on what ran before in the process).  Either
    # way the report must be right: a multi-lobe landing is warned about, listed in the
    # threshold and costs energy; a single-lobe one is the default state.
    if unseeded["lobes"] != 1:
        assert unseeded["warned"] and unseeded["energy_rel_to_default"] > 0
        assert rep["threshold"]["multi_lobe"] == [unseeded["variant"]]
    else:
        assert not unseeded["warned"] and abs(unseeded["energy_rel_to_default"]) < 1e-8
        assert rep["threshold"]["multi_lobe"] == []
    plot_regime(rep, tmp_path)


def test_a_cg_row_that_reached_the_full_load_compares_its_energy():
    """The other branch of the CG row, reached here without a cap (CG's line search
    stalls at the full load after about 3 s): its energy is compared with Newton's."""
    rep = st.probe_minimiser(TINY, cap=math.inf, js=(0.003,), with_fem=False)
    (row,) = rep["rows"]
    assert row["cg_load_fraction"] == 1.0 and "stalled" in row["cg_message"]
    _cg_row_says_why(row)
    assert row["cg_energy_rel"] > -1e-9        # not below Newton's certified minimum


def test_continuation_regime_one_step_from_the_axisymmetric_push_lands_elsewhere():
    rep = st.probe_continuation(TINY, epss=(0.3,))
    by = {r["protocol"]: r for r in rep["rows"]}
    dev = by["one step, developable start"]
    push = by["one step, axisymmetric push (seed = 0)"]
    assert dev["continuation_converged"] and dev["same_state"]
    # a certified equilibrium, but not the continuation's: its energy tells
    assert not push["same_state"] and push["energy_rel_to_continuation"] > 1e-3
    assert "differs from continuation" in rep["threshold"]["text"]



def _shell_row(R_over_h, s, dF, lobes=1, lattice_lobes=1, F_ratio=1.01, excess=0.0):
    return {"R_over_h": R_over_h, "mesh_size": s, "converged": True, "lobes": lobes, "lattice_lobes": lattice_lobes,
            "d_F_vs_finest": dF, "d_angle_vs_finest": 0.0, "stretch_excess": excess,
            "same_state_as_finest": True, "same_state_as_lattice": lobes == lattice_lobes == 1,
            "F_ratio_lattice": F_ratio}


def test_shell_thresholds_find_the_mesh_that_locks_and_the_state_unlike_the_lattice():
    # mesh 3 stiffens as the sheet thins (the signature of locking); mesh 2 stays put;
    # the thinnest sheet lands on three lobes where the lattice has one
    rows = []
    for x, dF3, f_ratio in ((50.0, 0.004, 1.01), (100.0, 0.012, 1.02), (200.0, 0.05, 1.05)):
        rows += [_shell_row(x, 3.0, dF3, excess=10 * dF3), _shell_row(x, 2.0, 0.001), _shell_row(x, 1.0, 0.0, F_ratio=f_ratio)]
    rows.append({**_shell_row(400.0, 1.0, 0.0, lobes=3), "other_start": "from the cone at ε = 0.1 in steps",
                 "other_converged": True, "other_lobes": 1, "other_energy_rel": -0.014})
    thr, txt = st.shell_thresholds(rows, (1.0, 3.0, 2.0))
    assert thr["R_over_h_mesh_3"] == 200.0 and thr["R_over_h_mesh_2"] is None
    # |F/F_lattice - 1| passes 3 % between R/h = 100 (2 %) and 200 (5 %): interpolated
    assert thr["R_over_h_shell_force_3pct"] == pytest.approx(100.0 + 100.0 / 3.0)
    text = "; ".join(txt)
    assert "mesh 3 against 1: moves > 2 %" in text and "mesh 2 against 1: within 2 %" in text
    assert "400 (3/1)" in text and "+50 %" in text
    assert "R/h ≈ 400: 3 against 1 lobes from the cone at ε = 0.1 in steps, the latter's energy -1.4 %" in text


# ------------------------------------------------------------------ slow: the map
@pytest.mark.slow
def test_fvk_regime_on_the_small_preset(tmp_path):
    rep = st.probe_fvk(SMALL, quick=True)
    rows = [r for r in rep["rows"] if "fem_error" not in r]
    assert len(rows) >= 2
    for r in rows:
        assert r["fem_converged"] and r["lattice_converged"]
    # the slope outside the core grows with ε
    slopes = [r["fem_slope_outside_core"] for r in rows]
    assert all(b > a for a, b in zip(slopes, slopes[1:]))
    assert rep["threshold"]["text"]
    plot_regime(rep, tmp_path)


def test_shell_regime_on_the_small_preset_is_mesh_converged_and_close_to_the_lattice(tmp_path):
    rep = st.probe_shell(SMALL, hs=(SMALL.h,), meshes=(2.0, 1.4))
    coarse, fine = sorted(rep["rows"], key=lambda r: -r["mesh_size"])
    assert fine["converged"] and coarse["converged"] and fine["lobes"] == coarse["lobes"] == 1
    assert fine["d_F_vs_finest"] == 0.0
    # R/h = 84 on Argyris quintics: mesh 2 within 1 % of mesh 1.4, no excess stretching
    # to speak of, the shell within 5 % of the lattice, and one solve from the
    # developable cone at the full ε (the default start) reaches the state of the path
    # stepping up from the cone at 0.10
    assert abs(coarse["d_F_vs_finest"]) < 0.01 and abs(coarse["stretch_excess"]) < 0.05
    assert abs(fine["F_ratio_lattice"] - 1.0) < 0.05
    assert rep["threshold"]["R_over_h_mesh_2"] is None
    assert fine["other_start"] == "from the cone at ε = 0.1 in steps"
    assert fine["other_lobes"] == 1 and abs(fine["other_energy_rel"]) < 1e-8
    assert plot_regime(rep, tmp_path).endswith("stability_shell.png")


@pytest.mark.slow
def test_coarse_rim_mesh_is_flagged_and_changes_the_fem_result():
    rep = st.probe_rim(SMALL, cps=(1e-5,), h_rims=(1.0, 3.0))
    fine, coarse = rep["rows_mesh"]
    assert fine["resolved"] and not coarse["resolved"]
    assert coarse["lobes"] != 1 or abs(coarse["d_angle_vs_finest"]) > 3.0


@pytest.mark.slow
def test_the_whole_map_writes_a_png_per_regime(tmp_path):
    rep = st.run(SMALL, quick=True, out_dir=tmp_path)
    assert set(rep) == set(st.REGIMES)
    for name, r in rep.items():
        assert (tmp_path / f"stability_{name}.png").stat().st_size > 5000
        assert r["threshold"]["text"] and r["detected_by"]
    assert (tmp_path / "stability.json").exists()
    assert math.isfinite(sum(r["time_s"] for r in rep.values()))


def test_regimes_in_parallel_processes_give_the_serial_map(tmp_path):
    serial = st.run(TINY, regimes=["core", "continuation"], quick=True)
    par = st.run(TINY, regimes=["core", "continuation"], quick=True, out_dir=tmp_path, jobs=2)
    assert list(par) == ["core", "continuation"]                # the order asked for
    for name in par:
        assert (tmp_path / f"stability_{name}.png").exists() and par[name]["cpu_s"] > 0
        assert par[name]["threshold"]["text"] and par[name]["detected_by"]
    assert par["core"]["threshold"]["text"] == serial["core"]["threshold"]["text"]
    # the same equilibria, to round-off (one BLAS thread against several)
    np.testing.assert_allclose([r["max_curvature_a"] for r in par["core"]["rows"]],
                               [r["max_curvature_a"] for r in serial["core"]["rows"]], rtol=1e-6)
