"""Measurements written once for both d-cone models, the exact d-cone, and the jobs.

Every measurement reads a :class:`~comparisons.surface.Surface`, built from either
solver's result by :meth:`Surface.from_result`:

- :mod:`comparisons.curvature`  per-triangle quadratic-fit curvature (PHYSICS.md §4)
- :mod:`comparisons.profiles`   azimuthal profiles C·r, C·r/ε about the lifted centre
- :mod:`comparisons.angles`     take-off points, opening angle, rim-force profile
- :mod:`comparisons.stress`     the models' membrane stress, power laws, force balance
- :mod:`comparisons.theory`     the exact small-slope d-cone, ε → 0 extrapolation
- :mod:`comparisons.opening_angle`  the main job (``python -m comparisons.opening_angle``)
- :mod:`comparisons.plots`      figures
- :mod:`comparisons.vtk`        ParaView files
- :mod:`comparisons.paraview`   a ParaView state showing every model's ParaView files side by side
"""

import logging

logging.getLogger(__name__).addHandler(logging.NullHandler())   # the CLIs configure logging

from .surface import Surface, SurfaceError  # noqa: E402

__all__ = ["Surface", "SurfaceError", "measure"]


def __getattr__(name):
    # ``comparisons.measure(surface)``: every measurement of one surface (the main job's),
    # imported on first use so that ``import comparisons`` stays light
    if name == "measure":
        from .opening_angle import measure
        return measure
    raise AttributeError(f"module 'comparisons' has no attribute {name!r}")
