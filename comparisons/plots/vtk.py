"""ParaView files of a measured d-cone (``--vtk DIR``): the surface with every
per-triangle field, the model's own and the measured ones (curvature, polar stress,
r and θ about the lifted-region centre)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np

from ..measures.curvature import triangle_curvature
from ..measures.profiles import lifted_centre, wrap
from ..measures.stress import polar_stress
from ..measures.surface import Surface

log = logging.getLogger(__name__)

__all__ = ["write_vtk"]


def write_vtk(surface: Surface, path) -> str:
    """The surface in the shared layout (:mod:`lattice.files`) with the measured fields
    added, the same names for every model: ``curvature``, ``curvature_k1``,
    ``curvature_k2``, ``curvature_gauss`` (discrete shape operator, 1/a, 1/a²),
    ``stress_rr``, ``stress_tt``, ``stress_rt`` (polar membrane stress, k; NaN where a
    model gives none), ``r`` (a) and ``theta`` (rad, about the lifted-region centre)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    c = triangle_curvature(surface)
    extra = dict(c.as_fields())
    try:
        ps = polar_stress(surface)
        extra.update({"stress_rr": ps.srr, "stress_tt": ps.stt, "stress_rt": ps.srt})
    except ValueError as e:
        log.warning("no stress in the .vtu: %s", e)
        nan = np.full(len(surface.triangles), np.nan)
        extra.update({"stress_rr": nan, "stress_tt": nan, "stress_rt": nan})
    r, th = surface.polar
    extra["r"] = r
    extra["theta"] = wrap(th - lifted_centre(surface))
    from lattice.files import atomic_write, save_vtu
    grid = surface.to_vtk(extra)
    atomic_write(path, lambda p: save_vtu(grid, p), suffix=".vtu")
    return str(path)
