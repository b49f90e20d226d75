"""Transfer of a dof vector between meshes (refinement restarts): exact on quadratics."""

import numpy as np
import pytest

from dcone_fem.mesh import MeshSpec, hexagon_mesh
from dcone_fem.space import PlateSpace, prolong


def test_prolong_is_exact_for_quadratic_fields(tmp_path):
    # two meshes of the same polygon (the hexagon), one a little finer
    spec = dict(Rp=6.0, R=4.0, h_tip=1.0, h_far=1.5, rim_band=0.5, tip_radius=1.0)
    a = PlateSpace(hexagon_mesh(MeshSpec(h_rim=1.0, **spec), cache_dir=tmp_path))
    b = PlateSpace(hexagon_mesh(MeshSpec(h_rim=0.6, **spec), cache_dir=tmp_path))
    f = lambda x, y: 0.2 + x - 0.5 * y + 0.7 * x * x - 0.3 * x * y + 0.1 * y * y   # noqa: E731
    gf = lambda x, y: (1 + 1.4 * x - 0.3 * y, -0.5 - 0.3 * x + 0.2 * y)              # noqa: E731
    ux = lambda x, y: 0.1 * x * y - 0.2 * y * y                                       # noqa: E731

    def field(s):
        U = np.zeros(s.n)
        U[:s.nu_] = s.interpolate_u(ux)
        U[s.nu_:2 * s.nu_] = s.interpolate_u(lambda x, y: -ux(y, x))
        U[s.off_w:] = s.interpolate_w(f, gf)
        return U

    V = prolong(field(a), a, b)
    # exact up to the 1e-9 inward pull of the probe points
    assert np.abs(V - field(b)).max() < 1e-6


def test_lumping_pairs_each_vertex_with_its_own_hat_function(tmp_path):
    # Σ_i x_i ∫ φ_i f dA = ∫ x f dA for every f, since Σ x_i φ_i = x on P1.  scikit-fem
    # sorts each element's vertex indices, so lumping by the gmsh order of mesh.t would
    # hand the integral of φ_a to another vertex of the triangle and break this identity.
    spec = MeshSpec(Rp=6.0, R=4.0, h_rim=1.0, h_tip=1.0, h_far=1.5, rim_band=0.5, tip_radius=1.0)
    s = PlateSpace(hexagon_mesh(spec, cache_dir=tmp_path))
    x, y = s.Xq[..., 0], s.Xq[..., 1]
    dens = np.stack([x, y * y], -1)                            # two densities f
    L = s.lump_to_vertices(dens)                               # (N, 2)
    p = s.mesh.p
    assert np.sum(p[:, 0] * L[:, 0]) == pytest.approx(np.sum(x * x * s.dx), rel=1e-12)
    assert np.sum(p[:, 1] * L[:, 1]) == pytest.approx(np.sum(y ** 3 * s.dx), abs=1e-10)
    assert np.sum(p[:, 0] * L[:, 1]) == pytest.approx(np.sum(x * y * y * s.dx), abs=1e-10)


def test_mirror_prolong_is_exact_for_symmetric_quadratics(tmp_path):
    # a half mesh and the full sheet made of it and its image: the mirror-symmetric
    # extension of an even w, even u1 and odd u2 is reproduced exactly
    from dcone_fem.symmetry import Mirror
    spec = MeshSpec(Rp=6.0, R=4.0, h_rim=1.0, h_tip=1.0, h_far=1.5, rim_band=0.5, tip_radius=1.0)
    hm = hexagon_mesh(spec, cache_dir=tmp_path, half=True)
    a = PlateSpace(hm)
    b = PlateSpace(Mirror(hm.p, hm.t).full_mesh(hm))
    f = lambda x, y: 0.2 + x + 0.7 * x * x + 0.1 * y * y           # noqa: E731
    gf = lambda x, y: (1 + 1.4 * x, 0.2 * y)                       # noqa: E731

    def field(s):
        U = np.zeros(s.n)
        U[:s.nu_] = s.interpolate_u(lambda x, y: 0.1 * x * x - 0.2 * y * y)
        U[s.nu_:2 * s.nu_] = s.interpolate_u(lambda x, y: 0.3 * x * y + 0.1 * y)
        U[s.off_w:] = s.interpolate_w(f, gf)
        return U

    V = prolong(field(a), a, b, mirror=True)
    assert np.abs(V - field(b)).max() < 1e-6
