"""The sparse factorisation: CHOLMOD and its fallback SuperLU give the same solves, the
same positive-definiteness verdict and, through Newton, the same certified state;
``DCONE_SPARSE`` chooses between them and a bad value is refused by name."""

import numpy as np
import pytest
import scipy.sparse as sp

from lattice import linsolve
from lattice.__main__ import main as lattice_main
from lattice.scene import OptionError, Scene
from lattice.solve import solve

TINY = Scene(Rp=12, R=8, J=0.004, eps=0.12)


def _laplacian_2d(m: int) -> sp.csr_matrix:
    """The 5-point Laplacian on an m x m grid (Dirichlet): SPD, eigenvalues known."""
    T = sp.diags([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], [-1, 0, 1])
    eye = sp.identity(m)
    return sp.csr_matrix(sp.kron(T, eye) + sp.kron(eye, T))


def test_superlu_is_chosen_by_the_environment_and_solves_exactly(monkeypatch):
    m = 20
    A = _laplacian_2d(m)
    b = np.random.default_rng(0).standard_normal(m * m)
    monkeypatch.setenv(linsolve.SPARSE_ENV, "superlu")
    assert linsolve.backend() == "superlu"
    F = linsolve.factor_spd(A)
    assert F is not None
    assert np.linalg.norm(A @ F(b) - b) <= 1e-12 * np.linalg.norm(b)
    # the smallest eigenvalue of the grid Laplacian is 4 sin²(π/(2(m+1))) · 2 = λ_min:
    # A − 0.99 λ_min I is still positive definite, A − 1.01 λ_min I is not
    lam = 2 * 4 * np.sin(np.pi / (2 * (m + 1))) ** 2
    assert linsolve.factor_spd(A, -0.99 * lam) is not None
    assert linsolve.factor_spd(A, -1.01 * lam) is None


@pytest.mark.skipif(not linsolve.HAVE_CHOLMOD, reason="CHOLMOD not installed: nothing to compare SuperLU with")
def test_cholmod_and_superlu_give_the_same_solve_and_verdict(monkeypatch):
    m = 20
    A = _laplacian_2d(m)
    b = np.random.default_rng(1).standard_normal(m * m)
    lam = 2 * 4 * np.sin(np.pi / (2 * (m + 1))) ** 2
    out = {}
    for name in ("cholmod", "superlu"):
        monkeypatch.setenv(linsolve.SPARSE_ENV, name)
        assert linsolve.backend() == name
        out[name] = (linsolve.factor_spd(A, 0.5)(b), linsolve.factor_spd(A, -1.01 * lam))
    assert np.allclose(out["cholmod"][0], out["superlu"][0], rtol=1e-12, atol=1e-14)
    assert out["cholmod"][1] is None and out["superlu"][1] is None


@pytest.mark.skipif(not linsolve.HAVE_CHOLMOD, reason="CHOLMOD not installed: every solve is already SuperLU's")
def test_newton_on_superlu_certifies_the_state_cholmod_certifies(monkeypatch):
    """The fallback is no second-class path: on a tiny sheet it takes the same steps to
    the same certified d-cone (energy to 1e-12, tip force to 1e-9, one lobe)."""
    res = {}
    for name in ("cholmod", "superlu"):
        monkeypatch.setenv(linsolve.SPARSE_ENV, name)
        res[name] = solve(TINY)
    c, s = res["cholmod"], res["superlu"]
    assert c.converged and s.converged, (c.message, s.message)
    assert s.energy["total"] == pytest.approx(c.energy["total"], rel=1e-12)
    assert s.tip_force == pytest.approx(c.tip_force, rel=1e-9)
    assert s.lobes == c.lobes == 1
    assert s.iterations == c.iterations


@pytest.mark.parametrize("value", ["umfpack", "CHOLMOD2", "1"])
def test_a_bad_backend_is_refused_by_name(monkeypatch, capsys, value):
    monkeypatch.setenv(linsolve.SPARSE_ENV, value)
    with pytest.raises(OptionError, match=f"DCONE_SPARSE={value!r}"):
        linsolve.backend()
    # the command says so and exits 2, without a traceback
    assert lattice_main(["--Rp", "12", "--R", "8", "--eps", "0.12", "-q"]) == 2
    err = capsys.readouterr().err
    assert "DCONE_SPARSE" in err and value in err and "Traceback" not in err


def test_cholmod_demanded_where_it_is_missing_is_refused(monkeypatch):
    monkeypatch.setattr(linsolve, "HAVE_CHOLMOD", False)
    monkeypatch.setenv(linsolve.SPARSE_ENV, "cholmod")
    with pytest.raises(OptionError, match="not installed"):
        linsolve.backend()
    monkeypatch.setenv(linsolve.SPARSE_ENV, "auto")
    assert linsolve.backend() == "superlu"
