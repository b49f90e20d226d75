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
