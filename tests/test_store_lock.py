"""Two writers on one sweep store: a per-scene lock (``<key>.lock``, created at once
with its body, host, pid and time) keeps them from solving the same scene; a
stale lock is taken over; the lock goes once the result is stored or the solve failed.

Nothing is solved here: the sweep's solve is replaced by a fake equilibrium of three
nodes (``sw._solve``), so every test takes milliseconds."""

import json
import logging
import os
import socket
import subprocess
import sys
import threading
import time
import types

import numpy as np
import pytest

from comparisons import sweep as sw
from comparisons.sweep import Chain, Store, run_chain
from lattice.scene import Scene

TINY = Scene(Rp=8.0, R=5.0, J=0.003, eps=0.10)
CHAIN = Chain("two", (TINY, TINY.replace(eps=0.12)))


def fake_result(scene, converged=True):
    X = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    return types.SimpleNamespace(scene=scene, positions=X, reference=X, triangles=np.array([[0, 1, 2]]),
                                 rim_force=np.zeros_like(X), tip_force=1.0, converged=converged,
                                 message="fake", eps=scene.eps, lobes=1, time_s=0.0, fields={},
                                 warnings=[], steps=[], pierced=False)


@pytest.fixture
def solves(monkeypatch):
    """The scenes the sweep solves (a fake solve), and the lock seen during each."""
    calls = []

    def fake(model, scene, start, settings):
        calls.append(scene)
        return fake_result(scene)
    monkeypatch.setattr(sw, "_solve", fake)
    return calls


@pytest.fixture
def other_process():
    """A live process that is not this one (its pid holds a lock)."""
    p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)"])
    yield p
    p.kill()
    p.wait()


def write_lock(store, key, pid, host=None, age_s=0.0):
    path = store.lock_path(key)
    path.write_text(json.dumps({"host": host or socket.gethostname(), "pid": pid,
                                "time": time.time() - age_s, "token": f"other:{pid}"}))
    if age_s:
        t = time.time() - age_s
        os.utime(path, (t, t))
    return path


def test_a_scene_locked_by_a_live_process_is_not_solved_again(tmp_path, solves, other_process, caplog):
    caplog.set_level(logging.WARNING)
    store = Store(tmp_path)
    k0 = CHAIN.keys()[0]
    lock = write_lock(store, k0, other_process.pid)
    before = lock.read_text()
    recs = run_chain(CHAIN, tmp_path)
    assert [r["status"] for r in recs] == ["locked", "skipped"] and solves == []
    who = f"being solved by pid {other_process.pid} on host {socket.gethostname()}"
    assert recs[0]["holder"] == who and who in caplog.text
    assert lock.read_text() == before                  # another worker's lock: left alone
    assert not store.path(k0).exists()
    # a sweep says so and is not complete (exit 1 on the command line)
    rep = sw.run_sweep([CHAIN], tmp_path, scheduler="serial")
    assert rep.count("locked") == 1 and "1 being solved by another worker" in rep.summary()


def test_a_lock_whose_process_died_is_taken_over_and_removed_afterwards(tmp_path, solves, other_process,
                                                                        caplog):
    caplog.set_level(logging.WARNING)
    store = Store(tmp_path)
    k0, k1 = CHAIN.keys()
    write_lock(store, k0, other_process.pid)
    other_process.kill()
    other_process.wait()                               # its pid is no longer alive on this host
    seen = []
    real = sw._solve

    def watching(model, scene, start, settings):
        key = CHAIN.keys()[len(seen)]
        seen.append(json.loads(store.lock_path(key).read_text()))
        return real(model, scene, start, settings)
    sw._solve = watching
    try:
        recs = run_chain(CHAIN, tmp_path)
    finally:
        sw._solve = real
    assert [r["status"] for r in recs] == ["computed", "computed"] and len(solves) == 2
    assert "took over the stale lock of pid" in caplog.text and "no longer alive" in caplog.text
    # each scene was locked by this process while it was solved, and no lock is left
    assert [(s["pid"], s["host"]) for s in seen] == [(os.getpid(), socket.gethostname())] * 2
    assert not list(tmp_path.glob("*.lock*")) and store.keys() == {k0, k1}


def test_an_old_lock_of_another_host_is_stale_a_young_one_is_not(tmp_path, solves, caplog):
    caplog.set_level(logging.WARNING)
    store = Store(tmp_path, lock_max_age_s=3600.0)
    k0 = CHAIN.keys()[0]
    write_lock(store, k0, 12345, host="elsewhere.example", age_s=10.0)
    assert store.try_lock(k0) == (None, store.lock_holder(k0))      # its pid cannot be checked here
    write_lock(store, k0, 12345, host="elsewhere.example", age_s=7200.0)
    token, holder = store.try_lock(k0)
    assert token is not None and holder is None
    assert "older than 3600 s" in caplog.text
    assert store.lock_holder(k0)["pid"] == os.getpid()
    store.unlock(k0, token)
    assert not store.lock_path(k0).exists()


def test_the_lock_goes_when_the_solve_fails_or_does_not_converge(tmp_path, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("solver crashed")
    monkeypatch.setattr(sw, "_solve", boom)
    with pytest.raises(RuntimeError, match="solver crashed"):
        run_chain(CHAIN, tmp_path)
    assert not list(tmp_path.glob("*.lock*"))
    monkeypatch.setattr(sw, "_solve", lambda m, scene, s, st: fake_result(scene, converged=False))
    recs = run_chain(CHAIN, tmp_path)
    assert [r["status"] for r in recs] == ["failed", "skipped"]
    assert not list(tmp_path.glob("*.lock*"))


def test_a_scene_stored_by_another_worker_meanwhile_is_not_solved(tmp_path, solves, monkeypatch):
    """Looked for, missing; stored by another worker before this one takes the lock: the
    store is read again under the lock."""
    k0 = CHAIN.keys()[0]
    real = Store.try_lock

    def late(self, key):
        if key == k0 and not self.path(key).exists():
            self.save(key, fake_result(TINY), "lattice")      # the other worker finishes
        return real(self, key)
    monkeypatch.setattr(Store, "try_lock", late)
    recs = run_chain(CHAIN, tmp_path)
    assert [r["status"] for r in recs] == ["stored", "computed"] and solves == [CHAIN.scenes[1]]
    assert not list(tmp_path.glob("*.lock*"))


def test_two_runners_on_one_store_solve_each_scene_once(tmp_path, monkeypatch):
    """Two runners at once (threads of one process: the lock's pid is alive): one solves
    the chain, the other finds the lock and skips it."""
    calls = []

    def slow(model, scene, start, settings):
        calls.append(scene)
        time.sleep(0.3)
        return fake_result(scene)
    monkeypatch.setattr(sw, "_solve", slow)
    one = Chain("one", (TINY,))
    out = {}
    threads = [threading.Thread(target=lambda n=n: out.setdefault(n, run_chain(one, tmp_path)))
               for n in range(2)]
    for t in threads:
        t.start()
        time.sleep(0.05)
    for t in threads:
        t.join()
    statuses = sorted(out[n][0]["status"] for n in range(2))
    assert statuses in (["computed", "locked"], ["computed", "stored"]) and len(calls) == 1
    assert not list(tmp_path.glob("*.lock*"))


def test_the_command_line_counts_a_locked_scene_as_not_done(tmp_path, solves, other_process, capsys):
    plan = tmp_path / "plan.json"
    sw.save_sweep([CHAIN], plan)
    store = Store(tmp_path / "store")
    write_lock(store, CHAIN.keys()[0], other_process.pid)
    assert sw.main([str(plan), "--store", str(store.root), "--serial", "--json", "-q"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["locked"] == 1 and out["skipped"] == 1 and solves == []


def test_a_lock_appears_with_its_body_so_a_kill_leaves_none_empty(tmp_path, monkeypatch):
    """The lock is linked from a file already written: at no instant is it empty (a
    worker killed between creating an empty lock and writing it left one that a resumed
    sweep took for live for a minute, and skipped its scene).  A hidden file a kill left
    before the link is no lock and no result."""
    store = Store(tmp_path)
    seen = []
    real_link = os.link

    def link(src, dst):
        seen.append((json.loads(open(src).read())["pid"], os.path.exists(dst)))
        return real_link(src, dst)
    monkeypatch.setattr(os, "link", link)
    token, holder = store.try_lock("k1")
    assert token and holder is None and seen == [(os.getpid(), False)]
    assert store.lock_holder("k1")["token"] == token
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]     # the hidden file is gone
    # killed after writing the hidden file, before linking it
    (tmp_path / f".k2.lock.{os.getpid()}.1").write_text("{}")
    assert store.lock_holder("k2") is None and store.keys() == set()
    token2, holder2 = store.try_lock("k2")
    assert token2 and holder2 is None
    # a second claim finds the live lock and its holder
    monkeypatch.setattr(os, "link", real_link)
    assert store.try_lock("k1") == (None, store.lock_holder("k1"))
