"""FvK energy terms: exact gradient and Hessian (centred differences), Morley dof
convention, and the closed-form membrane energy of a homogeneous strain."""

import numpy as np
import pytest

from dcone_fem.forms import PlateEnergy, RimLaw
from dcone_fem.material import Material, plate_material
from dcone_fem.mesh import disk_mesh
from dcone_fem.space import PlateSpace


@pytest.fixture(scope="module")
def space(tmp_path_factory):
    return PlateSpace(disk_mesh(1.0, 0.35, cache_dir=tmp_path_factory.mktemp("c")),
                      rim_band=(0.6, 0.2))


def test_morley_interpolation_reproduces_quadratics(space):
    f = lambda x, y: 1 + 2 * x - y + 0.3 * x * x - 0.7 * x * y + 0.2 * y * y   # noqa: E731
    gf = lambda x, y: (2 + 0.6 * x - 0.7 * y, -1 - 0.7 * x + 0.4 * y)          # noqa: E731
    U = np.zeros(space.n)
    U[space.off_w:] = space.interpolate_w(f, gf)
    Q = space.quantities(U)
    X = space.Xq
    assert np.abs(Q[..., 6] - f(X[..., 0], X[..., 1])).max() < 1e-12
    assert np.abs(Q[..., 8] - gf(X[..., 0], X[..., 1])[1]).max() < 1e-12
    assert np.allclose(Q[..., 9:12], [0.6, -0.7, 0.4])


def test_gradient_and_hessian_match_finite_differences(space):
    mat = Material(kappa=0.01, kappa_G=-0.012, Yh=1.2, nu=1 / 3)
    rim = RimLaw(R=0.6, Cp=1e-3, xi=0.2, area_per_node=np.sqrt(3) / 2)
    en = PlateEnergy(space, mat, rim=rim, fixed={int(space.vw[space.tip]): -0.1}, tip_force=0.0,
                     pressure=0.3)
    rng = np.random.default_rng(1)
    U = 0.05 * rng.normal(size=space.n)
    U[space.vw] += 0.05          # put part of the sheet on the rim's side of its plane
    q = en.reduce(U)
    E0, g = en.fun_grad(q)
    v = rng.normal(size=q.size)
    h = 1e-6
    (Ep, gp), (Em, gm) = en.fun_grad(q + h * v), en.fun_grad(q - h * v)
    assert abs((Ep - Em) / (2 * h) - g @ v) <= 1e-6 * abs(g @ v)
    assert len(space.rim_elems) > 0 and not space.rim_std.all()
    H = en.hessian(q)
    assert abs(H - H.T).max() < 1e-12 * abs(H).max()
    assert np.abs((gp - gm) / (2 * h) - H @ v).max() <= 1e-6 * np.abs(H @ v).max()
    assert en.terms_full(en.full(q))["rim"] > 0


def test_homogeneous_stretch_energy(space):
    # u = (e x, e y): biaxial strain e, energy density Yh e²/(1−ν)
    mat = plate_material(2.0, 0.1, 0.3)
    en = PlateEnergy(space, mat)
    e = 1e-3
    U = np.zeros(space.n)
    U[:space.nu_] = space.interpolate_u(lambda x, y: e * x)
    U[space.nu_:2 * space.nu_] = space.interpolate_u(lambda x, y: e * y)
    terms = en.terms_full(U)
    area = space.area_t.sum()
    assert terms["stretch"] == pytest.approx(mat.Yh * e * e / (1 - mat.nu) * area, rel=1e-12)
    assert terms["bend"] == 0.0


def test_pure_bending_energy_and_gauss_term(space):
    # w = (x² + y²)/2: Δw = 2, det = 1 → density 2κ + κ_G
    mat = Material(kappa=0.3, kappa_G=-0.1, Yh=1.0, nu=0.3)
    en = PlateEnergy(space, mat)
    U = np.zeros(space.n)
    U[space.off_w:] = space.interpolate_w(lambda x, y: 0.5 * (x * x + y * y), lambda x, y: (x, y))
    area = space.area_t.sum()
    assert en.terms_full(U)["bend"] == pytest.approx((2 * 0.3 - 0.1) * area, rel=1e-12)


def test_convexified_hessian_is_positive_semidefinite_part(space):
    # at a compressed, buckled state the exact Hessian is indefinite, the modified one is not
    import scipy.sparse.linalg as spla
    mat = Material(kappa=1e-4, kappa_G=-1e-4, Yh=1.0, nu=1 / 3)
    en = PlateEnergy(space, mat, fixed={i: 0.0 for i in range(2 * space.nu_)} |
                     {int(space.vw[space.tip]): 0.0})
    U = np.zeros(space.n)
    U[:space.nu_] = space.interpolate_u(lambda x, y: -0.05 * x)      # uniform compression
    U[space.nu_:2 * space.nu_] = space.interpolate_u(lambda x, y: -0.05 * y)
    fixed = {i: U[i] for i in range(2 * space.nu_)} | {int(space.vw[space.tip]): 0.0}
    en = PlateEnergy(space, mat, fixed=fixed)
    q = en.reduce(U)
    lo_exact = spla.eigsh(en.hessian(q), k=1, which="SA")[0][0]
    lo_conv = spla.eigsh(en.hessian(q, convex=True), k=1, which="SA")[0][0]
    assert lo_exact < 0 < lo_conv + 1e-12


def _rim_energy_and_state(space, seed):
    """A plate energy with the rim law on, and a random state lifted onto the rim's range."""
    mat = Material(kappa=0.01, kappa_G=-0.012, Yh=1.2, nu=1 / 3)
    rim = RimLaw(R=0.6, Cp=1e-3, xi=0.2, area_per_node=np.sqrt(3) / 2)
    en = PlateEnergy(space, mat, rim=rim)
    U = 0.05 * np.random.default_rng(seed).normal(size=space.n)
    U[space.vw] += 0.05
    return en, U


@pytest.mark.parametrize("convex", [False, True])
def test_compiled_element_hessians_equal_the_numpy_reference(space, convex):
    # the kernel exploits the block structure of the element tables; the reference builds
    # the full (E, Q, 12, 12) per-point Hessian (standard and rim-band quadrature both)
    en, U = _rim_energy_and_state(space, seed=2)
    K = en.element_hessians(U, convex)
    K_ref = en._element_hessians_reference(U, convex)
    assert np.abs(K - K_ref).max() <= 1e-13 * np.abs(K_ref).max()
    assert np.abs(K - K.transpose(0, 2, 1)).max() <= 1e-14 * np.abs(K).max()


@pytest.mark.parametrize("convex", [False, True])
def test_element_hessians_on_two_threads_are_the_same_to_the_bit(space, convex, monkeypatch):
    """The element matrices are computed in two halves of the elements at once
    (DCONE_ASSEMBLY_THREADS=2, lattice.resources.run_pair): each half fills only its own,
    so the result is the one thread's to the bit, every element filled.  The calling
    thread computes the rim band first and then fewer elements, at a split set from the
    last call's times: every split gives the same matrices."""
    en, U = _rim_energy_and_state(space, seed=5)
    assert len(space.rim_elems) > 0
    K = {}
    for n in ("1", "2"):
        monkeypatch.setenv("DCONE_ASSEMBLY_THREADS", n)
        K[n] = en.element_hessians(U, convex)
    assert np.array_equal(K["1"], K["2"])
    assert np.all(np.abs(K["2"]).reshape(len(K["2"]), -1).max(axis=1) > 0)
    ne = len(space.dx)
    assert 0 <= space._hessian_split <= ne // 2          # recorded from the call's times
    for m in (0, 1, ne // 3, ne // 2):
        monkeypatch.setattr(space, "_hessian_split", m, raising=False)
        assert np.array_equal(en.element_hessians(U, convex), K["1"])


def _isometric_bending_stretch(mesh, element):
    """min over u of the stretching energy, relative to the bending energy, with w held
    at the cylinder w = x²/2 — an exact isometry (u₁ = −x³/6 makes the FvK strain
    vanish), so any stretching left is the discretisation's (membrane locking)."""
    import scipy.sparse.linalg as spla
    sp_ = PlateSpace(mesh, element)
    mat = Material(kappa=1e-3, kappa_G=-0.67e-3, Yh=1.0, nu=1 / 3)   # Yh/κ as the d-cone's
    U = np.zeros(sp_.n)
    U[sp_.off_w:] = sp_.interpolate_w(lambda x, y: 0.5 * x * x, lambda x, y: (x, 0 * y))
    fixed = {int(i): float(U[i]) for i in range(sp_.off_w, sp_.n)}
    far = int(np.argmax(sp_.mesh.p[:, 0]))
    fixed.update({int(sp_.vu[sp_.tip]): 0.0, int(sp_.nu_ + sp_.vu[sp_.tip]): 0.0,
                  int(sp_.nu_ + sp_.vu[far]): 0.0})
    en = PlateEnergy(sp_, mat, fixed=fixed)
    q = en.reduce(U)
    for _ in range(2):      # quadratic in u for fixed w: one step, and one to confirm
        _, g = en.fun_grad(q)
        q = q - spla.spsolve(en.hessian(q).tocsc(), g)
    t = en.terms_full(en.full(q))
    return t["stretch"] / t["bend"]


def test_reduced_membrane_rule_relieves_membrane_locking(tmp_path):
    coarse, fine = disk_mesh(1.0, 0.2, cache_dir=tmp_path), disk_mesh(1.0, 0.1, cache_dir=tmp_path)
    red = [_isometric_bending_stretch(m, "morley") for m in (coarse, fine)]
    full = [_isometric_bending_stretch(m, "morley-full") for m in (coarse, fine)]
    # measured: morley 1.9e-4, 1.0e-5; morley-full 9.7e-4, 6.4e-5
    assert red[0] < 0.35 * full[0] and red[1] < 0.35 * full[1]
    assert red[1] < red[0] / 8          # and it vanishes with the mesh (rate >= 3)
