"""The one Newton's shift ladder (lattice.minimize.IdentityShift): after a failed
factorisation it skips the shifts that a Lanczos bound on the negative eigenvalue proves
cannot factor, so it lands on the shift the full tenfold ladder finds, in fewer
factorisations."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import lattice.minimize as M
from lattice.minimize import IdentityShift, NegativeCurvatureBound


def indefinite(n=3000, neg=-0.03, seed=3):
    """A sparse symmetric matrix with one well-separated negative eigenvalue near
    ``neg`` and the rest in about [1, 3]."""
    rng = np.random.default_rng(seed)
    d = rng.uniform(1.0, 3.0, n)
    d[0] = neg
    off = 0.01 * rng.standard_normal(n - 1)
    return sp.csr_matrix(sp.diags([off, d, off], [-1, 0, 1]))


def smallest(H):
    return float(spla.eigsh(H, k=1, which="SA", tol=1e-12, return_eigenvectors=False)[0])


def test_an_indefinite_matrix_does_not_factor_however_sparse():
    """A tridiagonal matrix is sparse enough that CHOLMOD, left to choose, would take a
    simplicial LDLᵀ and factor it though one eigenvalue is negative."""
    from lattice.linsolve import factor_spd
    H = indefinite()
    assert factor_spd(H, 0.0) is None and factor_spd(H, 0.01) is None
    assert factor_spd(H, 0.1) is not None


def test_the_bound_is_a_bound_and_tight_on_a_separated_mode():
    H = indefinite()
    lam = smallest(H)
    b = NegativeCurvatureBound(H).extend()
    assert b <= -lam + 1e-12
    assert b == pytest.approx(-lam, rel=1e-6)
    # a spectrum whose lowest end is clustered (a 1D Laplacian shifted down a little):
    # the Ritz value has not converged after a few steps, and the bound stays a bound
    n = 4000
    L = sp.diags([-np.ones(n - 1), 2 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]) - 1e-4 * sp.identity(n)
    L = sp.csr_matrix(L)
    probe = NegativeCurvatureBound(L)
    b1 = probe.extend(20)
    b2 = probe.extend(200)
    assert 0.0 <= b1 <= b2 <= -smallest(L) + 1e-12
    # positive definite: no bound
    assert NegativeCurvatureBound(sp.csr_matrix(sp.identity(50) * 2.0)).extend() == 0.0


def test_the_ladder_lands_on_the_full_ladders_shift_in_fewer_factorisations(monkeypatch):
    H = indefinite()
    shift = IdentityShift()
    probed = [0]
    F, mu, kind = shift.factor(H, None, None, 0.0, probed)
    # the full tenfold ladder: the same class with the bound switched off
    monkeypatch.setattr(NegativeCurvatureBound, "extend", lambda self, steps=0: 0.0)
    full = [0]
    F2, mu2, kind2 = shift.factor(H, None, None, 0.0, full)
    assert mu == mu2 and kind == kind2 == "shifted"
    assert -smallest(H) < mu <= -10 * smallest(H)     # the first decade past −λ_min
    assert full[0] == 9 and probed[0] == 2            # 0, 1e-8 … 1e-2, 0.1 against 0, 0.1
    b = np.ones(H.shape[0])
    np.testing.assert_allclose(F(b), F2(b), rtol=1e-12)
    # a positive definite matrix factors unshifted, with no probe
    calls = [0]
    monkeypatch.setattr(M, "NegativeCurvatureBound", None)
    F3, mu3, kind3 = shift.factor(sp.csr_matrix(sp.identity(40) * 3.0), None, None, 0.0, calls)
    assert (mu3, kind3, calls[0]) == (0.0, "exact", 1)
