"""How much memory a scene will need, checked before anything is built; and the one way
jobs share the machine's cores (:func:`map_processes`).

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
           "map_processes"]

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


def _one_thread_call(fn, args):
    """``fn(*args)`` with every BLAS and OpenMP pool of this process on one thread."""
    from threadpoolctl import threadpool_limits
    with threadpool_limits(1):
        return fn(*args)


def map_processes(fn, calls, jobs: int, on_done=None) -> list:
    """``[fn(*args) for args in calls]``, ``jobs`` of them at once, each in a fresh
    process on one thread (so two jobs share the 2-core machine's cores); in order,
    with ``on_done(i, result)`` called as each finishes.  ``fn`` must be importable.
    The processes are spawned, not forked: a fork of a process whose OpenMP or BLAS
    threads have run can deadlock.  One job, or one call, runs here."""
    calls = list(calls)
    out = [None] * len(calls)
    if jobs <= 1 or len(calls) <= 1:
        for i, args in enumerate(calls):
            out[i] = fn(*args)
            if on_done is not None:
                on_done(i, out[i])
        return out
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed
    with ProcessPoolExecutor(max_workers=min(jobs, len(calls)),
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(_one_thread_call, fn, args): i for i, args in enumerate(calls)}
        for f in as_completed(futures):
            i = futures[f]
            out[i] = f.result()
            if on_done is not None:
                on_done(i, out[i])
    return out
