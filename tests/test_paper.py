"""The report's FEM plan: one-scene chains stored and measured like the lattice's, and
the force scaling F ∝ h² (bending stiffness ∝ h² in lattice units) up to logarithms."""

import math

import numpy as np
import pytest

from comparisons.paper import analysis, cli, plans
from comparisons.sweep import Store, run_sweep
from lattice.scene import PRESETS


def test_fem_plan_is_one_scene_chains_with_the_tip_rule():
    plan = plans.Plan("t", PRESETS["small"], h_values=(0.1, 0.2), R_values=(12.0,), Rp_values=(20.0, 22.0),
                      eps_force=(0.10, 0.15), model="fem", tip_per_h=2.5)
    ch = plans.plan_chains(plan)
    chains = plans.all_chains(ch)
    assert len(chains) == 2 * (2 + 1) + 2 * 2
    assert all(c.model == "fem" and len(c.scenes) == 1 for c in chains)
    # the tip element follows h where that is finer than the family's s/4, else s/4
    tips = {c.scenes[0].h: c.settings["tip_size"] for c in ch["h"][0.10]}
    assert tips[0.1] == pytest.approx(0.25) and tips[0.2] == pytest.approx(0.35)
    assert sorted(c.scenes[0].eps for c in ch["Rp"][22.0]) == [0.10, 0.15]
    assert len({c.name for c in chains}) == len(chains)


def test_fem_plan_runs_measures_and_scales(tmp_path):
    base = PRESETS["small"]
    hs = (0.13, 0.155, 0.19)
    plan = plans.Plan("t", base, h_values=hs, R_values=(12.0, 13.0, 14.0), Rp_values=(20.0, 22.0, 24.0),
                      eps_force=(0.15,), eps_hysteresis=(0.15,), model="fem")
    ch = plans.plan_chains(plan)
    rep = run_sweep(plans.all_chains(ch), tmp_path / "store", scheduler="serial", then=analysis.measure_chain)
    # the base scene is in both the R and the Rp sweep: one key, solved once
    assert rep.count("failed") == 0 and rep.count("computed") == 8
    store = Store(tmp_path / "store")
    rows = analysis.measure_chains(ch, store)
    # the rows measured after each chain (as a sweep's workers do) are the analysis's own
    measured = {k: r for v in rep.then.values() for k, r in v.items()}
    assert len(measured) == 8
    again = analysis.measure_chains(ch, Store(tmp_path / "store"), measured)
    assert {g: [{k: str(v) for k, v in r.items()} for r in rs] for g, rs in again.items()} == \
        {g: [{k: str(v) for k, v in r.items()} for r in rs] for g, rs in rows.items()}
    hrows = rows[("h", 0.15)]
    assert [r["h"] for r in hrows] == list(hs)
    assert all(r["converged"] and r["lobes"] == 1 for r in hrows)
    assert all(math.isfinite(r["R_c"]) and r["R_c"] > 0 for r in hrows)
    F = np.array([r["F"] for r in hrows])
    # F changes by (0.19/0.13)² = 2.1 over the sweep, F/h² only logarithmically
    assert F[-1] / F[0] > 1.7
    fh2 = F / np.array(hs) ** 2
    assert np.ptp(np.log(fh2)) < 0.25
    out = tmp_path / "out"
    out.mkdir()
    report = analysis.analyse_plan(plan, ch, store, out)
    assert report["n_scenes"] == report["n_planned"] == 8 and report["n_unconverged"] == 0
    assert (out / "force_table.md").exists() and "0.15" in (out / "force_table.md").read_text()
    assert math.isfinite(report["exponents"]["R_c~h^k, eps=0.15"]["exponent"])


def test_analyse_only_reports_an_empty_store_without_solving(tmp_path):
    assert cli.main(["--quick", "--analyse-only", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    n = len(plans.unique_keys(plans.all_chains(plans.plan_chains(plans.QUICK))))
    assert f"0 equilibria stored of {n} planned" in text
    assert not list((tmp_path / "store").glob("*.npz"))
    assert '"stored_of_planned": "0/' in (tmp_path / "timing.json").read_text()


def _row(h, F, R_c, converged=True, lobes=1):
    return {"h": h, "R": 38.0, "Rp": 60.0, "eps": 0.15, "F": F, "R_c": R_c, "converged": converged, "lobes": lobes}


def test_mesh_change_matches_scenes_and_skips_failed_ones():
    coarse = {("h", 0.15): [_row(0.07, 2.0, 2.0), _row(0.10, 4.0, 2.5), _row(0.15, 8.0, 3.0)]}
    fine = {("h", 0.15): [_row(0.07, 1.9, 1.7), _row(0.10, 3.96, 2.25, converged=False), _row(0.12, 5.0, 2.6),
                          _row(0.15, 7.92, 2.7)]}
    m = analysis.mesh_change(coarse, fine)
    # only h = 0.07 and 0.15 are held converged by both meshes
    assert m["F"]["n"] == m["R_c"]["n"] == 2
    assert m["F"]["min"] == pytest.approx(-0.05) and m["F"]["max"] == pytest.approx(-0.01)
    assert m["R_c"]["min"] == pytest.approx(-0.15) and m["R_c"]["max"] == pytest.approx(-0.10)
    assert m["R_c"]["median"] == pytest.approx(-0.125)


def test_fem_fine_section_is_reported_from_an_empty_store(tmp_path):
    assert cli.main(["--quick", "--analyse-only", "--fem-fine", "--out", str(tmp_path)]) == 0
    text = (tmp_path / "report.md").read_text()
    n = len(plans.unique_keys(plans.all_chains(plans.plan_chains(plans.FEM_FINE))))
    assert f"the refined mesh: bulk s = 0.7, rim elements 0.25 (fem-fine: every scene solved afresh, 0 of {n}" in text
    assert (tmp_path / "fem-fine" / "force_table.md").exists()
    assert all(c.settings == {"mesh_size": 0.7, "rim_size": 0.25}
               for c in plans.all_chains(plans.plan_chains(plans.FEM_FINE)))


def test_size_extrapolation_recovers_a_continuum_with_a_one_over_R_correction():
    # a continuum ratio r∞ = 0.4 (R/h / 1000)^(-1), so R_c ∼ h^{1/3 + 1}, seen through a
    # lattice correction −c/R on sheets of R = 70 and 105
    from comparisons.measures.core_size import theory_scale

    def sheet(R, hs, c=9.0):
        rows = []
        for h in hs:
            r = 0.4 * (R / h / 1000) ** -1 - c / R
            rows.append({"h": h, "R": R, "R_c": r * theory_scale(h, R), "R_c_err": 0.05, "converged": True,
                         "lobes": 1})
        return {"R": R, "rows": rows}
    small = sheet(70.0, 70.0 / np.geomspace(900, 2100, 9))
    large = sheet(105.0, 105.0 / np.geomspace(1000, 2000, 6))
    s = analysis.size_extrapolation(small, large)
    assert len(s["rows"]) == 6
    for o in s["rows"]:
        # the small sheet is interpolated, not sampled at the large one's R/h: the error
        # of that interpolation is second order in the R/h spacing
        assert o["ratio_inf"] == pytest.approx(0.4 * 1000 / o["R_over_h"], rel=0.01)
        assert o["ratio_large"] < o["ratio_inf"]
    assert s["exponent"]["exponent"] == pytest.approx(1 / 3 + 1, abs=0.02)
    # without a lattice correction both forms return the sheets' common ratio
    s0 = analysis.size_extrapolation(sheet(70.0, 70.0 / np.geomspace(900, 2100, 9), c=0.0),
                                  sheet(105.0, 105.0 / np.geomspace(1000, 2000, 6), c=0.0))
    for o in s0["rows"]:
        assert o["ratio_inf"] == pytest.approx(o["ratio_large"], rel=0.02)
        assert o["ratio_inf_quadratic"] == pytest.approx(o["ratio_large"], rel=0.02)


def test_mesh_limit_extrapolates_the_bulk_size_family_only():
    # R_c(s) = 0.8 + 0.5 s² on the refined plan's mesh (s = 0.7) and its s = 0.5, 0.35 checks
    plan = plans.BEYOND_FEM_FINE
    h = 0.03431

    def row(s, chain=None):
        r = {"h": h, "R": 38.0, "converged": True, "lobes": 1, "R_c": 0.8 + 0.5 * s * s, "R_c_err": 0.05,
             "F": 3.6e-4 * (1 + 0.01 * s ** 2)}
        return {**r, "chain": chain} if chain else r
    checks = [row(c.settings["mesh_size"], c.name) for c, _ in plans.BEYOND_FEM_FINE_CHECKS
              if c.scenes[0].h == h and "mesh_size" in c.settings and c.settings["mesh_size"] < 0.7]
    assert len(checks) == 2
    # the rim check on the default bulk (s = 1.4) is of the family but not of its three
    # finest; the half-tip check changes the tip as well, so it is not of the family
    coarse = row(1.4, "beyond-fem-rim-h0.03431")
    odd = {**row(0.2, plans.BEYOND_FEM_CHECK.name), "R_c": 5.0}
    lim = analysis.mesh_limit(plan, [row(0.7)], checks + [coarse, odd])
    assert len(lim) == 1 and lim[0]["s"] == [0.35, 0.5, 0.7]
    assert lim[0]["R_c"]["p"] == pytest.approx(2.0, abs=1e-6)
    assert lim[0]["R_c"]["y_inf"] == pytest.approx(0.8, abs=1e-9)
    assert lim[0]["F"]["y_inf"] == pytest.approx(3.6e-4, rel=1e-9)
    # two sizes only: no limit is claimed
    assert analysis.mesh_limit(plan, [row(0.7)], checks[:1]) == []


def test_mesh_checks_give_the_two_point_exponent_and_its_shift():
    # R_c ∝ h^(1/3) on the plan's mesh and ∝ h^(1/2) on the check's, 5 % errors
    def check(h, eps):
        rc_plan, rc = 2.0 * h ** (1 / 3), 3.0 * h ** 0.5
        return {"h": h, "eps": eps, "R_c": rc, "R_c_err": 0.05 * rc, "R_c_plan": rc_plan, "R_c_err_plan": 0.05 * rc_plan}
    shifts = analysis.exponent_shift([check(0.07, 0.10), check(0.14, 0.10), check(0.07, 0.15)])
    assert len(shifts) == 1                          # ε = 0.15 has one thickness only
    s = shifts[0]
    assert s["p_plan_two_point"] == pytest.approx(1 / 3) and s["p_check_two_point"] == pytest.approx(0.5)
    assert s["shift"] == pytest.approx(1 / 6)
    assert s["p_check_err"] == pytest.approx(math.hypot(0.05, 0.05) / math.log(2.0))
    # the shell's checks are its plan's thickest and thinnest sheets at the hysteresis ε, on mesh 1.0
    assert {c.scenes[0].h for c, _ in plans.SHELL_CHECKS} == {min(plans.SHELL.h_values), max(plans.SHELL.h_values)}
    assert all(c.model == "shell" and c.settings["mesh_size"] == 1.0 for c, _ in plans.SHELL_CHECKS)


def test_a_part_not_solved_is_carried_from_the_earlier_report_marked_as_such(tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    assert cli.main(["--quick", "--analyse-only", "--fem-fine", "--out", str(first)]) == 0
    old = (first / "report.md").read_text()
    head = "## The same analysis on the FEM, the refined mesh"
    assert old.count(head) == 1
    # this run does not solve the refined FEM plan: its section comes from the first report
    assert cli.main(["--quick", "--analyse-only", "--out", str(second), "--carry", str(first / "report.md")]) == 0
    text = (second / "report.md").read_text()
    assert text.count(head) == 1
    section = text[text.index(head):].split("\n## ")[0]
    assert "Carried unchanged from the earlier report" in section and "--fem-fine solves them again" in section
    assert old[old.index(head):].split("\n## ")[0].split("\n", 1)[1].strip() in section
    # in its part's place: before the timing, and the timing says what was carried
    assert text.index(head) < text.index("## Timing")
    assert '"carried_from_an_earlier_report": [\n  "fem_fine"\n ]' in text
    # a run that solves the part writes its own section, nothing carried
    assert cli.main(["--quick", "--analyse-only", "--fem-fine", "--out", str(second),
                     "--carry", str(first / "report.md")]) == 0
    text = (second / "report.md").read_text()
    assert text.count(head) == 1 and "Carried unchanged" not in text


def test_carry_refuses_what_is_not_a_report_before_solving(tmp_path, capsys):
    other = tmp_path / "notes.md"
    other.write_text("# notes\n")
    for bad in (tmp_path / "missing.md", other):
        assert cli.main(["--quick", "--out", str(tmp_path / "out"), "--carry", str(bad)]) == 2
        err = capsys.readouterr().err
        assert f"--carry {bad}" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_one_scene_in_two_states_is_listed_and_one_state_is_not():
    """A scene solved on two chains is one state when the energies agree to the
    certificate (1e-10) and two when they do not; the table lists only the latter,
    with the spread of E and F."""
    from comparisons.paper.analysis import repeated_scenes
    from comparisons.paper.report import _repeated_section
    base = {"h": 0.102, "R": 38.0, "Rp": 60.0, "eps": 0.25, "converged": True, "lobes": 1}
    rows = [dict(base, key="a", chain="R", branch="up", E=1.762702e-2, F=2.90367e-3),
            dict(base, key="b", chain="Rp", branch="up", E=1.771369e-2, F=2.93541e-3),
            dict(base, eps=0.10, key="c", chain="R", branch="up", E=4.0988140e-3, F=1.62137e-3),
            dict(base, eps=0.10, key="d", chain="Rp", branch="up", E=4.0988140e-3 * (1 + 1e-11), F=1.62137e-3),
            dict(base, eps=0.15, key="e", chain="R", branch="up", E=7.75e-3, F=2.2e-3)]
    rep = repeated_scenes(rows)
    assert rep["n_repeated"] == 2 and rep["n_differ"] == 1
    d = rep["differ"][0]
    assert d["eps"] == 0.25 and [s["chain"] for s in d["solves"]] == ["R", "Rp"]
    assert d["E_spread"] == pytest.approx(1.771369e-2 / 1.762702e-2 - 1) and d["F_spread"] > 0.01
    text = "\n".join(_repeated_section(rep))
    assert "One scene, two states" in text and "0.492 %" in text and "1.09 %" in text
    assert _repeated_section(repeated_scenes(rows[2:])) == []
