"""The ParaView state (:mod:`comparisons.plots.paraview`) opened in a real ParaView: ``pvbatch``
renders both models' ``.vtu`` and their ``.pvd`` step series from a moved folder, prints
no error, writes a screenshot that is not blank, and reads every promised array with the
values the files hold.  The ParaView tests are skipped when ``pvbatch`` is not installed
(``.ci/setup --paraview``); the state's own checks run everywhere."""

import json
import math
import os
import re
import shutil
import subprocess
from pathlib import Path

import meshio
import numpy as np
import pytest

from comparisons.plots.paraview import (
    FALLBACK,
    STATE_NAME,
    UNITS,
    pvbatch_command,
    state_files,
    write_state,
)
from comparisons.measures.surface import Surface
from comparisons.plots.vtk import write_vtk
from lattice.files import CELL_FIELDS, POINT_FIELDS, StepWriter
from lattice.scene import PRESETS

SCENE = PRESETS["small"]
MODELS = ("lattice", "fem")
MEASURED = {"curvature", "curvature_k1", "curvature_k2", "curvature_gauss", "stress_rr", "stress_tt", "stress_rt",
            "r", "theta"}
PROMISED_CELLS = set(CELL_FIELDS) | MEASURED
SCENE_DATA = {"scene_R", "scene_Rp", "scene_k", "scene_J", "scene_h", "tip_force"}
#: model fields a model does not compute: NaN everywhere, so ParaView finds no finite range
ALL_NAN = {"lattice": set(), "fem": set()}

needs_pvbatch = pytest.mark.skipif(shutil.which("pvbatch") is None,
                                   reason="pvbatch (ParaView) is not on PATH: install it with `.ci/setup --paraview`")


# -- the state, without ParaView ----------------------------------------------------------------

def _fake_vtu(path: Path, model: str):
    path.write_text(f'<?xml version="1.0"?>\n<!-- d-cone toolkit: model {model}; lattice units -->\n<VTKFile/>\n')


def test_state_names_its_files_relative_to_itself_in_display_order(tmp_path):
    for m in ("fem", "lattice"):
        _fake_vtu(tmp_path / f"dcone_{m}.vtu", m)
    for i in range(2):
        _fake_vtu(tmp_path / f"lattice_steps_{i:03d}.vtu", "lattice")
    (tmp_path / "lattice_steps.pvd").write_text(
        '<?xml version="1.0"?><VTKFile type="Collection"><Collection>'
        '<DataSet timestep="0.5" file="lattice_steps_000.vtu"/><DataSet timestep="1" file="lattice_steps_001.vtu"/>'
        '</Collection></VTKFile>')
    (tmp_path / ".dcone_fem.tmp.vtu").write_text("half-written")
    files = state_files(tmp_path)
    # the step files appear once, through their series; a temporary file not at all
    assert [(f["path"].name, f["label"]) for f in files] == [
        ("dcone_lattice.vtu", "lattice"), ("dcone_fem.vtu", "fem"), ("lattice_steps.pvd", "lattice steps")]
    state = write_state(tmp_path)
    assert state == tmp_path / STATE_NAME
    text = state.read_text()
    compile(text, str(state), "exec")
    cfg = {}
    for line in text.splitlines():
        if line.startswith(("FILES = ", "FIELD = ", "UNIT = ", "FALLBACK = ")):
            k, v = line.split(" = ", 1)
            cfg[k] = eval(v)
    assert [f["file"] for f in cfg["FILES"]] == ["dcone_lattice.vtu", "dcone_fem.vtu", "lattice_steps.pvd"]
    assert cfg["FIELD"] == "curvature" and cfg["UNIT"] == "1/a" and cfg["FALLBACK"] == {"curvature": "curvature_model"}
    # ParaView's Python only: nothing of this project
    imports = re.findall(r"^\s*(?:from|import)\s+([\w.]+)", text, re.MULTILINE)
    assert set(imports) <= {"json", "math", "os", "sys", "paraview.simple"}, imports
    # a state beside the folder names the files through it
    other = write_state(tmp_path, names=["fem"], field="stress_rr", out=tmp_path.parent / "elsewhere" / "s.py")
    assert f"'file': '../{tmp_path.name}/dcone_fem.vtu'" in other.read_text()


def test_state_refuses_what_it_cannot_show(tmp_path):
    with pytest.raises(FileNotFoundError, match="no .vtu or .pvd"):
        write_state(tmp_path)
    _fake_vtu(tmp_path / "dcone_lattice.vtu", "lattice")
    with pytest.raises(ValueError, match="unknown field 'curvatur'"):
        write_state(tmp_path, field="curvatur")
    with pytest.raises(FileNotFoundError, match="no file for 'fem'"):
        write_state(tmp_path, names=["fem"])
    with pytest.raises(ValueError, match="lo < hi"):
        write_state(tmp_path, data_range=(1.0, 1.0))
    assert set(FALLBACK.values()) <= set(CELL_FIELDS) and set(UNITS) == PROMISED_CELLS


# -- the state in ParaView ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """Both models' surfaces and step series in one folder, the state written there, the
    folder moved, then ``pvbatch dcone.py --screenshot shot.png --describe`` run in it."""
    from dcone_fem.solve import solve as fem_solve
    from lattice.solve import solve as lattice_solve
    solvers = {"lattice": lattice_solve, "fem": fem_solve}
    d = tmp_path_factory.mktemp("pv") / "written"
    for name in MODELS:
        r = solvers[name](SCENE, on_state=StepWriter(d, SCENE, name))
        assert r.converged, (name, r.message)
        write_vtk(Surface.from_result(r, model=name), d / f"dcone_{name}.vtu")
    state = write_state(d)
    moved = d.with_name("moved")
    d.rename(moved)                       # the state names its files relative to itself
    shot = moved / "shot.png"
    cmd = pvbatch_command(moved / STATE_NAME, "--screenshot", "shot.png", "--describe")
    for attempt in range(3):      # a fresh X server (xvfb-run) now and then refuses the first connection
        p = subprocess.run(cmd, cwd=moved, capture_output=True, text=True, timeout=300, check=False)
        out = p.stdout + p.stderr
        if p.returncode == 0 or "bad X server connection" not in out:
            break
        (moved / f"pvbatch_attempt_{attempt}.log").write_text(out)
    if p.returncode != 0 and "bad X server connection" in out and not os.environ.get("DISPLAY") \
            and shutil.which("xvfb-run") is None:
        pytest.skip("this pvbatch renders through X and there is no display: install xvfb (`.ci/setup --paraview`)")
    return {"dir": moved, "state": state, "proc": p, "out": out, "shot": shot}


@needs_pvbatch
def test_pvbatch_renders_the_state_without_error(rendered):
    p, out = rendered["proc"], rendered["out"]
    assert p.returncode == 0, out[-3000:]
    bad = [ln for ln in out.splitlines()
           if re.search(r"error|traceback|missing array", ln, re.IGNORECASE) or re.search(r"warn.*array|array.*warn", ln, re.IGNORECASE)]
    assert not bad, "\n".join(bad[:20])
    assert "dcone state: wrote shot.png" in out


@needs_pvbatch
def test_the_screenshot_shows_coloured_sheets(rendered):
    shot = rendered["shot"]
    assert shot.is_file() and shot.stat().st_size > 10_000
    import matplotlib.image     # reads PNG itself (a declared dependency)
    img = (np.asarray(matplotlib.image.imread(shot))[..., :3] * 255).round().astype(np.uint8)
    assert img.shape == (900, 1600, 3)
    flat = img.reshape(-1, 3)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    background = colours[counts.argmax()]
    assert np.all(background >= 250), background                 # the white background
    drawn = np.any(flat != background, axis=1).mean()
    assert drawn > 0.10, f"only {drawn:.1%} of the pixels are not background"
    assert len(colours) > 200, f"only {len(colours)} distinct colours"
    # both ends of the shared colour map appear (blue: negative curvature, red: positive)
    r, b = flat[:, 0].astype(int), flat[:, 2].astype(int)
    assert np.mean((b - r > 80) & (b > 120)) > 1e-4 and np.mean((r - b > 80) & (r > 120)) > 1e-4


def _described(out):
    return {e["file"]: e for e in (json.loads(ln.split(" ", 1)[1]) for ln in out.splitlines()
                                   if ln.startswith("DCONE_ARRAYS "))}


def _check_ranges(paraview: dict, arrays: dict, where: str):
    """ParaView's finite range of every array equals the file's (NaN ignored); None
    exactly where the file holds no finite value."""
    for name, info in paraview.items():
        a = np.asarray(arrays[name], float)
        a = a.reshape(len(a), -1)
        assert info["components"] == a.shape[1], (where, name)
        for c, rng in enumerate(info["range"]):
            col = a[:, c]
            if not np.isfinite(col).any():
                assert rng is None, (where, name, c, rng)
                continue
            assert rng is not None and all(math.isfinite(v) for v in rng), (where, name, c, rng)
            assert rng == pytest.approx([np.nanmin(col), np.nanmax(col)], rel=1e-9, abs=1e-300), (where, name, c)


@needs_pvbatch
def test_paraview_reads_every_promised_field_of_both_models(rendered):
    assert rendered["proc"].returncode == 0, rendered["out"][-3000:]
    seen = _described(rendered["out"])
    assert set(seen) == {"dcone_lattice.vtu", "dcone_fem.vtu", "lattice_steps.pvd", "fem_steps.pvd"}
    for name in MODELS:
        e = seen[f"dcone_{name}.vtu"]
        assert e["label"] == name
        assert set(e["cells"]) == PROMISED_CELLS, (name, set(e["cells"]) ^ PROMISED_CELLS)
        assert set(e["points"]) == set(POINT_FIELDS), name
        assert all(v["components"] == 3 for v in e["points"].values())
        assert all(v["components"] == 1 for v in e["cells"].values())
        assert SCENE_DATA <= set(e["field"]), name
        assert e["field"]["scene_R"]["range"] == [[SCENE.R, SCENE.R]]
        no_value = {k for k, v in e["cells"].items() if v["range"][0] is None}
        assert no_value == ALL_NAN[name], (name, no_value)
        m = meshio.read(rendered["dir"] / f"dcone_{name}.vtu")
        _check_ranges(e["cells"], {k: v[0] for k, v in m.cell_data.items()}, name)
        _check_ranges(e["points"], m.point_data, name)


@needs_pvbatch
def test_paraview_reads_the_step_series_at_its_last_step(rendered):
    import xml.etree.ElementTree as ET
    seen = _described(rendered["out"])
    for name in MODELS:
        e = seen[f"{name}_steps.pvd"]
        assert e["label"] == f"{name} steps"
        assert set(e["cells"]) == set(CELL_FIELDS) and set(e["points"]) == set(POINT_FIELDS), name
        last = ET.parse(rendered["dir"] / f"{name}_steps.pvd").getroot().findall("./Collection/DataSet")[-1]
        m = meshio.read(rendered["dir"] / last.get("file"))
        _check_ranges(e["cells"], {k: v[0] for k, v in m.cell_data.items()}, f"{name} steps")
        _check_ranges(e["points"], m.point_data, f"{name} steps")


@needs_pvbatch
def test_every_sheet_uses_one_colour_map_over_the_range_of_all_models(rendered):
    import xml.etree.ElementTree as ET
    line = next(ln for ln in rendered["out"].splitlines() if ln.startswith("DCONE_COLOURS "))
    c = json.loads(line.split(" ", 1)[1])
    assert c["field"] == "curvature" and c["unit"] == "1/a"
    assert set(c["sheets"]) == {"lattice", "fem", "lattice steps", "fem steps"}
    assert set(c["sheets"].values()) == {c["map_id"]}          # one colour map, not one per sheet
    # the range over every sheet, NaN ignored: the measured curvature of the surfaces and the
    # model's own of the series' last steps (a series has no measured fields)
    d, values = rendered["dir"], []
    for name in MODELS:
        values.append(meshio.read(d / f"dcone_{name}.vtu").cell_data["curvature"][0])
        last = ET.parse(d / f"{name}_steps.pvd").getroot().findall("./Collection/DataSet")[-1].get("file")
        values.append(meshio.read(d / last).cell_data[FALLBACK["curvature"]][0])
    allv = np.concatenate(values)
    want = [np.nanmin(allv), np.nanmax(allv)]
    assert c["range"] == pytest.approx(want, rel=1e-9) and c["map"] == pytest.approx(want, rel=1e-9)
