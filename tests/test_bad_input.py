"""Bad input is refused at the edge, before any work, with a message that names the
option and the value (the solvers' and the scene's checks; the command lines turn these
into exit status 2)."""

import math

import numpy as np
import pytest

from lattice.minimize import Criterion
from lattice.scene import PRESETS, OptionError, Scene, SceneError

SMALL = PRESETS["small"]


@pytest.mark.parametrize("kw, words", [
    (dict(Rp=12.7, R=9.9), "Rp=12 or Rp=13"),        # the lattice builds whole spacings only
    (dict(Rp=12.6, R=9.9), "whole number of lattice spacings"),
    (dict(Rp=20.51, R=13.0), "Rp=20 or Rp=21"),
    (dict(Rp=10.0, R=7.0, a=0.3), "whole number"),
    (dict(eps=0.0), "eps must lie in \\(0, 0.5\\)"),
    (dict(eps=None, F=0.0), "F is a downward force and must be > 0"),
])
def test_scenes_that_cannot_be_built_or_loaded(kw, words):
    with pytest.raises(SceneError, match=words):
        SMALL.replace(**kw) if "a" not in kw else Scene(**{**SMALL.to_dict(), **kw})


def test_a_whole_number_of_spacings_is_accepted_in_any_unit():
    assert Scene(Rp=10.0, R=7.0, a=0.5).Rp == 10.0


@pytest.mark.parametrize("kw, words", [
    (dict(tol=0.0), "tol must be > 0, got 0.0"),
    (dict(tol=-1.0), "tol must be > 0"),
    (dict(tol=math.nan), "tol must be a finite number"),
    (dict(gap_rtol=-1.0), "gap_rtol must be > 0"),
])
def test_criterion_options(kw, words):
    with pytest.raises(OptionError, match=words):
        Criterion(**kw)


@pytest.mark.parametrize("kw, words", [
    (dict(d_eps=0.0), "d_eps must be > 0, got 0.0"),         # hung at eps = 0 before
    (dict(d_eps=-0.05), "d_eps must be > 0"),                  # pushed the tip upwards before
    (dict(max_time=-5.0), "max_time must be > 0"),
    (dict(seed=-1.0), "seed must be >= 0"),
    (dict(method="newtn"), "method must be one of"),
    (dict(balance_rtol=math.nan), "balance_rtol must be a finite number"),
    (dict(balance_rtol=0.0), "balance_rtol must be > 0"),
])
def test_lattice_solver_options_refused_before_any_work(kw, words):
    from lattice.solve import solve
    with pytest.raises(OptionError, match=words):
        solve(SMALL, **kw)


@pytest.mark.parametrize("kw, words", [
    (dict(mesh_size=0.0), "mesh_size must be > 0"),
    (dict(d_eps=-0.01), "d_eps must be > 0"),
    (dict(max_time=-1.0), "max_time must be > 0"),
    (dict(tip_size=math.nan), "tip_size must be a finite number"),
    (dict(start="flatt"), "start must be"),
])
def test_fem_solver_options_refused_before_meshing(kw, words):
    from dcone_fem.solve import solve
    with pytest.raises(OptionError, match=words):
        solve(SMALL, **kw)


@pytest.mark.slow
def test_fem_soft_rim_gives_way_like_the_lattice(tmp_path):
    """Cp = 1e-7 cannot hold the small sheet: the FEM says so (pierced, not certified, its
    files written with the flag) instead of raising out of Newton (200 s on 2 cores)."""
    import json

    from dcone_fem.__main__ import main
    rc = main(["--preset", "small", "--Cp", "1e-7", "--out", str(tmp_path), "-q", "--json"])
    meta = json.loads((tmp_path / "fem.json").read_text())
    assert rc == 1 and meta["pierced"] and not meta["converged"]
    assert any("the rim gave way" in w for w in meta["warnings"])


@pytest.mark.parametrize("content, words", [
    ("R = 30.0\n[scene]\nRp = 60.0\n", "both a \\[scene\\] table and top-level keys \\['R'\\]"),
    ("scene = 3\n", "must be a \\[scene\\] table"),
    (b"\x89PNG\r\n\x1a\n\x00\xff\xfe", "not text"),
    ("Rp = = 3", "not valid TOML"),
])
def test_scene_files_that_cannot_be_read_as_one_scene(tmp_path, content, words):
    f = tmp_path / "scene.toml"
    f.write_bytes(content if isinstance(content, bytes) else content.encode())
    with pytest.raises(SceneError, match=words):
        Scene.load(f)


def test_a_directory_is_not_a_scene_file(tmp_path):
    with pytest.raises(SceneError, match="is a directory"):
        Scene.load(tmp_path)


@pytest.mark.parametrize("workers", [0, -1, 1.5])
def test_a_sweep_needs_at_least_one_worker(tmp_path, workers):
    from comparisons.sweep import Chain, run_sweep
    with pytest.raises(ValueError, match="--workers must be a whole number >= 1"):
        run_sweep([Chain("c", (SMALL,))], tmp_path, n_workers=workers)


@pytest.fixture(scope="module")
def saved_small(tmp_path_factory):
    from lattice.solve import solve
    d = tmp_path_factory.mktemp("save")
    r = solve(SMALL.replace(eps=0.10))
    r.save(d)
    return d, r


def _copy(src, dst):
    import shutil
    shutil.copytree(src, dst)
    return dst


@pytest.mark.parametrize("damage, words", [
    (lambda d: (d / "lattice.npz").write_bytes((d / "lattice.npz").read_bytes()[:200]), "lattice.npz is damaged"),
    (lambda d: (d / "lattice.json").write_text("{garbage"), "lattice.json is damaged"),
    (lambda d: (d / "lattice.npz").unlink(), "lattice.npz is missing"),
    (lambda d: np.savez_compressed(d / "lattice.npz", **{**dict(np.load(d / "lattice.npz")),
                                                        "positions": np.load(d / "lattice.npz")["positions"] + 1e-3}),
     "does not match the digest"),
])
def test_a_damaged_save_is_named_and_refused(saved_small, tmp_path, damage, words, capsys):
    from lattice.__main__ import main
    from lattice.files import SaveError
    from lattice.result import load_state
    d = _copy(saved_small[0], tmp_path / "s")
    damage(d)
    with pytest.raises(SaveError, match=words):
        load_state(d)
    # on the command line: exit 2, the message, no traceback
    assert main(["--preset", "small", "--start", str(d), "-q"]) == 2
    err = capsys.readouterr().err
    assert words.split()[0] in err and "Traceback" not in err


def test_a_save_of_another_sheet_or_not_converged_is_refused_unless_forced(saved_small, tmp_path):
    import json

    from lattice.files import SaveError
    from lattice.result import load_state
    from lattice.solve import solve
    d, _ = saved_small
    with pytest.raises(OptionError, match="it is a save of another sheet"):
        solve(SMALL.replace(Rp=21.0, R=13.0), start=load_state(d))
    d2 = _copy(d, tmp_path / "nc")
    meta = json.loads((d2 / "lattice.json").read_text())
    meta["converged"] = False
    (d2 / "lattice.json").write_text(json.dumps(meta))
    with pytest.raises(SaveError, match="not converged.*--force"):
        load_state(d2)
    assert load_state(d2, force=True).lobes == 1


def test_a_damaged_stored_equilibrium_is_named_moved_aside_and_recomputed(tmp_path, caplog):
    import logging

    from comparisons.sweep import Chain, Store, run_chain
    caplog.set_level(logging.WARNING)
    ch = Chain("one", (SMALL.replace(eps=0.10),))
    assert [r["status"] for r in run_chain(ch, tmp_path)] == ["computed"]
    key = ch.keys()[0]
    store = Store(tmp_path)
    # a damaged positions array under an intact file: caught by the digest, not later
    with np.load(store.path(key)) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["positions"] = arrays["positions"] * 1.001
    np.savez_compressed(store.path(key), **arrays)
    assert not Store(tmp_path).has(key)
    assert "does not match its digest" in caplog.text and key in caplog.text
    assert (tmp_path / "damaged" / f"{key}.npz").exists()
    # a truncated file: the same, and the chain recomputes it
    assert [r["status"] for r in run_chain(ch, tmp_path)] == ["computed"]
    store.path(key).write_bytes(store.path(key).read_bytes()[:100])
    assert [r["status"] for r in run_chain(ch, tmp_path)] == ["computed"]
    assert Store(tmp_path).load(key).converged


def test_written_files_are_readable_by_others_like_any_file(tmp_path):
    import os
    import stat

    from lattice.files import atomic_write
    p = tmp_path / "x.json"
    atomic_write(p, lambda t: open(t, "w").write("{}"))
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]     # no temporary left


def test_a_scene_too_large_for_the_machine_is_refused_before_building(monkeypatch):
    from dcone_fem.solve import solve as fem_solve
    from lattice import resources
    from lattice.solve import solve
    big = Scene(Rp=5000.0, R=3000.0, J=0.0013, eps=0.15)
    with pytest.raises(OptionError, match=r"about 75,015,001 nodes needs an estimated .* GB"):
        solve(big)
    with pytest.raises(OptionError, match="the FEM mesh of Rp = 5000, mesh size 0.01"):
        fem_solve(big, mesh_size=0.01)
    # the estimate follows the measured per-node cost; allow_large passes the check
    assert resources.lattice_nodes(60.0, 1.0) == 10981
    monkeypatch.setattr(resources, "available_bytes", lambda: 1e8)
    with pytest.raises(OptionError, match="more than the 0.1 GB"):
        resources.check_size(1261, "the small lattice")
    assert resources.check_size(1261, "the small lattice", allow_large=True) == pytest.approx(250e6 + 50e3 * 1261)


@pytest.mark.parametrize("plan, words", [
    ({"chains": []}, 'needs a non-empty list "chains"'),
    ({"chain": [{}]}, 'needs a non-empty list "chains"'),
    ({"chains": [{"name": "a"}]}, "chain 0 lacks or mistypes 'scenes'"),
    ({"chains": [{"name": "a", "model": "lattise", "scenes": [{"Rp": 20.0, "R": 13.0}]}]}, "unknown model 'lattise'"),
    ({"chains": [{"name": "a", "settings": {"methd": "cg"}, "scenes": [{"Rp": 20.0, "R": 13.0}]}]},
     r"unknown setting\(s\) \['methd'\] for model 'lattice'"),
    ({"chains": [{"name": "a", "scenes": [{"Rp": 20.0, "R": 13.0}]},
                 {"name": "a", "scenes": [{"Rp": 20.0, "R": 13.0}]}]}, r"repeated: \['a'\]"),
])
def test_a_malformed_sweep_plan_is_refused_before_any_solve(tmp_path, plan, words):
    import json

    from comparisons.sweep import load_sweep
    f = tmp_path / "plan.json"
    f.write_text(json.dumps(plan))
    with pytest.raises(ValueError, match=words):
        load_sweep(f)


def test_fem_settings_are_checked_against_its_solver_too():
    from comparisons.sweep import Chain
    with pytest.raises(ValueError, match=r"unknown setting\(s\) \['mesh_siz'\] for model 'fem'"):
        Chain("f", (SMALL,), model="fem", settings={"mesh_siz": 1.0})
    assert Chain("f", (SMALL,), model="fem", settings={"mesh_size": 1.0}).settings == {"mesh_size": 1.0}
