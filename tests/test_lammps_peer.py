"""The LAMMPS peer of the benchmark (lattice.lammps_peer): LAMMPS's bonds, dihedrals,
rim callback and setforce fixes are the project's energy, term by term and force by
force; its CG lands on Newton's energy; without LAMMPS ``--peer lammps`` says how to
install it and exits 2.  LAMMPS is optional (``pip install '.[peer]'``): the tests that
need it are skipped without it, the refusal is tested always."""

import importlib.util
import json
import sys

import numpy as np
import pytest

from lattice.energy import LatticeEnergy
from lattice.scene import Scene
from lattice.sheet import hexagon_sheet
from lattice.solve import developable_state



def _have_lammps() -> bool:
    try:
        return importlib.util.find_spec("lammps") is not None
    except (ImportError, ValueError):       # a module blocked in sys.modules
        return False


HAVE_LAMMPS = _have_lammps()
needs_lammps = pytest.mark.skipif(not HAVE_LAMMPS, reason="LAMMPS is not installed (optional: pip install '.[peer]')")

# a tiny sheet (127 nodes) with a rim strong enough to matter at the random states
TINY = Scene(Rp=6.0, R=4.0, J=0.05, eps=0.15, Cp=1e-3, xi=0.5)


@needs_lammps
@pytest.mark.parametrize("noise", [0.0, 0.05, 0.15, 0.4])
def test_lammps_energy_and_forces_are_the_lattice_energy(noise):
    from lattice.lammps_peer import LammpsLattice
    sh = hexagon_sheet(TINY.Rp, TINY.a)
    e = LatticeEnergy(sh, TINY, tip_z=-TINY.d)
    X0 = developable_state(sh, TINY, TINY.eps)
    rng = np.random.default_rng(int(noise * 100))
    with LammpsLattice(e, X0) as lmp:
        for _ in range(3):
            X = e.full(e.reduce(X0 + noise * rng.standard_normal(X0.shape)), X0)
            lmp.set_positions(X)
            pe, F, terms = lmp.energy_forces()
            E, g = e.fun_grad(e.reduce(X), X)
            t = e.terms(X)
            assert (X[:, 2] > 0).sum() > 50 and t["rim"] > 0.02 * E      # the rim is in play
            assert pe == pytest.approx(E, rel=1e-13)
            assert terms["ebond"] == pytest.approx(t["stretch"], rel=1e-12, abs=1e-15)
            assert terms["edihed"] == pytest.approx(t["bend"], rel=1e-12, abs=1e-15)
            assert terms["rim"] == pytest.approx(t["rim"], rel=1e-12)
            f = F.reshape(-1)
            assert np.max(np.abs(f[e.free] + g)) <= 1e-13 * np.max(np.abs(g))
            assert np.all(f[~e.free] == 0.0)       # the tip and the pin: setforce
            assert np.array_equal(lmp.positions(), X)


@needs_lammps
def test_a_bent_hinge_costs_J_one_minus_cos_theta_in_lammps():
    """The sign of the dihedral: the flat sheet costs nothing, and the sheet folded by θ
    along the lattice line y = 0 costs J(1 − cos θ) for each of the 12 hinges on the fold
    and nothing elsewhere (dihedral harmonic with d = +1; d = −1 would cost 2J per flat
    hinge), past θ = 90° too."""
    from lattice.lammps_peer import LammpsLattice
    sh = hexagon_sheet(TINY.Rp, TINY.a)
    e = LatticeEnergy(sh, TINY, tip_z=-TINY.d)
    X = sh.ref.copy()
    X[:, 2] = -TINY.d
    on_fold = np.sum((np.abs(X[sh.hinges[:, 0], 1]) < 1e-12) & (np.abs(X[sh.hinges[:, 1], 1]) < 1e-12))
    assert on_fold == 12
    with LammpsLattice(e, X) as lmp:
        assert abs(lmp.energy_forces()[2]["edihed"]) < 1e-13     # d = -1: 2J per hinge, 31 here
        for theta in (0.3, 1.2, 2.5):
            Y = X.copy()
            Y[:, 1] = X[:, 1] * np.where(X[:, 1] > 0, np.cos(theta), 1.0)
            Y[:, 2] = X[:, 2] + np.maximum(X[:, 1], 0.0) * np.sin(theta)
            lmp.set_positions(Y)
            assert lmp.energy_forces()[2]["edihed"] == pytest.approx(
                on_fold * TINY.J * (1 - np.cos(theta)), rel=1e-13)


@needs_lammps
def test_lammps_cg_lands_on_newtons_energy_on_the_tiny_sheet(tmp_path):
    """The peer's whole run (start, CG to 1e-10, measured by the project) on a small
    sheet's last step (331 nodes, 0.5 s of LAMMPS): the energy Newton certifies, to 1e-7
    (in fact 1e-15).  (On the 127-node sheet of Rp = 6 CG ends in another, two-lobe
    minimum, 2e-4 higher: a tiny sheet has several.)"""
    from lattice.lammps_peer import run_peer
    from lattice.minimize import Criterion
    from lattice.solve import solve
    scene = Scene(Rp=10.0, R=7.0, J=0.003)
    start = solve(scene.replace(eps=0.10))
    assert start.converged
    newton = solve(scene, start=start, crit=Criterion())
    assert newton.converged
    row = run_peer(scene, start, tol=1e-10)
    assert row["converged"], row["message"]
    assert row["max_force"] <= 1e-10 and row["lammps"]["stop"] == "force tolerance"
    assert row["energy"]["total"] == pytest.approx(newton.energy["total"], rel=1e-7)
    assert row["lammps_pe"] == pytest.approx(row["energy"]["total"], rel=1e-12)
    assert row["lobes"] == newton.lobes


def _without_lammps(monkeypatch):
    monkeypatch.setitem(sys.modules, "lammps", None)        # import lammps -> ImportError


def test_peer_lammps_without_lammps_says_how_to_install_it_and_exits_2(monkeypatch, capsys):
    from lattice import bench
    _without_lammps(monkeypatch)
    started = []
    monkeypatch.setattr(bench, "run_one", lambda *a, **k: started.append(a) or {})
    assert bench.main(["--peer", "lammps", "--methods", "newton", "--preset", "small"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: LAMMPS is not installed: pip install '.[peer]'"), err
    assert "Traceback" not in err and not started          # refused before any work


def test_the_peer_command_without_lammps_exits_2(monkeypatch, capsys, tmp_path):
    from lattice import lammps_peer
    _without_lammps(monkeypatch)
    assert lammps_peer.main(["--start", str(tmp_path), "--preset", "small"]) == 2
    err = capsys.readouterr().err
    assert "LAMMPS is not installed: pip install '.[peer]'" in err and "Traceback" not in err


def test_the_benchmark_prints_the_peer_row_its_check_and_the_ratio(monkeypatch, capsys):
    """Wiring only (no solve): the peer runs after Newton's last step even when Newton is
    not among --methods, its row is in --json, and a failed check is exit status 1."""
    from lattice import bench, lammps_peer
    monkeypatch.setattr(lammps_peer, "import_lammps", lambda: None)
    calls = []

    def fake_one(method, cap, tol, extra=()):
        calls.append((method, tuple(extra)))
        return {"converged": True, "time_s": 2.0, "energy": {"total": 1.0}, "n_fev": 3, "lobes": 1}

    energy = {"total": 1.0 + 5e-8}
    monkeypatch.setattr(bench, "run_one", fake_one)
    monkeypatch.setattr(bench, "run_peer", lambda peer, start, cap, tol, extra=(): {
        "converged": True, "time_s": 300.0, "energy": dict(energy), "n_fev": 9, "lobes": 1, "iterations": 7})
    assert bench.main(["--methods", "cg", "--peer", "lammps", "--json", "--preset", "small"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert ("newton", ("--preset", "small", "--start", calls[-1][1][-1])) in calls
    assert out["last_step"]["lammps-cg"]["time_s"] == 300.0
    c = out["peers"]["lammps-cg"]
    assert c["time_ratio_to_newton"] == 150.0 and c["energy_agrees"] and c["ok"]
    assert c["energy_rel_diff"] == pytest.approx(5e-8)
    energy["total"] = 1.0 + 2e-7                                # outside 1e-7: the check fails
    assert bench.main(["--methods", "newton", "--peer", "lammps", "--preset", "small"]) == 1
    text = capsys.readouterr().out
    assert "lammps-cg against newton" in text and "DISAGREES" in text and "150.0 x newton's" in text
    # with newton's whole path in the run: the peer's last step against it, a lower bound
    assert "last step alone against newton's whole path" in text and ">= 150 x newton's 2.00 s" in text


def test_the_benchmark_times_superlu_beside_cholmod_and_checks_its_state(monkeypatch, capsys):
    """Wiring only (no solve): --superlu runs newton's full path once more with
    DCONE_SPARSE=superlu, reports its time as a ratio and fails (status 1) when its
    energy is not CHOLMOD's."""
    from lattice import bench, linsolve
    if not linsolve.HAVE_CHOLMOD:
        pytest.skip("CHOLMOD not installed: every row already runs on SuperLU")
    monkeypatch.delenv(linsolve.SPARSE_ENV, raising=False)
    calls, energy = [], {"superlu": 1.0}

    def fake_one(method, cap, tol, extra=(), env=None):
        name = (env or {}).get(linsolve.SPARSE_ENV, "cholmod")
        calls.append((method, name))
        return {"converged": True, "time_s": 6.0 if name == "superlu" else 2.0, "n_fev": 3, "lobes": 1,
                "energy": {"total": energy["superlu"] if name == "superlu" else 1.0}, "n_factor": 26}

    monkeypatch.setattr(bench, "run_one", fake_one)
    assert bench.main(["--methods", "newton", "--superlu", "--json", "--preset", "small"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert ("newton", "superlu") in calls and out["full_path"]["newton-superlu"]["time_s"] == 6.0
    assert out["superlu"]["time_ratio_to_cholmod"] == 3.0 and out["superlu"]["ok"]
    energy["superlu"] = 1.0 + 1e-8                              # outside 1e-10: the check fails
    assert bench.main(["--methods", "newton", "--superlu", "--preset", "small"]) == 1
    text = capsys.readouterr().out
    assert "newton on SuperLU against CHOLMOD" in text and "DISAGREES" in text and "3.00 x CHOLMOD's" in text


def test_the_benchmark_repeats_a_full_path_and_reports_every_runs_time(monkeypatch, capsys):
    """Wiring only (no solve): --repeat N runs each method's full path N times; the row is
    the fastest run, with every run's solver and wall time and their medians; runs that
    reach different states are exit status 1; --repeat 0 is refused by name."""
    from lattice import bench
    times = iter([5.0, 3.0, 4.0, 9.0, 9.0, 9.0])
    energy = {"total": 1.0}

    def fake_one(method, cap, tol, extra=(), env=None):
        t = next(times, 2.0)
        return {"converged": True, "time_s": t, "wall_s": t + 1.0, "energy": dict(energy), "n_fev": 3, "lobes": 1}

    monkeypatch.setattr(bench, "run_one", fake_one)
    assert bench.main(["--methods", "newton", "--repeat", "3", "--json", "--preset", "small"]) == 0
    row = json.loads(capsys.readouterr().out)["full_path"]["newton"]
    assert row["time_s"] == 3.0 and row["wall_s"] == 4.0
    rep = row["repeats"]
    assert rep["n"] == 3 and rep["time_s"] == [5.0, 3.0, 4.0] and rep["wall_s"] == [6.0, 4.0, 5.0]
    assert rep["time_s_median"] == 4.0 and rep["wall_s_median"] == 5.0 and rep["same_state"]
    runs = iter([1.0, 1.0 + 1e-9])

    def drifting(method, cap, tol, extra=(), env=None):
        return {"converged": True, "time_s": 2.0, "wall_s": 3.0, "energy": {"total": next(runs, 1.0)},
                "n_fev": 3, "lobes": 1}

    monkeypatch.setattr(bench, "run_one", drifting)
    assert bench.main(["--methods", "newton", "--repeat", "2", "--preset", "small"]) == 1
    assert "RUNS DISAGREE" in capsys.readouterr().out
    assert bench.main(["--methods", "newton", "--repeat", "0"]) == 2
    assert "--repeat" in capsys.readouterr().err


def test_the_compiled_rim_callback_is_the_rim_law():
    """The callback's kernel against lattice.rim.rim_gradient, on both sides of the rim
    plane, on the axis and on the ring (no LAMMPS needed)."""
    from lattice.lammps_peer import _rim_forces
    from lattice.rim import rim_gradient
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-10, 10, (500, 3)) * (1, 1, 0.2),
                        [[0.0, 0.0, 0.3], [7.0, 0.0, 1e-3], [0.0, 7.0, 0.0], [7.0, 0.0, -1e-3]]])
    f = np.full_like(x, np.nan)
    E = _rim_forces(x, 7.0, 1e-3, 0.5, f)
    U, g = rim_gradient(x, 7.0, 1e-3, 0.5)
    assert E == pytest.approx(U.sum(), rel=1e-14)
    assert np.allclose(f, -g, rtol=1e-13, atol=1e-16 * np.abs(g).max())
    assert np.all(f[x[:, 2] <= 0] == 0.0)
