"""The ParaView files: one layout for every model and every writer, NaN where a model has
no value, the scene in the field data, and the continuation path as a ``.pvd`` series."""

import math
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from comparisons.measures.surface import Surface
from comparisons.plots.vtk import write_vtk
from lattice.files import CELL_FIELDS, POINT_FIELDS, StepWriter
from lattice.scene import PRESETS

SCENE = PRESETS["small"]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    from dcone_fem.solve import solve as fem_solve
    from lattice.solve import solve as lattice_solve
    d = tmp_path_factory.mktemp("steps")
    steps = {m: StepWriter(d, SCENE, m) for m in ("lattice", "fem")}
    res = {"lattice": lattice_solve(SCENE, on_state=steps["lattice"]),
           "fem": fem_solve(SCENE, on_state=steps["fem"])}
    return res, steps


def _layout(path):
    m = meshio.read(path)
    cells = {k: v[0].shape for k, v in m.cell_data.items()}
    points = {k: v.shape[1:] for k, v in m.point_data.items()}
    return m, cells, points


def test_both_models_write_the_same_fields_from_every_writer(results, tmp_path):
    res, _ = results
    out, vtk = {}, {}
    for name, r in res.items():
        assert r.converged, (name, r.message)
        out[name] = _layout(r.save(tmp_path / name)["vtu"])
        vtk[name] = _layout(write_vtk(Surface.from_result(r, model=name), tmp_path / f"dcone_{name}.vtu"))
    # the model writer (--out): the shared layout, scalars per triangle, 3-vectors per node
    for name, (m, cells, points) in out.items():
        assert set(cells) == set(CELL_FIELDS), name
        assert all(len(s) == 1 for s in cells.values()), (name, cells)      # (T,), not (T, 1)
        assert set(points) == set(POINT_FIELDS) and all(s == (3,) for s in points.values())
    assert out["lattice"][1].keys() == out["fem"][1].keys()
    # the comparisons writer (--vtk): the same for both models, the model layout plus measurements
    assert vtk["lattice"][1].keys() == vtk["fem"][1].keys()
    assert set(CELL_FIELDS) < set(vtk["lattice"][1])
    assert {"curvature", "curvature_gauss", "stress_rr", "r", "theta"} <= set(vtk["fem"][1])


def test_missing_values_are_nan_never_zero_and_the_scene_is_in_the_field_data(results, tmp_path):
    res, _ = results
    lat = meshio.read(res["lattice"].save(tmp_path)["vtu"])
    c = lat.cell_data["curvature_model"][0]
    # boundary triangles miss hinges: no value, written as NaN; the interior all finite
    assert np.isnan(c).any() and np.isfinite(c).mean() > 0.8
    assert not np.any(c == 0.0)
    # the lattice writes its membrane stress (lattice.stress) on every triangle: the
    # springs' tensions, the same stress the comparisons read for it
    sxx = lat.cell_data["stress_xx"][0]
    assert np.all(np.isfinite(sxx)) and np.any(sxx != 0.0)
    assert np.array_equal(sxx, res["lattice"].fields["stress_xx"])
    # its rim energy density adds up to the rim energy
    area0 = math.sqrt(3) / 4
    assert np.nansum(lat.cell_data["rim_density"][0]) * area0 == pytest.approx(res["lattice"].energy["rim"], rel=1e-9)
    # the angle-deficit Gaussian curvature of a d-cone: developable outside the core
    K = lat.cell_data["gauss_model"][0]
    assert np.nanmedian(np.abs(K)) < 1e-2 * np.nanmax(np.abs(K))
    fd = lat.field_data
    assert fd["scene_R"][0] == SCENE.R and fd["scene_J"][0] == SCENE.J
    assert fd["scene_h"][0] == pytest.approx(SCENE.h)
    assert fd["tip_force"][0] == pytest.approx(res["lattice"].tip_force)
    head = open(tmp_path / "lattice.vtu", "rb").read(400)
    assert b"model lattice" in head and b"lattice units" in head


def test_steps_write_a_pvd_time_series_of_the_accepted_continuation_steps(results):
    res, steps = results
    for name, w in steps.items():
        root = ET.parse(w.pvd).getroot()
        sets = root.findall("./Collection/DataSet")
        accepted = [s for s in res[name].steps if s["converged"]]
        assert len(sets) == len(accepted) >= 2, name
        times = [float(s.get("timestep")) for s in sets]
        assert times == [pytest.approx(s["load_fraction"]) for s in accepted]
        last = meshio.read(w.out / sets[-1].get("file"))
        # the last step is the solver's answer
        assert np.allclose(last.points, res[name].positions)
        assert set(last.cell_data) == set(CELL_FIELDS)
