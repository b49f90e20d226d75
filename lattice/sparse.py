"""The sparsity pattern of a Hessian assembled from element blocks, shared by every model.

An energy that is a sum over elements (the lattice's bonds, hinges and nodes; the FEM's
triangles) has a Hessian whose entries are sums of the elements' local (m × m) blocks.
:class:`ElementPattern` is built once per set of free coordinates: the CSR structure
of the Hessian restricted to them, and for every local entry the slot of the CSR data it
adds to (−1 where a row or column is fixed), so that each assembly is one ``bincount``
(or a compiled scatter through the per-block slot maps).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

__all__ = ["ElementPattern"]


class ElementPattern:
    """CSR pattern of the reduced Hessian of element blocks.

    ``blocks``: a list of (E_i, m_i) integer arrays, the global coordinates of each
    element's local dofs; ``free``: bool mask over the n_full global coordinates.
    Attributes: ``n`` (free coordinates), ``nnz``, ``indices``/``indptr`` (int32 CSR),
    ``keep`` (indices of the local entries, all blocks flattened in order, with free
    row and column), ``slot`` (their CSR data slot) and ``slots[i]`` ((E_i, m_i²) slot
    of every local entry of block i, −1 where fixed).
    """

    def __init__(self, blocks, free: np.ndarray):
        self.free = np.asarray(free, bool).copy()
        self.n_full = len(self.free)
        red = -np.ones(self.n_full, dtype=np.int64)
        red[self.free] = np.arange(int(self.free.sum()))
        self.n = int(self.free.sum())
        rows, cols, sizes = [], [], []
        for dofs in blocks:
            E, m = dofs.shape
            rows.append(np.broadcast_to(dofs[:, :, None], (E, m, m)).ravel())
            cols.append(np.broadcast_to(dofs[:, None, :], (E, m, m)).ravel())
            sizes.append((E, m * m))
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        rr, cc = red[rows], red[cols]
        self.keep = np.flatnonzero((rr >= 0) & (cc >= 0))
        key = rr[self.keep] * self.n + cc[self.keep]
        ukey, slot = np.unique(key, return_inverse=True)
        self.slot = slot.ravel()
        self.nnz = len(ukey)
        self.indices = (ukey % self.n).astype(np.int32)
        self.indptr = np.searchsorted(ukey // self.n, np.arange(self.n + 1)).astype(np.int32)
        full = -np.ones(len(rows), dtype=np.int64)
        full[self.keep] = self.slot
        bounds = np.cumsum([0] + [E * mm for E, mm in sizes])
        self.slots = [full[b0:b1].reshape(E, mm) for (E, mm), b0, b1 in zip(sizes, bounds[:-1], bounds[1:])]

    @classmethod
    def reuse(cls, pattern, free: np.ndarray, *args):
        """``pattern`` when it was built for the same free coordinates, else a new one
        ``cls(*args, free)``: a pattern is built once per set of free coordinates."""
        if pattern is not None and np.array_equal(pattern.free, free):
            return pattern
        return cls(*args, free)

    def matrix(self, data) -> sp.csr_matrix:
        """The (n × n) CSR matrix with this pattern and ``data``."""
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))

    def assemble(self, blocks) -> sp.csr_matrix:
        """The Hessian from dense local blocks, one (E_i, m_i, m_i) array per block kind
        (in the order of construction)."""
        vals = np.concatenate([np.asarray(b).ravel() for b in blocks])
        return self.matrix(np.bincount(self.slot, vals[self.keep], self.nnz))
