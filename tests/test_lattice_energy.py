"""Energy terms of the lattice: the independent reference values, finite-difference
checks of every gradient and Hessian, and the zero modes of the flat sheet."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from lattice import energy as EN
from lattice.energy import (LatticeEnergy, bend_energy, bend_gradient, bend_hessian,
                            stretch_energy, stretch_gradient, stretch_hessian)
from lattice.rim import rim_energy, rim_gradient, rim_hessian, rim_hessian_psd
from lattice.scene import Scene
from lattice.sheet import hexagon_sheet

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def reference():
    meta = json.loads((DATA / "lattice_energy_check.json").read_text())
    z = np.load(DATA / "lattice_energy_check.npz")
    return meta, {k: z[k] for k in z.files}


def _matched(sheet, arrays):
    """Deformed positions in the sheet's row order, matched by lattice index."""
    key = {tuple(r): i for i, r in enumerate(arrays["lattice_ij"])}
    perm = np.array([key[tuple(r)] for r in sheet.ij])
    assert np.allclose(arrays["reference_xy"][perm], sheet.ref[:, :2], atol=1e-12)
    return arrays["deformed_xyz"][perm]


def test_reference_energies_to_1e12(reference):
    meta, arrays = reference
    s = meta["scene"]
    sheet = hexagon_sheet(s["Rp"])
    assert sheet.n_nodes == len(arrays["reference_xy"]) == 3 * 60 * 61 + 1
    X = _matched(sheet, arrays)
    scene = Scene(Rp=s["Rp"], R=s["R"], k=s["k"], J=s["J"], Cp=s["Cp"], xi=s["xi"])
    terms = LatticeEnergy(sheet, scene, tip_z=s["tip_z"]).terms(X)
    for name, ref in meta["energies"].items():
        assert terms[name] == pytest.approx(ref, rel=1e-12), name


def test_hexagon_topology():
    n = 7
    sh = hexagon_sheet(n)
    assert sh.n_nodes == 3 * n * (n + 1) + 1
    assert len(sh.triangles) == 6 * n * n
    assert len(sh.bonds) - len(sh.hinges) == 6 * n        # boundary edges
    # Euler characteristic of a disc
    assert sh.n_nodes - len(sh.bonds) + len(sh.triangles) == 1
    # every triangle is counter-clockwise and equilateral in the reference
    t = sh.triangles
    e1 = sh.ref[t[:, 1]] - sh.ref[t[:, 0]]
    e2 = sh.ref[t[:, 2]] - sh.ref[t[:, 0]]
    assert np.allclose(np.cross(e1, e2)[:, 2], math.sqrt(3) / 2)
    assert np.allclose(np.linalg.norm(sh.ref[sh.bonds[:, 1]] - sh.ref[sh.bonds[:, 0]], axis=1), 1.0)
    # one vertex on +x
    assert sh.node_at(n, 0) >= 0 and np.allclose(sh.ref[sh.node_at(n, 0)], (n, 0, 0))


def _random_state(sheet, amp=0.15, seed=1):
    rng = np.random.default_rng(seed)
    X = sheet.ref.copy()
    r = np.hypot(X[:, 0], X[:, 1])
    X[:, 2] = 0.05 * r ** 1.3 * np.cos(np.arctan2(X[:, 1], X[:, 0]))
    return X + amp * rng.standard_normal(X.shape)


def _fd_gradient(f, X, h=1e-6):
    g = np.zeros_like(X)
    for i in range(X.shape[0]):
        for c in range(3):
            Xp, Xm = X.copy(), X.copy()
            Xp[i, c] += h
            Xm[i, c] -= h
            g[i, c] = (f(Xp) - f(Xm)) / (2 * h)
    return g


@pytest.mark.parametrize("term", ["stretch", "bend"])
def test_gradient_matches_centred_differences(term):
    sh = hexagon_sheet(3)
    X = _random_state(sh)
    if term == "stretch":
        f = lambda Y: float(np.sum(stretch_energy(Y, sh.bonds, 1.3, 1.0)))  # noqa: E731
        E, g = stretch_gradient(X, sh.bonds, 1.3, 1.0)
    else:
        f = lambda Y: float(np.sum(bend_energy(Y, sh.hinges, 0.7)))  # noqa: E731
        E, g = bend_gradient(X, sh.hinges, 0.7)
    assert E == pytest.approx(f(X), rel=1e-14)
    gfd = _fd_gradient(f, X)
    assert np.max(np.abs(g - gfd)) < 1e-8 * max(1.0, np.max(np.abs(g)))


def test_rim_gradient_and_hessian_fd():
    rng = np.random.default_rng(3)
    R, Cp, xi = 10.0, 1e-5, 0.5
    th = rng.uniform(0, 2 * np.pi, 40)
    rho = R + rng.uniform(-1.2, 1.2, 40)
    x = np.stack([rho * np.cos(th), rho * np.sin(th), rng.uniform(0.05, 1.2, 40)], axis=1)
    U, g = rim_gradient(x, R, Cp, xi)
    assert np.allclose(U, rim_energy(x, R, Cp, xi), rtol=1e-14)
    H = rim_hessian(x, R, Cp, xi)
    h = 1e-6
    for c in range(3):
        dx = np.zeros(3)
        dx[c] = h
        gfd = (rim_energy(x + dx, R, Cp, xi) - rim_energy(x - dx, R, Cp, xi)) / (2 * h)
        assert np.allclose(g[:, c], gfd, rtol=1e-6, atol=1e-12 * np.abs(g).max())
        Hfd = (rim_gradient(x + dx, R, Cp, xi)[1] - rim_gradient(x - dx, R, Cp, xi)[1]) / (2 * h)
        assert np.allclose(H[:, :, c], Hfd, rtol=1e-5, atol=1e-9 * np.abs(H).max())
    # the law acts only on the sheet's side of the rim plane
    below = x * np.array([1, 1, -1])
    assert np.all(rim_energy(below, R, Cp, xi) == 0) and np.all(rim_gradient(below, R, Cp, xi)[1] == 0)


def test_rim_hessian_psd_part_from_the_law_s_eigenvectors_is_the_eigensolver_s():
    """The convexified rim term (each point's Hessian with its negative eigenvalues set
    to zero) from the law's own eigenvectors: the eigensolver's to round-off, positive
    semidefinite, the Hessian less only negative parts, zero below the rim plane; points
    on the axis, where e_ρ is not defined, included."""
    rng = np.random.default_rng(8)
    R, Cp, xi = 10.0, 1e-5, 0.5
    th = rng.uniform(0, 2 * np.pi, 400)
    rho = R + rng.uniform(-2.0, 2.0, 400)
    x = np.stack([rho * np.cos(th), rho * np.sin(th), rng.uniform(-0.5, 1.5, 400)], axis=1)
    x = np.vstack([x, [[0.0, 0.0, 0.4], [3.0, -4.0, 1e-3]]])
    H = rim_hessian(x, R, Cp, xi)
    lam, V = np.linalg.eigh(H)
    ref = np.einsum("mij,mj,mkj->mik", V, np.maximum(lam, 0.0), V)
    P = rim_hessian_psd(x, R, Cp, xi)
    scale = np.abs(H).max()
    assert np.max(np.abs(P - ref)) < 1e-13 * scale
    assert np.linalg.eigvalsh(P).min() > -1e-14 * scale
    assert np.linalg.eigvalsh(H - P).max() < 1e-13 * scale     # only negative parts removed
    # above the plane the law always has a negative eigenvalue, 2φ' along w: there is
    # work to do at every point
    assert np.all(lam[x[:, 2] > 0].min(axis=1) < 0)
    assert np.all(P[x[:, 2] <= 0] == 0)


@pytest.mark.parametrize("term", ["stretch", "bend"])
def test_local_hessians_match_fd_of_gradient(term):
    sh = hexagon_sheet(2)
    X = _random_state(sh, seed=5)
    grad = (lambda Y: stretch_gradient(Y, sh.bonds, 1.0, 1.0)[1]) if term == "stretch" else \
           (lambda Y: bend_gradient(Y, sh.hinges, 1.0)[1])
    if term == "stretch":
        blocks, elems = stretch_hessian(X, sh.bonds, 1.0, 1.0), sh.bonds
    else:
        blocks, elems = bend_hessian(X, sh.hinges, 1.0), sh.hinges
    n = 3 * sh.n_nodes
    H = np.zeros((n, n))
    dofs = (3 * elems[:, :, None] + np.arange(3)).reshape(len(elems), -1)
    for e in range(len(elems)):
        H[np.ix_(dofs[e], dofs[e])] += blocks[e]
    h = 1e-6
    Hfd = np.zeros((n, n))
    for j in range(n):
        Xp, Xm = X.copy().ravel(), X.copy().ravel()
        Xp[j] += h
        Xm[j] -= h
        Hfd[:, j] = (grad(Xp.reshape(-1, 3)) - grad(Xm.reshape(-1, 3))).ravel() / (2 * h)
    assert np.allclose(H, H.T, atol=1e-12)
    assert np.max(np.abs(H - Hfd)) < 1e-6 * np.max(np.abs(H))


def _without_kernels(fn):
    """``fn()`` with the compiled kernels off: the vectorised reference formulas."""
    saved = EN._kernels
    try:
        EN._kernels = None
        return fn()
    finally:
        EN._kernels = saved


def test_total_hessian_compiled_equals_reference_and_fd():
    sh = hexagon_sheet(4)
    scene = Scene(Rp=4.0, R=2.2, J=0.01, eps=0.1, Cp=1e-3, xi=0.5)
    X = _random_state(sh, amp=0.05, seed=7)
    X[:, 2] += 0.6
    en = LatticeEnergy(sh, scene)
    q = en.reduce(X)
    H = en.hessian(q, X).toarray()
    Href = _without_kernels(lambda: en.hessian(q, X).toarray())
    assert np.max(np.abs(H - Href)) < 1e-13 * np.max(np.abs(H))
    h = 1e-6
    Hfd = np.zeros_like(H)
    for j in range(len(q)):
        qp, qm = q.copy(), q.copy()
        qp[j] += h
        qm[j] -= h
        Hfd[:, j] = (en.fun_grad(qp, X)[1] - en.fun_grad(qm, X)[1]) / (2 * h)
    assert np.max(np.abs(H - Hfd)) < 1e-6 * np.max(np.abs(H))


def test_hessian_assembly_on_two_threads_is_the_same_to_the_bit(monkeypatch):
    """The hinges are assembled in three parts (all nodes above the mirror line, all
    below, the rest), the first two at the same time on two threads: they must add into
    disjoint slots of the CSR data, cover every hinge once, and give the same Hessian to
    the bit on one thread or two, equal to the reference formulas to round-off."""
    sh = hexagon_sheet(8)
    scene = Scene(Rp=8.0, R=5.0, J=0.01, eps=0.1, Cp=1e-3, xi=0.5)
    X = _random_state(sh, amp=0.3, seed=11)
    X[:, 2] += 0.6
    en = LatticeEnergy(sh, scene)
    pt = en.pattern
    above, below, rest = pt.hinge_parts
    assert len(above) == len(below) > 2 * len(rest) > 0         # the rest: 19 % here, 5 % on the canonical sheet
    assert np.array_equal(np.sort(np.concatenate(pt.hinge_parts)), np.arange(len(sh.hinges)))
    slots = [set(pt.slots_hinges[part].ravel().tolist()) - {-1} for part in (above, below)]
    assert not slots[0] & slots[1]
    q = en.reduce(X)
    H = {}
    for n in ("1", "2"):
        monkeypatch.setenv("DCONE_ASSEMBLY_THREADS", n)
        H[n] = en.hessian(q, X)
    assert np.array_equal(H["1"].data, H["2"].data)
    Href = _without_kernels(lambda: en.hessian(q, X).toarray())
    assert np.max(np.abs(H["2"].toarray() - Href)) < 1e-13 * np.max(np.abs(Href))


def test_half_sheet_hessian_assembles_no_hinge_below_the_line_on_two_threads_to_the_bit(monkeypatch):
    """The mirror half sheet's hinges: those above the line in two parts with disjoint
    slots (either side of the median x) and the rest, those across the line among them;
    none below.  The same Hessian to the bit on one thread or two, and PᵀHP of the whole
    sheet's Hessian to round-off."""
    from lattice.solve import developable_state
    sh = hexagon_sheet(8)
    scene = Scene(Rp=8.0, R=5.0, J=0.01, eps=0.1, Cp=1e-3, xi=0.5)
    en = LatticeEnergy(sh, scene, mirror=True)
    pt = en.pattern
    left, right, rest = pt.half_hinge_parts
    above, below, across = pt.hinge_parts
    assert len(left) == len(right) > 0
    assert np.array_equal(np.sort(np.concatenate(pt.half_hinge_parts)), np.sort(np.concatenate([above, across])))
    slots = [set(pt.slots_hinges[part].ravel().tolist()) - {-1} for part in (left, right)]
    assert not slots[0] & slots[1]
    X = developable_state(sh, scene, scene.eps)
    q = en.reduce(X) + 0.01 * np.random.default_rng(5).standard_normal(en.n)
    H = {}
    for n in ("1", "2"):
        monkeypatch.setenv("DCONE_ASSEMBLY_THREADS", n)
        H[n] = en.hessian(q, X)
    assert np.array_equal(H["1"].data, H["2"].data)
    Xs = en.full(q, X)
    whole = LatticeEnergy(sh, scene, tip_z=en.tip_z)
    Hw = whole.hessian(whole.reduce(Xs), Xs).toarray()
    P = np.zeros((whole.n, en.n))                   # the map q -> the whole sheet's coordinates
    for j in range(en.n):
        e = np.zeros(en.n)
        e[j] = 1.0
        P[:, j] = whole.reduce(en.full(q + e, X) - en.full(q, X) + Xs) - whole.reduce(Xs)
    ref = P.T @ Hw @ P
    assert np.max(np.abs(H["2"].toarray() - ref)) < 1e-13 * np.max(np.abs(ref))


def test_total_gradient_compiled_equals_reference():
    """The compiled stretching and bending gradients (lattice._kernels) against the
    vectorised reference formulas: the energy and every gradient entry to round-off,
    on a sheet deformed well off flat and lifted onto the rim's range."""
    sh = hexagon_sheet(6)
    scene = Scene(Rp=6.0, R=3.5, J=0.01, eps=0.1, Cp=1e-3, xi=0.5)
    X = _random_state(sh, amp=0.3, seed=3)
    X[:, 2] += 0.6
    en = LatticeEnergy(sh, scene)
    E, g = en.gradient_full(X)
    assert EN._kernels is not None
    Eref, gref = _without_kernels(lambda: en.gradient_full(X))
    assert E == pytest.approx(Eref, rel=1e-13)
    assert np.max(np.abs(g - gref)) < 1e-13 * np.max(np.abs(gref))


def test_flat_sheet_and_rigid_motions_cost_nothing():
    sh = hexagon_sheet(6)
    X = sh.ref.copy()
    for Y in (X, X + np.array([0.3, -1.2, 0.7])):
        for f in (stretch_gradient(Y, sh.bonds, 1.0, 1.0), bend_gradient(Y, sh.hinges, 1.0)):
            assert abs(f[0]) < 1e-28 and np.max(np.abs(f[1])) < 1e-14
    # any rigid rotation of a deformed sheet leaves stretching and bending unchanged
    D = _random_state(sh, amp=0.1)
    a, b = 0.4, 1.1
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    Rx = np.array([[1, 0, 0], [0, np.cos(b), -np.sin(b)], [0, np.sin(b), np.cos(b)]])
    Dr = D @ (Rz @ Rx).T + np.array([1.0, 2.0, -3.0])
    for fn, args in ((stretch_energy, (sh.bonds, 1.0, 1.0)), (bend_energy, (sh.hinges, 1.0))):
        assert np.sum(fn(Dr, *args)) == pytest.approx(np.sum(fn(D, *args)), rel=1e-12)
    # and the internal forces sum to zero (no net force, no net torque)
    g = stretch_gradient(D, sh.bonds, 1.0, 1.0)[1] + bend_gradient(D, sh.hinges, 1.0)[1]
    assert np.max(np.abs(g.sum(axis=0))) < 1e-12
    assert np.max(np.abs(np.cross(D, g).sum(axis=0))) < 1e-11


def test_mirror_energy_is_the_symmetric_restriction_with_exact_derivatives():
    """The half sheet (states symmetric under y → −y): the state it builds is exactly
    symmetric, its energy is the whole sheet's, and its gradient PᵀG and Hessian PᵀHP
    match centred differences of that energy."""
    from lattice.energy import mirror_partners
    from lattice.solve import developable_state
    sc = Scene(Rp=6, R=4, J=0.004, eps=0.1, Cp=1e-3)
    sh = hexagon_sheet(sc.Rp)
    en = LatticeEnergy(sh, sc, mirror=True)
    full = LatticeEnergy(sh, sc)
    X = developable_state(sh, sc, sc.eps)
    rng = np.random.default_rng(3)
    q = en.reduce(X) + 0.02 * rng.standard_normal(en.n)
    Xs = en.full(q, X)
    partner = mirror_partners(sh)
    assert np.array_equal(Xs[partner] * (1, -1, 1), Xs)
    assert en.fun_grad(q, X)[0] == full.fun_grad(full.reduce(Xs), Xs)[0]
    # about half the unknowns of the whole sheet
    assert 0.45 < en.n / full.n < 0.55
    g = en.fun_grad(q, X)[1]
    H = en.hessian(q, X).toarray()
    h = 1e-6
    gfd, Hfd = np.zeros_like(g), np.zeros_like(H)
    for j in range(en.n):
        qp, qm = q.copy(), q.copy()
        qp[j] += h
        qm[j] -= h
        (Ep, gp), (Em, gm) = en.fun_grad(qp, X), en.fun_grad(qm, X)
        gfd[j] = (Ep - Em) / (2 * h)
        Hfd[:, j] = (gp - gm) / (2 * h)
    assert np.max(np.abs(g - gfd)) < 1e-7 * np.max(np.abs(g))
    assert np.allclose(H, H.T, atol=1e-14)
    assert np.max(np.abs(H - Hfd)) < 1e-6 * np.max(np.abs(H))


def test_mirror_needs_the_buckle_on_the_mirror_line():
    sc = Scene(Rp=6, R=4, J=0.004, eps=0.1, buckle_azimuth=0.3)
    with pytest.raises(ValueError, match="mirror line"):
        LatticeEnergy(hexagon_sheet(sc.Rp), sc, mirror=True)
