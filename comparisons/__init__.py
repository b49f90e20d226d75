"""Measurements written once for every d-cone model, the theory they are compared with,
figures, and the jobs that solve scenes through the model registry.

- :mod:`comparisons.measures`   functions of a :class:`~comparisons.measures.surface.Surface`
  (curvature, profiles, angles, stress, core size, minor radius, fits, :func:`measure`)
- :mod:`comparisons.theory`     the exact small-slope d-cone and the force equation
- :mod:`comparisons.plots`      figures and ParaView files: drawing only, never solving
- :mod:`comparisons.models`     the model registry every job solves through
- the jobs: :mod:`~comparisons.opening_angle` (the main job), :mod:`~comparisons.crossmodel`,
  :mod:`~comparisons.speed_accuracy`, :mod:`~comparisons.stability`, :mod:`~comparisons.sweep`,
  :mod:`~comparisons.paper` (the sweep report), :mod:`~comparisons.reproduce`,
  :mod:`~comparisons.regression`
"""

import logging

logging.getLogger(__name__).addHandler(logging.NullHandler())   # the CLIs configure logging

from .measures.surface import Surface, SurfaceError  # noqa: E402

__all__ = ["Surface", "SurfaceError", "measure"]


def __getattr__(name):
    # ``comparisons.measure(surface)``: every measurement of one surface (the main job's),
    # imported on first use so that ``import comparisons`` stays light
    if name == "measure":
        from .measures.measurement import measure
        return measure
    raise AttributeError(f"module 'comparisons' has no attribute {name!r}")
