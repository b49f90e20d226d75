"""Transfer of a dof vector between meshes (refinement restarts): exact on quadratics."""

import numpy as np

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
