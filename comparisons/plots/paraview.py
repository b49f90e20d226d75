"""A ParaView state for the ``.vtu`` files of a folder: every model side by side, one colour scale.

:func:`write_state` writes ``dcone.py`` into the folder of the ``--vtk`` files
(``python -m comparisons.opening_angle --vtk DIR``) and of any ``.pvd`` series
(``python -m lattice --steps DIR``, ``python -m dcone_fem --steps DIR``).  The state is
plain ``paraview.simple`` (it runs in ParaView's own Python and imports nothing of this
project) and names its files relative to its own folder, so the folder can be moved.
Open it with File → Load State (a ``.py`` state), or render it without a window::

    pvbatch DIR/dcone.py --screenshot shot.png [--size 1600x900] [--describe]

It shows every model's sheet, shifted along x so none overlap, labelled with the model's
name, coloured by one cell field with one colour map and one data range shared by all
models (NaN ignored; NaN cells are grey), a colour bar with the field's unit
(:data:`UNITS`), the rim (the circle of radius ``scene_R`` at z = 0 about each sheet's
centre) in black, and the camera above the row, looking down at an angle at the lifted
lobes.  ``--describe`` prints one ``DCONE_ARRAYS {json}`` line per file: the cell, point
and field arrays ParaView read, with their numbers of components and finite ranges.

Debian's ParaView renders through X only: without a display, run it under
``xvfb-run -a`` (:func:`pvbatch_command` adds it when needed).  ``.ci/setup --paraview``
installs both.  ``python -m comparisons.plots.paraview DIR [--field F] [--screenshot PNG]``
writes the state and, with ``--screenshot``, renders it.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

__all__ = ["FALLBACK", "STATE_NAME", "UNITS", "pvbatch_command", "state_files", "write_state"]

STATE_NAME = "dcone.py"

#: unit of every cell field of the shared layout (:mod:`lattice.files`, :mod:`comparisons.plots.vtk`),
#: in lattice units (length a, spring constant k)
UNITS = {
    "curvature": "1/a", "curvature_k1": "1/a", "curvature_k2": "1/a", "curvature_model": "1/a",
    "curvature_gauss": "1/a²", "gauss_model": "1/a²",
    "stress_xx": "k", "stress_yy": "k", "stress_xy": "k",
    "stress_rr": "k", "stress_tt": "k", "stress_rt": "k",
    "stretch_density": "k", "bend_density": "k", "rim_density": "k",
    "r": "a", "theta": "rad",
}
#: a measured field a step series (``.pvd``, the model's own fields only) lacks -> the
#: model's own field it shows instead, in the same unit
FALLBACK = {"curvature": "curvature_model", "curvature_gauss": "gauss_model"}
#: the models in the order they are shown (others follow, by name)
_ORDER = ("lattice", "fem")


def _model_of(vtu: Path) -> str | None:
    """The model named in a ``.vtu``'s header comment (:func:`lattice.files.save_vtu`)."""
    try:
        with open(vtu, "rb") as f:
            head = f.read(600).decode("utf-8", "replace")
    except OSError:
        return None
    m = re.search(r"d-cone toolkit: model ([^;\s]+)", head)
    return m.group(1) if m else None


def _pvd_members(pvd: Path) -> list[str]:
    """The files a ``.pvd`` lists (relative to its folder)."""
    try:
        return [d.get("file") for d in ET.parse(pvd).getroot().iter("DataSet") if d.get("file")]
    except (ET.ParseError, OSError) as e:
        from lattice.files import SaveError
        raise SaveError(f"{pvd} is not a readable .pvd series: {e}") from None


def _order_key(path: Path, model: str | None):
    i = _ORDER.index(model) if model in _ORDER else len(_ORDER)
    return (path.suffix == ".pvd", i, path.name)


def state_files(vtk_dir, names=None) -> list[dict]:
    """The files the state opens: ``[{"file", "kind", "model", "label"}]`` in display order.

    ``names=None``: every ``.vtu`` of the folder that no ``.pvd`` there lists (the step
    files of a series are shown through their ``.pvd``) and every ``.pvd``.  Otherwise a
    list of model names (``"lattice"`` → ``dcone_lattice.vtu``, else ``lattice.vtu``; add
    ``"lattice_steps"`` for a series) or of file names in the folder."""
    d = Path(vtk_dir)
    if not d.is_dir():
        raise FileNotFoundError(f"{d} is not a folder")
    if names is None:
        pvds = sorted(p for p in d.glob("*.pvd") if not p.name.startswith("."))
        members = {(d / m).resolve() for p in pvds for m in _pvd_members(p)}
        vtus = sorted(p for p in d.glob("*.vtu") if not p.name.startswith(".") and p.resolve() not in members)
        paths = vtus + pvds
    else:
        if isinstance(names, str):
            names = [names]
        paths = []
        for n in names:
            cands = [d / n] if n.endswith((".vtu", ".pvd")) else [d / f"dcone_{n}.vtu", d / f"{n}.vtu", d / f"{n}.pvd"]
            hit = next((c for c in cands if c.is_file()), None)
            if hit is None:
                raise FileNotFoundError(f"no file for {n!r} in {d}: looked for {', '.join(c.name for c in cands)}")
            paths.append(hit)
    if not paths:
        raise FileNotFoundError(f"{d} holds no .vtu or .pvd file (write them with "
                                f"python -m comparisons.opening_angle --vtk {d})")
    out = []
    for p in paths:
        if p.suffix == ".pvd":
            files = _pvd_members(p)
            if not files:
                from lattice.files import SaveError
                raise SaveError(f"{p} lists no data set")
            model = _model_of(p.parent / files[0])
            label = f"{model or p.stem} steps"
        else:
            model = _model_of(p)
            label = model or p.stem
        out.append({"path": p, "kind": p.suffix[1:], "model": model, "label": label})
    seen: dict = {}
    for e in out:
        seen[e["label"]] = seen.get(e["label"], 0) + 1
    for e in out:
        if seen[e["label"]] > 1:            # two files of one model: name the file too
            e["label"] = f"{e['label']} ({e['path'].name})"
    out.sort(key=lambda e: _order_key(e["path"], e["model"]))
    return out


def write_state(vtk_dir, names=None, field: str = "curvature", out=None, R: float | None = None,
                data_range=None, size=(1600, 900)) -> Path:
    """Write the ParaView state ``dcone.py`` (module docstring) and return its path.

    Parameters
    ----------
    vtk_dir : folder of the ``.vtu`` (and ``.pvd``) files
    names : which files (see :func:`state_files`); default all
    field : the cell field that colours every sheet (a key of :data:`UNITS`)
    out : the state file; default ``vtk_dir/dcone.py``.  The data files are named
        relative to its folder.
    R : the rim radius to draw; default each file's ``scene_R`` field datum
    data_range : (lo, hi) of the colour map; default the range of ``field`` over every
        model, NaN ignored
    size : the screenshot's size in pixels (``--size`` overrides it)
    """
    from lattice.scene import OptionError
    if field not in UNITS:
        raise OptionError(f"unknown field {field!r}: choose a cell field of the shared layout, "
                         f"one of {', '.join(UNITS)}")
    if data_range is not None:
        lo, hi = (float(v) for v in data_range)
        if not lo < hi:
            raise OptionError(f"data_range must be (lo, hi) with lo < hi, got {data_range!r}")
        data_range = [lo, hi]
    if R is not None and not float(R) > 0:
        raise OptionError(f"R must be a positive radius, got {R!r}")
    files = state_files(vtk_dir, names)
    out = Path(out) if out is not None else Path(vtk_dir) / STATE_NAME
    out.parent.mkdir(parents=True, exist_ok=True)
    base = out.parent.resolve()
    entries = [{"file": Path(os.path.relpath(e["path"].resolve(), base)).as_posix(), "kind": e["kind"],
                "label": e["label"]} for e in files]
    config = {
        "FILES": entries,
        "FIELD": field,
        "UNIT": UNITS[field],
        "FALLBACK": {field: FALLBACK[field]} if field in FALLBACK else {},
        "RIM_R": None if R is None else float(R),
        "DATA_RANGE": data_range,
        "SIZE": [int(size[0]), int(size[1])],
        "CAMERA": {"azimuth": 0.0, "elevation": 30.0, "margin": 1.06},
        "WRITTEN_IN": str(base),
    }
    lines = [f"{k} = {v!r}" for k, v in config.items()]
    text = _STATE.replace("#@CONFIG@", "\n".join(lines))
    compile(text, str(out), "exec")          # a syntax error here is this module's bug
    from lattice.files import atomic_write
    atomic_write(out, lambda p: Path(p).write_text(text), suffix=".py")
    return out


def pvbatch_command(state, *args, pvbatch: str = "pvbatch") -> list[str]:
    """The command that runs ``state`` under ``pvbatch`` without a window: prefixed by
    ``xvfb-run -a`` when there is no X display and ``xvfb-run`` is installed (Debian's
    ParaView renders through X only)."""
    exe = shutil.which(pvbatch)
    if exe is None:
        raise FileNotFoundError(f"{pvbatch} is not on PATH: install ParaView (.ci/setup --paraview)")
    cmd = [exe, str(state), *map(str, args)]
    if not os.environ.get("DISPLAY") and shutil.which("xvfb-run"):
        # -a finds a free display from -n on; start away from the shared default (99) so
        # that runs started at once do not race for the same one
        cmd = [shutil.which("xvfb-run"), "-a", "-n", str(100 + os.getpid() % 800), "-s", "-screen 0 1920x1080x24", *cmd]
    return cmd


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m comparisons.plots.paraview", description=__doc__.split("\n\n")[0])
    p.add_argument("vtk_dir", help="folder of the .vtu / .pvd files")
    p.add_argument("--field", default="curvature", choices=list(UNITS), help="cell field that colours the sheets")
    p.add_argument("--names", default=None, help="comma-separated models or file names (default: all)")
    p.add_argument("--screenshot", default=None, metavar="PNG", help="also render the state with pvbatch into PNG")
    ns = p.parse_args(argv)
    from lattice.cli import run_main
    return run_main(_main, ns)


def _main(ns) -> int:
    if not Path(ns.vtk_dir).is_dir():
        raise FileNotFoundError(f"vtk_dir: no such folder {ns.vtk_dir!r}")
    state = write_state(ns.vtk_dir, names=ns.names.split(",") if ns.names else None, field=ns.field)
    print(state)
    if ns.screenshot:
        return subprocess.run(pvbatch_command(state, "--screenshot", Path(ns.screenshot).resolve()), check=False).returncode
    return 0


# The state.  Plain paraview.simple: it runs in ParaView's Python, not this project's.
_STATE = r'''# ParaView state of d-cone surfaces, written by comparisons.plots.paraview.write_state (d-cone toolkit).
#
#   ParaView:  File > Load State > this file
#   batch:     pvbatch dcone.py [--screenshot shot.png] [--size 1600x900] [--describe]
#              (no X display: xvfb-run -a pvbatch dcone.py ...)
#
# Every sheet is shifted along x so none overlap and labelled with its model; all are
# coloured by FIELD with one colour map and one data range (NaN ignored, NaN cells grey);
# the black circle is the rim (radius scene_R at z = 0 about each sheet's centre).
# The data files are named relative to this file's folder.  Units: lattice units
# (lengths a, stresses and energy densities k, curvatures 1/a).

#@CONFIG@

import json
import math
import os
import sys

import paraview.simple as pvs


def _here():
    f = globals().get("__file__")
    if f and os.path.isfile(f):
        return os.path.dirname(os.path.abspath(f))
    if sys.argv and sys.argv[0].endswith(".py") and os.path.isfile(sys.argv[0]):
        return os.path.dirname(os.path.abspath(sys.argv[0]))
    return WRITTEN_IN


def _args(argv):
    shot, size, describe = None, list(SIZE), False
    i = 1
    while i < len(argv):
        a = argv[i]
        if a == "--screenshot" and i + 1 < len(argv):
            shot, i = argv[i + 1], i + 1
        elif a == "--size" and i + 1 < len(argv):
            size, i = [int(v) for v in argv[i + 1].lower().split("x")], i + 1
        elif a == "--describe":
            describe = True
        i += 1
    return shot, size, describe


def _finite_range(arr, comp=0):
    lo, hi = arr.GetRange(comp)
    return (lo, hi) if lo <= hi and math.isfinite(lo) and math.isfinite(hi) else None


def _describe(label, path, src):
    def arrays(group):
        out = {}
        for name in group.keys():
            a = group[name]
            n = a.GetNumberOfComponents()
            out[name] = {"components": n, "range": [_finite_range(a, c) for c in range(n)]}
        return out
    info = {"label": label, "file": path, "cells": arrays(src.CellData), "points": arrays(src.PointData),
            "field": arrays(src.FieldData)}
    print("DCONE_ARRAYS " + json.dumps(info), flush=True)


SHOT, SHOT_SIZE, DESCRIBE = _args(list(getattr(sys, "argv", []) or []))
HERE = _here()
pvs._DisableFirstRenderCameraReset()
view = pvs.GetActiveViewOrCreate("RenderView")
if SHOT:
    view.ViewSize = SHOT_SIZE

# -- read every file; a series shows its last step ------------------------------------------
readers = []
for f in FILES:
    path = os.path.join(HERE, f["file"])
    if not os.path.isfile(path):
        raise FileNotFoundError("the state names %s, which is not in %s" % (f["file"], HERE))
    if f["kind"] == "pvd":
        src = pvs.PVDReader(registrationName=os.path.basename(path), FileName=path)
    else:
        src = pvs.XMLUnstructuredGridReader(registrationName=os.path.basename(path), FileName=[path])
    readers.append((f, path, src))
anim = pvs.GetAnimationScene()
anim.UpdateAnimationUsingDataTimeSteps()
times = list(pvs.GetTimeKeeper().TimestepValues or [])
if times:
    anim.AnimationTime = max(times)
for f, path, src in readers:
    src.UpdatePipeline(max(times) if times else 0.0)
    if DESCRIBE:
        _describe(f["label"], f["file"], src)


def _array_of(src):
    names = src.CellData.keys()
    if FIELD in names:
        return FIELD
    alt = FALLBACK.get(FIELD)
    return alt if alt in names else None


# -- one data range over every model, NaN ignored ---------------------------------------------
lo, hi = math.inf, -math.inf
for f, path, src in readers:
    a = _array_of(src)
    r = _finite_range(src.CellData[a]) if a else None
    if r:
        lo, hi = min(lo, r[0]), max(hi, r[1])
if DATA_RANGE:
    lo, hi = DATA_RANGE
if not lo <= hi:
    print("dcone state: no finite %s value in any file; colour range set to 0..1" % FIELD)
    lo, hi = 0.0, 1.0
if lo == hi:
    lo, hi = lo - 0.5 * (abs(lo) or 1.0), hi + 0.5 * (abs(hi) or 1.0)

# -- one colour map for every sheet (its colours are set once all sheets use it) ---------------
lut = pvs.GetColorTransferFunction(FIELD)
lut.AutomaticRescaleRangeMode = "Never"

# -- the sheets in a row along x, each with its rim circle and label ----------------------------
widths, Rs = [], []
for f, path, src in readers:
    b = src.GetDataInformation().GetBounds()
    widths.append(max(b[1] - b[0], b[3] - b[2]))
    R = RIM_R
    if R is None and "scene_R" in src.FieldData.keys():
        R = src.FieldData["scene_R"].GetRange(0)[0]
    Rs.append(R)
LABEL_PT = 22
pitch = 1.1 * max(widths)
row = []
for i, ((f, path, src), R) in enumerate(zip(readers, Rs)):
    x0 = i * pitch
    moved = pvs.Transform(registrationName=f["label"] + " (shifted)", Input=src)
    moved.Transform = "Transform"
    moved.Transform.Translate = [x0, 0.0, 0.0]
    pvs.Hide(src, view)
    d = pvs.Show(moved, view)
    d.Representation = "Surface"
    d.Specular = 0.25
    a = _array_of(src)
    if a:
        pvs.ColorBy(d, ("CELLS", a))
        d.LookupTable = lut
        if a != FIELD:
            pvs.HideScalarBarIfNotNeeded(pvs.GetColorTransferFunction(a), view)
    else:
        d.ColorArrayName = ["POINTS", ""]
        d.AmbientColor = d.DiffuseColor = [0.8, 0.8, 0.8]
    d.SetScalarBarVisibility(view, False)
    b = src.GetDataInformation().GetBounds()
    if R:
        rim = pvs.Ellipse(registrationName="rim " + f["label"], Center=[x0, 0.0, 0.0], Normal=[0.0, 0.0, 1.0],
                          MajorRadiusVector=[R, 0.0, 0.0], Ratio=1.0, Resolution=360)
        rd = pvs.Show(rim, view)
        rd.ColorArrayName = ["POINTS", ""]
        rd.AmbientColor = rd.DiffuseColor = [0.0, 0.0, 0.0]
        rd.LineWidth = 2.5
        # the sheet rests on the rim and hides it: draw the circle in front of everything
        rd.UseShaderReplacements = 1
        rd.ShaderReplacements = json.dumps([{"type": "fragment", "original": "//VTK::Depth::Impl",
                                             "replacement": "//VTK::Depth::Impl\n  gl_FragDepth = 0.0;\n"}])
    text = f["label"]
    if a is None:
        text += " (no %s)" % FIELD
    elif a != FIELD:
        text += " (%s)" % a
    label = pvs.Text(registrationName="label " + f["label"], Text=text)
    ld = pvs.Show(label, view)
    # a billboard anchored below the sheet's front edge (its lower-left corner: a billboard
    # ignores centring, so the text is shifted left by about half its width, in pixels)
    ld.TextPropMode = "Billboard 3D Text"
    lab = [x0, b[2], 0.0]
    ld.BillboardPosition = lab
    ld.FontSize = LABEL_PT
    ld.DisplayOffset = [-int(0.29 * LABEL_PT * len(text)), -int(1.6 * LABEL_PT)]
    ld.Bold = 1
    ld.Color = [0.0, 0.0, 0.0]
    row.append((x0, b, lab, moved))

# -- the colours: diverging with white at 0 for a signed field, else sequential; the shared range
if lo < 0.0 < hi:
    lut.ColorSpace = "Diverging"
    lut.RGBPoints = [lo, 0.230, 0.299, 0.754, 0.0, 0.865, 0.865, 0.865, hi, 0.706, 0.016, 0.150]
else:
    lut.ApplyPreset("Viridis (matplotlib)", True)
    lut.RescaleTransferFunction(lo, hi)
lut.NanColor = [0.55, 0.55, 0.55]
pvs.GetOpacityTransferFunction(FIELD).RescaleTransferFunction(lo, hi)

if DESCRIBE:
    def _lut_id(m):
        t = pvs.GetDisplayProperties(m, view).LookupTable
        return t.GetGlobalIDAsString() if t is not None else None
    print("DCONE_COLOURS " + json.dumps({"field": FIELD, "unit": UNIT, "range": [lo, hi],
                                         "map": [lut.RGBPoints[0], lut.RGBPoints[-4]], "map_id": lut.GetGlobalIDAsString(),
                                         "sheets": {f["label"]: _lut_id(m) for f, (x0, b, lab, m) in zip(FILES, row)}}),
          flush=True)

# -- colour bar, title, background ------------------------------------------------------------
bar = pvs.GetScalarBar(lut, view)
bar.Title = "%s (%s)" % (FIELD, UNIT)
bar.ComponentTitle = ""
bar.Orientation = "Horizontal"
bar.ScalarBarLength = 0.45
bar.ScalarBarThickness = 18
bar.TitleFontSize = 20
bar.LabelFontSize = 16
bar.TitleColor = bar.LabelColor = [0.0, 0.0, 0.0]
bar.RangeLabelFormat = "%-#.3g"
bar.AddRangeLabels = 1
bar.Visibility = 1
rims = sorted(set("%g" % R for R in Rs if R))
title = pvs.Text(registrationName="title",
                 Text="d-cone, coloured by %s (%s): one colour scale for every model, %.3g .. %.3g\n"
                      "black circle: the rim at z = 0%s;  grey: no value"
                      % (FIELD, UNIT, lo, hi, (" (R = %s a)" % ", ".join(rims)) if rims else ""))
td = pvs.Show(title, view)
td.WindowLocation = "Upper Center"
td.Justification = "Center"
td.FontSize = 18
td.Color = [0.0, 0.0, 0.0]
try:
    view.UseColorPaletteForBackground = 0
except AttributeError:
    pass
view.Background = [1.0, 1.0, 1.0]
view.OrientationAxesVisibility = 1
view.OrientationAxesLabelColor = [0.0, 0.0, 0.0]

# -- camera: above the row, looking down at an angle at the lifted lobes (+x side) --------------
# (CAMERA in the header), with parallel projection so every sheet is drawn at the same scale
az, el = math.radians(CAMERA["azimuth"]), math.radians(CAMERA["elevation"])
to_cam = [math.sin(az) * math.cos(el), -math.cos(az) * math.cos(el), math.sin(el)]
right = [math.cos(az), math.sin(az), 0.0]
up = [to_cam[1] * right[2] - to_cam[2] * right[1], to_cam[2] * right[0] - to_cam[0] * right[2],
      to_cam[0] * right[1] - to_cam[1] * right[0]]
# the extent of every sheet on the screen's axes (u right, w up), from its points
us, ws = [], []
for x0, b, lab, moved in row:
    calc = pvs.Calculator(Input=moved, AttributeType="Point Data", ResultArrayName="dcone_screen_uw",
                          Function="(coordsX*(%r)+coordsY*(%r)+coordsZ*(%r))*iHat+(coordsX*(%r)+coordsY*(%r)+coordsZ*(%r))*jHat"
                                   % tuple(right + up))
    calc.UpdatePipeline(max(times) if times else 0.0)
    us += list(calc.PointData["dcone_screen_uw"].GetRange(0))
    ws += list(calc.PointData["dcone_screen_uw"].GetRange(1))
    pvs.Delete(calc)
    ws.append(sum(lab[k] * up[k] for k in range(3)))
vsize = SHOT_SIZE if SHOT else list(view.ViewSize)
aspect = max(vsize[0], 1) / float(max(vsize[1], 1))
# the screen from the top: title, the sheets, their labels, the colour bar (fractions of the height);
# the block of sheets, labels and bar is centred below the title
top, label_h, bar_h = 0.08, 2.0 * LABEL_PT / vsize[1], 0.11
m = CAMERA["margin"]
scale = max((max(ws) - min(ws)) * m / (2.0 * (1.0 - top - label_h - bar_h - 0.02)),
            (max(us) - min(us)) * m / (2.0 * aspect))
sheets_h = (max(ws) - min(ws)) / (2.0 * scale)
block_bottom = max(0.0, 0.5 * (1.0 - top - (sheets_h + label_h + bar_h)))
sheets_bottom = block_bottom + bar_h + label_h
uc, wc = 0.5 * (min(us) + max(us)), min(ws) - (sheets_bottom - 0.5) * 2.0 * scale
focal = [uc * right[k] + wc * up[k] for k in range(3)]
dist = 4.0 * (max(us) - min(us))
view.CameraParallelProjection = 1
view.CameraFocalPoint = focal
view.CameraPosition = [focal[k] + dist * to_cam[k] for k in range(3)]
view.CameraViewUp = up
view.CameraParallelScale = scale
view.CenterOfRotation = focal
bar.WindowLocation = "Any Location"            # just below the labels
bar.Position = [0.5 - 0.5 * bar.ScalarBarLength, block_bottom + 0.01]
pvs.SetActiveView(view)
pvs.Render(view)

if SHOT:
    pvs.SaveScreenshot(SHOT, view, ImageResolution=SHOT_SIZE, TransparentBackground=0)
    print("dcone state: wrote %s" % SHOT, flush=True)
'''


if __name__ == "__main__":
    sys.exit(main())
