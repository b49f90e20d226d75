"""Result files, written the same way for both models.

Every result is saved as ``stem.npz`` (arrays), ``stem.json`` (scene, certificates,
metadata) and ``stem.vtu`` (the deformed surface for ParaView, with the field names
shared by both models: point data ``displacement``, ``rim_force``, ``reference``; cell
data the per-triangle fields).  Each file is written to a temporary name and renamed,
so an interrupted run never leaves a half-written result.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .scene import Scene

__all__ = ["json_number", "surface_mesh", "write_result_files", "read_result_files", "atomic_write",
           "SheetResult"]


def json_number(v):
    """A number for JSON: None for a missing or non-finite value (JSON has no NaN)."""
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


def _js(o):
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))


class SheetResult:
    """What every model's result derives from its whole-sheet arrays (``positions``,
    ``rim_force``), so the lattice and FEM results share the same names."""

    @property
    def n_nodes(self) -> int:
        return len(self.positions)

    @property
    def rim_force_total(self) -> float:
        """Total vertical force of the rim on the sheet."""
        return float(self.rim_force[:, 2].sum())


def atomic_write(path: Path, write, suffix=""):
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it into place:
    a reader sees the old file or the whole new one, never a partial write."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=suffix)
    os.close(fd)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def surface_mesh(positions, reference, triangles, rim_force, fields):
    """The deformed surface as a ``meshio.Mesh`` with the shared field names."""
    import meshio
    point_data = {"displacement": positions - reference, "rim_force": rim_force,
                  "reference": reference}
    cell_data = {k: [np.nan_to_num(np.asarray(v, float))] for k, v in fields.items()}
    return meshio.Mesh(positions, [("triangle", triangles)], point_data=point_data,
                       cell_data=cell_data)


def write_result_files(out_dir, stem: str, arrays: dict, meta: dict, mesh) -> dict:
    """Write ``stem.npz``, ``stem.json`` and ``stem.vtu`` atomically; their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"npz": out / f"{stem}.npz", "json": out / f"{stem}.json", "vtu": out / f"{stem}.vtu"}
    atomic_write(paths["npz"], lambda p: np.savez_compressed(p, **arrays), suffix=".npz")
    atomic_write(paths["json"], lambda p: Path(p).write_text(json.dumps(meta, indent=1, default=_js)))
    atomic_write(paths["vtu"], lambda p: mesh.write(p, file_format="vtu"), suffix=".vtu")
    return {k: str(v) for k, v in paths.items()}


def read_result_files(out_dir, stem: str) -> dict:
    """Read back what :func:`write_result_files` wrote: ``{"meta", "arrays", "scene"}``."""
    out = Path(out_dir)
    meta = json.loads((out / f"{stem}.json").read_text())
    with np.load(out / f"{stem}.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return {"meta": meta, "arrays": arrays, "scene": Scene.from_dict(meta["scene"])}
