"""How much memory a scene will need, checked before anything is built; and the one way
jobs share the machine's cores (:func:`map_processes`, :func:`one_thread`,
:func:`run_pair`).

Measured peak resident memory of one solve on this kind of machine (Python, numpy,
scipy, CHOLMOD loaded): the lattice 229 MB at 1,261 nodes and 384 MB at 4,921
(42 KB a node); the FEM 231 MB at 969 vertices and 315 MB at 3,201 (38 KB a vertex).
:func:`estimate_bytes` takes 250 MB plus 50 KB a node, a little above both.  A scene
whose estimate exceeds the memory the machine has available is refused with the
estimate in the message, unless the caller allows it (``allow_large``).
"""

from __future__ import annotations

import math
import os

from .scene import OptionError

__all__ = ["estimate_bytes", "available_bytes", "check_size", "lattice_nodes", "BASE_BYTES", "BYTES_PER_NODE",
           "map_processes", "one_thread", "run_pair", "assembly_threads", "ASSEMBLY_ENV"]

BASE_BYTES = 250e6
BYTES_PER_NODE = 50e3


def lattice_nodes(Rp: float, a: float) -> int:
    """Nodes of the hexagonal lattice of side n = Rp/a: 3n² + 3n + 1."""
    n = int(round(Rp / a))
    return 3 * n * n + 3 * n + 1


def estimate_bytes(nodes: int) -> float:
    return BASE_BYTES + BYTES_PER_NODE * nodes


def available_bytes() -> float | None:
    """MemAvailable of /proc/meminfo (Linux), else None (then nothing is refused)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        return None
    return None


def check_size(nodes: int, what: str, allow_large: bool = False) -> float:
    """Refuse ``nodes`` nodes when their estimate exceeds the available memory; the estimate (bytes)."""
    est = estimate_bytes(nodes)
    avail = available_bytes()
    if avail is not None and est > avail and not allow_large and os.environ.get("DCONE_ALLOW_LARGE") != "1":
        raise OptionError(f"{what}: about {nodes:,} nodes needs an estimated {est / 1e9:.3g} GB, more than the "
                          f"{avail / 1e9:.3g} GB this machine has available; make the sheet smaller or coarser, "
                          "or pass allow_large=True (--allow-large) to try anyway")
    return est


def fem_vertices(scene, mesh_size: float) -> int:
    """Vertices of the graded hexagon mesh of size ``mesh_size`` (whole sheet), from the
    measured density: 1.8 vertices per s² of sheet area (969 at Rp = 20, s = 1.4)."""
    area = 1.5 * math.sqrt(3.0) * scene.Rp ** 2
    return int(1.8 * area / mesh_size ** 2)


#: how many threads the Hessian assembly runs on (the lattice's hinges, the FvK plate's
#: element matrices): 1 or 2 (``DCONE_ASSEMBLY_THREADS``; default 2 where this process may
#: run on two cores or more, else 1).  The assembly is split into the same parts whatever
#: the count (:func:`run_pair`), so the Hessian is the same to the bit on one thread or two.
ASSEMBLY_ENV = "DCONE_ASSEMBLY_THREADS"

#: set by :func:`one_thread` for the jobs that share the cores between processes
_ONE_THREAD = [False]


def assembly_threads() -> int:
    """Threads of the Hessian assembly (:data:`ASSEMBLY_ENV`); a value that is not 1 or 2
    raises :class:`lattice.scene.OptionError` naming the variable and the value (every
    command checks it before any work: :func:`lattice.linsolve.check_environment`)."""
    raw = os.environ.get(ASSEMBLY_ENV)
    if raw is None or raw.strip() == "":
        n = 2 if _cores() >= 2 else 1
    elif raw.strip() in ("1", "2"):
        n = int(raw)
    else:
        raise OptionError(f"{ASSEMBLY_ENV}={raw!r}: give 1 or 2 (threads of the Hessian assembly)")
    return 1 if _ONE_THREAD[0] else n


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


_POOL: list = [None, None]      # (executor, pid it was made in)


def run_pair(first, second) -> None:
    """``first()`` and ``second()``, at the same time on two threads when
    :func:`assembly_threads` is 2 (``second`` on a worker thread; both must release the
    GIL to gain, as the compiled kernels do), else one after the other.  They must write
    to disjoint memory: then the outcome does not depend on the thread count."""
    if assembly_threads() < 2:
        first()
        second()
        return
    from concurrent.futures import ThreadPoolExecutor
    if _POOL[0] is None or _POOL[1] != os.getpid():      # a pool does not survive a fork
        _POOL[0], _POOL[1] = ThreadPoolExecutor(max_workers=1, thread_name_prefix="dcone-assembly"), os.getpid()
    fut = _POOL[0].submit(second)
    try:
        first()
    finally:
        fut.result()


class one_thread:
    """Context manager: every BLAS and OpenMP pool of this process on one thread, and
    the Hessian assembly too, for jobs that share the machine's cores between processes
    (:func:`map_processes`, the sweeps' chains)."""

    def __enter__(self):
        from threadpoolctl import threadpool_limits
        from .linsolve import cap_cholmod_threads
        cap_cholmod_threads()     # before the limits, which restore what they found
        self._limits = threadpool_limits(1)
        self._before, _ONE_THREAD[0] = _ONE_THREAD[0], True
        return self

    def __exit__(self, *exc):
        _ONE_THREAD[0] = self._before
        self._limits.restore_original_limits()
        return False


def _one_thread_call(fn, args):
    """``fn(*args)`` on one thread (:class:`one_thread`)."""
    with one_thread():
        return fn(*args)


def _exit_at_once():
    """A worker's initializer: when the worker is told to stop, it leaves at once
    (``os._exit``) without tearing its modules down; that teardown, numba's and scipy's,
    took 0.25-0.6 s a worker, and the pool's shutdown waits for it.  Nothing is lost:
    the worker has sent its results, and multiprocessing flushes its standard streams
    before the interpreter's exit handlers run."""
    import atexit
    atexit.register(os._exit, 0)     # registered last, so run first: before any teardown


def map_processes(fn, calls, jobs: int, on_done=None) -> list:
    """``[fn(*args) for args in calls]``, ``jobs`` of them at once, each on one thread (so
    two jobs share the 2-core machine's cores); in order, with ``on_done(i, result)``
    called in this thread as each finishes.  ``fn`` must be importable.

    Where every call has a job of its own (``len(calls) <= jobs``), the last call runs in
    this process, which has its imports already, while fresh processes run the others
    (the main job: the shell here, the lattice in one process, about 1 s sooner than
    two processes); results of the others that came in meanwhile are handed to ``on_done``
    when it is done.  Otherwise ``jobs`` fresh processes take the calls in turn.  The
    processes are spawned, not forked: a fork of a process whose OpenMP or BLAS threads
    have run can deadlock.  One job, or one call, runs here on every thread."""
    calls = list(calls)
    out = [None] * len(calls)

    def done(i, value):
        out[i] = value
        if on_done is not None:
            on_done(i, value)
    if jobs <= 1 or len(calls) <= 1:
        for i, args in enumerate(calls):
            done(i, fn(*args))
        return out
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    here = len(calls) - 1 if len(calls) <= jobs else None
    spawned = [i for i in range(len(calls)) if i != here]
    pool = ProcessPoolExecutor(max_workers=min(jobs, len(spawned)), initializer=_exit_at_once,
                               mp_context=multiprocessing.get_context("spawn"))
    try:
        futures = {pool.submit(_one_thread_call, fn, calls[i]): i for i in spawned}
        if here is not None:
            done(here, _one_thread_call(fn, calls[here]))
        for f in as_completed(futures):
            done(futures[f], f.result())
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return out
