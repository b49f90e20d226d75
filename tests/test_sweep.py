"""Sweep runner: keys, atomic store, resume after an interruption, a rerun computes nothing.

Tiny lattice scenes (Rp = 8, 217 nodes, well under a second each) keep this fast; the
physics asserted is that a chain resumed from its stored equilibria ends in the same
equilibria as one run without interruption (continuation from a file loses nothing).
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from comparisons.measures.surface import Surface

from comparisons import sweep as sw
from comparisons.sweep import Chain, Store, chain_keys, continuation_chain, run_chain, run_sweep
from lattice.scene import Scene

TINY = Scene(Rp=8.0, R=5.0, J=0.003, eps=0.10)


def tiny_chain(name="h", values=(0.155, 0.145), hysteresis=True):
    # small steps: each continued solve is a few Newton iterations with no saddle escape,
    # so the resumed chain must reproduce the uninterrupted one to the solver's tolerance
    return continuation_chain(TINY, "h", values, name=name, hysteresis=hysteresis)


def test_keys_follow_content_settings_and_path():
    c = tiny_chain()
    assert [s.h for s in c.scenes] == pytest.approx([0.155, 0.145, 0.155])
    k = chain_keys(c)
    assert k == chain_keys(tiny_chain())                       # deterministic
    assert len(set(k)) == 3                                    # up and down 0.155 differ: path
    assert sw.scene_key(c.scenes[0]) == k[0]
    assert sw.scene_key(c.scenes[0], settings={"method": "lbfgs"}) != k[0]
    assert sw.scene_key(c.scenes[0], model="fem") != k[0]
    assert sw.scene_key(c.scenes[0].replace(eps=0.11)) != k[0]
    with pytest.raises(ValueError, match="one sheet"):
        Chain("bad", (TINY, TINY.replace(Rp=9.0)))
    with pytest.raises(ValueError, match="unknown model"):
        Chain("bad", (TINY,), model="spring")


def test_store_round_trip_and_continuation_from_file(tmp_path):
    from lattice.solve import solve
    r = solve(TINY)
    store = Store(tmp_path)
    store.save("k0", r, "lattice")
    back = store.load("k0")
    np.testing.assert_array_equal(back.positions, r.positions)
    np.testing.assert_array_equal(back.triangles, r.triangles)
    assert back.tip_force == r.tip_force and back.converged and back.lobes == r.lobes
    assert set(back.fields) == set(r.fields)
    surf = Surface.from_result(back)
    assert back.model == "lattice" and sw.stored_record(back)["key"] == "k0"
    assert surf.model == "lattice" and surf.tip_force == r.tip_force
    nxt = TINY.replace(h=0.145)
    a, b = solve(nxt, start=r), solve(nxt, start=back)
    assert a.converged and b.converged
    # both are equilibria to the solver criterion (forces <= 1e-8): positions agree to far below a
    np.testing.assert_allclose(b.positions, a.positions, atol=1e-7)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]   # no temp files left


def test_has_then_load_reads_the_file_once_unless_it_changed(tmp_path, monkeypatch):
    from lattice.solve import solve
    r = solve(TINY)
    store = Store(tmp_path)
    store.save("k0", r, "lattice")
    reads = []
    real = np.load
    monkeypatch.setattr(sw.np, "load", lambda *a, **k: reads.append(a[0]) or real(*a, **k))
    fresh = Store(tmp_path)
    assert fresh.has("k0") and len(reads) == 1
    back = fresh.load("k0")
    assert len(reads) == 1                                       # has() read and checked it
    np.testing.assert_array_equal(back.positions, r.positions)
    assert fresh.load("k0") is not back and len(reads) == 2     # kept for one load only
    # a file written again between has() and load() is read again
    other = Store(tmp_path)
    assert other.has("k0") and len(reads) == 3
    moved = r.positions.copy()
    moved[0, 2] += 1e-3
    import dataclasses
    store.save("k0", dataclasses.replace(r, positions=moved), "lattice")
    os.utime(store.path("k0"), ns=(time.time_ns(), time.time_ns() + 10 ** 9))
    assert other.load("k0").positions[0, 2] == moved[0, 2] and len(reads) == 4


def test_npz_files_are_written_at_the_fast_zlib_level_and_read_back_exactly(tmp_path):
    import zipfile
    from lattice.files import NPZ_LEVEL, write_npz
    rng = np.random.default_rng(1)
    arrays = {"positions": rng.normal(size=(50, 3)), "triangles": np.arange(30, dtype=np.int64).reshape(10, 3),
              "meta": np.array('{"key": "k"}'), "empty": np.zeros((0, 3))}
    write_npz(tmp_path / "a.npz", arrays)
    with np.load(tmp_path / "a.npz") as z:
        assert sorted(z.files) == sorted(arrays)
        for k, v in arrays.items():
            assert z[k].dtype == v.dtype
            np.testing.assert_array_equal(z[k], v)
    with zipfile.ZipFile(tmp_path / "a.npz") as z:
        assert all(i.compress_type == zipfile.ZIP_DEFLATED for i in z.infolist())
        assert NPZ_LEVEL == 1 and z.getinfo("triangles.npy").compress_size < z.getinfo("triangles.npy").file_size


def test_a_store_file_from_before_the_lattice_wrote_its_stress_is_migrated_on_read(tmp_path):
    """Older lattice files have no stress fields: reading one computes them from the
    stored state, equal to what the solver writes now, and nothing is recomputed."""
    import dataclasses
    from lattice.solve import solve
    r = solve(TINY)
    old = dataclasses.replace(r, fields={k: v for k, v in r.fields.items() if not k.startswith("stress_")})
    store = Store(tmp_path)
    store.save("old", old, "lattice")
    back = store.load("old")
    for k in ("stress_xx", "stress_yy", "stress_xy"):
        np.testing.assert_allclose(back.fields[k], r.fields[k], rtol=1e-12, atol=1e-15)
    assert np.isfinite(Surface.from_result(back).fields["stress_xx"]).all()


def test_a_stored_contact_pattern_is_read_again_from_the_state(tmp_path):
    """The lobe count, lifted width and buckle azimuth are a measurement of the stored
    state: a file written with another detector's count (two lobes where the state has
    one) reads with the count the one detector gives now."""
    import dataclasses
    from lattice.rim import contact_pattern
    from lattice.solve import solve
    r = solve(TINY)
    store = Store(tmp_path)
    store.save("old", dataclasses.replace(r, lobes=2, lifted_width=0.4, buckle_azimuth=0.7), "lattice")
    assert store.meta("old")["summary"]["lobes"] == 2
    back = store.load("old")
    cp = contact_pattern(r.positions, TINY.R, TINY.a)
    assert back.lobes == cp.lobes == r.lobes == 1
    assert back.lifted_width == cp.lifted_width and back.buckle_azimuth == cp.buckle_azimuth


def test_interrupted_chain_resumes_and_rerun_computes_nothing(tmp_path, monkeypatch):
    chain = tiny_chain()
    ref = run_chain(chain, tmp_path / "ref")
    assert [r["status"] for r in ref] == ["computed"] * 3

    calls = {"n": 0}
    real = sw._solve

    def interrupted(*a, **k):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt("simulated interruption")
        return real(*a, **k)

    monkeypatch.setattr(sw, "_solve", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_chain(chain, tmp_path / "run")
    store = Store(tmp_path / "run")
    keys = chain_keys(chain)
    assert store.keys() == {keys[0]}                # the first equilibrium was kept
    monkeypatch.setattr(sw, "_solve", real)

    rep = run_sweep([chain], tmp_path / "run", scheduler="serial")
    assert [r["status"] for r in rep.records] == ["stored", "computed", "computed"]
    for k in keys:                                 # resumed = uninterrupted
        np.testing.assert_allclose(store.load(k).positions, Store(tmp_path / "ref").load(k).positions,
                                   atol=1e-7)
    mtimes = {k: os.stat(store.path(k)).st_mtime_ns for k in keys}

    def boom(*a, **k):
        raise AssertionError("a rerun must not solve anything")

    monkeypatch.setattr(sw, "_solve", boom)
    rep2 = run_sweep([chain], tmp_path / "run", scheduler="serial")
    assert rep2.computed == 0 and rep2.count("stored") == 3
    assert {k: os.stat(store.path(k)).st_mtime_ns for k in keys} == mtimes


def test_failure_is_stored_and_stops_the_chain(tmp_path, monkeypatch):
    # a rim too weak to hold the tip: the sheet passes through it and the solve fails
    weak = continuation_chain(TINY.replace(Cp=1e-9), "eps", (0.10, 0.2), name="weak", hysteresis=False)
    recs = run_chain(weak, tmp_path)
    assert recs[0]["status"] == "failed" and recs[1]["status"] == "skipped"
    assert not Store(tmp_path).meta(chain_keys(weak)[0])["converged"]
    again = run_chain(weak, tmp_path)              # stored failure: not recomputed
    assert again[0]["status"] == "stored" and again[1]["status"] == "skipped"


def _after_chain(chain, store_dir):
    """run_sweep's ``then`` in the tests: where it ran and what it found stored; it fails
    on the chain named R."""
    if chain.name == "R":
        raise RuntimeError("a measurement that fails")
    return {"pid": os.getpid(), "stored": sorted(set(chain_keys(chain)) & Store(store_dir).keys())}


def test_local_cluster_runs_chains_in_parallel(tmp_path, caplog):
    chains = [tiny_chain("h-up-down"), continuation_chain(TINY, "R", (5.0, 4.8), name="R", hysteresis=False)]
    lines = []
    rep = run_sweep(chains, tmp_path, n_workers=2, progress=lines.append, poll=0.2, then=_after_chain)
    assert rep.count("computed") == 5, rep.records
    assert any("total 5/5" in s for s in lines) and any("R 2/2" in s for s in lines)
    pids = {Store(tmp_path).meta(k)["pid"] for c in chains for k in chain_keys(c)}
    assert os.getpid() not in pids                  # solved on the workers
    # ``then`` ran on the chain's worker after all its scenes were stored; the one that
    # failed has no value, and its chain's equilibria are stored all the same
    assert set(rep.then) == {"h-up-down"}
    assert rep.then["h-up-down"]["pid"] in pids
    assert rep.then["h-up-down"]["stored"] == sorted(chain_keys(chains[0]))
    assert Store(tmp_path).keys() >= set(chain_keys(chains[1]))
    rep2 = run_sweep(chains, tmp_path, n_workers=2)
    assert rep2.computed == 0


def test_cli_killed_mid_chain_leaves_whole_files_and_resumes(tmp_path):
    chain = continuation_chain(TINY, "h", (0.155, 0.14, 0.13, 0.12), name="h", hysteresis=False)
    spec = tmp_path / "sweep.json"
    sw.save_sweep([chain], spec)
    store = tmp_path / "store"
    cmd = [sys.executable, "-m", "comparisons.sweep", str(spec), "--store", str(store), "--serial"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    t0 = time.time()
    while time.time() - t0 < 120 and not (store.exists() and list(store.glob("[!.]*.npz"))):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    st = Store(store)
    have = st.keys()
    assert have, "the first equilibrium should have been stored before the kill"
    for k in have:                                  # every file that exists is whole
        assert st.load(k).converged
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"{len(have)} already stored" in out.stdout
    assert st.keys() >= set(chain_keys(chain))
    assert json.loads(spec.read_text())["chains"][0]["name"] == "h"


def test_progress_counts_one_scene_chains_together(tmp_path):
    from comparisons.sweep import _progress_line
    fem = [Chain(f"fem-h-{i}", (TINY.replace(J=j),), model="fem") for i, j in enumerate((0.002, 0.003))]
    lat = tiny_chain("lat")
    store = Store(tmp_path)
    line = _progress_line(fem + [lat], [c.keys() for c in fem + [lat]], store, 0.0)
    assert "fem-h 0/2" in line and f"lat 0/{len(lat.scenes)}" in line
    assert f"total 0/{2 + len(lat.scenes)}" in line


def test_a_continued_solve_out_of_iterations_is_resumed_from_where_it_stopped(monkeypatch):
    import functools

    import lattice.minimize as lm
    from lattice.solve import solve
    first = solve(TINY)
    nxt = TINY.replace(J=0.145 ** 2 / 8)
    direct = solve(nxt, start=first)
    real_newton, real_solve, calls = lm.newton, sw._solve, []

    def starved_once(model, scene, start, settings):
        calls.append(start)
        if len(calls) == 1:                    # the first attempt gets 2 Newton iterations
            monkeypatch.setattr(lm, "newton", functools.partial(real_newton, max_iter=2))
        try:
            return real_solve(model, scene, start, settings)
        finally:
            monkeypatch.setattr(lm, "newton", real_newton)
    monkeypatch.setattr(sw, "_solve", starved_once)
    r, substeps = sw._solve_continued("lattice", nxt, first, {})
    assert len(calls) == 2 and calls[0] is first
    assert not calls[1].converged and "iteration limit" in calls[1].message
    assert r.converged and substeps == 0
    np.testing.assert_allclose(r.positions, direct.positions, atol=1e-6)
    assert r.tip_force == pytest.approx(direct.tip_force, rel=1e-8)


def test_chains_start_in_priority_order_on_a_cluster(tmp_path):
    # Six high-priority one-scene chains (one dask task group, which dask queues on the
    # scheduler) and two low-priority ones named apart (groups of one, which dask hands
    # straight to a worker): on one single-threaded worker every high one must finish
    # before either low one starts.
    high = [Chain(f"hi-{i}", (TINY.replace(h=0.15 + 0.002 * i),)) for i in range(6)]
    low = [Chain(name, (TINY.replace(h=h),)) for name, h in (("lowA", 0.135), ("lowB", 0.14))]
    prio = {**{c.name: 10 for c in high}, **{c.name: 0 for c in low}}
    rep = run_sweep(low + high, tmp_path, n_workers=1, poll=0.05, priority=lambda c: prio[c.name])
    assert rep.count("computed") == 8, rep.records
    st = Store(tmp_path)
    end = {c.name: st.meta(chain_keys(c)[0])["finished"] for c in high + low}
    start_low = min(end[c.name] - st.meta(chain_keys(c)[0])["solve_wall_s"] for c in low)
    assert max(end[c.name] for c in high) <= start_low, end
