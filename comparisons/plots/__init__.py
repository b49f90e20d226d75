"""Figures and ParaView files: drawing only.  A figure draws what it is given (surfaces,
measurements, stored states, report rows) and never solves.

- :mod:`~comparisons.plots.style`           axes conventions: units, model and scene labels, log ticks
- :mod:`~comparisons.plots.dcone`           the main job's figures of a solved d-cone (``--plot DIR``)
- :mod:`~comparisons.plots.stability`       one figure per failure regime of :mod:`comparisons.stability`
- :mod:`~comparisons.plots.speed_accuracy`  the speed–accuracy chart
- :mod:`~comparisons.plots.reproduce`       the figures of :mod:`comparisons.reproduce`
- :mod:`~comparisons.plots.vtk`             ``.vtu`` files with the measured fields (``--vtk DIR``)
- :mod:`~comparisons.plots.paraview`        a ParaView state showing every model side by side
  (``python -m comparisons.plots.paraview``)
"""
