"""The sparsity pattern of a Hessian assembled from element blocks, shared by every model.

An energy that is a sum over elements (the lattice's bonds, hinges and nodes; the FEM's
triangles) has a Hessian whose entries are sums of the elements' local (m × m) blocks.
:class:`ElementPattern` is built once per set of free coordinates: the CSR structure
of the Hessian restricted to them, and for every local entry the slot of the CSR data it
adds to (−1 where a row or column is fixed), so that each assembly is one ``bincount``
(or a compiled scatter through the per-block slot maps).

The structure is built by :func:`segment_pattern`: every free row's columns are gathered
from the elements at the row, deduplicated and sorted, and each local entry's slot is
looked up in its row (compiled, a count-then-fill pass over the local entries; without
numba the same arrays from a sort of the (row, column) keys).  It also maps a pattern
through a coordinate map (the lattice's mirror-symmetric reduction).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse as sp

try:  # the compiled pattern build; the numpy reference below is used without numba
    from numba import njit
except ImportError:  # pragma: no cover
    njit = None

__all__ = ["ElementPattern", "segment_pattern"]


class ElementPattern:
    """CSR pattern of the reduced Hessian of element blocks.

    ``blocks``: a list of (E_i, m_i) integer arrays, the global coordinates of each
    element's local dofs; ``free``: bool mask over the n_full global coordinates.
    Attributes: ``n`` (free coordinates), ``nnz``, ``indices``/``indptr`` (int32 CSR),
    ``keep`` (indices of the local entries, all blocks flattened in order, with free
    row and column), ``slot`` (their CSR data slot) and ``slots[i]`` ((E_i, m_i²) slot
    of every local entry of block i, −1 where fixed).
    """

    #: build the structure with the compiled kernel (False: the numpy reference, for the tests)
    compiled = True

    def __init__(self, blocks, free: np.ndarray):
        self.free = np.asarray(free, bool).copy()
        self.n_full = len(self.free)
        red = -np.ones(self.n_full, dtype=np.int64)
        red[self.free] = np.arange(int(self.free.sum()))
        self.n = int(self.free.sum())
        # one segment per local dof (e, i): row i of element e's local block, its
        # columns the element's reduced dofs, its entries the local entries (i, ·)
        vals, seg_src, seg_len, seg_dst, sizes = [], [], [], [], []
        off = soff = 0
        for dofs in blocks:
            E, m = dofs.shape
            el = np.arange(E, dtype=np.int64)[:, None]
            vals.append(red[dofs].ravel())
            seg_src.append(np.broadcast_to(off + m * el, (E, m)).ravel())
            seg_len.append(np.full(E * m, m, dtype=np.int64))
            seg_dst.append((soff + m * m * el + m * np.arange(m)).ravel())
            sizes.append((E, m * m))
            off, soff = off + E * m, soff + E * m * m
        vals = np.concatenate(vals)
        use = vals >= 0                                   # rows of fixed dofs hold no entry
        indptr, indices, full = segment_pattern(
            vals, vals[use], *(np.concatenate(a)[use] for a in (seg_src, seg_len, seg_dst)),
            self.n, soff, compiled=self.compiled, split=False)
        self.nnz = int(indptr[-1])
        self.indices = indices.astype(np.int32)
        self.indptr = indptr.astype(np.int32)
        bounds = np.cumsum([0] + [E * mm for E, mm in sizes])
        self.slots = [full[b0:b1].reshape(E, mm) for (E, mm), b0, b1 in zip(sizes, bounds[:-1], bounds[1:])]

    @classmethod
    def reuse(cls, pattern, free: np.ndarray, *args):
        """``pattern`` when it was built for the same free coordinates, else a new one
        ``cls(*args, free)``: a pattern is built once per set of free coordinates."""
        if pattern is not None and np.array_equal(pattern.free, free):
            return pattern
        return cls(*args, free)

    @cached_property
    def keep(self) -> np.ndarray:
        """The local entries (all blocks flattened in order) with free row and column,
        found from the slot maps when first asked for: only the bincount assembly needs
        them, the compiled scatters do without (on the canonical lattice's whole sheet
        they are 5.9 M entries, with ``slot``, 0.1-0.3 s of first-touch page faults)."""
        return np.flatnonzero(self._slot_map() >= 0)

    @cached_property
    def slot(self) -> np.ndarray:
        return self._slot_map()[self.keep]

    def _slot_map(self) -> np.ndarray:
        s = [b.ravel() for b in self.slots]
        return s[0] if len(s) == 1 else np.concatenate(s)

    def matrix(self, data) -> sp.csr_matrix:
        """The (n × n) CSR matrix with this pattern and ``data``."""
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))

    def assemble(self, blocks) -> sp.csr_matrix:
        """The Hessian from dense local blocks, one (E_i, m_i, m_i) array per block kind
        (in the order of construction)."""
        vals = np.concatenate([np.asarray(b).ravel() for b in blocks])
        return self.matrix(np.bincount(self.slot, vals[self.keep], self.nnz))


def segment_pattern(vals, seg_row, seg_src, seg_len, seg_dst, n, n_slots, compiled=True, split=True):
    """CSR structure of the sum of entries given as row segments, and where each lands.

    Segment s puts the entries (``seg_row[s]``, ``vals[seg_src[s] + t]``) for
    t < ``seg_len[s]`` (columns −1: dropped); entry t of segment s is local entry
    ``seg_dst[s] + t`` of ``n_slots``.  Rows are 0…n−1 (no segment has row −1).
    Returns (indptr, indices, full, keep, slot), int64: the CSR structure of the n × n
    pattern, columns sorted within rows; the data slot of every local entry (−1:
    dropped); the local entries kept and their slots (``full[keep]``).
    ``compiled=False`` (or without numba): the same arrays from a sort of the keys.
    ``split=False``: only (indptr, indices, full)."""
    args = [np.ascontiguousarray(a, dtype=np.int64) for a in (vals, seg_row, seg_src, seg_len, seg_dst)]
    vals, seg_row, seg_src, seg_len, seg_dst = args
    if compiled and njit is not None:
        # the large outputs are allocated here: numpy's allocations of large arrays get
        # huge pages, numba's do not, and their page faults would cost more than the build
        ptr, order, indptr, n_keep = _segment_count_nb(vals, seg_row, seg_src, seg_len, n)
        indices = np.empty(indptr[-1], np.int64)
        full = np.full(int(n_slots), -1, np.int64)
        _segment_fill_nb(vals, seg_src, seg_len, seg_dst, ptr, order, indptr, indices, full)
        if not split:
            return indptr, indices, full
        keep, slot = np.empty(n_keep, np.int64), np.empty(n_keep, np.int64)
        _split_nb(full, keep, slot)
        return indptr, indices, full, keep, slot
    total = int(seg_len.sum())
    start = np.cumsum(seg_len) - seg_len
    t = np.arange(total, dtype=np.int64) - np.repeat(start, seg_len)
    col = vals[np.repeat(seg_src, seg_len) + t]
    dst = np.repeat(seg_dst, seg_len) + t
    use = np.flatnonzero(col >= 0)
    key = np.repeat(seg_row, seg_len)[use] * n + col[use]
    ukey, inv = np.unique(key, return_inverse=True)
    full = np.full(int(n_slots), -1, np.int64)
    full[dst[use]] = inv.ravel()
    indptr = np.searchsorted(ukey // max(n, 1), np.arange(n + 1)).astype(np.int64)
    if not split:
        return indptr, (ukey % max(n, 1)).astype(np.int64), full
    keep = np.flatnonzero(full >= 0)
    return indptr, (ukey % max(n, 1)).astype(np.int64), full, keep, full[keep]


def _segment_count_py(vals, seg_row, seg_src, seg_len, n):
    """The segments sorted by row (counting sort: ``order`` from ``ptr``), the CSR row
    pointer of the distinct columns of each row and the number of kept local entries."""
    n_seg = len(seg_row)
    ptr = np.zeros(n + 1, np.int64)
    for s in range(n_seg):
        ptr[seg_row[s] + 1] += 1
    for r in range(n):
        ptr[r + 1] += ptr[r]
    order = np.empty(n_seg, np.int64)
    fill = ptr[:-1].copy()
    for s in range(n_seg):
        r = seg_row[s]
        order[fill[r]] = s
        fill[r] += 1
    stamp = np.full(n, -1, np.int64)
    indptr = np.zeros(n + 1, np.int64)
    n_keep = c = k = 0
    for r in range(n):
        if not (r > 0 and _same_segments_nb(ptr, order, seg_src, seg_len, r - 1, r)):
            c = k = 0                 # else the row of the previous one (c, k as they are)
            for p in range(ptr[r], ptr[r + 1]):
                s = order[p]
                for t in range(seg_src[s], seg_src[s] + seg_len[s]):
                    d = vals[t]
                    if d >= 0:
                        k += 1
                        if stamp[d] != r:
                            stamp[d] = r
                            c += 1
        n_keep += k
        indptr[r + 1] = indptr[r] + c
    return ptr, order, indptr, n_keep


def _segment_fill_py(vals, seg_src, seg_len, seg_dst, ptr, order, indptr, indices, full):
    """Fill ``indices`` (each row's distinct columns, sorted) and ``full`` (the slot of
    every entry of every segment; left as is where the column is dropped)."""
    n = len(indptr) - 1
    stamp = np.full(n, -1, np.int64)
    pos = np.zeros(n, np.int64)                   # a column's place in the current row
    for r in range(n):
        b0 = indptr[r]
        if r > 0 and _same_segments_nb(ptr, order, seg_src, seg_len, r - 1, r):
            indices[b0:indptr[r + 1]] = indices[indptr[r - 1]:b0]      # pos holds
        else:
            c = b0
            for p in range(ptr[r], ptr[r + 1]):
                s = order[p]
                for t in range(seg_src[s], seg_src[s] + seg_len[s]):
                    d = vals[t]
                    if d >= 0 and stamp[d] != r:
                        stamp[d] = r
                        indices[c] = d
                        c += 1
            indices[b0:c].sort()
            for q in range(b0, c):
                pos[indices[q]] = q - b0
        for p in range(ptr[r], ptr[r + 1]):
            s = order[p]
            src, dst = seg_src[s], seg_dst[s]
            for t in range(seg_len[s]):
                d = vals[src + t]
                if d >= 0:
                    full[dst + t] = b0 + pos[d]


def _same_segments_py(ptr, order, seg_src, seg_len, a, b):
    """Whether rows a and b gather the same segments of columns (the rows of one node's
    coordinates): then their columns are the same."""
    if ptr[a + 1] - ptr[a] != ptr[b + 1] - ptr[b]:
        return False
    for p in range(ptr[b + 1] - ptr[b]):
        sa, sb = order[ptr[a] + p], order[ptr[b] + p]
        if seg_src[sa] != seg_src[sb] or seg_len[sa] != seg_len[sb]:
            return False
    return True


def _split_py(full, keep, slot):
    """``keep``: the indices of the entries of ``full`` ≥ 0, ``slot``: those entries."""
    k = 0
    for i in range(len(full)):
        if full[i] >= 0:
            keep[k] = i
            slot[k] = full[i]
            k += 1


if njit is not None:
    _same_segments_nb = njit(cache=True)(_same_segments_py)
    _segment_count_nb = njit(cache=True)(_segment_count_py)
    _segment_fill_nb = njit(cache=True)(_segment_fill_py)
    _split_nb = njit(cache=True)(_split_py)
