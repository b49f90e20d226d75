"""The hexagonal sheet cut from a triangular lattice: nodes, bonds, triangles, hinges.

Node (i, j) sits at a·(i + j/2, j·√3/2); the hexagon of side n·a (one vertex on +x)
is |i| ≤ n, |j| ≤ n, |i + j| ≤ n, which holds 3n(n+1) + 1 nodes.  Rows are ordered by
j, then i.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Sheet", "hexagon_sheet"]

SQRT3 = math.sqrt(3.0)


@dataclass(frozen=True, eq=False)
class Sheet:
    """Topology and reference geometry of a triangulated sheet.

    Attributes
    ----------
    ij : (N, 2) int
        Lattice indices of the nodes.
    ref : (N, 3) float
        Flat reference positions (z = 0).
    bonds : (B, 2) int
        Nearest-neighbour pairs (every triangle edge once).
    triangles : (T, 3) int
        Triangles, counter-clockwise seen from +z in the reference state.
    hinges : (H, 4) int
        ``(p, q, u, v)``: the edge p–q is shared by triangles (p, q, u) and (q, p, v),
        both counter-clockwise, so their normals are consistently oriented.
    hinge_tris : (H, 2) int
        The two triangles of each hinge.
    bond_tris : (B, 2) int
        The triangles each bond belongs to (−1 where the bond is on the boundary).
    a : float
        Lattice spacing.
    """

    ij: np.ndarray
    ref: np.ndarray
    bonds: np.ndarray
    triangles: np.ndarray
    hinges: np.ndarray
    hinge_tris: np.ndarray
    bond_tris: np.ndarray
    a: float

    @property
    def n_nodes(self) -> int:
        return len(self.ref)

    @property
    def centre(self) -> int:
        """Index of the node at the origin (the tip)."""
        return int(np.flatnonzero((self.ij[:, 0] == 0) & (self.ij[:, 1] == 0))[0])

    def node_at(self, i: int, j: int) -> int:
        hit = np.flatnonzero((self.ij[:, 0] == i) & (self.ij[:, 1] == j))
        if len(hit) == 0:
            raise KeyError(f"no node at lattice index ({i}, {j})")
        return int(hit[0])


def _edges_of(triangles: np.ndarray):
    """Directed edges (p→q) of each triangle with the opposite vertex."""
    t = triangles
    p = np.concatenate([t[:, 0], t[:, 1], t[:, 2]])
    q = np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    opp = np.concatenate([t[:, 2], t[:, 0], t[:, 1]])
    tri = np.tile(np.arange(len(t)), 3)
    return p, q, opp, tri


def topology(triangles: np.ndarray, n_nodes: int):
    """Bonds, hinges and their triangles from a consistently oriented triangulation."""
    p, q, opp, tri = _edges_of(triangles)
    lo, hi = np.minimum(p, q), np.maximum(p, q)
    key = lo.astype(np.int64) * n_nodes + hi
    order = np.argsort(key, kind="stable")
    ks = key[order]
    first = np.concatenate([[True], ks[1:] != ks[:-1]])
    starts = np.flatnonzero(first)
    counts = np.diff(np.concatenate([starts, [len(ks)]]))
    if np.any(counts > 2):
        raise ValueError("non-manifold triangulation: an edge is shared by more than two triangles")
    e0 = order[starts]
    bonds = np.stack([lo[e0], hi[e0]], axis=1)
    bond_tris = np.full((len(bonds), 2), -1, dtype=np.int64)
    bond_tris[:, 0] = tri[e0]
    two = counts == 2
    e1 = order[starts[two] + 1]
    bond_tris[two, 1] = tri[e1]
    # hinge (p, q, u, v): first directed edge p→q with opposite u, second must be q→p
    ha, hb = order[starts[two]], e1
    if np.any(p[ha] != q[hb]) or np.any(q[ha] != p[hb]):
        raise ValueError("triangulation is not consistently oriented")
    hinges = np.stack([p[ha], q[ha], opp[ha], opp[hb]], axis=1)
    hinge_tris = np.stack([tri[ha], tri[hb]], axis=1)
    return bonds, bond_tris, hinges, hinge_tris


def hexagon_sheet(Rp: float, a: float = 1.0) -> Sheet:
    """The hexagon of side ``Rp`` (rounded down to whole lattice spacings).

    Parameters
    ----------
    Rp : float
        Hexagon side in the same units as ``a``; one vertex on +x, centre node at 0.
    a : float
        Lattice spacing.
    """
    n = int(math.floor(Rp / a + 1e-9))
    if n < 1:
        raise ValueError(f"hexagon side Rp={Rp} is smaller than the lattice spacing a={a}")
    jj, ii = np.mgrid[-n:n + 1, -n:n + 1]
    ii, jj = ii.ravel(), jj.ravel()
    keep = np.abs(ii + jj) <= n
    ii, jj = ii[keep], jj[keep]
    ij = np.stack([ii, jj], axis=1).astype(np.int64)
    N = len(ij)
    index = -np.ones((2 * n + 1, 2 * n + 1), dtype=np.int64)
    index[ii + n, jj + n] = np.arange(N)

    def at(i, j):
        ok = (np.abs(i) <= n) & (np.abs(j) <= n) & (np.abs(i + j) <= n)
        out = -np.ones(len(i), dtype=np.int64)
        out[ok] = index[i[ok] + n, j[ok] + n]
        return out

    a0 = np.arange(N)
    # each triangle anchored at a vertex of its own, so none is missed at the border
    b_r, b_u, b_dr = at(ii + 1, jj), at(ii, jj + 1), at(ii + 1, jj - 1)
    up = np.stack([a0, b_r, b_u], axis=1)
    down = np.stack([a0, b_dr, b_r], axis=1)
    tris = np.concatenate([up[(up >= 0).all(1)], down[(down >= 0).all(1)]])
    ref = np.zeros((N, 3))
    ref[:, 0] = a * (ii + 0.5 * jj)
    ref[:, 1] = a * (SQRT3 / 2.0) * jj
    bonds, bond_tris, hinges, hinge_tris = topology(tris, N)
    return Sheet(ij=ij, ref=ref, bonds=bonds, triangles=tris, hinges=hinges,
                 hinge_tris=hinge_tris, bond_tris=bond_tris, a=float(a))
