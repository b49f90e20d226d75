"""The Hessian's sparsity pattern (:class:`lattice.sparse.ElementPattern`) and the mirror
map (:class:`lattice.energy._MirrorMap`) against a straightforward construction: a COO
matrix of ones over the local entries, summed and converted to CSR with sorted columns;
the compiled build and the numpy reference give the same arrays."""

import numpy as np
import pytest
import scipy.sparse as sp

from lattice.energy import HessianPattern, LatticeEnergy, _MirrorMap
from lattice.scene import Scene
from lattice.sheet import hexagon_sheet
from lattice.sparse import ElementPattern, segment_pattern

SCENE = Scene(Rp=8.0, R=5.2, J=0.003, eps=0.15)


@pytest.fixture(scope="module")
def sheet():
    return hexagon_sheet(SCENE.Rp, SCENE.a)


def _blocks(sheet):
    ar3 = np.arange(3)
    return [(3 * nodes[:, :, None] + ar3).reshape(len(nodes), -1)
            for nodes in (sheet.bonds, sheet.hinges, np.arange(sheet.n_nodes)[:, None])]


def _reference(rows, cols, n):
    """CSR of the summed ones at (rows, cols) and the data slot of every entry."""
    A = sp.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)).tocsr()
    A.sort_indices()
    keys = np.repeat(np.arange(n), np.diff(A.indptr)) * n + A.indices
    return A, np.searchsorted(keys, rows * n + cols)


def _check_pattern(pt, blocks, free):
    red = -np.ones(len(free), dtype=np.int64)
    red[free] = np.arange(free.sum())
    rr = np.concatenate([np.repeat(red[d], d.shape[1], axis=1).ravel() for d in blocks])
    cc = np.concatenate([np.tile(red[d], d.shape[1]).ravel() for d in blocks])
    keep = np.flatnonzero((rr >= 0) & (cc >= 0))
    A, slot = _reference(rr[keep], cc[keep], pt.n)
    assert pt.nnz == A.nnz
    assert np.array_equal(pt.indices, A.indices) and np.array_equal(pt.indptr, A.indptr)
    assert np.array_equal(pt.keep, keep) and np.array_equal(pt.slot, slot)
    full = -np.ones(len(rr), dtype=np.int64)
    full[keep] = slot
    assert np.array_equal(np.concatenate([s.ravel() for s in pt.slots]), full)
    # random symmetric blocks, assembled by bincount and scattered through the slots
    rng = np.random.default_rng(1)
    K = [rng.standard_normal((len(d), d.shape[1], d.shape[1])) for d in blocks]
    K = [k + k.transpose(0, 2, 1) for k in K]
    vals = np.concatenate([k.ravel() for k in K])[keep]
    ref = sp.coo_matrix((vals, (rr[keep], cc[keep])), shape=(pt.n, pt.n)).toarray()
    assert np.allclose(pt.assemble(K).toarray(), ref, rtol=0, atol=1e-12)
    data = np.zeros(pt.nnz)
    for k, s in zip(K, pt.slots):
        ok = s.ravel() >= 0
        np.add.at(data, s.ravel()[ok], k.ravel()[ok])
    assert np.allclose(pt.matrix(data).toarray(), ref, rtol=0, atol=1e-12)
    return pt


def _same(a, b, names):
    for name in names:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, list):
            assert all(np.array_equal(u, v) and u.dtype == v.dtype for u, v in zip(x, y)), name
        else:
            assert np.array_equal(x, y) and np.asarray(x).dtype == np.asarray(y).dtype, name


PATTERN = ["indices", "indptr", "nnz", "keep", "slot", "slots"]
MIRROR = ["hkeep", "hslot", "hindices", "hindptr", "hweight", "col", "sign", "sqrtw", "gscale"]


@pytest.mark.parametrize("mirror", [False, True])
def test_lattice_pattern_is_the_coo_sum(sheet, mirror, monkeypatch):
    E = LatticeEnergy(sheet, SCENE, mirror=mirror)
    free = E.free_all if mirror else E.free
    pts = []
    for compiled in (True, False):
        monkeypatch.setattr(ElementPattern, "compiled", compiled)
        pts.append(_check_pattern(HessianPattern(sheet, free), _blocks(sheet), free))
    _same(*pts, PATTERN)
    _same(pts[0], E.pattern, PATTERN)


def test_mirror_map_is_the_coo_sum(sheet, monkeypatch):
    """The reduced pattern is the COO sum of every entry the map sends to q; the entries
    summed are those but the below-below ones (the images of the above-above ones at a
    symmetric state, which count twice), and on a mirror-symmetric matrix the reduced
    one is PᵀHP."""
    E = LatticeEnergy(sheet, SCENE, mirror=True)
    pt, m = E.pattern, E.pattern.mirror
    rows = np.repeat(np.arange(pt.n), np.diff(pt.indptr))
    cr, cc = m.col[rows], m.col[pt.indices]
    hkeep = np.flatnonzero((cr >= 0) & (cc >= 0))
    A, hslot = _reference(cr[hkeep], cc[hkeep], m.n)
    assert np.array_equal(m.hindices, A.indices) and np.array_equal(m.hindptr, A.indptr)
    node = np.flatnonzero(E.free_all) // 3
    y = sheet.ref[node, 1]
    below = (y[rows[hkeep]] < -1e-9) & (y[pt.indices[hkeep]] < -1e-9)
    assert 0.3 < below.mean() < 0.5
    assert np.array_equal(m.hkeep, hkeep[~below]) and np.array_equal(m.hslot, hslot[~below])
    # a random matrix on the pattern made mirror-symmetric: H = (K + M K Mᵀ)/2 with M the
    # whole sheet's y → −y (partners swapped, y negated)
    rng = np.random.default_rng(2)
    K = [rng.standard_normal((len(d), d.shape[1], d.shape[1])) for d in _blocks(sheet)]
    Kd = pt.assemble([k + k.transpose(0, 2, 1) for k in K]).toarray()
    coord = np.flatnonzero(E.free_all)
    image = 3 * m.partner[coord // 3] + coord % 3
    red = -np.ones(3 * sheet.n_nodes, dtype=np.int64)
    red[coord] = np.arange(pt.n)
    M = sp.csr_matrix((np.where(coord % 3 == 1, -1.0, 1.0), (red[image], np.arange(pt.n))), shape=(pt.n, pt.n))
    Hd = 0.5 * (Kd + M @ Kd @ M.T)
    H = pt.matrix(Hd[rows, pt.indices])
    assert np.array_equal(H.toarray(), Hd)                  # it lives on the pattern
    live = np.flatnonzero(m.col >= 0)
    P = sp.csr_matrix((m.gscale[live], (live, m.col[live])), shape=(pt.n, m.n))
    assert np.allclose(E._reduce_hessian(H).toarray(), (P.T @ H @ P).toarray(), rtol=0, atol=1e-12)
    # not on a matrix that is not symmetric: the below-below entries are not summed
    Kn = pt.matrix(Kd[rows, pt.indices])
    assert not np.allclose(E._reduce_hessian(Kn).toarray(), (P.T @ Kn @ P).toarray(), rtol=0, atol=1e-6)
    monkeypatch.setattr(ElementPattern, "compiled", False)
    _same(m, _MirrorMap(sheet, E.free_all, pt), MIRROR)


def test_mirror_reduction_compiled_is_the_bincount_to_the_bit(sheet):
    """The compiled sum of the reduced Hessian (lattice._kernels.weighted_scatter) adds
    the same terms in the same order as numpy's bincount."""
    from lattice import _kernels
    E = LatticeEnergy(sheet, SCENE, mirror=True)
    m = E.pattern.mirror
    src = np.random.default_rng(4).standard_normal(E.pattern.nnz)
    data = np.zeros(len(m.hindices))
    _kernels.weighted_scatter(src, m.hkeep, m.hslot, m.hweight, data)
    assert np.array_equal(data, np.bincount(m.hslot, src[m.hkeep] * m.hweight, len(m.hindices)))


def test_generic_blocks_with_repeated_dofs(monkeypatch):
    """Blocks of several sizes, dofs repeated within an element, a random fixed set."""
    rng = np.random.default_rng(3)
    n_full = 40
    blocks = [rng.integers(0, n_full, (30, 4)), rng.integers(0, n_full, (7, 9)),
              np.arange(n_full)[:, None]]
    blocks[0][:, 1] = blocks[0][:, 0]
    free = rng.random(n_full) > 0.25
    pts = []
    for compiled in (True, False):
        monkeypatch.setattr(ElementPattern, "compiled", compiled)
        pts.append(_check_pattern(ElementPattern(blocks, free), blocks, free))
    _same(*pts, PATTERN)


def test_segment_pattern_empty():
    z = np.zeros(0, np.int64)
    for compiled in (True, False):
        indptr, indices, full, keep, slot = segment_pattern(z, z, z, z, z, 3, 2, compiled=compiled)
        assert list(indptr) == [0, 0, 0, 0] and len(indices) == len(keep) == len(slot) == 0
        assert list(full) == [-1, -1]


def test_pattern_is_kept_between_energies_of_one_sheet():
    """A new energy on the same sheet (another solve of a chain) takes this thread's last
    pattern, with its mirror map; another sheet, the same topology at other reference
    positions, another set of free coordinates or another thread builds its own."""
    import threading
    from dataclasses import replace

    s1 = hexagon_sheet(SCENE.Rp, SCENE.a)
    e1 = LatticeEnergy(s1, SCENE, mirror=True)
    e2 = LatticeEnergy(hexagon_sheet(SCENE.Rp, SCENE.a), SCENE)        # an equal sheet, built again
    assert e2.pattern is e1.pattern and e2.pattern.mirror is e1.pattern.mirror
    moved = replace(s1, ref=s1.ref * 1.01)                            # same bonds and hinges
    assert LatticeEnergy(moved, SCENE).pattern is not e1.pattern
    other = hexagon_sheet(SCENE.Rp + 1.0, SCENE.a)
    assert LatticeEnergy(other, SCENE).pattern is not e1.pattern
    back = LatticeEnergy(s1, SCENE)
    forced = LatticeEnergy(s1, SCENE, force=1e-3)                    # the tip's z is free too
    assert forced.pattern is not back.pattern and forced.n == back.n + 1
    seen = []
    t = threading.Thread(target=lambda: seen.append(LatticeEnergy(s1, SCENE, force=1e-3).pattern))
    t.start()
    t.join()
    assert seen[0] is not forced.pattern
    # the kept pattern is the one a fresh build gives
    fresh = HessianPattern(s1, back.free)
    for name in ("indptr", "indices"):
        np.testing.assert_array_equal(getattr(fresh, name), getattr(back.pattern, name))
