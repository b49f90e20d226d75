"""Core-size scaling, the force equation and the minor radius on parameter sweeps: the report.

``python -m comparisons.paper [--quick] [--out DIR] [--scheduler ADDR] [--workers N]``

runs the sweeps (:mod:`comparisons.sweep`; stored in ``OUT/store``, so a rerun only
analyses) and writes into ``OUT`` (default ``paper_out`` or ``paper_quick``):

- ``rc_vs_h.png``, ``rc_vs_R.png``, ``rc_vs_Rp.png``: R_c on log–log axes with power-law
  fits, at ε = 0.10 and 0.15; error bars from hysteresis (each value reached going up
  and coming down the chain, the bar is half the difference) combined in quadrature with
  the hyperbola fit's error;
- ``force_R.png``, ``force_h.png``, ``force_Rp.png``: F·R vs ln R, F/h² vs ln h, F vs ln Rp
  at ε = 0.10, 0.15, 0.20, 0.25 with their line fits;
- ``minor_radius.png``: the section through the tip along the buckle, scaled by R_c, for
  four thicknesses (ε = 0.15);
- ``curvature_reach.png``: max |C|·a against R/h (how far the lattice is a continuum);
- ``force_table.md``, ``force_table.csv`` (:mod:`comparisons.theory.force_equation`),
  ``rc_points.csv``, ``exponents.json``, ``timing.json``, ``report.md``.

The package: :mod:`~comparisons.paper.plans` (what is swept: the full, quick, FEM and beyond plans),
:mod:`~comparisons.paper.analysis` (the stored equilibria measured and fitted),
:mod:`~comparisons.paper.figures` (drawing only), :mod:`~comparisons.paper.report` (the
text), :mod:`~comparisons.paper.replot.replot` (figures redrawn from a written report) and
:mod:`~comparisons.paper.cli` (the command line, the sweeps and their order).
"""

