"""Lattice versus FEM on the same scene, through :mod:`comparisons.crossmodel`.

Default suite: the comparison machinery on synthetic data, and the small preset
(R/h = 84, the FvK plate at mesh 1.5) end to end.  Slow (``pytest -m slow
tests/test_crossmodel.py``): the canonical scene and two others with different ε and R/h
against the witness ``--witness auto`` chooses (all three past FvK's range: the Koiter
shell, mesh 2.0, check mesh 2.8), each comparison at its stated tolerance.  Where the
models disagree beyond it the test is a strict expected failure whose reason carries the
measured values and the suspected cause; the tolerance is never widened.
"""

import math

import numpy as np
import pytest

from comparisons import crossmodel as cm
from comparisons import models
from comparisons.measures.core_size import core_radius
from comparisons.measures.measurement import PROFILE_BAND, profile_radii
from comparisons.measures.profiles import profile_rms
from lattice.scene import PRESETS, Scene


def _row(report, quantity):
    rows = [r for r in report["comparisons"] if r["quantity"] == quantity]
    assert rows, f"no comparison {quantity!r}"
    return rows[0]


def _assert_within(report, quantity):
    r = _row(report, quantity)
    assert r["within"], (f"{quantity}: lattice {r['lattice']}, FEM {r['fem']}, difference "
                         f"{r['difference']:.4g} > {r['tolerance']:g} ({r['kind']}); "
                         f"suspected: {r.get('suspected_causes')}")


# ------------------------------------------------------------------ no solve
def test_profile_rms_is_relative_to_the_peak():
    th = np.linspace(-math.pi, math.pi, 72, endpoint=False)
    ref = -1.0 + 10.0 * np.exp(-th ** 2 / 0.1)
    assert profile_rms(ref, ref) == 0.0
    # a uniform offset of 0.5 on a peak of 9 is 0.5/9 of the peak
    assert profile_rms(ref, ref + 0.5) == pytest.approx(0.5 / np.abs(ref).max(), rel=1e-12)
    # empty bins (NaN) are left out, not counted as zero
    other = ref + 0.5
    other[::3] = np.nan
    assert profile_rms(ref, other) == pytest.approx(0.5 / np.abs(ref).max(), rel=1e-12)
    assert math.isnan(profile_rms(ref, np.full_like(ref, np.nan)))


def test_tolerances_abs_and_rel():
    t = cm.Tolerance(0.05, "rel", "", "test")
    assert t.within(1.0, 1.04) == (pytest.approx(0.04), True)
    assert t.within(1.0, 1.06)[1] is False
    a = cm.Tolerance(3.0, "abs", "deg", "test")
    assert a.within(100.0, 97.5) == (pytest.approx(-2.5), True)
    assert a.within(None, 100.0)[1] is False       # a missing measurement never passes
    for key, tol in cm.TOLERANCES.items():
        assert tol.reason and tol.value > 0, key


def test_profile_radii_are_the_cross_check_s_on_the_canonical_scene():
    assert profile_radii(PRESETS["canonical"]) == pytest.approx([20.0, 30.0, 40.0, 50.0])
    small = PRESETS["small"]
    radii = profile_radii(small)
    inradius = small.Rp * math.sqrt(3) / 2
    assert radii and all(2 * core_radius(small) <= r <= inradius - PROFILE_BAND for r in radii)


def test_half_domain_asked_of_a_model_without_it_is_a_clear_error():
    from comparisons import models
    seen = {}

    def solve(scene, mesh_size=1.0):      # a model that has no half= option
        seen["kw"] = mesh_size
        raise RuntimeError("stop")
    models.register(models.Model("no-half", solve, "a model without a half sheet"))
    try:
        with pytest.raises(cm.HalfUnsupported, match="no half= option"):
            cm.solve_surface(PRESETS["small"], "no-half", half=True)
        assert seen == {}                     # refused before solving
        # the whole sheet is what such a model gives: asking for it passes no keyword
        with pytest.raises(RuntimeError, match="stop"):
            cm.solve_surface(PRESETS["small"], "no-half", half=False)
        assert seen == {"kw": 1.0}
    finally:
        models.unregister("no-half")


def test_mirror_images_of_a_drifted_lobe_count_as_one_state():
    """A lobe that drifted to +δ off the vertex and one at −δ are mirror images."""
    def m(theta0):
        return {"takeoff_rad": [-0.9, 0.9], "theta0_rad": theta0, "profiles": {},
                "force_balance_r": [], "diagnostics": {"balance": 0.0}}
    rows = cm.compare(m(math.radians(-6.0)), m(math.radians(5.0)))
    lc = [r for r in rows if r["quantity"] == "lifted_centre"][0]
    assert lc["fem_mirrored"] and lc["within"] and lc["difference"] == pytest.approx(1.0)
    rows = cm.compare(m(0.0), m(math.radians(25.0)))
    lc = [r for r in rows if r["quantity"] == "lifted_centre"][0]
    assert not lc["within"] and lc["suspected_causes"] is not None


# ------------------------------------------------------------------ small preset
SMALL_MESH = 1.5


@pytest.fixture(scope="module")
def small():
    return cm.run(PRESETS["small"], mesh_size=SMALL_MESH)


def test_small_both_models_certify_a_single_lobe_dcone(small):
    for name in ("lattice", "fem"):
        m = small["models"][name]
        assert m["converged"], m["diagnostics"]["message"]
        assert m["diagnostics"]["lobes"] == 1
    _assert_within(small, "certificate_balance_lattice")
    _assert_within(small, "certificate_balance_fem")


def test_small_every_comparison_has_a_tolerance_a_reason_and_a_cause_when_failing(small):
    assert small["n_total"] >= 18
    for r in small["comparisons"]:
        assert r["reason"] and r["tolerance"] > 0
        assert math.isfinite(r["difference"]), r
        if not r["within"]:
            assert r["suspected_causes"], r["quantity"]


@pytest.mark.parametrize("quantity", ["sigma_rr_exponent", "sigma_tt_exponent", "delta_ratio"]
                         + [f"membrane_balance_{i}" for i in range(6)])
def test_small_stresses_and_rim_ratio_agree(small, quantity):
    _assert_within(small, quantity)


@pytest.mark.parametrize("i", [0, 1])
def test_small_profiles_agree_outside_the_core(small, i):
    r = profile_radii(PRESETS["small"])[i]
    _assert_within(small, f"profile_r{r:.4g}")


def test_small_profile_at_the_rim(small):
    """Measured 0.096 of the peak at r = R (FEM at 0f0646d; 0.107 with the FEM's earlier
    6-point membrane rule), where the take-off peaks of the rim force sit."""
    r = profile_radii(PRESETS["small"])[2]
    _assert_within(small, f"profile_r{r:.4g}")


def test_small_opening_angle_from_the_rim_force(small):
    """Measured: lattice 107.8°, FEM 105.7° (the FEM on its half sheet, mesh 1.5)."""
    _assert_within(small, "opening_angle_deg")


@pytest.mark.xfail(strict=True, reason=(
    "measured on the small preset (FEM at 0f0646d, half sheet, mesh 1.5): contact gap "
    "lattice 96.4°, FEM 79.3° (−17°); curvature profile 153.1° vs 156.9° (+3.8°).  On a 13a "
    "rim the lattice core has max|C|a = 0.74 and the FvK slopes reach 0.91: both models are "
    "outside their range, and the FEM's 1.5-a elements at the rim leave few points for the "
    "gap's cubic fit; the rim-force angle agrees to 2.1°"))
@pytest.mark.parametrize("quantity", ["opening_angle_deg_gap", "opening_angle_deg_curvature"])
def test_small_opening_angles(small, quantity):
    _assert_within(small, quantity)


@pytest.mark.xfail(strict=True, reason=(
    "measured on the small preset (FEM at 0f0646d, mesh 1.5): tip force lattice 0.01234, "
    "FEM 0.01347 (+9.1 %, target 5 %; +23 % with the FEM's earlier 6-point membrane rule, "
    "whose locking over-stiffened the core)"))
def test_small_tip_force(small):
    _assert_within(small, "tip_force")


# ------------------------------------------------------------------ slow: three scenes
SCENES = {
    "canonical": PRESETS["canonical"],                          # ε 0.15, R/h 373
    "thick_shallow": Scene(J=0.003, eps=0.10),                  # ε 0.10, R/h 245
    "small_rim_deep": Scene(R=30.0, eps=0.20),                  # ε 0.20, R/h 294
}
#: the witness's mesh and the coarser check mesh: the FvK plate at 1.0 (check 2.0), the
#: shell at its default 2.0 (check 2.8; its quintic elements resolve more per element)
SLOW_MESH = {"fem": (1.0, 2.0), "shell": (2.0, 2.8)}
_cache = {}


def _report(name):
    """The scene against the witness ``--witness auto`` chooses (every slow scene has
    ε > FVK_MAX_EPS: the Koiter shell)."""
    if name not in _cache:
        witness, _ = models.choose_fem(SCENES[name])
        mesh, check = SLOW_MESH[witness]
        _cache[name] = cm.run(SCENES[name], mesh_size=mesh, mesh_check=check, witness="auto")
    return _cache[name]


@pytest.mark.slow
@pytest.mark.parametrize("name", list(SCENES))
def test_scene_certified_single_lobe(name):
    rep = _report(name)
    for model in ("lattice", "fem"):
        m = rep["models"][model]
        assert m["converged"] and m["diagnostics"]["lobes"] == 1, (model, m["diagnostics"]["message"])
    for r in rep["comparisons"]:
        if not r["within"]:
            assert r["suspected_causes"], r["quantity"]


# (scene, group) -> measured values and suspected cause, where the cross-check's target is not
# met against the witness --witness auto chooses (the Koiter shell at every slow scene:
# mesh 2.0, its change from the check mesh 2.8 in brackets); lattice Newton 1e-10.  The
# canonical scene meets every target (22 of 22: rim-force angle -1.46 deg, curvature
# +0.41, gap +0.42, tip force +2.6 %, C r/eps profiles 1.0-1.7 % of the peak); against
# the FvK plate it missed five (tip force +7.7 %, rim-force angle -5.2 deg, ...)
KNOWN_UNMET = {
    ("thick_shallow", "lifted_centre"): (
        "the lattice's whole-sheet minimum breaks the mirror: its lobe sits at +11.2 deg off the "
        "vertex, the shell's half sheet holds it at 0 (a soft azimuthal mode); the angles agree "
        "within 1.0 deg and the tip force to 0.7 %"),
    ("small_rim_deep", "tip_force"): (
        "eps = 0.20: tip force lattice 0.003458, shell 0.003693 (+6.8 %; -0.01 % from mesh 2.8 to "
        "2, so not the mesh): the shell's stretching energy is 1.47x the lattice's at both meshes, "
        "bending 0.99x; the lattice's core has max |C|a = 1.01, where its hinges are softer than "
        "the continuum (the lattice fails, see the stability map's core regime)"),
    ("small_rim_deep", "opening_angle_deg_curvature"): (
        "eps = 0.20: from the curvature profile lattice 131.8, shell 127.0 deg (-4.7; -4.2 from "
        "mesh 2.8 to 2: the shell's curvature profile is not mesh-converged); by the rim force "
        "105.6 vs 104.7 and by the gap 102.1 vs 102.6 deg, within 1 deg"),
}
GROUPS = ["opening_angle_deg", "opening_angle_deg_gap", "opening_angle_deg_curvature", "takeoff",
          "lifted_centre", "profile", "tip_force", "delta_ratio", "sigma_rr_exponent",
          "sigma_tt_exponent", "membrane_balance"]


def _params():
    out = []
    for name in SCENES:
        for g in GROUPS:
            reason = KNOWN_UNMET.get((name, g))
            marks = [pytest.mark.xfail(strict=True, reason=f"measured on {name}: {reason}")] if reason else []
            out.append(pytest.param(name, g, marks=marks, id=f"{name}-{g}"))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name, group", _params())
def test_scene_comparison(name, group):
    """Every comparison of the group within its stated tolerance."""
    rep = _report(name)
    prefix = group in ("takeoff", "profile", "membrane_balance")
    rows = [r["quantity"] for r in rep["comparisons"]
            if (r["quantity"].startswith(group + "_") if prefix else r["quantity"] == group)]
    assert rows, f"no comparison in group {group!r}"
    for q in rows:
        _assert_within(rep, q)


def test_small_report_prints_as_a_table_and_as_strict_json(small):
    import json
    txt = cm.format_table(small)
    assert "tip_force" in txt and f"{small['n_within']} of {small['n_total']}" in txt
    back = json.loads(cm.to_json(small))          # strict JSON: NaN written as null
    assert back["n_total"] == small["n_total"]
    assert set(back["models"]) >= {"lattice", "fem"}


def test_cli_rejects_a_bad_scene(capsys):
    assert cm.main(["--R", "100"]) == 2
    assert "rim radius" in capsys.readouterr().err


# ------------------------------------------------------------------ slow: the shell's own targets
@pytest.mark.slow
def test_canonical_shell_agrees_with_the_lattice_to_3_deg_and_3_percent():
    """The shell's targets on the canonical scene (tighter than the cross-check's 5 % on
    F): measured -1.46 deg and +2.6 %, profiles 1.0-1.7 % of the peak (target 5 %)."""
    rep = _report("canonical")
    assert rep["witness"] == "shell"
    lat, sh = rep["models"]["lattice"], rep["models"]["fem"]
    assert abs(sh["opening_angle_deg"] - lat["opening_angle_deg"]) <= 3.0
    assert abs(sh["tip_force"] / lat["tip_force"] - 1.0) <= 0.03
    for r in (x for x in rep["comparisons"] if x["quantity"].startswith("profile_r")):
        if 20.0 <= float(r["quantity"][len("profile_r"):]) <= 50.0:
            assert r["difference"] <= 0.05, r


def _continuum_limit():
    import json
    from pathlib import Path
    return json.loads((Path(cm.__file__).parent / "figures" / "continuum_limit_canonical.json").read_text())


@pytest.mark.slow
def test_canonical_shell_tip_force_is_the_lattice_s_continuum_limit_within_2_percent():
    """Against the lattice's a -> 0 limit (Richardson through a = 0.8, 0.667, 0.571, order
    1.66; the committed speed-accuracy limit 0.0022655): measured -0.17 %."""
    F_inf = _continuum_limit()["tip_force"]["y_inf"]
    assert abs(_report("canonical")["models"]["fem"]["tip_force"] / F_inf - 1.0) <= 0.02


@pytest.mark.slow
def test_canonical_shell_angle_is_the_lattice_s_continuum_limit_within_1_5_deg():
    """Against the lattice's a -> 0 limit of the rim-force opening angle.  Through the
    committed chart's three finest spacings (a = 0.8, 0.667, 0.571: 100.65, 99.88,
    100.67 deg) the angle is not monotone in a, so Richardson gives no limit; the limit,
    if the lattice converges, lies among values that scatter by less than the
    measurement's own ±2 deg, and the shell must then be within 1.5 deg of each of them.
    Measured: shell 100.96 deg, at most 1.08 deg from any."""
    lim = _continuum_limit()["angle"]
    shell = _report("canonical")["models"]["fem"]["opening_angle_deg"]
    if lim["y_inf"] is not None and math.isfinite(lim["y_inf"]):
        assert abs(shell - lim["y_inf"]) <= 1.5
    else:
        assert max(abs(shell - y) for y in lim["y"]) <= 1.5
