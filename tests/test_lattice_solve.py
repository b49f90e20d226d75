"""The lattice solver on small scenes: certified single-lobe d-cones, force balance,
the lattice's symmetry, the three minimisers, load control, and its failures."""

import json
import math

import meshio
import numpy as np
import pytest

from lattice.__main__ import main as lattice_main
from lattice.minimize import Criterion
from lattice.rim import contact_pattern, ring_height
from lattice.scene import PRESETS, Scene
from lattice.solve import developable_state, solve
from lattice.sheet import hexagon_sheet

SMALL = PRESETS["small"]            # Rp = 20, R = 13, J = 0.003, eps = 0.15
TINY = Scene(Rp=12, R=8, J=0.004, eps=0.12)


@pytest.fixture(scope="module")
def small():
    return solve(SMALL)


def test_small_scene_is_a_certified_single_lobe_dcone(small):
    r = small
    assert r.converged, r.message
    assert r.max_force <= 1e-10
    assert r.energy_gap <= 1e-10 * r.energy["total"]
    assert r.min_eig > 0 and r.hessian_pd
    # vertical force balance: the tip force is carried by the rim alone
    assert r.balance < 1e-6
    assert r.tip_force > 0 and r.rim_force_total == pytest.approx(r.tip_force, rel=1e-6)
    assert r.lobes == 1 and not r.pierced
    # the buckle forms where it was seeded (+x), within one azimuthal bin
    assert abs(r.buckle_azimuth) < 2 * math.pi / 27
    # partial contact: part of the rim carries the sheet, part is lifted
    cp = contact_pattern(r.positions, SMALL.R)
    assert 0.2 < cp.contact.mean() < 0.95
    # the tip sits where it is held
    assert r.positions[hexagon_sheet(SMALL.Rp).centre, 2] == pytest.approx(-SMALL.d, abs=1e-12)
    # the lattice's own warning: where in the core |C|·a is too large to be a continuum
    assert r.diagnostics["max_curvature_a"] > 0.3 and 1.0 <= r.diagnostics["curvature_warn_radius"] < 0.5 * SMALL.R
    assert any("out to r" in w for w in r.warnings)
    assert r.eps == pytest.approx(SMALL.eps, rel=1e-12)


def test_lattice_symmetry_rotates_the_solution(small):
    """A lobe seeded at the next hexagon vertex (60°) is the same d-cone rotated: same
    energy and force to round-off level of the certificate."""
    r60 = solve(SMALL.replace(buckle_azimuth=math.pi / 3))
    assert r60.converged and r60.lobes == 1
    assert abs(r60.buckle_azimuth - math.pi / 3) < 2 * math.pi / 27
    assert r60.energy["total"] == pytest.approx(small.energy["total"], rel=1e-8)
    assert r60.tip_force == pytest.approx(small.tip_force, rel=1e-6)


def test_half_sheet_is_a_certified_symmetric_state_at_or_above_the_minimum(small):
    """The mirror half sheet gives an exactly symmetric, force-balanced equilibrium
    certified against symmetric perturbations.  The whole sheet's minimum can only be
    lower (variational); on this scene it is: its lobe turns 0.1 rad off the vertex, a
    mirror-breaking minimum, so the half sheet is not a substitute for it here."""
    from lattice.energy import mirror_partners
    h = solve(SMALL, half=True)
    assert h.converged, h.message
    assert h.half and "mirror-symmetric" in h.criterion and h.summary()["half"]
    assert h.lobes == 1 and h.balance < 1e-6 and h.min_eig > 0
    X = h.positions
    assert np.array_equal(X[mirror_partners(hexagon_sheet(SMALL.Rp))] * (1, -1, 1), X)
    assert h.energy["total"] >= small.energy["total"] * (1 - 1e-12)
    assert abs(h.buckle_azimuth) < 1e-3 < abs(small.buckle_azimuth)


def test_symmetric_path_reaches_the_same_minimum_as_the_whole_sheet_path(small):
    """Intermediate load steps on the half sheet (the default) or on the whole sheet:
    the same certified final state, found from the symmetric one where it is not."""
    w = solve(SMALL, symmetric_path=False)
    assert w.converged and all(not s["half_sheet"] for s in w.steps)
    assert [s["half_sheet"] for s in small.steps] == [True] * (len(small.steps) - 1) + [False]
    assert small.energy["total"] == pytest.approx(w.energy["total"], rel=1e-10)
    assert small.tip_force == pytest.approx(w.tip_force, rel=1e-8)
    # the same lobe up to the mirror (y → −y) the path cannot prefer
    assert abs(small.buckle_azimuth) == pytest.approx(abs(w.buckle_azimuth), abs=1e-6)


def test_the_first_step_on_the_cone_at_eps_start_is_on_the_stepped_path():
    """The first load step goes to ε = min(ε, eps_start) on the developable cone and the
    later ones by d_eps: on the small preset at ε = 0.25 the path 0.10, 0.15, 0.20, 0.25 ends
    on the state of the path in steps of 0.05 from the cone at 0.05 (energy to 1e-10,
    the same lobe), with fewer factorisations; a start beyond ε is ε itself."""
    sc = SMALL.replace(eps=0.25)
    a, b = solve(sc), solve(sc, eps_start=0.05)
    assert a.converged and b.converged and a.lobes == b.lobes == 1
    assert [s["eps"] for s in a.steps] == pytest.approx([0.10, 0.15, 0.20, 0.25])
    assert [s["eps"] for s in b.steps] == pytest.approx([0.05, 0.10, 0.15, 0.20, 0.25])
    assert a.energy["total"] == pytest.approx(b.energy["total"], rel=1e-10)
    assert a.tip_force == pytest.approx(b.tip_force, rel=1e-8)
    assert a.diagnostics["n_factor"] < b.diagnostics["n_factor"]
    c = solve(SMALL.replace(eps=0.12), eps_start=0.5)
    assert c.converged and [s["eps"] for s in c.steps] == pytest.approx([0.12])


@pytest.mark.slow
def test_a_lobe_turned_far_off_the_mirror_is_followed_to_a_certified_minimum():
    """Canonical sheet at R = 30, ε = 0.10 (~5 min): the mirror-symmetric state is a
    saddle of the whole sheet, and the finish turns the lobe 0.30 rad off the mirror
    along the lattice's slow mode in about 290 Newton iterations (measured: one run
    stopped at Newton's default 300, 5e-8 above the state another certified), then
    certifies it: lower than the symmetric state, the same from either first step."""
    sc = PRESETS["canonical"].replace(R=30.0, eps=0.10)
    r = solve(sc)
    assert r.converged and r.hessian_pd and r.lobes == 1, r.message
    assert 0.25 < abs(r.buckle_azimuth) < 0.35
    h = solve(sc, half=True)
    assert h.converged and r.energy["total"] < h.energy["total"]
    s = solve(sc, eps_start=0.05)        # the path in steps of 0.05 from the cone at 0.05
    assert s.converged and r.energy["total"] == pytest.approx(s.energy["total"], rel=1e-10)


#: a sweep scene of the paper report's h chain at ε = 0.25 (thinnest sheet, h = 0.07)
THIN_DEEP = Scene(J=0.0006125, eps=0.25)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=(
    "measured: on the canonical sheet at h = 0.07, eps = 0.25 the symmetric path ends on the mirror-symmetric "
    "state E = 8.85605e-3, F = 1.399431e-3 (57 iterations, 20 s), which the whole sheet certifies as a minimum; "
    "the whole-sheet path ends on the lobe turned 0.014 rad off the mirror, E = 8.80321e-3 (0.60 % lower), "
    "F = 1.389844e-3 (216 iterations, 187 s). The paper report's full plan differs so on 46 of 162 scenes "
    "(F 1-2.4 % higher at eps >= 0.15 on the thinner sheets)"))
def test_symmetric_path_reaches_the_whole_sheet_path_s_state_on_a_thin_deep_scene():
    r = solve(THIN_DEEP)
    w = solve(THIN_DEEP, symmetric_path=False)
    assert r.converged and w.converged
    assert r.energy["total"] == pytest.approx(w.energy["total"], rel=1e-10)
    assert r.tip_force == pytest.approx(w.tip_force, rel=1e-8)


def test_symmetric_final_state_is_certified_on_the_whole_sheet_in_one_factorisation(monkeypatch):
    """Where the whole sheet's minimum is mirror-symmetric, the symmetric path solves
    every step on the half sheet and certifies the final state on the whole sheet with
    a single factorisation of the whole sheet's Hessian: the same certified minimum as
    the path on the whole sheet."""
    import lattice.minimize as minimize_module
    sizes, factor = [], minimize_module.factor_spd

    def counted(H, shift=0.0):
        sizes.append(H.shape[0])
        return factor(H, shift)

    monkeypatch.setattr(minimize_module, "factor_spd", counted)
    r = solve(TINY)
    n_whole = 3 * hexagon_sheet(TINY.Rp).n_nodes - 4          # tip x, y, z and the pin's y held
    assert r.converged and r.hessian_pd and r.lobes == 1, r.message
    assert sizes.count(n_whole) == 1 and sizes[-1] == n_whole and len(sizes) > 10
    assert [s["half_sheet"] for s in r.steps][-1] is False
    w = solve(TINY, symmetric_path=False)
    assert r.energy["total"] == pytest.approx(w.energy["total"], rel=1e-12)
    assert r.tip_force == pytest.approx(w.tip_force, rel=1e-9)


def test_mirror_symmetric_starts_are_told_from_asymmetric_ones():
    from lattice.solve import SYMMETRIC_START_TOL, flat_state, mirror_symmetric
    sheet = hexagon_sheet(TINY.Rp)
    X = developable_state(sheet, TINY, TINY.eps)          # the buckle on the mirror line
    assert mirror_symmetric(flat_state(sheet), sheet) and mirror_symmetric(X, sheet)
    bump = X.copy()
    bump[sheet.node_at(3, 2), 2] += 0.5 * SYMMETRIC_START_TOL     # a node off the line
    assert mirror_symmetric(bump, sheet)
    bump[sheet.node_at(3, 2), 2] += 2.0 * SYMMETRIC_START_TOL
    assert not mirror_symmetric(bump, sheet)
    turned = X @ np.array([[np.cos(0.1), np.sin(0.1), 0], [-np.sin(0.1), np.cos(0.1), 0], [0, 0, 1]])
    assert not mirror_symmetric(turned, sheet)


def test_a_continued_solve_from_a_symmetric_state_takes_the_half_sheet_to_the_same_minimum(monkeypatch):
    """A solve continued from a mirror-symmetric equilibrium (a sweep's next h) solves on
    the half sheet and certifies on the whole sheet: the same minimum as continuing on the
    whole sheet (to the solver's tolerance), fewer whole-sheet factorisations; from an
    asymmetric start the whole sheet throughout."""
    import lattice.minimize as minimize_module
    start = solve(TINY)
    nxt = TINY.replace(h=TINY.h * 1.05)
    sizes, factor = [], minimize_module.factor_spd

    def counted(H, shift=0.0):
        sizes.append(H.shape[0])
        return factor(H, shift)

    monkeypatch.setattr(minimize_module, "factor_spd", counted)
    n_whole = 3 * hexagon_sheet(TINY.Rp).n_nodes - 4
    half = solve(nxt, start=start)
    on_half = [n for n in sizes if n < n_whole]
    assert half.converged and half.hessian_pd and on_half and sizes.count(n_whole) <= 2, sizes
    sizes.clear()
    whole = solve(nxt, start=start, symmetric_path=False)
    assert all(n == n_whole for n in sizes) and whole.converged
    assert half.energy["total"] == pytest.approx(whole.energy["total"], rel=1e-12)
    assert half.tip_force == pytest.approx(whole.tip_force, rel=1e-8)
    np.testing.assert_allclose(half.positions, whole.positions, atol=1e-7)
    # a start turned off the mirror is continued on the whole sheet
    from dataclasses import replace
    c, s_ = np.cos(0.05), np.sin(0.05)
    turned = replace(start, positions=start.positions @ np.array([[c, s_, 0], [-s_, c, 0], [0, 0, 1]]))
    sizes.clear()
    solve(nxt, start=turned)
    assert all(n == n_whole for n in sizes)


def test_a_solve_is_reproducible_to_the_bit(small):
    """Every step is deterministic, the Lanczos start of the saddle test included: the
    same scene gives the same positions on the same machine and BLAS thread count, so
    stored sweep results can be trusted.  (Across thread counts round-off differs, and
    at a bifurcation, e.g. an unseeded axisymmetric path, it can pick the branch.)"""
    again = solve(SMALL)
    assert np.array_equal(again.positions, small.positions)
    assert again.iterations == small.iterations


@pytest.mark.slow
def test_canonical_half_sheet_reproduces_the_whole_sheet():
    """On the canonical scene the whole sheet's minimum is mirror-symmetric: the half
    sheet reproduces its energy, tip force and contact pattern."""
    sc = PRESETS["canonical"]
    w, h = solve(sc), solve(sc, half=True)
    assert w.converged and h.converged
    assert h.energy["total"] == pytest.approx(w.energy["total"], rel=1e-10)
    assert h.tip_force == pytest.approx(w.tip_force, rel=1e-8)
    assert np.max(np.abs(h.positions - w.positions)) < 1e-4
    assert h.lobes == w.lobes == 1


def test_methods_agree_on_the_same_state():
    """Newton, L-BFGS and CG from the same start under the same criterion: those that
    converge agree on the energy to 1e-8; one that does not says so."""
    sc = Scene(Rp=8, R=5, J=0.005, eps=0.12)
    crit = Criterion(tol=1e-9, gap_rtol=1e-9)
    # (seconds of CPU each; the cap is only a safety net, far above them even on a
    # loaded machine, so that the outcome never depends on the wall clock)
    results = {m: solve(sc, method=m, crit=crit, d_eps=0.12, max_time=1200)
               for m in ("newton", "lbfgs", "cg")}
    newton = results["newton"]
    assert newton.converged and newton.lobes == 1
    assert results["lbfgs"].converged
    for m, r in results.items():
        assert r.lobes == newton.lobes
        if r.converged:
            assert r.energy["total"] == pytest.approx(newton.energy["total"], rel=1e-8), m
        else:
            assert r.message and r.max_force > crit.tol or r.energy_gap > crit.gap_rtol * r.energy["total"]
        # a non-converged result still reports how far it is from certified
        assert math.isfinite(r.energy_gap)


def test_force_control_reproduces_displacement_control():
    rd = solve(TINY)
    rf = solve(TINY.replace(F=rd.tip_force))
    assert rd.converged and rf.converged and rf.lobes == 1
    assert rf.eps == pytest.approx(TINY.eps, rel=1e-6)
    assert rf.energy["total"] - rf.energy["load"] == pytest.approx(rd.energy["total"], rel=1e-8)


def test_a_rim_too_weak_is_reported_as_pierced():
    r = solve(SMALL.replace(Cp=1e-9))
    assert r.pierced and not r.converged
    assert any("rim" in w for w in r.warnings)


def test_developable_start_keeps_lengths():
    sh = hexagon_sheet(20)
    sc = SMALL
    X = developable_state(sh, sc, 0.15)
    d = np.linalg.norm(X[sh.bonds[:, 1]] - X[sh.bonds[:, 0]], axis=1)
    rho = np.hypot(*sh.ref[sh.bonds].mean(axis=1)[:, :2].T)
    far = rho > 5
    # away from the apex the map is an isometry up to the lattice's discreteness
    assert np.max(np.abs(d[far] - 1.0)) < 0.02
    cp = contact_pattern(X, sc.R)
    assert cp.lobes == 1 and abs(cp.buckle_azimuth) < 0.25


def test_contact_pattern_counts_lobes():
    th = np.linspace(-math.pi, math.pi, 4000, endpoint=False)
    for n in (1, 2, 3):
        rho = np.full_like(th, 20.0)
        lift = 5 * np.clip(np.cos(n * th), 0.3, None) - 1.5
        x = np.stack([rho * np.cos(th), rho * np.sin(th), 0.8 + lift], axis=1)
        cp = contact_pattern(x, 20.0)
        assert cp.lobes == n
    cone = np.stack([20 * np.cos(th), 20 * np.sin(th), np.full_like(th, 0.8)], axis=1)
    assert contact_pattern(cone, 20.0).lobes == 0
    # a ripple lower than a lattice spacing is no lobe, though its highest arc has a centre
    ripple = cone + np.stack([0 * th, 0 * th, 0.3 * np.clip(np.cos(th - 1.0), 0, None)], axis=1)
    cp = contact_pattern(ripple, 20.0)
    assert cp.lobes == 0 and math.isnan(cp.buckle_azimuth) and cp.lifted_width == 0.0
    assert cp.centre == pytest.approx(1.0, abs=0.02)


def test_contact_pattern_reads_an_empty_lobe_centre_as_lifted():
    """At the centre of a lobe lifted steeply (ε = 0.25 on a thick sheet) the sheet turns
    up before it reaches the rim, so the ring bins there hold no point: they are part of
    the lobe (taken as the lowest height, they split it into two narrow ones).  A stray
    empty bin where the sheet rests takes its neighbours' state."""
    th = np.linspace(-math.pi, math.pi, 4000, endpoint=False)
    lift = 12.0 * np.clip(np.cos(th), 0.0, None) ** 2
    x = np.stack([20 * np.cos(th), 20 * np.sin(th), 0.8 + lift], axis=1)
    full = contact_pattern(x, 20.0)
    assert full.lobes == 1
    steep = contact_pattern(x[lift < 9.0], 20.0)          # the lobe's centre left empty
    assert np.isnan(ring_height(x[lift < 9.0], 20.0, len(steep.height), 2.0)).sum() >= 5
    assert steep.lobes == 1 and abs(steep.centre) < 0.02
    # read against the interpolated (lower) maximum, the arc is two bins wider here
    assert steep.lifted_width == pytest.approx(full.lifted_width, abs=3 * 2 * math.pi / len(full.height))
    stray = contact_pattern(x[np.abs(th - 2.5) > 0.03], 20.0)   # one empty bin in contact
    assert stray.lobes == 1 and stray.contact.sum() == full.contact.sum()


def test_cli_writes_files_and_json(tmp_path, capsys):
    code = lattice_main(["--Rp", "12", "--R", "8", "--J", "0.004", "--eps", "0.12", "--json", "-q",
                         "--out", str(tmp_path)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["converged"]
    for key in ("converged", "method", "iterations", "time_s", "energy", "tip_force", "rim_force",
                "max_force", "n_nodes", "lobes", "buckle_azimuth", "pierced", "max_curvature_a"):
        assert key in out
    assert set(out["energy"]) >= {"stretch", "bend", "rim", "total"}
    assert out["rim_force"] == pytest.approx(out["tip_force"], rel=1e-6)
    m = meshio.read(tmp_path / "lattice.vtu")
    assert m.points.shape == (out["n_nodes"], 3)
    assert {"displacement", "rim_force"} <= set(m.point_data)
    assert {"stretch_density", "bend_density"} <= set(m.cell_data)
    z = np.load(tmp_path / "lattice.npz")
    assert np.allclose(z["positions"], m.points)
    meta = json.loads((tmp_path / "lattice.json").read_text())
    assert Scene.from_dict(meta["scene"]) == TINY


def test_cli_rejects_bad_scene(capsys):
    assert lattice_main(["--R", "70", "--json"]) == 2
    assert "rim radius" in capsys.readouterr().err


def test_certificate_tells_a_flat_mode_from_a_saddle():
    """A zero eigenvalue (to round-off) is a flat mode and passes; a negative one beyond
    the shift is a saddle and fails, with its direction."""
    import scipy.sparse as sps
    from lattice.minimize import Objective, certify

    def cert(eigs):
        A = sps.diags(np.asarray(eigs, float)).tocsr()
        obj = Objective(lambda q: (0.5 * q @ (A @ q), A @ q), lambda q: A)
        q = np.zeros(len(eigs))
        return certify(obj, q, 0.0, np.zeros(len(eigs)), Criterion())
    flat = cert([3.0, 1.0, 2.0, -5e-13])
    assert flat.ok and flat.pd and abs(flat.min_eig) < 1e-12
    saddle = cert([3.0, 1.0, 2.0, -1e-6])
    assert not saddle.ok and not saddle.pd and saddle.min_eig == pytest.approx(-1e-6, rel=1e-6)
    assert abs(saddle.eigvec[3]) == pytest.approx(1.0, abs=1e-6)


def test_certificates_smallest_eigenvalue_is_exact_with_few_lanczos_vectors():
    """The certificate's shift-invert Lanczos keeps only CERTIFY_NCV vectors: on a chain
    Laplacian (λ_min = 2 − 2cos(π/(n+1)), known) it finds λ_min to 1e-8, and below a
    cluster of three eigenvalues 1e-6 apart (relative) it still returns the smallest."""
    import scipy.sparse as sps
    from lattice.minimize import CERTIFY_NCV, Objective, certify
    assert CERTIFY_NCV < 20                 # fewer than ARPACK's default

    def cert(A):
        obj = Objective(lambda q: (0.5 * q @ (A @ q), A @ q), lambda q: A)
        n = A.shape[0]
        return certify(obj, np.zeros(n), 0.0, np.zeros(n), Criterion())
    n = 3000
    lap = sps.diags([-np.ones(n - 1), 2.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1]).tocsr()
    c = cert(lap)
    assert c.ok and c.pd and c.min_eig == pytest.approx(2 - 2 * math.cos(math.pi / (n + 1)), rel=1e-8)
    cluster = sps.block_diag([sps.diags([1.000002e-7, 1e-7, 1.000001e-7]), lap]).tocsr()
    c = cert(cluster)
    assert c.pd and c.min_eig == pytest.approx(1e-7, rel=1e-8)
    assert abs(c.eigvec[1]) == pytest.approx(1.0, abs=1e-3)


def test_cholmod_s_blas_can_be_limited_without_touching_numpy_s():
    """lattice.linsolve.limit_cholmod_blas (DCONE_BLAS_THREADS, default 1) sets the
    OpenMP runtime and the BLAS that CHOLMOD runs on and leaves numpy's own BLAS."""
    from threadpoolctl import threadpool_info
    from lattice import linsolve
    if not linsolve.HAVE_CHOLMOD:
        pytest.skip("CHOLMOD not installed: SuperLU runs no BLAS threads of its own")

    def counts():
        return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] in ("blas", "openmp")}
    before = counts()
    try:
        done = linsolve.limit_cholmod_blas(1)
        after = counts()
        assert done and all(after[p] == 1 for p in done)
        openmp = [i["filepath"] for i in threadpool_info() if i["user_api"] == "openmp"]
        assert all(p in done for p in openmp)                                    # CHOLMOD's OpenMP
        assert all(after[p] == n for p, n in before.items() if p not in done)      # numpy's untouched
        assert not any("numpy" in p or "scipy" in p for p in done)
    finally:
        for p in done:
            linsolve.limit_cholmod_blas(before[p])


@pytest.mark.parametrize("context", ["one_thread", "command"])
def test_cholmod_s_thread_cap_outlives_a_context_that_restores_the_threads(context, monkeypatch):
    """The cap is set once per process: set first inside a context that limits the threads
    and restores them (a command run in the process, one_thread), it was undone at the
    context's end, and CHOLMOD's OpenBLAS ran on two threads for the rest of the process
    (other bits: a command run before the models' report of test_models changed it)."""
    import scipy.sparse as sps
    from threadpoolctl import threadpool_info
    from lattice import linsolve
    from lattice.__main__ import build_parser
    from lattice.cli import command
    from lattice.resources import one_thread
    if not linsolve.HAVE_CHOLMOD or linsolve.BLAS_THREADS <= 0:
        pytest.skip("CHOLMOD not installed, or DCONE_BLAS_THREADS=0: no cap to keep")

    def counts():
        return {i["filepath"]: i["num_threads"] for i in threadpool_info() if i["user_api"] in ("blas", "openmp")}
    before = counts()
    done = linsolve.limit_cholmod_blas(2)            # as a fresh process finds them
    monkeypatch.setattr(linsolve, "_limited", False)
    lap = sps.diags([-np.ones(99), 2.0 * np.ones(100), -np.ones(99)], [-1, 0, 1]).tocsr()
    try:
        if context == "one_thread":
            with one_thread():
                assert linsolve.factor_spd(lap) is not None
        else:
            assert command(build_parser, lambda args: 0 if linsolve.factor_spd(lap) else 1, ["-q"]) == 0
        after = counts()
        assert all(after[p] == linsolve.BLAS_THREADS for p in done), {p: after[p] for p in done}
    finally:
        for p in done:
            linsolve.limit_cholmod_blas(before[p])


def test_the_command_loads_the_whole_sheet_at_every_step_when_asked(tmp_path, capsys):
    """``--whole-sheet-path``: every load step on the whole sheet (the sweeps' protocol);
    the default takes the load steps on the mirror half sheet.  On this tiny sheet both
    end in the same certified state (energy to 1e-12); with --half it is refused by name."""
    base = ["--Rp", "12", "--R", "8", "--J", "0.004", "--eps", "0.12", "--eps-start", "0.06", "-q"]
    runs = {}
    for name, extra in (("symmetric", []), ("whole", ["--whole-sheet-path"])):
        out = tmp_path / name
        assert lattice_main(base + extra + ["--out", str(out)]) == 0
        runs[name] = json.loads((out / "lattice.json").read_text())
    sym, whole = runs["symmetric"]["steps"], runs["whole"]["steps"]
    assert len(sym) == len(whole) >= 2
    assert all(s["half_sheet"] for s in sym[:-1]) and not sym[-1]["half_sheet"]   # the final on the whole
    assert not any(s["half_sheet"] for s in whole)
    assert runs["whole"]["energy"]["total"] == pytest.approx(runs["symmetric"]["energy"]["total"], rel=1e-12)
    capsys.readouterr()
    assert lattice_main(base + ["--half", "--whole-sheet-path"]) == 2
    err = capsys.readouterr().err
    assert "--half" in err and "--whole-sheet-path" in err and "Traceback" not in err


def test_a_path_stopped_by_time_names_the_option_that_stopped_it():
    """Out of time, the verdict names the cap, the path's max_time or the step's
    step_max_time, not the seconds left for the last step (negative where the path's
    time ran out before that step began)."""
    r = solve(TINY, max_time=1e-9)
    assert not r.converged and r.message.startswith("time limit (max_time = 1e-09 s)"), r.message
    r = solve(TINY, step_max_time=1e-9)
    assert not r.converged and r.message.startswith("time limit (step_max_time = 1e-09 s)"), r.message


def test_a_start_from_another_rim_radius_is_lowered_with_its_cone(monkeypatch):
    """A stored equilibrium continued to another rim radius (an R chain) starts lowered
    by ε₀ΔR, the scale-free cone's move with its rim; at the same R it is the stored
    state.  It reaches the state of a fresh solve of the new scene, in fewer Newton
    iterations than from the state with its tip moved alone."""
    import importlib
    from lattice.solve import start_positions
    solve_module = importlib.import_module("lattice.solve")
    start = solve(TINY)
    nxt = TINY.replace(R=9.0)
    lowered = start_positions(start, nxt)
    np.testing.assert_array_equal(lowered[:, :2], start.positions[:, :2])
    np.testing.assert_allclose(lowered[:, 2], start.positions[:, 2] - start.eps * 1.0, rtol=0, atol=1e-15)
    assert np.array_equal(start_positions(start, TINY.replace(h=TINY.h * 1.1)), start.positions)
    a = solve(nxt, start=start)
    monkeypatch.setattr(solve_module, "start_positions", lambda s, sc: np.array(s.positions, float))
    b = solve(nxt, start=start)
    fresh = solve(nxt)
    assert a.converged and b.converged and fresh.converged
    assert a.energy["total"] == pytest.approx(fresh.energy["total"], rel=1e-12)
    assert a.buckle_azimuth == pytest.approx(fresh.buckle_azimuth, abs=1e-9)
    assert a.iterations < b.iterations, (a.iterations, b.iterations)      # 9 against 11 here
