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


# ---------------------------------------------------------------- temporary files
def _age(path, seconds):
    import os
    import time
    t = time.time() - seconds
    os.utime(path, (t, t))


def test_a_failed_write_leaves_no_temporary_and_the_old_file_whole(tmp_path):
    from lattice.files import atomic_write
    p = tmp_path / "x.json"
    p.write_text("old")

    def half_written(t):
        open(t, "w").write("{half")
        raise OSError("disk full")
    with pytest.raises(OSError, match="disk full"):
        atomic_write(p, half_written)
    with pytest.raises(KeyboardInterrupt):
        atomic_write(p, lambda t: (_ for _ in ()).throw(KeyboardInterrupt()), suffix=".npz")
    assert p.read_text() == "old" and [q.name for q in tmp_path.iterdir()] == ["x.json"]


def test_stale_temporaries_of_a_killed_writer_are_removed_young_ones_kept(saved_small, tmp_path):
    """Result folders (the next save into them) and the sweep store (when opened)."""
    from comparisons.sweep import Store
    d = _copy(saved_small[0], tmp_path / "out")
    old, young = d / ".lattice.k1ll3d.npz", d / ".lattice.wr1t1ng.npz"
    for q in (old, young):
        q.write_bytes(b"")
    _age(old, 2 * 3600)
    saved_small[1].save(d)
    assert not old.exists() and young.exists()
    store = tmp_path / "store"
    store.mkdir()
    old, young, other = store / ".abc.x1.npz", store / ".abc.x2.npz", store / "abc.lock"
    for q in (old, young, other):
        q.write_bytes(b"")
    _age(old, 2 * 3600)
    _age(other, 2 * 3600)
    Store(store)
    assert not old.exists() and young.exists() and other.exists()    # a lock has its own rule


def test_the_mesh_cache_keeps_no_temporary_of_a_failed_or_killed_mesher(tmp_path):
    from dcone_fem.mesh import MeshError, _cached

    def gmsh_fails(tmp):
        raise RuntimeError("gmsh: out of memory")
    with pytest.raises(RuntimeError, match="out of memory"):
        _cached("a.msh", gmsh_fails, tmp_path)
    with pytest.raises(MeshError, match="the mesher wrote nothing for b.msh"):
        _cached("b.msh", lambda tmp: None, tmp_path)          # an empty file is not cached
    assert list(tmp_path.iterdir()) == []
    killed, running = tmp_path / ".tmp.k1ll3d.msh", tmp_path / ".tmp.runn1ng.msh"
    killed.write_bytes(b"")
    running.write_bytes(b"")
    _age(killed, 2 * 3600)
    path = _cached("c.msh", lambda tmp: open(tmp, "w").write("$MeshFormat"), tmp_path)
    assert path.read_text() == "$MeshFormat"
    assert sorted(q.name for q in tmp_path.iterdir()) == [".tmp.runn1ng.msh", "c.msh"]


def test_an_empty_store_file_is_named_and_moved_aside(tmp_path, caplog):
    import logging

    from comparisons.sweep import Store
    caplog.set_level(logging.WARNING)
    (tmp_path / "k0.npz").write_bytes(b"")
    assert not Store(tmp_path).has("k0")
    assert "k0.npz is damaged" in caplog.text and (tmp_path / "damaged" / "k0.npz").exists()


# ---------------------------------------------------------------- bad input vs bugs
def test_only_the_projects_bad_input_is_exit_2_a_bug_keeps_its_traceback(capsys):
    from lattice.cli import run_main
    from lattice.files import SaveError

    def raises(e):
        def body(_):
            raise e
        return body
    for e in (OptionError("--x must be > 0, got -1"), SceneError("R must be positive"),
              SaveError("d/lattice.npz is damaged"), FileNotFoundError(2, "No such file", "f.toml")):
        assert run_main(raises(e), None) == 2
        err = capsys.readouterr().err
        assert err.startswith("error: ") and "Traceback" not in err
    with pytest.raises(ValueError, match="operands could not be broadcast"):
        run_main(raises(ValueError("operands could not be broadcast")), None)
    with pytest.raises(KeyError):
        run_main(raises(KeyError("x")), None)
    # a project error class of a module loaded while the body ran (the FEM's mesh)
    from dcone_fem.mesh import MeshError
    assert run_main(raises(MeshError("mesh m.msh has a sliver")), None) == 2


@pytest.mark.parametrize("module, argv, words", [
    ("lattice.__main__", ["--preset", "small", "--half", "--buckle-azimuth", "1"], "--half solves the mirror half"),
    ("dcone_fem.__main__", ["--preset", "small", "--half", "--buckle-azimuth", "1"], "half=True needs the buckle"),
    ("dcone_fem.__main__", ["--preset", "small", "--mesh-size", "1000"], "mesh_size 1000 is too large"),
    ("comparisons.crossmodel", ["--preset", "small", "--element", "morly"], "unknown element 'morly'"),
    ("comparisons.crossmodel", ["--preset", "small", "--half", "--buckle-azimuth", "0.3"],
     "half=True solves the mirror half y >= 0"),
    ("comparisons.speed_accuracy", ["--quick", "--fem-meshes", "1,abc"], "--fem-meshes must be comma-separated"),
    ("comparisons.speed_accuracy", ["--quick", "--scales", "0"], "--scales must be comma-separated positive"),
    ("comparisons.speed_accuracy", ["--quick", "--models", "lattise"], "unknown model(s) ['lattise'] in --models"),
    ("comparisons.opening_angle", ["--preset", "small", "--plot-eps-series", "--plot", "p", "--F", "0.01"],
     "needs a scene under displacement control"),
    ("comparisons.opening_angle", ["--preset", "small", "--F", "0.01"], "auto chooses the FEM by ε"),
    ("comparisons.paper.cli", ["--quick", "--plan", "shell", "--out", "o"], "--quick is --plan quick, not --plan shell"),
    ("comparisons.crossmodel", ["--preset", "small", "--F", "0.01"], "auto chooses the FEM by ε"),
    ("comparisons.sweep", ["PLAN", "--store", "S", "--workers", "0"], "--workers must be a whole number"),
])
def test_option_errors_reach_the_command_line_as_exit_2_before_any_work(module, argv, words, tmp_path,
                                                                         monkeypatch, capsys):
    """Each was a plain ValueError before (exit 2 only because every ValueError was)."""
    import importlib
    import json
    import time
    monkeypatch.chdir(tmp_path)
    (tmp_path / "PLAN").write_text(json.dumps({"chains": [{"name": "a", "scenes": [SMALL.to_dict()]}]}))
    t0 = time.perf_counter()
    assert importlib.import_module(module).main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err
    assert time.perf_counter() - t0 < 20          # refused before solving (a cold FEM import included)


def test_a_mesh_size_the_mesher_would_clip_is_refused_in_the_spec():
    from dcone_fem.mesh import MeshError, spec_for_scene
    with pytest.raises(MeshError, match=r"mesh_size 1000 is too large .* R/6 = 2.167 .* use mesh_size <= 2.167"):
        spec_for_scene(SMALL, 1000.0)
    assert spec_for_scene(SMALL, 2.0).h_rim == 2.0          # the quick ladder's coarsest is kept


# ---------------------------------------------------------------- FEM restarts
def _fem_save(d, scene=SMALL, **meta):
    """A saved FEM result as the restart reads it (fem.json, fem.npz with its digest)."""
    import json

    from lattice.files import arrays_digest
    d.mkdir()
    X = np.zeros((3, 3))
    arrays = {"positions": X, "reference": X, "triangles": np.array([[0, 1, 2]]), "dofs": np.zeros(5)}
    m = {"scene": scene.to_dict(), "converged": True, "pierced": False, "mesh_size": 1.4,
         "element": "morley", "half": True, "message": "certified equilibrium", **meta}
    for k in m.pop("_drop", ()):          # arrays and metadata a save lacks
        arrays.pop(k, None)
        m.pop(k, None)
    m["arrays_sha256"] = arrays_digest(arrays)
    np.savez_compressed(d / "fem.npz", **arrays)
    (d / "fem.json").write_text(json.dumps(m))
    return d


@pytest.mark.parametrize("meta, argv, words", [
    ({}, ["--eps", "0.10"], "is of another scene (eps 0.15 there, 0.1 here)"),
    ({"converged": False}, [], "is not converged"),
    ({"pierced": True}, [], "is pierced"),
    ({"_drop": ("dofs",)}, [], "holds no dofs to restart from"),
    ({"_drop": ("mesh_size",)}, [], "fem.json lacks 'mesh_size'"),
])
def test_a_fem_restart_from_an_unusable_save_is_refused_before_meshing(tmp_path, monkeypatch, capsys,
                                                                        meta, argv, words):
    import dcone_fem.__main__ as fem_cli

    def no_solve(*a, **k):
        raise AssertionError("nothing may be solved")
    monkeypatch.setattr(fem_cli, "solve", no_solve)
    d = _fem_save(tmp_path / "s", **meta)
    assert fem_cli.main(["--preset", "small", "--from", str(d), "-q", *argv]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


def test_a_damaged_fem_save_is_named_on_the_command_line(tmp_path, capsys):
    from dcone_fem.__main__ import main
    d = _fem_save(tmp_path / "s")
    (d / "fem.npz").write_bytes((d / "fem.npz").read_bytes()[:50])
    assert main(["--preset", "small", "--from", str(d), "-q"]) == 2
    err = capsys.readouterr().err
    assert "fem.npz is damaged" in err and "Traceback" not in err


def test_a_pierced_lattice_save_is_refused_unless_forced(saved_small, tmp_path):
    import json

    from lattice.files import SaveError
    from lattice.result import load_state
    d = _copy(saved_small[0], tmp_path / "p")
    meta = json.loads((d / "lattice.json").read_text())
    meta["pierced"] = True
    (d / "lattice.json").write_text(json.dumps(meta))
    with pytest.raises(SaveError, match="is pierced .*--force"):
        load_state(d)
    assert load_state(d, force=True).lobes == saved_small[1].lobes


@pytest.mark.parametrize("kw", [dict(d_eps=0.0), dict(d_eps=-0.05)])
def test_the_continuation_step_is_checked_under_force_control_too(kw):
    from lattice.solve import solve
    with pytest.raises(OptionError, match="d_eps must be > 0"):
        solve(SMALL.replace(F=0.01), **kw)


def test_a_rim_that_gives_way_in_a_sweep_is_stored_as_failed_and_a_rerun_goes_on(tmp_path, monkeypatch):
    """The sweep's side of the soft-rim row (the FEM's own is the slow test above): a pierced,
    not converged FEM result is stored as failed, and a rerun reports it without solving."""
    import types

    from comparisons import sweep as sw
    calls = []

    def gives_way(model, scene, start, settings):
        calls.append(model)
        X = np.zeros((3, 3))
        return types.SimpleNamespace(scene=scene, positions=X, reference=X, triangles=np.array([[0, 1, 2]]),
                                     rim_force=X, tip_force=0.0, converged=False, pierced=True,
                                     message="the rim gave way at load fraction 0.33", eps=scene.eps,
                                     lobes=0, fields={}, warnings=["the rim gave way"])
    monkeypatch.setattr(sw, "_solve", gives_way)
    ch = sw.Chain("soft", (SMALL.replace(Cp=1e-7),), model="fem")
    assert [r["status"] for r in sw.run_chain(ch, tmp_path)] == ["failed"]
    assert [r["status"] for r in sw.run_chain(ch, tmp_path)] == ["stored"] and calls == ["fem"]
    assert sw.Store(tmp_path).meta(ch.keys()[0])["message"].startswith("the rim gave way")


def test_the_report_from_a_store_names_a_damaged_file_and_goes_on(tmp_path, caplog, capsys):
    """``comparisons.paper --analyse-only`` with a garbage file among the stored states."""
    import logging

    from comparisons.paper import cli, plans
    caplog.set_level(logging.WARNING)
    key = plans.all_chains(plans.plan_chains(plans.QUICK))[0].keys()[0]
    (tmp_path / "store").mkdir()
    (tmp_path / "store" / f"{key}.npz").write_bytes(b"PK\x03\x04 not a zip")
    assert cli.main(["--quick", "--analyse-only", "--out", str(tmp_path)]) == 0
    assert f"{key}.npz is damaged" in caplog.text and "Traceback" not in capsys.readouterr().err
    assert (tmp_path / "store" / "damaged" / f"{key}.npz").exists()


@pytest.mark.parametrize("module, argv, words", [
    ("lattice.bench", ["--methods", "newton,foo"], ["--methods", "'foo'"]),
    ("lattice.bench", ["--cap", "-1"], ["cap", "-1"]),
    ("lattice.bench", ["--tol", "nan"], ["tol", "nan"]),
    ("comparisons.plots.paraview", ["/no/such/folder"], ["vtk_dir", "/no/such/folder"]),
])
def test_the_benchmark_and_paraview_entry_points_refuse_bad_input_before_any_work(module, argv, words, capsys):
    import importlib
    assert importlib.import_module(module).main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and "Traceback" not in err
    assert all(w in err for w in words), err
    assert "full path" not in err               # refused before the first solve started


@pytest.mark.parametrize("module, argv", [
    ("lattice", ["--preset", "small", "-q"]),
    ("dcone_fem", ["--preset", "small", "-q"]),
    ("comparisons.opening_angle", ["--preset", "small"]),
    ("lattice.calibrate", []),
    ("dcone_fem.verify", ["--only", "plate"]),
    ("lattice.bench", ["--methods", "newton"]),
    ("comparisons.paper.cli", ["--quick", "--out", "OUT"]),
])
@pytest.mark.parametrize("variable, value", [("DCONE_SPARSE", "umfpack"), ("DCONE_BLAS_THREADS", "two"),
                                             ("DCONE_ASSEMBLY_THREADS", "4")])
def test_a_bad_solver_environment_is_refused_by_name_before_any_work(module, argv, variable, value,
                                                                      monkeypatch, capsys, tmp_path):
    """DCONE_SPARSE (the factorisation), DCONE_BLAS_THREADS (its threads) and
    DCONE_ASSEMBLY_THREADS (the Hessian assembly's) are checked when a command starts:
    exit 2, the variable and its value named, no traceback, and no output folder made."""
    import importlib
    from lattice import linsolve
    if variable != "DCONE_BLAS_THREADS":
        monkeypatch.setenv(variable, value)
    else:                                   # read when linsolve is imported: as it was then
        monkeypatch.setattr(linsolve, "_BAD_BLAS_THREADS", value)
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    main = importlib.import_module(module if "." in module else module + ".__main__").main
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"{variable}={value!r}" in err and "Traceback" not in err, err
    assert not (tmp_path / "out").exists()


def test_a_bad_thread_count_in_the_environment_does_not_break_the_import(tmp_path):
    """DCONE_BLAS_THREADS is read when lattice.linsolve is imported: a bad value there
    is a message at the command's start, not a traceback at the import."""
    import os
    import subprocess
    import sys
    env = {**os.environ, "DCONE_BLAS_THREADS": "-3"}
    p = subprocess.run([sys.executable, "-m", "lattice", "--preset", "small", "-q"], env=env,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "DCONE_BLAS_THREADS='-3'" in p.stderr and "Traceback" not in p.stderr
