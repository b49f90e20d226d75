"""Result files, written the same way for every model.

Every result is saved as ``stem.npz`` (arrays), ``stem.json`` (scene, certificates,
metadata) and ``stem.vtu`` (the deformed surface for ParaView).  Each file is written to
a temporary name and renamed, so an interrupted run never leaves a half-written result;
a failed write removes its temporary, and one left by a killed writer (older than
:data:`TEMP_MAX_AGE_S`) is removed by the next write into the same folder.

The ``.vtu`` has one layout for every model, so one ParaView pipeline opens any of them:

- point data :data:`POINT_FIELDS` (3-vectors per node);
- cell data every name of :data:`CELL_FIELDS`, one scalar per triangle, NaN where the
  model has no value there (a boundary triangle without its three hinges, a field the
  model does not compute), never a made-up 0;
- field data: the scene's parameters (``scene_R``, ``scene_J``, …, one number each) and
  the tip force; a comment in the file's header names the model and the units.

The comparisons add their measured fields (:mod:`comparisons.plots.vtk`) under their own
names, again the same for every model.  A continuation path is a ParaView time series:
one ``.vtu`` per load step and a ``.pvd`` listing them (:func:`write_pvd`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .scene import Scene

__all__ = ["json_number", "json_default", "surface_grid", "write_result_files", "read_result_files", "atomic_write",
           "write_npz", "remove_stale_temps", "TEMP_MAX_AGE_S",
           "write_pvd", "save_vtu", "SaveError", "check_restart", "arrays_digest", "StepWriter", "POINT_FIELDS", "CELL_FIELDS", "UNITS"]

#: point data of every ``.vtu``: name -> meaning (lattice units: length a, force k a)
POINT_FIELDS = {
    "displacement": "position minus reference position (a)",
    "rim_force": "force of the rim potential on the node (k a)",
    "reference": "reference (flat) position (a)",
}
#: cell data every model writes, one value per triangle: name -> meaning
CELL_FIELDS = {
    "stretch_density": "stretching energy per reference area (k)",
    "bend_density": "bending energy per reference area (k)",
    "rim_density": "rim-potential energy per reference area (k)",
    "stress_xx": "membrane stress resultant N_xx in the reference frame (k)",
    "stress_yy": "membrane stress resultant N_yy in the reference frame (k)",
    "stress_xy": "membrane stress resultant N_xy in the reference frame (k)",
    "curvature_model": "the model's own mean-curvature estimate, sum of principal curvatures (1/a)",
    "gauss_model": "the model's own Gaussian-curvature estimate (1/a^2)",
}
UNITS = ("lattice units: lengths in a (lattice spacing), forces in k a, energies in k a^2, "
         "energy densities and stresses in k, curvatures in 1/a")


def json_number(v):
    """A number for JSON: None for a missing or non-finite value (JSON has no NaN)."""
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def json_default(o):
    """``json.dumps``'s ``default=`` for the project's files: numpy numbers and arrays as
    Python's, a read-only mapping (a fit, a measurement: :class:`lattice.fits.Record`) as
    its fields; anything else is a TypeError."""
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Mapping):
        return dict(o)
    raise TypeError(f"{type(o).__name__} is not JSON serialisable")


_UMASK = os.umask(0o022)
os.umask(_UMASK)


#: a temporary file of an atomic write older than this (s) belongs to a writer that died
TEMP_MAX_AGE_S = 3600.0


def atomic_write(path: Path, write, suffix=""):
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it into place:
    a reader sees the old file or the whole new one, never a partial write.  The
    temporary (``.<stem>.XXXXXXXX<suffix>``) is removed whatever goes wrong in
    ``write`` or the rename; only a killed process leaves one, which
    :func:`remove_stale_temps` clears later."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=suffix)
    try:
        os.close(fd)
        write(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)     # as a plain open() would (mkstemp makes it 0600)
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)


#: zlib level of the ``.npz`` files written: 1 rather than numpy's 6.  The float arrays
#: of an equilibrium hardly compress (0.73-0.88), so level 6 spends twice the time for
#: 2 % less: 37 against 18 ms for the quick report's 2,791-node states (454 against
#: 462 kB), about 2.6 s of its 138 saves.  Any reader of ``.npz`` reads them.
NPZ_LEVEL = 1


def write_npz(path, arrays: Mapping) -> None:
    """Write ``arrays`` (name → array) to ``path`` as numpy's compressed ``.npz`` (what
    ``np.load`` reads), at zlib level :data:`NPZ_LEVEL`."""
    import zipfile
    with zipfile.ZipFile(path, mode="w", compression=zipfile.ZIP_DEFLATED, compresslevel=NPZ_LEVEL,
                         allowZip64=True) as z:
        for name, a in arrays.items():
            with z.open(f"{name}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, np.asanyarray(a), allow_pickle=False)


def remove_stale_temps(directory, pattern: str, max_age_s: float = TEMP_MAX_AGE_S) -> list[str]:
    """Remove the files of ``directory`` matching the glob ``pattern`` (a temporary of
    an atomic write) last modified more than ``max_age_s`` ago: left by a writer that
    was killed.  A younger one may be a write in progress and is kept.  Returns the
    names removed (each logged at INFO)."""
    import logging
    import time
    now, gone = time.time(), []
    try:
        candidates = list(Path(directory).glob(pattern))
    except OSError:
        return gone
    for p in candidates:
        try:
            if now - p.stat().st_mtime > max_age_s and p.is_file():
                p.unlink()
                gone.append(p.name)
        except OSError:      # removed meanwhile by another process, or not ours to remove
            continue
    if gone:
        logging.getLogger(__name__).info("removed %d stale temporary file(s) in %s: %s", len(gone),
                                         directory, ", ".join(sorted(gone)))
    return gone


def _cell_array(v, T: int) -> np.ndarray:
    a = np.asarray(v, float)
    if a.ndim == 2 and a.shape[1] == 1:
        a = a[:, 0]
    if a.shape != (T,):
        raise ValueError(f"a per-triangle field must have shape ({T},), got {a.shape}")
    return a


def surface_grid(positions, reference, triangles, rim_force, fields: dict, scene: Scene | None = None,
                 model: str = "", measured: dict | None = None, info: dict | None = None):
    """The deformed surface as a ``pyvista.UnstructuredGrid`` in the shared layout (module
    docstring).  ``fields``: the model's own per-triangle fields (names of
    :data:`CELL_FIELDS`; the missing ones are written as NaN, an unknown one is an
    error); ``measured``: further per-triangle fields under their own names;
    ``info``: further numbers for the field data."""
    import pyvista as pv
    tri = np.asarray(triangles, np.int64)
    T = len(tri)
    unknown = sorted(set(fields) - set(CELL_FIELDS))
    if unknown:
        raise ValueError(f"fields {unknown} are not in the shared layout {sorted(CELL_FIELDS)}")
    grid = pv.UnstructuredGrid({pv.CellType.TRIANGLE: tri}, np.asarray(positions, float))
    ref = np.asarray(reference, float)
    grid.point_data["displacement"] = np.asarray(positions, float) - ref
    grid.point_data["rim_force"] = np.asarray(rim_force, float)
    grid.point_data["reference"] = ref
    for k in CELL_FIELDS:
        grid.cell_data[k] = _cell_array(fields[k], T) if k in fields else np.full(T, np.nan)
    for k, v in (measured or {}).items():
        if k in CELL_FIELDS or k in POINT_FIELDS:
            raise ValueError(f"measured field {k!r} would hide the model's own")
        grid.cell_data[k] = _cell_array(v, T)
    if scene is not None:
        for k, v in scene.to_dict().items():
            if isinstance(v, (int, float)) and v is not None:
                grid.field_data[f"scene_{k}"] = np.array([float(v)])
        grid.field_data["scene_h"] = np.array([float(scene.h)])
    for k, v in (info or {}).items():
        if v is not None and isinstance(v, (int, float, np.floating)):
            grid.field_data[k] = np.array([float(v)])
    grid._dcone_model = model or "unknown"      # for save_vtu's header comment
    return grid


def save_vtu(grid, path) -> None:
    """Write ``grid`` as ``.vtu`` with a header comment naming the model and the units.
    Field data stay numeric (meshio cannot read VTK string arrays)."""
    grid.save(path)
    raw = Path(path).read_bytes()
    head, sep, rest = raw.partition(b"\n")
    note = f"<!-- d-cone toolkit: model {getattr(grid, '_dcone_model', 'unknown')}; {UNITS} -->".encode()
    Path(path).write_bytes(head + sep + note + b"\n" + rest if head.startswith(b"<?xml") else note + b"\n" + raw)


def write_pvd(path, entries) -> str:
    """A ParaView time series: ``entries`` are (time, file) pairs, the files given
    relative to the ``.pvd``'s folder.  Written atomically."""
    path = Path(path)
    lines = ['<?xml version="1.0"?>', '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "<Collection>"]
    lines += [f'<DataSet timestep="{float(t):.10g}" group="" part="0" file="{f}"/>' for t, f in entries]
    lines += ["</Collection>", "</VTKFile>", ""]
    atomic_write(path, lambda p: Path(p).write_text("\n".join(lines)), suffix=".pvd")
    return str(path)


class StepWriter:
    """An ``on_state`` hook of the solvers: one ``stem_NNN.vtu`` per accepted continuation
    step in ``out_dir`` and ``stem.pvd`` listing them (time = load fraction), rewritten
    after every step, so an interrupted run keeps a valid series of what it computed."""

    def __init__(self, out_dir, scene: Scene, model: str, stem: str | None = None):
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.scene, self.model = scene, model
        self.stem = stem or f"{model}_steps"
        self.entries: list = []
        remove_stale_temps(self.out, f".{self.stem}[._]*")     # of an earlier writer that was killed

    def __call__(self, rec: dict, state: dict) -> None:
        if not rec.get("converged"):
            return          # a rejected step: the continuation retries it with a shorter one
        name = f"{self.stem}_{len(self.entries):03d}.vtu"
        info = {k: rec.get(k) for k in ("load_fraction", "eps", "tip_force", "energy")}
        grid = surface_grid(state["positions"], state["reference"], state["triangles"], state["rim_force"],
                            state["fields"], self.scene, self.model, info=info)
        atomic_write(self.out / name, lambda p: save_vtu(grid, p), suffix=".vtu")
        self.entries.append((float(rec["load_fraction"]), name))
        self.pvd = write_pvd(self.out / f"{self.stem}.pvd", self.entries)


def write_result_files(out_dir, stem: str, arrays: dict, meta: dict, grid) -> dict:
    """Write ``stem.npz``, ``stem.json`` and ``stem.vtu`` atomically; their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(out, f".{stem}.*")       # of an earlier writer that was killed
    meta = {**meta, "arrays_sha256": arrays_digest(arrays)}
    paths = {"npz": out / f"{stem}.npz", "json": out / f"{stem}.json", "vtu": out / f"{stem}.vtu"}
    atomic_write(paths["npz"], lambda p: write_npz(p, arrays), suffix=".npz")
    atomic_write(paths["json"], lambda p: Path(p).write_text(json.dumps(meta, indent=1, default=json_default)))
    atomic_write(paths["vtu"], lambda p: save_vtu(grid, p), suffix=".vtu")
    return {k: str(v) for k, v in paths.items()}


class SaveError(ValueError):
    """A saved result that cannot be used: missing, damaged, or not what was asked for."""


def arrays_digest(arrays: dict) -> str:
    """SHA-256 of the arrays (names, dtypes, shapes and bytes, in name order)."""
    import hashlib
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}|{a.dtype.str}|{a.shape}|".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def read_result_files(out_dir, stem: str) -> dict:
    """Read back what :func:`write_result_files` wrote: ``{"meta", "arrays", "scene"}``.
    A missing, truncated or altered file is a :class:`SaveError` naming it (the arrays
    are checked against the digest the metadata recorded)."""
    out = Path(out_dir)
    jpath, npath = out / f"{stem}.json", out / f"{stem}.npz"
    for p in (jpath, npath):
        if not p.is_file():
            raise SaveError(f"{p} is missing: {out} holds no complete saved {stem} result")
    try:
        meta = json.loads(jpath.read_text())
        if not isinstance(meta, dict):
            raise ValueError("not a JSON object")
    except (ValueError, UnicodeDecodeError) as e:
        raise SaveError(f"{jpath} is damaged (not the JSON of a saved result: {e})") from None
    try:
        with np.load(npath) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as e:  # noqa: BLE001 - zip, pickle, truncation: all mean a damaged file
        raise SaveError(f"{npath} is damaged ({type(e).__name__}: {e})") from None
    want = meta.get("arrays_sha256")
    if want is not None and arrays_digest(arrays) != want:
        raise SaveError(f"{npath} does not match the digest in {jpath.name}: the arrays were altered or damaged")
    for k in ("positions", "reference", "triangles"):
        if k not in arrays:
            raise SaveError(f"{npath} lacks the array {k!r}")
    try:
        scene = Scene.from_dict(meta["scene"])
    except (KeyError, TypeError, ValueError) as e:
        raise SaveError(f"{jpath} holds no valid scene ({e})") from None
    return {"meta": meta, "arrays": arrays, "scene": scene}


def check_restart(saved: dict, where, force: bool = False) -> None:
    """Refuse to continue from a save that is not a certified, unpierced equilibrium,
    unless ``force``: a restart inherits whatever state it is given."""
    m = saved["meta"]
    bad = [w for w, b in (("not converged", not m.get("converged", False)), ("pierced", m.get("pierced", False)))
           if b]
    if bad and not force:
        raise SaveError(f"the save in {where} is {' and '.join(bad)} ({m.get('message', '')}); "
                        "continue from it only with --force")
