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


_PROBE = """
import json, os
import lattice
from lattice.scene import Scene
from lattice.solve import solve
before = len(os.listdir("/proc/self/task"))
r = solve(Scene(Rp=20, R=13, J=0.003, eps=0.15))
print(json.dumps({"new_threads": len(os.listdir("/proc/self/task")) - before,
                  "limit": os.environ.get("OMP_THREAD_LIMIT"), "energy": r.energy["total"]}))
"""


def _probe(**env):
    import json
    import os
    import subprocess
    import sys
    # the Hessian assembly on one thread: the threads counted are CHOLMOD's alone
    e = {k: v for k, v in os.environ.items() if k not in ("OMP_THREAD_LIMIT", "DCONE_BLAS_THREADS")}
    e["DCONE_ASSEMBLY_THREADS"] = "1"
    p = subprocess.run([sys.executable, "-c", _PROBE], env={**e, **env}, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not linsolve.HAVE_CHOLMOD, reason="CHOLMOD not installed: no OpenMP team to cap")
@pytest.mark.skipif(not __import__("os").path.isdir("/proc/self/task"), reason="needs Linux's /proc")
def test_cholmods_openmp_team_is_capped_before_it_is_loaded():
    """CHOLMOD's supernodal loops ask for a team of 4 OpenMP threads, compiled in; only
    OMP_THREAD_LIMIT caps it, read once when the runtime loads.  Importing lattice sets it
    to DCONE_BLAS_THREADS (default 1) first: a solve then starts no thread, where with
    DCONE_BLAS_THREADS=0 (the libraries' own counts) it starts the team's three; a limit
    the user set is kept.  The state is the same either way."""
    capped, free, user = _probe(), _probe(DCONE_BLAS_THREADS="0"), _probe(OMP_THREAD_LIMIT="2")
    assert capped["limit"] == "1" and capped["new_threads"] == 0
    assert free["limit"] is None and free["new_threads"] >= 1
    assert user["limit"] == "2" and user["new_threads"] <= 1
    assert free["energy"] == pytest.approx(capped["energy"], rel=1e-12)
    assert user["energy"] == pytest.approx(capped["energy"], rel=1e-12)
