"""Parameter sweeps as continuation chains, run in parallel and stored as they are found.

A sweep is a list of :class:`Chain` s.  A chain is a list of scenes solved in sequence,
each started from the equilibrium of the one before (``lattice.solve.solve(scene,
start=previous)`` loads from the previous state to the scene's ε, lowered with its cone
where the rim radius changed, :func:`lattice.solve.start_positions`); the first is
loaded from the flat sheet.  A hysteresis chain goes up through a list of parameter values and
back down through the same values (:func:`continuation_chain`), so every value but the
turning point has two equilibria reached from opposite sides.

Chains run in parallel on dask.distributed, each chain sequentially on one worker: a
:class:`~distributed.LocalCluster` by default, or an existing cluster given by its
scheduler address (every worker must see the store directory, e.g. a shared file
system).  ``scheduler="serial"`` runs the chains one after the other in this process.

Store.  Every equilibrium is written as soon as it is found, one file per scene,
``<store>/<key>.npz`` (arrays and a JSON metadata string), written to a temporary name
and renamed (``os.replace``), so an interrupted sweep leaves only whole files.  The key
is a hash of the scene's content, the model, the solver settings, **and the key of the
equilibrium it was continued from**: the same scene reached from two sides of a
hysteresis loop is two stored states, and a scene whose path changed is a new one.  A
rerun recomputes only the scenes without a file: an interrupted chain resumes from its
last stored equilibrium, and a sweep whose files all exist computes nothing (and starts
no cluster).  A scene that failed to converge is stored too (``converged`` false), the
rest of its chain is skipped and reported; ``retry_failed=True`` solves it again.
The store does not know about code changes: delete it (or use a new one) after changing
the solver.

One writer per scene.  Several runners may share a store (two ``comparisons.sweep``
processes, or workers on several hosts): before solving a scene a runner creates
``<store>/<key>.lock`` beside the result, atomically (``O_CREAT | O_EXCL``), holding
its host, pid and time, and removes it once the result is stored or the solve failed
(:meth:`Store.try_lock`, :meth:`Store.unlock`).  A runner that finds a live lock does
not solve that scene: it reports it as ``locked`` ("being solved by pid … on host …")
and skips the rest of its chain, which continues from it (a rerun once the other runner
is done finds them stored).  A stale lock is taken over with a warning: its pid is no
longer alive on this host, or it is older than :data:`LOCK_MAX_AGE_S` (24 h; the only
test for a lock of another host, so a worker there that died holds its scenes that
long).  A runner checks the store again once it holds the lock, so a scene stored in
the meantime is not solved twice.  A temporary ``.<key>.*.npz`` of a writer that was
killed is removed when the store is next opened (after an hour).  A continued solve that fails is retried through the scene halfway between
(up to three halvings, :func:`_solve_continued`); a lattice solve that ran out of Newton
iterations is first resumed once from where it stopped.  The file records how many
``substeps`` it took, and the key stays that of the chain's scene.

Progress is shown per chain and in total, read from the store by the client (so it works
the same for local and remote workers): as lines (``progress=``) and as counts
(``on_stored=``, which the command lines draw as a progress bar, :func:`sweep_bar`).

CLI::

    python -m comparisons.sweep SWEEP.json --store DIR [--scheduler ADDR | --serial]
                                [--workers N] [--retry-failed] [--json] [-q] [-v]

Exit status 0 when every scene is stored converged, 1 when some failed, were skipped or
are being solved by another worker, 2 on bad input (a missing or malformed SWEEP.json).

where SWEEP.json is ``{"chains": [{"name": ..., "model": "lattice", "settings": {...},
"scenes": [{scene fields}, ...]}, ...]}`` (:meth:`Chain.to_dict`).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import hashlib
import json
import logging
import math
import os
import socket
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lattice.cli import (EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, add_output_arguments, command, progress_bar)
from lattice.files import SaveError, arrays_digest, atomic_write, write_npz
from lattice.result import SolveResult
from lattice.scene import OptionError, Scene, SceneError

from . import models

log = logging.getLogger(__name__)

__all__ = ["Chain", "stored_record", "Store", "LOCK_MAX_AGE_S", "scene_key", "chain_keys", "continuation_chain",
           "run_chain", "run_sweep", "chain_results", "SweepReport", "sweep_bar", "main"]


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=float)


def scene_key(scene: Scene, model: str = "lattice", settings: dict | None = None,
              start: str | None = None) -> str:
    """Hash of the scene's content, the model, the solver settings and the key of the
    equilibrium the solve starts from (None: the flat sheet)."""
    payload = {"scene": {k: float(v) for k, v in scene.to_dict().items()}, "model": model,
               "settings": settings or {}, "start": start}
    return hashlib.sha256(_canonical(payload).encode()).hexdigest()[:24]


@dataclass(frozen=True)
class Chain:
    """Scenes solved in sequence, each continued from the previous equilibrium.

    ``settings`` are keyword arguments of the model's solve function (JSON values only,
    e.g. ``{"method": "newton"}``); they are part of every key.
    """

    name: str
    scenes: tuple
    model: str = "lattice"
    settings: dict = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "scenes", tuple(self.scenes))
        if not self.scenes:
            raise OptionError(f"chain {self.name!r} has no scenes")
        from . import models
        if self.model not in models.names():
            raise OptionError(f"chain {self.name!r}: unknown model {self.model!r}; choose from {models.names()}")
        for s in self.scenes:
            if not isinstance(s, Scene):
                raise TypeError(f"chain {self.name!r}: {s!r} is not a Scene")
        if models.get(self.model).continue_from is not None:
            rp = {s.Rp for s in self.scenes}
            if len(rp) > 1 or len({s.a for s in self.scenes}) > 1:
                raise OptionError(f"chain {self.name!r}: a {self.model} chain continues on one sheet; "
                                 f"it has the sheet sizes Rp = {sorted(rp)}")
        _canonical(self.settings)   # must be JSON
        unknown = models.get(self.model).unknown_options(self.settings)
        if unknown:
            raise OptionError(f"chain {self.name!r}: unknown setting(s) {unknown} for model {self.model!r}")

    def keys(self) -> list[str]:
        return chain_keys(self)

    def to_dict(self) -> dict:
        return {"name": self.name, "model": self.model, "settings": self.settings,
                "scenes": [s.to_dict() for s in self.scenes]}

    @classmethod
    def from_dict(cls, d: dict) -> "Chain":
        return cls(name=d["name"], model=d.get("model", "lattice"), settings=d.get("settings", {}),
                   scenes=tuple(Scene.from_dict(s) for s in d["scenes"]))


def chain_keys(chain: Chain) -> list[str]:
    """The key of every scene of ``chain``, each chained to the one before."""
    keys, prev = [], None
    for s in chain.scenes:
        prev = scene_key(s, chain.model, chain.settings, prev)
        keys.append(prev)
    return keys


def continuation_chain(base: Scene, param: str, values, name: str | None = None,
                       hysteresis: bool = True, **chain_kw) -> Chain:
    """The chain through ``base.replace(param=v)`` for v in ``values``; with
    ``hysteresis`` it then comes back down through the same values (the turning value
    is not repeated)."""
    vals = list(values)
    path = vals + (vals[-2::-1] if hysteresis else [])
    scenes = tuple(base.replace(**{param: v}) for v in path)
    return Chain(name=name or f"{param}", scenes=scenes, **chain_kw)


# ------------------------------------------------------------------------ store
#: what the store's own record adds to a result's summary (the store's truth for these)
_RECORD_KEYS = ("model", "converged", "message", "tip_force", "eps", "lobes", "time_s", "warnings", "steps")


def stored_record(result: SolveResult) -> dict:
    """The store's record of a result read back from it (:meth:`Store.load`): its key,
    start key, chain, worker and timing, and the solver's summary."""
    return result.diagnostics["store"]


def _summary(result) -> dict:
    fn = getattr(result, "summary", None)
    if callable(fn):
        try:
            return fn()
        except Exception as e:  # noqa: BLE001 - the summary is informative only
            log.warning("result summary failed: %s", e)
    return {}


#: a scene lock older than this (s) is stale whoever holds it (a solve of one scene takes
#: minutes to hours; a worker on another host that died leaves its lock behind)
LOCK_MAX_AGE_S = 24 * 3600.0


def _pid_alive(pid) -> bool:
    """Whether process ``pid`` runs on this host (one we may not signal counts as alive)."""
    if isinstance(pid, bool) or not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OverflowError:
        return False
    return True


class Store:
    """One ``.npz`` per equilibrium in a directory, keyed by :func:`scene_key`; a
    ``<key>.lock`` beside it while a worker solves that scene (:meth:`try_lock`)."""

    def __init__(self, root, lock_max_age_s: float = LOCK_MAX_AGE_S):
        from lattice.files import remove_stale_temps
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self._verified: set[str] = set()
        # the result :meth:`has` read to check a file, kept for one :meth:`load` of it
        # (the report's analysis asks has(), then loads: one read instead of two)
        self._checked: tuple | None = None
        self.lock_max_age_s = float(lock_max_age_s)
        # temporaries of a writer that was killed mid-write (atomic_write's ".<key>.*.npz")
        remove_stale_temps(self.root, ".*.npz")

    def path(self, key: str) -> Path:
        return self.root / f"{key}.npz"

    # -- one writer per scene -----------------------------------------------------
    def lock_path(self, key: str) -> Path:
        return self.root / f"{key}.lock"

    def lock_holder(self, key: str) -> dict | None:
        """What the lock of ``key`` says (``host``, ``pid``, ``time``, ``token``), None
        without a lock, ``{}`` for a lock not (yet) readable."""
        try:
            data = json.loads(self.lock_path(key).read_text())
        except FileNotFoundError:
            return None
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}

    def _stale(self, key: str, holder: dict) -> str | None:
        """Why the lock ``holder`` of ``key`` is stale (None: it is live)."""
        try:
            age = time.time() - self.lock_path(key).stat().st_mtime
        except FileNotFoundError:
            return "gone"
        if age > self.lock_max_age_s:
            return f"older than {self.lock_max_age_s:g} s ({age:.0f} s)"
        if not holder:
            # written in the instant after its creation, or by a writer that died there
            return None if age < 60.0 else f"unreadable and {age:.0f} s old"
        if holder.get("host") == socket.gethostname() and not _pid_alive(holder.get("pid")):
            return f"pid {holder.get('pid')} is no longer alive on this host"
        return None

    def try_lock(self, key: str) -> tuple[str | None, dict | None]:
        """Claim the scene ``key`` for this process before solving it.

        The lock is ``<key>.lock`` beside the result, created atomically with its body,
        this host, pid and time (:meth:`_create_lock`).  Returns ``(token, None)``
        when claimed (give the token to :meth:`unlock`), or ``(None, holder)`` when a
        live lock is held by another worker.  A stale lock (its pid no longer alive on
        this host, or older than ``lock_max_age_s``) is taken over with a warning."""
        path = self.lock_path(key)
        token = f"{socket.gethostname()}:{os.getpid()}:{time.time_ns()}"
        body = json.dumps({"host": socket.gethostname(), "pid": os.getpid(), "time": time.time(),
                           "token": token}).encode()
        for _ in range(3):
            if not self._create_lock(path, body):
                return token, None
            holder = self.lock_holder(key)
            if holder is None:
                continue                     # released meanwhile: try again
            why = self._stale(key, holder)
            if why is None:
                return None, holder
            if why == "gone" or not self._take_over(key, holder, body):
                continue
            log.warning("stored result %s: took over the stale lock of pid %s on host %s (%s)",
                        key, holder.get("pid", "?"), holder.get("host", "?"), why)
            return token, None
        return None, self.lock_holder(key) or {}

    def _create_lock(self, path: Path, body: bytes) -> bool:
        """Create the lock ``path`` with its ``body`` at once; True where it exists
        already.  The body is written to a hidden file first and linked to the lock's
        name (a link never replaces a file): a worker killed in between leaves no empty
        lock, which a resumed sweep would have had to take for a live one for a minute (a
        lock created empty and then written could be cut there).  Where the file system
        has no hard links, the lock is created empty and written."""
        tmp = self.root / f".{path.name}.{os.getpid()}.{time.time_ns()}"
        tmp.write_bytes(body)
        try:
            os.link(tmp, path)
            return False
        except FileExistsError:
            return True
        except OSError:                  # no hard links here
            try:
                fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            except FileExistsError:
                return True
            try:
                os.write(fd, body)
            finally:
                os.close(fd)
            return False
        finally:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()

    def _take_over(self, key: str, stale: dict, body: bytes) -> bool:
        """Replace the stale lock ``stale`` of ``key`` by ``body``; one worker at a time
        (a second, short-lived ``<key>.lock.takeover``), and only if the lock is still
        the stale one."""
        guard = self.root / f"{key}.lock.takeover"
        try:
            gfd = os.open(guard, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            with contextlib.suppress(OSError):
                if time.time() - guard.stat().st_mtime > 60.0:    # its writer died
                    guard.unlink()
            return False
        os.close(gfd)
        try:
            if self.lock_holder(key) != stale:
                return False
            tmp = self.root / f".{key}.lock.{os.getpid()}"
            tmp.write_bytes(body)
            os.replace(tmp, self.lock_path(key))
            return True
        finally:
            with contextlib.suppress(FileNotFoundError):
                guard.unlink()

    def unlock(self, key: str, token: str) -> None:
        """Remove the lock of ``key`` if it is still the one claimed with ``token``."""
        holder = self.lock_holder(key)
        if holder and holder.get("token") == token:
            with contextlib.suppress(FileNotFoundError):
                self.lock_path(key).unlink()
        elif holder is not None:
            log.warning("stored result %s: its lock is no longer this worker's (%s); left in place",
                        key, holder)

    def has(self, key: str) -> bool:
        """Whether ``key`` is stored and readable: the first time a key is asked for, its
        file is read and its arrays checked against the digest in its metadata; a
        damaged file is moved aside to ``damaged/`` (with a warning naming it), so the
        key counts as missing and is recomputed."""
        if key in self._verified:
            return True
        if not self.path(key).exists():
            return False
        try:
            result = self.load(key)
        except SaveError as e:
            bad = self.root / "damaged"
            bad.mkdir(exist_ok=True)
            os.replace(self.path(key), bad / self.path(key).name)
            log.warning("%s; moved to %s, it will be recomputed", e, bad)
            return False
        self._checked = (key, self._file_stamp(key), result)
        return True

    def _file_stamp(self, key: str):
        """(modification time, size) of the stored file, or None where it is gone."""
        try:
            st = self.path(key).stat()
        except OSError:
            return None
        return st.st_mtime_ns, st.st_size

    def keys(self) -> set[str]:
        return {p.stem for p in self.root.glob("*.npz") if not p.name.startswith(".")}

    def save(self, key: str, result, model: str, extra: dict | None = None) -> Path:
        """Write ``result`` (a solver result) atomically under ``key``."""
        arrays = {"positions": np.asarray(result.positions, float),
                  "reference": np.asarray(result.reference, float),
                  "triangles": np.asarray(result.triangles, np.int64),
                  "rim_force": np.asarray(result.rim_force, float)}
        for k, v in (getattr(result, "fields", None) or {}).items():
            arrays[f"field_{k}"] = np.asarray(v)
        eps = getattr(result, "eps", None)
        meta = {"key": key, "model": model, "scene": result.scene.to_dict(),
                "converged": bool(result.converged), "message": str(getattr(result, "message", "")),
                "tip_force": float(result.tip_force),
                "eps": None if eps is None or not math.isfinite(eps) else float(eps),
                "lobes": int(getattr(result, "lobes", -1)),
                "time_s": float(getattr(result, "time_s", math.nan)),
                "max_curvature_a": float(getattr(result, "diagnostics", {}).get("max_curvature_a", math.nan)),
                "warnings": list(getattr(result, "warnings", []) or []),
                "summary": _summary(result),
                # the loading path, step by step (load, iterations, stop reason)
                "steps": [{k: v for k, v in st.items() if isinstance(v, (int, float, str, bool, type(None)))}
                          for st in (getattr(result, "steps", None) or [])],
                **(extra or {})}
        meta["arrays_sha256"] = arrays_digest(arrays)
        arrays["meta"] = np.array(_canonical(meta))
        path = self.path(key)
        atomic_write(path, lambda p: write_npz(p, arrays), suffix=".npz")
        return path

    def meta(self, key: str) -> dict:
        try:
            with np.load(self.path(key)) as z:
                return json.loads(str(z["meta"]))
        except Exception as e:  # noqa: BLE001 - any failure to read is a damaged file
            raise SaveError(f"stored result {self.path(key)} is damaged ({type(e).__name__}: {e})") from None

    def load(self, key: str) -> SolveResult:
        """The result stored under ``key`` (its store record in ``diagnostics['store']``,
        :func:`stored_record`); a damaged file is a SaveError naming it."""
        checked, self._checked = self._checked, None
        if checked is not None and checked[0] == key and checked[1] == self._file_stamp(key):
            return checked[2]          # the file has() just read and checked, unchanged
        path = self.path(key)
        try:
            with np.load(path) as z:
                arrays = {k: z[k] for k in z.files}
            meta = json.loads(str(arrays.pop("meta")))
        except Exception as e:  # noqa: BLE001 - zip, JSON, truncation: a damaged file
            raise SaveError(f"stored result {path} is damaged ({type(e).__name__}: {e})") from None
        want = meta.get("arrays_sha256")
        if want is not None and arrays_digest(arrays) != want:
            raise SaveError(f"stored result {path} does not match its digest: the arrays were altered or damaged")
        missing = [k for k in ("positions", "reference", "triangles", "rim_force") if k not in arrays]
        if missing or "scene" not in meta:
            raise SaveError(f"stored result {path} lacks {missing or ['scene']}")
        self._verified.add(key)
        fields = {k[6:]: v for k, v in arrays.items() if k.startswith("field_")}
        scene = Scene.from_dict(meta["scene"])
        if meta["model"] in models.names():
            fields = models.get(meta["model"]).complete_fields(fields, arrays["positions"], arrays["reference"],
                                                               arrays["triangles"], scene)
        summary = {**meta.get("summary", {}), **{k: meta[k] for k in _RECORD_KEYS if k in meta}}
        res = SolveResult.from_record(summary, arrays, scene, stem=meta["model"])
        return dataclasses.replace(res, fields=fields, diagnostics={**res.diagnostics, "store": meta})

    def delete(self, key: str) -> None:
        self.path(key).unlink(missing_ok=True)


# ------------------------------------------------------------------------ running
def _solve(model: str, scene: Scene, start, settings: dict):
    """One solve through the model registry (:mod:`comparisons.models`): a model that
    continues (the lattice) from ``start``, another afresh (its chains are one scene)."""
    if model == "lattice":     # the published study's protocol is the lattice's alone
        if "paper_protocol" in settings:
            # the published study's loading (force control, CG stopped by its rule)
            from lattice.paper_protocol import PaperProtocol, solve_paper_protocol
            if start is not None:
                raise OptionError("a paper-protocol chain loads from the flat sheet: give one scene")
            return solve_paper_protocol(scene, PaperProtocol(**settings["paper_protocol"]))
    from . import models
    if start is not None and models.get(model).continue_from is None:
        raise OptionError(f"{model} chains cannot continue from a stored equilibrium; "
                         f"give one scene per {model} chain")
    return models.solve_model(scene, model, from_state=start, **settings)[0]


def _midway(a: Scene, b: Scene) -> Scene:
    """The scene halfway between two scenes of one sheet (every number averaged)."""
    da, db = a.to_dict(), b.to_dict()
    mid = {k: 0.5 * (da[k] + db[k]) if k in db and da[k] != db[k] else da[k] for k in da}
    return Scene.from_dict(mid)


def _solve_continued(model: str, scene: Scene, start, settings: dict, depth: int = 0,
                     max_depth: int = 3):
    """:func:`_solve`, and where a continued solve fails (not pierced) go through the
    scene halfway between the start's and this one first, up to ``max_depth`` halvings.

    A change of J or R at full load is one Newton solve from the old state; on the
    canonical sheet a 5 % step in h converges in ~6 iterations and an 18 % step did not
    in 300, so too large a step is split rather than lost.  Returns (result, substeps).
    """
    r = _solve(model, scene, start, settings)
    if "paper_protocol" in settings:
        return r, 0      # the published protocol is run as it is: no resume, no split
    if (not r.converged and model == "lattice" and "iteration limit" in r.message
            and not r.pierced and np.all(np.isfinite(r.positions))):
        # Newton ran out of iterations on its way (a buckle rotating along a soft mode:
        # canonical sheet, ε = 0.10, R 38 → 40 took 394): go on from where it stopped
        log.info("continued solve hit the iteration limit; resuming from its last state")
        r = _solve(model, scene, r, settings)
    if r.converged or start is None or depth >= max_depth or getattr(r, "pierced", False):
        return r, 0
    if start.scene.Rp != scene.Rp or start.scene == scene:
        return r, 0
    log.info("continued solve failed (%s); splitting the step", getattr(r, "message", ""))
    rm, n1 = _solve_continued(model, _midway(start.scene, scene), start, settings, depth + 1, max_depth)
    if not rm.converged:
        return r, n1 + 1
    r2, n2 = _solve_continued(model, scene, rm, settings, depth + 1, max_depth)
    return r2, n1 + n2 + 1


def _already_stored(store, key: str, retry_failed: bool) -> dict | None:
    """The chain record of a scene the store holds (None when it must be solved: not
    stored, or stored as failed and ``retry_failed``)."""
    if not store.has(key):
        return None
    m = store.meta(key)
    if not (m["converged"] or not retry_failed):
        return None
    return {"status": "stored", "converged": m["converged"], "time_s": m.get("solve_wall_s", m["time_s"]),
            "cpu_s": m.get("solve_cpu_s", math.nan)}


def run_chain(chain: Chain, store_dir, retry_failed: bool = False, on_solved=None) -> list[dict]:
    """Solve the scenes of ``chain`` that have no stored file, in order, each from the
    previous equilibrium, storing each as it is found.

    Returns one record per scene: ``key``, ``status`` (``"stored"``: found in the store,
    ``"computed"``, ``"failed"``: computed and not converged, ``"locked"``: being
    solved by another worker, named in ``holder`` (:meth:`Store.try_lock`),
    ``"skipped"``: after a failure or a locked scene), ``converged``, ``time_s``,
    ``cpu_s``.  ``on_solved(index, record)`` is called after each computed scene.
    """
    from lattice.resources import one_thread

    store = Store(store_dir)
    keys = chain_keys(chain)
    out: list[dict] = []
    prev = None           # loaded previous equilibrium (None: not loaded / flat start)
    failed = False
    with one_thread():
        for i, (scene, key) in enumerate(zip(chain.scenes, keys)):
            rec = {"chain": chain.name, "index": i, "key": key}
            if failed:
                out.append({**rec, "status": "skipped", "converged": False})
                continue
            done = _already_stored(store, key, retry_failed)
            if done is not None:
                out.append({**rec, **done})
                prev, failed = None, not done["converged"]
                continue
            token, holder = store.try_lock(key)
            if token is None:
                # another worker solves this scene now: not twice; the rest of the chain
                # continues from it, so that worker's run (or a rerun) does it
                who = f"being solved by pid {holder.get('pid', '?')} on host {holder.get('host', '?')}"
                log.warning("chain %s: scene %d (%s) is %s; skipped here with the rest of its chain",
                            chain.name, i, key, who)
                out.append({**rec, "status": "locked", "converged": False, "holder": who})
                failed = True
                continue
            try:
                done = _already_stored(store, key, retry_failed)   # by another worker meanwhile
                if done is not None:
                    out.append({**rec, **done})
                    prev, failed = None, not done["converged"]
                    continue
                if i > 0 and prev is None:
                    prev = store.load(keys[i - 1])
                t0, c0 = time.perf_counter(), time.process_time()
                result, substeps = _solve_continued(chain.model, scene, prev if i > 0 else None,
                                                    chain.settings)
                wall, cpu = time.perf_counter() - t0, time.process_time() - c0
                store.save(key, result, chain.model, extra={
                    "chain": chain.name, "index": i, "start": keys[i - 1] if i > 0 else None,
                    "substeps": substeps,
                    "settings": chain.settings, "solve_wall_s": wall, "solve_cpu_s": cpu,
                    "host": socket.gethostname(), "pid": os.getpid(), "finished": time.time()})
            finally:
                store.unlock(key, token)
            ok = bool(result.converged)
            r = {**rec, "status": "computed" if ok else "failed", "converged": ok,
                 "time_s": wall, "cpu_s": cpu}
            if not ok:
                log.warning("chain %s: scene %d did not converge (%s); the rest of the chain is "
                            "skipped", chain.name, i, getattr(result, "message", ""))
                failed = True
            out.append(r)
            if on_solved is not None:
                on_solved(i, r)
            prev = result
    return out


@dataclass
class SweepReport:
    """What a sweep did: per-scene records, counts and times; ``then``: by chain name,
    what :func:`run_sweep`'s ``then`` gave for each chain it ran."""

    records: list
    wall_s: float
    cpu_s: float                    # CPU time of the solves (summed over workers)
    then: dict = field(default_factory=dict)

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.records)

    @property
    def computed(self) -> int:
        return self.count("computed") + self.count("failed")

    def summary(self) -> str:
        locked = f", {self.count('locked')} being solved by another worker" if self.count("locked") else ""
        return (f"{len(self.records)} scenes: {self.count('computed')} computed, "
                f"{self.count('stored')} already stored, {self.count('failed')} failed, "
                f"{self.count('skipped')} skipped{locked}; wall {self.wall_s:.1f} s, "
                f"solver CPU {self.cpu_s:.1f} s")


def _progress_line(chains, keys, store: Store, t0: float) -> str:
    """Per chain and in total; one-scene chains named ``NAME-<i>`` (e.g. the FEM's,
    which does not continue) are counted together as ``NAME``."""
    done, total, detail = _progress_counts(chains, keys, store)
    return f"[{time.perf_counter() - t0:7.1f} s] total {done}/{total} | " + detail


def _progress_counts(chains, keys, store: Store) -> tuple[int, int, str]:
    """(stored scenes, planned scenes, the per-chain counts as text)."""
    import re
    have = store.keys()
    groups, done, total = {}, 0, 0
    for c, ks in zip(chains, keys):
        n = sum(k in have for k in ks)
        name = re.sub(r"-\d+$", "", c.name) if len(ks) == 1 else c.name
        g = groups.setdefault(name, [0, 0])
        g[0] += n
        g[1] += len(ks)
        done += n
        total += len(ks)
    parts = [f"{name} {n}/{m}" for name, (n, m) in groups.items()]
    return done, total, ", ".join(parts)


def _chain_then(chain: Chain, store_dir, then):
    """``then(chain, store_dir)`` on one thread, like the chain (None without ``then``);
    an error in it is logged and gives None: the chain's equilibria are stored whatever
    it does, and the caller does that work itself."""
    if then is None:
        return None
    from lattice.resources import one_thread
    try:
        with one_thread():
            return then(chain, store_dir)
    except Exception as e:  # noqa: BLE001 - the caller does the work itself instead
        log.warning("chain %s: what follows it failed (%s: %s); left to the caller", chain.name,
                    type(e).__name__, e)
        return None


def _run_on_dask(pending: list, store: Store, scheduler, n_workers: int, retry_failed: bool, prio, tell,
                 poll: float, then=None) -> dict:
    """Run the ``pending`` chains (sorted, highest priority first) on dask.distributed: a
    LocalCluster of ``n_workers`` (``scheduler`` None) or the scheduler at that address;
    ``tell(last)`` is called as the store changes.  Returns ``{chain name: (records,
    then's value)}``.  ``then`` (:func:`_chain_then`) runs as a task of its own once
    every chain has been handed out: on a worker whose last chain is done while the
    others still solve theirs (on the quick report the workers' last chains end up to
    5 s apart), not in the middle of the sweep."""
    from dask.distributed import Client, LocalCluster, wait
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0")
        client = Client(cluster)
    else:
        client = Client(scheduler)
    out, values = {}, {}
    root = str(store.root.resolve())
    try:
        # Chains go to dask only as threads free up, highest priority first.  Submitted
        # all at once, dask does not keep the order: it queues large task groups on the
        # scheduler but hands small ones straight to the workers, whose local queues then
        # run ahead of the queued ones whatever their priority (a full-plan run did its
        # one-scene FEM chains, priority 3000, after the lattice's ε = 0.20 chains, 0).
        queue = list(pending)            # sorted, highest priority first
        futs, thens = {}, {}
        solved = []                      # chains done whose ``then`` is not yet submitted
        last = ""
        remaining = set()
        while queue or remaining:
            room = max(1, sum(client.nthreads().values())) - len(remaining)
            while queue and room > 0:
                c = queue.pop(0)
                f = client.submit(run_chain, c, root, retry_failed,
                                  pure=False, key=f"chain-{c.name}-{chain_keys(c)[-1][:8]}",
                                  priority=prio(c))
                futs[f] = c
                remaining.add(f)
                room -= 1
            ready = [f for f in remaining if f.done()]
            for f in ready:
                remaining.discard(f)
                if f in thens:
                    values[thens[f]] = _then_value(f, thens[f])
                    continue
                out[futs[f].name] = f.result()   # re-raises a worker's error
                if then is not None:
                    solved.append(futs[f])
            if not queue:
                # every chain handed out: what follows each goes to whichever worker is free
                for c in solved:
                    tf = client.submit(_chain_then, c, root, then, pure=False,
                                       key=f"then-{c.name}-{chain_keys(c)[-1][:8]}", priority=-10 ** 6)
                    thens[tf] = c.name
                    remaining.add(tf)
                solved = []
            last = tell(last)
            if remaining and not ready:
                # back as soon as a chain ends (its worker is idle until the next is
                # submitted; polling every ``poll`` s cost a second per chain), at most
                # ``poll`` s later to say the progress
                try:
                    wait(list(remaining), timeout=poll, return_when="FIRST_COMPLETED")
                except TimeoutError:        # dask's is the built-in one
                    pass
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return {name: (recs, values.get(name)) for name, recs in out.items()}


def _then_value(future, name: str):
    """A ``then`` task's value; None where its worker failed (logged: the chain's
    equilibria are stored, and the caller does that work itself)."""
    try:
        return future.result()
    except Exception as e:  # noqa: BLE001
        log.warning("chain %s: what follows it failed on its worker (%s: %s); left to the caller", name,
                    type(e).__name__, e)
        return None


def _check_sweep(chains: list, scheduler, n_workers) -> None:
    names = [c.name for c in chains]
    if len(set(names)) != len(names):
        raise OptionError(f"chain names must be unique: {names}")
    if scheduler is None and (isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1):
        raise OptionError(f"--workers must be a whole number >= 1, got {n_workers!r}")


def _chain_todo(store: Store, keys: list, retry_failed: bool) -> bool:
    """Whether a chain has a scene to solve: one not stored, or stored failed and retried."""
    for k in keys:
        if not store.has(k):
            return True
        if retry_failed and not store.meta(k)["converged"]:
            return True
    return False


def run_sweep(chains, store_dir, scheduler: str | None = None, n_workers: int = 2,
              retry_failed: bool = False, progress=None, poll: float = 2.0,
              priority=None, on_stored=None, then=None) -> SweepReport:
    """Run every chain (in parallel on dask.distributed, each chain sequential).

    Parameters
    ----------
    chains : list of Chain
    store_dir : path of the store (shared by all workers)
    scheduler : None (a LocalCluster of ``n_workers`` single-threaded processes), a
        scheduler address ``"tcp://host:port"``, or ``"serial"`` (this process).
    progress : callable(str), optional
        Receives a progress line (per chain and total) when the store changes
        (default: logged at INFO level).
    on_stored : callable(done, total, detail), optional
        The same progress as numbers: scenes stored, scenes planned, and the per-chain
        counts as text (e.g. for a progress bar, :func:`sweep_bar`).
    priority : callable(Chain) -> number, optional
        Chains with higher values start first (default: the longest first, since a
        chain is sequential and the longest bounds the wall time).
    then : callable(Chain, store_dir) -> object, optional
        Run for each chain this sweep solves, on one thread, once the chain is done:
        work on its stored equilibria that would otherwise wait for the whole sweep (the
        report's measurements, :func:`comparisons.paper.analysis.measure_chain`).  On
        dask it is a task of its own, started once every chain has been handed out, so
        a worker whose chains are done does it while another still solves
        (:func:`_run_on_dask`); serially, after each chain.  Picklable.  Its values are
        the report's ``then``, by chain name; a chain whose ``then`` failed (logged) or
        that needed no solving has none.
    """
    chains = list(chains)
    _check_sweep(chains, scheduler, n_workers)
    store = Store(store_dir)
    keys = [chain_keys(c) for c in chains]
    t0 = time.perf_counter()
    say = progress or (lambda line: log.info(line))

    def tell(last=None):
        """Say the progress line (unless its counts are ``last``); returns the counts."""
        done, total, detail = _progress_counts(chains, keys, store)
        if detail != last:
            say(f"[{time.perf_counter() - t0:7.1f} s] total {done}/{total} | " + detail)
            if on_stored is not None:
                on_stored(done, total, detail)
        return detail

    prio = priority or (lambda c: len(c.scenes))
    pending = sorted((c for c, ks in zip(chains, keys) if _chain_todo(store, ks, retry_failed)),
                     key=lambda c: -prio(c))
    done_records = {c.name: None for c in chains}
    after = {}
    if pending and scheduler == "serial":
        for c in pending:
            done_records[c.name] = run_chain(
                c, store.root, retry_failed,
                on_solved=lambda i, r: tell())
            after[c.name] = _chain_then(c, store.root, then)      # None without ``then``
    elif pending:
        ran = _run_on_dask(pending, store, scheduler, n_workers, retry_failed, prio, tell, poll, then)
        for name, (recs, value) in ran.items():
            done_records[name] = recs
            after[name] = value
    records: list = []
    for c, ks in zip(chains, keys):
        recs = done_records[c.name]
        if recs is None:    # nothing to do: every scene stored
            recs = [{"chain": c.name, "index": i, "key": k, "status": "stored",
                     "converged": store.meta(k)["converged"]} for i, k in enumerate(ks)]
        records.extend(recs)
    cpu = sum(r.get("cpu_s", 0.0) for r in records if r["status"] in ("computed", "failed"))
    rep = SweepReport(records, time.perf_counter() - t0, cpu,
                      {name: v for name, v in after.items() if v is not None})
    tell()
    say(rep.summary())
    return rep


def chain_results(chain: Chain, store_dir) -> list:
    """The stored equilibria of ``chain`` in order (None where missing)."""
    store = Store(store_dir)
    return [store.load(k) if store.has(k) else None for k in chain_keys(chain)]


# ------------------------------------------------------------------------ CLI
def load_sweep(path) -> list[Chain]:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise OptionError(f"sweep plan {path}: not a readable JSON file ({e})") from None
    chains = data.get("chains") if isinstance(data, dict) else None
    if not isinstance(chains, list) or not chains:
        raise OptionError(f'sweep plan {path}: needs a non-empty list "chains"')
    out = []
    for i, c in enumerate(chains):
        try:
            out.append(Chain.from_dict(c))
        except (KeyError, TypeError) as e:
            raise OptionError(f"sweep plan {path}: chain {i} lacks or mistypes {e}") from None
        except (OptionError, SceneError) as e:
            raise OptionError(f"sweep plan {path}: {e}") from None
    names = [c.name for c in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise OptionError(f"sweep plan {path}: chain names must be unique, repeated: {dup}")
    return out


def save_sweep(chains, path) -> None:
    Path(path).write_text(json.dumps({"chains": [c.to_dict() for c in chains]}, indent=1))


@contextlib.contextmanager
def sweep_bar(args=None, desc: str = "sweep"):
    """A progress bar over a sweep's stored states (tqdm, stderr, off with ``-q``);
    yields the ``on_stored`` callback of :func:`run_sweep`."""
    with progress_bar(args, total=None, desc=desc, unit="state") as bar:
        def on_stored(done, total, detail):
            bar.total = total
            bar.n = done
            bar.set_postfix_str(detail, refresh=False)
            bar.refresh()
        yield on_stored


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m comparisons.sweep", description=__doc__.split("\n\n")[0])
    p.add_argument("sweep", help="sweep description (JSON: {'chains': [...]})")
    p.add_argument("--store", required=True, help="directory of the stored equilibria")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scheduler", help="address of an existing dask scheduler (tcp://host:port)")
    g.add_argument("--serial", action="store_true", help="run the chains in this process")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    p.add_argument("--retry-failed", action="store_true", help="solve stored failures again")
    add_output_arguments(p, json_help="print the counts and the per-scene records as one JSON object",
                         exit_status="exit status: 0 every scene stored converged, 1 some failed, "
                                     "were skipped or are being solved by another worker, 2 bad input")
    return p


def _main(ns) -> int:
    try:
        chains = load_sweep(ns.sweep)
    except (KeyError, TypeError, json.JSONDecodeError) as e:
        raise OptionError(f"{ns.sweep} is not a sweep description ({type(e).__name__}: {e})") from e
    with sweep_bar(ns) as on_stored:
        rep = run_sweep(chains, ns.store, scheduler="serial" if ns.serial else ns.scheduler,
                        n_workers=ns.workers, retry_failed=ns.retry_failed, on_stored=on_stored)
    if ns.json:
        counts = {k: rep.count(k) for k in ("computed", "stored", "failed", "skipped", "locked")}
        def clean(v):
            return None if isinstance(v, float) and not math.isfinite(v) else v
        records = [{k: clean(v) for k, v in r.items()} for r in rep.records]
        print(json.dumps({"scenes": len(rep.records), **counts, "wall_s": rep.wall_s,
                          "cpu_s": rep.cpu_s, "records": records}, indent=1, default=float))
    else:
        print(rep.summary())
    ok = all(rep.count(k) == 0 for k in ("failed", "skipped", "locked"))
    return EXIT_CERTIFIED if ok else EXIT_NOT_CERTIFIED


def main(argv=None) -> int:
    return command(build_parser, _main, argv)


if __name__ == "__main__":
    sys.exit(main())
