"""How much memory a scene will need, checked before anything is built.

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

__all__ = ["estimate_bytes", "available_bytes", "check_size", "lattice_nodes", "BASE_BYTES", "BYTES_PER_NODE"]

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
