"""Hexagon and disc meshes from meshes/: invariants, cache, and clear errors on bad files."""

import math

import numpy as np
import pytest

from dcone_fem.mesh import MeshError, MeshSpec, disk_mesh, hexagon_mesh, load_mesh, spec_for_scene
from lattice.scene import PRESETS


@pytest.fixture(scope="module")
def small_mesh(tmp_path_factory):
    return hexagon_mesh(spec_for_scene(PRESETS["small"], 1.0),
                        cache_dir=tmp_path_factory.mktemp("cache"))


def test_hexagon_area_groups_and_tip(small_mesh):
    m = small_mesh
    assert abs(m.area - 1.5 * math.sqrt(3) * 20.0 ** 2) <= 1e-10 * m.area
    assert {"sheet", "rim", "border", "tip"} <= set(m.groups)
    assert np.hypot(*m.p[m.tip]) == 0.0
    q = m.quality()
    assert q["min_angle_deg"] > 20.0


def test_rim_circle_is_resolved(small_mesh):
    # the rim is an embedded curve: vertices lie on it, spaced about h_rim
    r = np.hypot(small_mesh.p[:, 0], small_mesh.p[:, 1])
    on = np.abs(r - 13.0) < 1e-9
    assert on.sum() >= 2 * math.pi * 13.0 / 1.0 * 0.8


def test_cache_reuses_file(tmp_path):
    spec = spec_for_scene(PRESETS["small"], 1.5)
    a = hexagon_mesh(spec, cache_dir=tmp_path)
    b = hexagon_mesh(spec, cache_dir=tmp_path)
    assert a.path == b.path and len(list(tmp_path.glob("*.msh"))) == 1
    assert np.array_equal(a.t, b.t)


def test_missing_file_is_clear(tmp_path):
    with pytest.raises(MeshError, match="does not exist"):
        load_mesh(tmp_path / "nope.msh")


def test_wrong_groups_are_clear(tmp_path):
    import meshio
    p = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0.0]])
    meshio.write(tmp_path / "bad.msh", meshio.Mesh(p, [("triangle", np.array([[0, 1, 2]]))]),
                 file_format="gmsh22", binary=False)
    with pytest.raises(MeshError, match="physical groups"):
        load_mesh(tmp_path / "bad.msh")


def test_inverted_triangle_is_clear(tmp_path):
    import meshio
    m = disk_mesh(1.0, 0.4, cache_dir=tmp_path)
    raw = meshio.read(m.path)
    for block in raw.cells:
        if block.type == "triangle":
            block.data[0] = block.data[0][[0, 2, 1]]
    raw.write(tmp_path / "inv.msh", file_format="gmsh22", binary=False)
    with pytest.raises(MeshError, match="inverted"):
        load_mesh(tmp_path / "inv.msh")


def test_bad_spec():
    with pytest.raises(MeshError, match="inradius"):
        MeshSpec(Rp=10, R=8.5, h_rim=0.5, h_tip=0.5, h_far=2, rim_band=1, tip_radius=1)


def test_rim_and_tip_sizes_refine_only_their_regions(tmp_path):
    sc = PRESETS["small"]
    base = hexagon_mesh(spec_for_scene(sc, 1.0), cache_dir=tmp_path)
    fine = hexagon_mesh(spec_for_scene(sc, 1.0, rim_size=0.4), cache_dir=tmp_path)

    def edges_at(m, lo, hi):
        e = np.concatenate([m.t[:, [0, 1]], m.t[:, [1, 2]], m.t[:, [2, 0]]])
        mid = np.hypot(*(0.5 * (m.p[e[:, 0]] + m.p[e[:, 1]])).T)
        L = np.linalg.norm(m.p[e[:, 0]] - m.p[e[:, 1]], axis=1)
        return np.median(L[(mid > lo) & (mid < hi)])
    # on the rim band the edges follow rim_size; near the tip they are unchanged
    assert edges_at(fine, sc.R - 0.5, sc.R + 0.5) == pytest.approx(0.4, rel=0.25)
    assert edges_at(base, sc.R - 0.5, sc.R + 0.5) == pytest.approx(1.0, rel=0.25)
    assert edges_at(fine, 0.0, 0.5) == pytest.approx(edges_at(base, 0.0, 0.5), rel=0.05)
    on = np.abs(np.hypot(fine.p[:, 0], fine.p[:, 1]) - sc.R) < 1e-9
    assert on.sum() >= 2 * math.pi * sc.R / 0.4 * 0.8
    with pytest.raises(MeshError, match="rim_size"):
        spec_for_scene(sc, 1.0, rim_size=1.5)
    with pytest.raises(MeshError, match="rim_size"):
        spec_for_scene(sc, 1.0, rim_size=-0.1)
