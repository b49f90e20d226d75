"""ParaView files of a measured d-cone (``--vtk DIR``): the surface with every
per-triangle field, the model's own and the measured ones (curvature, polar stress,
r and θ about the lifted-region centre)."""

from __future__ import annotations

import logging
from pathlib import Path

from .curvature import triangle_curvature
from .profiles import lifted_centre, wrap
from .stress import polar_stress
from .surface import Surface

log = logging.getLogger(__name__)

__all__ = ["write_vtk"]


def write_vtk(surface: Surface, path) -> str:
    """The surface with every per-triangle field (curvature, stresses, the model's own)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    c = triangle_curvature(surface)
    extra = dict(c.as_fields())
    try:
        ps = polar_stress(surface)
        extra.update({"stress_rr": ps.srr, "stress_tt": ps.stt, "stress_rt": ps.srt})
    except ValueError as e:
        log.warning("no stress in the .vtu: %s", e)
    r, th = surface.polar
    extra["r"] = r
    extra["theta"] = wrap(th - lifted_centre(surface))
    surface.to_meshio(extra).write(path, file_format="vtu")
    return str(path)
