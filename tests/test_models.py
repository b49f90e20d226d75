"""One registry of models: every job solves through it, so a new model is one
registration (here a toy model in this file alone: the lattice solved on its mirror half
sheet, under its own name)."""

import math

import pytest

from comparisons import models
from comparisons.opening_angle import run
from comparisons.sweep import Chain, Store, run_chain
from lattice.scene import PRESETS
from lattice.solve import solve as lattice_solve

SMALL = PRESETS["small"]


def toy_solve(scene, **kw):
    kw.pop("half", None)
    return lattice_solve(scene, half=True, **kw)


@pytest.fixture
def toy():
    m = models.register(models.Model("toy", toy_solve, "toy (lattice, half sheet)", continue_from="start"))
    yield m
    models.unregister("toy")


def test_a_registered_model_runs_through_the_main_job_and_the_sweep(toy, tmp_path):
    rep = run(SMALL, ["toy"])
    m = rep["models"]["toy"]
    assert "error" not in m, m
    ref = run(SMALL, ["lattice"])["models"]["lattice"]
    # the same physics as the lattice (the half sheet holds this mirror-symmetric state)
    assert m["converged"] and m["tip_force"] == pytest.approx(ref["tip_force"], rel=1e-4)
    assert m["lifted_arcs"] == ref["lifted_arcs"] == 1
    assert math.isfinite(m["opening_angle_deg"])
    assert math.isfinite(m["sigma_rr_exponent"])          # its stress measured like the lattice's
    # a sweep chain of the toy continues from its stored state like the lattice's
    ch = Chain("toy-eps", (SMALL.replace(eps=0.10), SMALL.replace(eps=0.12)), model="toy")
    recs = run_chain(ch, tmp_path)
    assert [r["status"] for r in recs] == ["computed", "computed"]
    store = Store(tmp_path)
    assert all(store.load(k).converged and store.load(k).model == "toy" for k in ch.keys())


def test_the_registry_refuses_what_a_model_cannot_do():
    with pytest.raises(ValueError, match="unknown model 'tyo'; choose from lattice, fem"):
        models.get("tyo")
    with pytest.raises(ValueError, match="cannot continue from a stored equilibrium"):
        models.solve_model(SMALL, "fem", from_state=object())
    with pytest.raises(ValueError, match="already registered"):
        models.register(models.Model("lattice", toy_solve, "again"))
    with pytest.raises(ValueError, match="unknown model"):
        Chain("x", (SMALL,), model="tyo")


# ------------------------------------------------------------------ auto: no more model than a scene needs
def test_auto_takes_the_plate_where_fvk_holds_and_the_shell_beyond():
    name, why = models.choose_fem(SMALL.replace(eps=models.FVK_MAX_EPS))
    assert name == "fem" and f"{models.FVK_MAX_EPS:g}" in why
    name, why = models.choose_fem(SMALL.replace(eps=models.FVK_MAX_EPS + 0.01))
    assert name == "shell" and "2 %" in why
    assert models.choose_fem(PRESETS["canonical"])[0] == "shell"            # ε = 0.15
    with pytest.raises(ValueError, match="force control .* name it"):
        models.choose_fem(SMALL.replace(eps=None, F=0.01))
    assert models.resolve("lattice", SMALL) == ("lattice", None)
    with pytest.raises(ValueError, match="unknown model 'fvk'"):
        models.resolve("fvk", SMALL)


def test_the_main_job_solves_the_lattice_and_the_fem_the_scene_needs_once_each():
    from comparisons.opening_angle import available_models, resolve_models
    assert available_models() == ["lattice", "auto"]
    got = resolve_models(["lattice", "auto", "shell"], PRESETS["canonical"])
    assert [n for n, _ in got] == ["lattice", "shell"]
    assert got[1][1].startswith("auto: ε = 0.15 > 0.09")       # the rule's reason is kept
    assert [n for n, _ in resolve_models(["auto", "fem"], SMALL.replace(eps=0.05))] == ["fem"]
    with pytest.raises(ValueError, match=r"unknown model\(s\) \['fvk'\] in --models; choose from .*auto"):
        resolve_models(["fvk"], SMALL)


def test_the_auto_threshold_is_the_stability_map_s_measured_crossing():
    """FVK_MAX_EPS is the committed stability map's ε where F_FvK/F_shell − 1 crosses 2 %
    (measured 0.0949 on the small preset, mesh 1.5), rounded down to two decimals."""
    import json
    from pathlib import Path
    rep = json.loads((Path(models.__file__).parent / "figures" / "stability" / "stability.json").read_text())["fvk"]
    crossing = rep["threshold"]["eps_fvk_vs_shell_force_2pct"]
    assert math.floor(100 * crossing) / 100 == pytest.approx(models.FVK_MAX_EPS)
    below = [r for r in rep["rows"] if r.get("shell_same_state") and r["eps"] <= models.FVK_MAX_EPS]
    assert below and all(abs(r["fvk_vs_shell_F"]) <= 0.02 for r in below)


def _failing_solve(scene, **kw):
    raise RuntimeError("a model that fails on purpose")


def test_models_solved_at_once_give_the_same_report_and_a_failure_is_reported():
    """The main job's ``jobs``: the models in separate processes give the report of one
    after the other, number for number (processes started after this one has solved:
    no deadlock); a model that raises is reported in its entry, the others still
    measured."""
    models.register(models.Model("broken", _failing_solve, "a model that raises"))
    try:
        one = run(SMALL, ["lattice", "fem", "broken"], jobs=1)["models"]
    finally:
        models.unregister("broken")
    two = run(SMALL, ["lattice", "fem"], jobs=2)["models"]
    for name in ("lattice", "fem"):
        assert one[name]["converged"] and two[name]["converged"]
        assert two[name]["tip_force"] == one[name]["tip_force"]
        assert two[name]["opening_angle_deg"] == one[name]["opening_angle_deg"]
    assert one["broken"]["error"] == "RuntimeError: a model that fails on purpose"
    assert not one["broken"]["converged"]
    with pytest.raises(ValueError, match="jobs must be >= 1, got 0"):
        run(SMALL, ["lattice"], jobs=0)
