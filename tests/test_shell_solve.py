"""The Koiter shell as a solver model (dcone_fem.shell_solve): the result contract,
certificate and force balance, the mirror half sheet against the whole sheet, the result
files, the developable start and the sampled surface, and the shell against the FvK
plate where slopes are small and against the lattice (slow)."""

import json
import math

import numpy as np
import pytest

from dcone_fem.mesh import _signed_areas
from dcone_fem.shell_solve import ShellProblem, mirror_state, solve
from lattice.files import CELL_FIELDS
from lattice.result import SolveResult, load_result
from lattice.scene import PRESETS, OptionError, Scene

# the smallest scene with a single-lobe d-cone in one or two Newton steps: Rp 10, R 6
# (Rp 12, R 8 ends in two lobes for both FEM models); mesh 1.0 is R/6, the coarsest
TINY = Scene(Rp=10.0, R=6.0, J=0.003, eps=0.1)
MESH = 1.0
_WRITERS = {}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    from lattice.files import StepWriter
    pb = ShellProblem(TINY, MESH, half=True)
    steps = StepWriter(tmp_path_factory.mktemp("steps"), TINY, "shell")
    # from the plate's ε₀ = 0.05 (the shell's default start is at this scene's ε): the
    # path has steps at ε = 0.05 and 0.10, as the plate's, for the comparison with it
    from dcone_fem.solve import EPS_START as PLATE_EPS_START
    r = solve(TINY, problem=pb, on_state=steps, eps_start=PLATE_EPS_START)
    _WRITERS["tiny"] = steps
    return pb, r


@pytest.fixture(scope="module")
def shell_registered():
    """The shell in the model registry while a test needs it (for Surface.kinematics)."""
    from comparisons import models
    added = "shell" not in models.names()
    if added:
        models.register(models.Model("shell", "dcone_fem.shell_solve:solve", "FEM (Koiter shell)", half=True,
                                     kinematics="exact"))
    yield
    if added:
        models.unregister("shell")


def _measure(res):
    try:
        from comparisons.measures.measurement import measure
        from comparisons.measures.surface import Surface
    except ImportError:                      # the layout before comparisons.measures
        from comparisons.surface import Surface

        from comparisons.opening_angle import measure
    return measure(Surface.from_result(res, model=res.model))


def test_converged_and_certified(tiny):
    pb, r = tiny
    assert isinstance(r, SolveResult) and r.model == "shell"
    assert r.converged, r.message
    assert r.message == "certified equilibrium" and r.hessian_pd
    assert r.max_force <= 1e-8 and "mirror-symmetric" in r.criterion
    assert r.lobes == 1 and abs(r.buckle_azimuth) < 0.05 and not r.pierced and not r.warnings
    assert r.half and r.eps == pytest.approx(TINY.eps, rel=1e-12)
    assert r.positions[pb.mesh.tip] == pytest.approx([0.0, 0.0, -TINY.d], abs=1e-12)
    assert set(r.energy) == {"stretch", "bend", "rim", "load", "total"}
    assert r.energy["total"] == pytest.approx(r.energy["stretch"] + r.energy["bend"] + r.energy["rim"])
    assert [s["eps"] for s in r.steps] == pytest.approx([0.05, 0.1])
    d = r.diagnostics
    assert d["theory"] == "shell" and d["element"] == "argyris" and d["mesh_size"] == MESH
    assert d["n_dofs"] == pb.energy(1.0).n_free and d["tip_dofs"] == "free"
    assert d["max_slope"] > 0.3 and 0 < d["max_tilt_deg"] < 90
    assert {"n_vertices", "n_triangles", "min_angle_deg"} <= set(d["mesh"]) and d["material"]["kappa"] > 0
    assert set(r.fields) == set(CELL_FIELDS)
    for k, v in r.fields.items():
        assert v.shape == (len(r.triangles),) and np.all(np.isfinite(v)), k
    json.dumps(r.summary())


def test_step_writer_gets_the_whole_sheet(tiny):
    import meshio
    _, r = tiny
    w = _WRITERS["tiny"]
    assert [e[0] for e in w.entries] == pytest.approx([0.5, 1.0])
    m = meshio.read(w.out / w.entries[-1][1])
    assert len(m.points) == len(r.positions) and set(CELL_FIELDS) <= set(m.cell_data)


def test_force_balance(tiny):
    _, r = tiny
    # the rim carries the tip force: F = Σ F_rim,z (measured 1.6e-11 relative)
    assert r.tip_force > 0
    assert r.rim_force[:, 2].sum() == pytest.approx(r.tip_force, rel=1e-6)
    assert r.balance < 1e-6
    # the whole sheet: the mirror-line points carry no y force
    on = np.abs(r.reference[:, 1]) < 1e-12
    assert np.allclose(r.rim_force[on, 1], 0.0)


def test_energy_densities_integrate_to_energies(tiny):
    _, r = tiny
    A = _signed_areas(r.reference[:, :2], r.triangles)
    assert np.all(A > 0) and A.sum() == pytest.approx(1.5 * math.sqrt(3) * TINY.Rp ** 2, rel=1e-12)
    for k in ("stretch", "bend", "rim"):
        # the fields' rule (12 points per sub-triangle) is not the energy's: measured
        # −2.5e-6, 1.2e-6 and, the narrow ring, 1.2e-5
        assert np.sum(r.fields[f"{k}_density"] * A) == pytest.approx(r.energy[k], rel=5e-5), k


def test_mirrored_half_state_is_an_equilibrium_of_the_whole_sheet(tiny):
    # The half problem's mirror conditions and its factor 2 are right exactly when its
    # state, reflected, is an equilibrium of the whole sheet (the half mesh plus its
    # image) with the reported energy, tip force, rim forces and fields.
    pb, r = tiny
    full = ShellProblem(TINY, MESH, mesh=pb.mirror.full_mesh(pb.mesh))
    U = mirror_state(r.state, pb.space, full.space)
    e = full.energy(1.0)
    E, g = e.fun_grad(e.reduce(U))
    assert E == pytest.approx(r.energy["total"], rel=1e-12)
    assert np.abs(g).max() < 2.5e-8                  # the half was certified to 1e-8 (here 4.4e-12)
    assert -e.reaction(U, full.tip_w) == pytest.approx(r.tip_force, rel=1e-10)
    w = full.whole_sheet(e, U)                       # refine 1: the points are the vertices
    assert np.abs(w["positions"] - r.positions).max() < 1e-12
    assert np.abs(w["rim_force"] - r.rim_force).max() < 1e-12 * np.abs(r.rim_force).max()
    for k, v in w["fields"].items():
        assert np.abs(v - r.fields[k]).max() <= 1e-9 * np.abs(v).max(), k


def test_save_round_trip(tiny, tmp_path):
    import meshio
    _, r = tiny
    paths = r.save(tmp_path)
    assert load_result(tmp_path, "shell")["scene"] == TINY
    b = SolveResult.load(tmp_path, "shell")
    assert b.model == "shell" and b.converged and b.half and b.lobes == r.lobes
    assert b.tip_force == r.tip_force and b.energy == pytest.approx(r.energy)
    np.testing.assert_array_equal(b.state, r.state)
    np.testing.assert_array_equal(b.positions, r.positions)
    np.testing.assert_array_equal(b.rim_force, r.rim_force)
    for k in CELL_FIELDS:
        np.testing.assert_array_equal(b.fields[k], r.fields[k])
    assert b.diagnostics["n_dofs"] == r.diagnostics["n_dofs"] and b.diagnostics["theory"] == "shell"
    m = meshio.read(paths["vtu"])
    assert {"displacement", "rim_force"} <= set(m.point_data) and "bend_density" in m.cell_data


def test_agrees_with_the_fvk_plate_where_slopes_are_small(tiny):
    # Same scene, mesh size, rim, tip and path.  Measured shell/FvK − 1 of the tip force:
    # −0.47 % at ε = 0.05 (within the two discretisations' difference: the Morley plate
    # moves by about 1 % per mesh halving) and −3.7 % at ε = 0.10, where the slopes reach
    # 0.75 and FvK's ½∇w⊗∇w strain overestimates the stiffness of the tilted sheet.
    from dcone_fem.solve import solve as fvk_solve
    _, r = tiny
    f = fvk_solve(TINY, mesh_size=MESH, half=True)
    assert f.converged and f.lobes == 1
    F = {round(s["eps"], 6): s["tip_force"] for s in r.steps}
    G = {round(s["eps"], 6): s["tip_force"] for s in f.steps}
    d05, d10 = F[0.05] / G[0.05] - 1, F[0.1] / G[0.1] - 1
    assert abs(d05) < 0.01
    assert -0.08 < d10 < -0.02 and abs(d10) > 4 * abs(d05)


def test_held_tip_dofs_and_bad_options():
    pb = ShellProblem(TINY, MESH, half=True, tip_dofs="held")
    e = pb.energy(1.0)
    assert len(pb.tip_derivative_dofs) == 15 and not e.free[pb.tip_derivative_dofs].any()
    free = ShellProblem(TINY, MESH, half=True, mesh=pb.mesh).energy(1.0)
    assert set(e.fixed_idx) == set(free.fixed_idx) | set(pb.tip_derivative_dofs)
    assert free.free[pb.tip_derivative_dofs].sum() == 8      # 15 less the mirror line's 7 at the tip
    with pytest.raises(OptionError, match="tip_dofs"):
        solve(TINY, mesh_size=MESH, tip_dofs="clamped")
    with pytest.raises(ValueError, match="mirror line"):
        solve(TINY.replace(buckle_azimuth=0.3), mesh_size=MESH, half=True)


def test_developable_start_is_the_lattice_cone():
    # The vertex values are lattice.solve.developable_state's positions; the Argyris
    # interpolant is nearly isometric: membrane/bending energy measured 7.3e-3 here
    # (2.6e-3 on the small preset), all but 1.4e-5 of it in the elements at the apex (r < 1).
    from types import SimpleNamespace

    from dcone_fem.shell_density import membrane_density
    from lattice.solve import developable_state
    pb = ShellProblem(TINY, MESH, half=True)
    U = pb.developable_cone(0.05)
    sp_ = pb.space
    X = developable_state(SimpleNamespace(ref=np.column_stack([sp_.p, np.zeros(sp_.nv)])), TINY, 0.05)
    assert np.abs(sp_.vertex_positions(U) - X).max() < 1e-12
    t = pb.energy(0.5).terms_full(U)
    assert t["stretch"] < 1e-2 * t["bend"]
    Wm = membrane_density(sp_.quantities(U), pb.material, 0)[0] * sp_.dx
    r = np.hypot(sp_.Xq[..., 0], sp_.Xq[..., 1])
    assert Wm[r > 1.0].sum() < 1e-4 * t["bend"]


def test_sampled_surface_keeps_the_balance(tiny):
    # n² sub-triangles per element: the same state, its rim forces summing to the same
    # total, its fields integrating to the same energies, the vertices where they were
    pb, r = tiny
    fine = ShellProblem(TINY, MESH, half=True, mesh=pb.mesh, surface_refine=3)
    w = fine.whole_sheet(fine.energy(1.0), r.state)
    n_v = pb.space.nv
    assert np.abs(w["positions"][:n_v] - r.positions[:n_v]).max() < 1e-12
    assert w["rim_force"][:, 2].sum() == pytest.approx(r.rim_force[:, 2].sum(), rel=1e-12)
    assert len(w["triangles"]) == 9 * len(r.triangles)
    A = _signed_areas(w["reference"][:, :2], w["triangles"])
    assert np.all(A > 0)
    for k in ("stretch", "bend", "rim"):                 # measured −1.1e-7, −1.7e-7, −6e-8
        assert np.sum(w["fields"][f"{k}_density"] * A) == pytest.approx(r.energy[k], rel=5e-5), k


# -- the compiled kernels against their numpy references ------------------------------------

def _kernel_case():
    """The tiny half sheet as the solver has it (held tip, mirror line, dof scales, the
    rim), with a pressure and an edge couple added, at the developable cone perturbed so
    that it is compressed and sheared and its rim band sits on the law's shoulder and slope."""
    from dcone_fem.shell import EdgeCouple, ShellEnergy, boundary_facets_where
    pb = ShellProblem(TINY, MESH, half=True)
    sp_ = pb.space
    base = pb.energy(1.0)
    outer = boundary_facets_where(sp_, lambda x, y: np.hypot(x, y) > 0.8 * TINY.Rp)
    en = ShellEnergy(sp_, pb.material, fixed=dict(zip(base.fixed_idx.tolist(), base.fixed_val.tolist())),
                     pressure=1e-4, couples=[EdgeCouple(sp_, outer, 1e-3)], rim=pb.rim,
                     pattern=base.pattern, dof_scale=pb.dof_scale)
    U = pb.developable_cone(0.1) + 0.02 * np.random.default_rng(7).normal(size=sp_.n)
    U[en.fixed_idx] = en.fixed_val
    x = np.concatenate([sp_.rim_positions(U, rule).reshape(-1, 3) for rule in sp_.rim_rules])
    assert np.sum(x[:, 2] > 0) > 100 and len(outer)          # the rim and the couple are in play
    return pb, en, U


def _compiled_and_numpy(f):
    from dcone_fem.shell import ShellEnergy
    a = f()
    ShellEnergy.compiled = False
    try:
        b = f()
    finally:
        ShellEnergy.compiled = True
    return a, b


def test_compiled_energy_gradient_and_hessians_are_the_numpy_reference():
    # the compiled energy/gradient, the Hessian assembled straight into the pattern's data
    # (elastic, rim with its positive part clipped per point, couple) and the compiled
    # element matrices: the numpy reference to round-off (measured 2e-16 to 8e-16; an
    # element with two couple edges gets both, as in the gradient)
    pb, en, U = _kernel_case()
    (E1, g1), (E2, g2) = _compiled_and_numpy(lambda: en.fun_grad_full(U))
    assert abs(E1 - E2) <= 1e-12 * abs(E2)
    assert np.abs(g1 - g2).max() <= 1e-12 * np.abs(g2).max()
    q = en.reduce(U)
    for convex in (False, True):
        H1, H2 = _compiled_and_numpy(lambda: en.hessian(q, convex))
        assert abs(H1 - H2).max() <= 1e-12 * abs(H2).max(), convex
        assert abs(H1 - H1.T).max() <= 1e-14 * abs(H1).max()
        K1, K2 = _compiled_and_numpy(lambda: en.element_hessians(U, convex))
        assert np.abs(K1 - K2).max() <= 1e-12 * np.abs(K2).max(), convex
    assert en.n_hev == 4 and en.n_fev == 2


def test_compiled_tables_and_psd_part_are_the_numpy_reference():
    from dcone_fem.shell import _psd3, _scalar_tables_numpy, scalar_tables
    sp_ = ShellProblem(TINY, MESH, half=True).space
    for rule_x in (sp_.Xq, sp_.rim_rules[-1].Xq):
        e = np.arange(len(rule_x)) if rule_x is sp_.Xq else sp_.rim_rules[-1].elems
        T1 = scalar_tables(sp_.coef[e], sp_.centre[e], sp_.scale[e], rule_x)
        T2 = _scalar_tables_numpy(sp_.coef[e], sp_.centre[e], sp_.scale[e], rule_x)
        for r in range(6):                      # rows of different orders and magnitudes
            assert np.abs(T1[..., r, :] - T2[..., r, :]).max() <= 1e-13 * np.abs(T2[..., r, :]).max(), r
    # the positive semidefinite part of symmetric 3×3 matrices: PD (kept as is), indefinite,
    # negative definite, rank-deficient, repeated eigenvalues, zero
    rng = np.random.default_rng(3)
    Q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    cases = [Q @ np.diag(d) @ Q.T for d in ([3.0, 2.0, 1.0], [2.0, -1.0, 0.5], [-1.0, -2.0, -3.0],
                                             [1.0, 0.0, 0.0], [1.0, 1.0, -2.0], [0.0, 0.0, 0.0])]
    cases = [(A + A.T) / 2 for A in cases + list(rng.normal(size=(40, 3, 3)))]
    for A in cases:
        lam, V = np.linalg.eigh(A)
        ref = (V * np.maximum(lam, 0.0)) @ V.T
        B = A.copy()
        _psd3(B, np.empty((3, 3)))
        assert np.abs(B - ref).max() <= 1e-13 * max(np.abs(A).max(), 1e-300)
        assert np.array_equal(B, B.T)


def test_fast_pattern_on_the_half_sheet_is_the_shared_element_pattern():
    from lattice.sparse import ElementPattern
    pb = ShellProblem(TINY, MESH, half=True, tip_dofs="held")
    a = pb.energy(1.0).pattern
    b = ElementPattern([pb.space.edofs], a.free)
    assert a.nnz == b.nnz and a.n == b.n
    for k in ("indices", "indptr", "keep", "slot"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    np.testing.assert_array_equal(a.slots[0], b.slots[0])


# -- slow: the small preset against the lattice and FvK ------------------------------------

@pytest.mark.slow
def test_small_preset_against_the_lattice(shell_registered):
    # ~1.5 min.  The small preset (Rp 20, R 13, ε 0.15, slopes to 0.78), all on the
    # mirror half: the shell at its default mesh (2.0) against the lattice (a = 1) and
    # FvK (default mesh 1.4).  Measured: tip force shell 1.27005e-2, lattice 1.23409e-2
    # (+2.9 %; the lattice's own discreteness at a = 1 is about −1.7 % on this scene,
    # tests/test_fem_vs_lattice.py), FvK 1.34969e-2 (+9.4 %); rim-force opening angle
    # shell 109.6°, lattice 113.4°, FvK 106.4°, each ± 6.2° (σ of the measurement: 54 bins
    # on this rim).  Tolerances: 4 % in F, one σ in the angle, and the shell nearer the
    # lattice than half FvK's departure.
    from dcone_fem.solve import solve as fvk_solve
    from lattice.solve import solve as lattice_solve
    sc = PRESETS["small"]
    s = solve(sc, half=True)
    lat = lattice_solve(sc, half=True)
    fvk = fvk_solve(sc, half=True)
    assert s.converged and lat.converged and fvk.converged
    assert s.lobes == lat.lobes == 1
    ms, ml = _measure(s), _measure(lat)
    assert s.tip_force == pytest.approx(lat.tip_force, rel=0.04)
    assert abs(s.tip_force / lat.tip_force - 1) < 0.5 * abs(fvk.tip_force / lat.tip_force - 1)
    assert abs(ms["opening_angle_deg"] - ml["opening_angle_deg"]) < ml["opening_angle_sigma_deg"]
    assert ms["lifted_arcs"] == 1


@pytest.mark.slow
def test_held_tip_derivatives_are_a_constraint_that_fades_with_the_mesh():
    # ~1.5 min, small preset.  The free tip (default) is mesh-converged: F = 1.27005,
    # 1.26997, 1.26993, 1.26991 e-2 at mesh 2.0, 1.4, 1.0, 0.7.  Holding the tip vertex's
    # ∇φ, ∇∇φ at the flat sheet's (a locally flat tip) adds a constraint the continuum
    # does not have (a point gradient is no continuous functional on H²): measured
    # +0.50 % (mesh 2.0) and +0.28 % (1.4) in F, fading with the tip element size.
    sc = PRESETS["small"]
    free = {h: solve(sc, mesh_size=h, half=True) for h in (2.0, 1.4)}
    held = {h: solve(sc, mesh_size=h, half=True, tip_dofs="held") for h in (2.0, 1.4)}
    assert all(r.converged for r in (*free.values(), *held.values()))
    d = {h: held[h].tip_force / free[h].tip_force - 1 for h in free}
    assert 0 < d[1.4] < d[2.0] < 0.01
    assert abs(free[2.0].tip_force / free[1.4].tip_force - 1) < 1e-4


@pytest.mark.slow
def test_canonical_against_the_lattice(shell_registered):
    # ~3 min (the lattice's canonical path dominates).  Issue 16's targets: the shell's
    # rim-force opening angle within 3° and its tip force within 3 % of the lattice's.
    # Measured: shell 100.96°, F = 2.2616e-3; lattice 102.4°, F = 2.2035e-3 (+2.6 %).
    from lattice.solve import solve as lattice_solve
    sc = PRESETS["canonical"]
    s = solve(sc, half=True)
    lat = lattice_solve(sc, half=True)
    assert s.converged and s.lobes == 1, s.message
    assert s.tip_force == pytest.approx(lat.tip_force, rel=0.03)
    assert abs(_measure(s)["opening_angle_deg"] - _measure(lat)["opening_angle_deg"]) < 3.0
