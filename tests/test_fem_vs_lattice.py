"""Tip force of the FvK plate against the lattice along the loading path (PHYSICS.md §5).

The two models share the scene, the rim law and the calibrated constants; along one
continuation path both record the tip force at ε = 0.05, 0.10, 0.15.  Where slopes are
small (ε = 0.05) FvK is the lattice's continuum limit and the forces agree; their
departure grows like ε² (FvK keeps only the leading order of the slopes, the lattice's
geometry is exact).  Measured, FEM (default mesh) over lattice (a = 1) − 1:

=========  =========  =========  =========
scene      ε = 0.05   ε = 0.10   ε = 0.15
=========  =========  =========  =========
small      +1.4 %     +4.4 %     +9.4 %
canonical  +0.5 %     +3.2 %     +8.5 %
=========  =========  =========  =========

About 2 points of the ε = 0.15 departure are the lattice's own discreteness: at half the
lattice spacing (Rp, R, h, ξ scaled by 2, Cp by 2⁸) its canonical tip force rises by
2.2 % (small scene: +1.7 %, then +0.3 % more at a third), the FEM's is converged to
0.3 % in the mesh.
"""

import math

import pytest

from dcone_fem.solve import solve as fem_solve
from lattice.scene import PRESETS
from lattice.solve import solve as lattice_solve


def _forces(result):
    return {round(s["eps"], 6): s["tip_force"] for s in result.steps if s.get("eps") is not None}


def _departures(scene):
    f = _forces(fem_solve(scene, half=True))
    lat = _forces(lattice_solve(scene, half=True, eps_start=0.05))    # its path through 0.05 too
    return {e: f[e] / lat[e] - 1.0 for e in (0.05, 0.1, 0.15)}


def test_small_scene_tip_force_agrees_where_slopes_are_small():
    d = _departures(PRESETS["small"])
    assert abs(d[0.05]) < 0.03                   # the models meet where FvK holds
    assert d[0.15] > 3.0 * abs(d[0.05])          # and part as ε grows (FvK's small slopes)
    assert d[0.15] < 0.15


@pytest.mark.slow
def test_canonical_tip_force_along_the_path():
    # ~1.5 min: the lattice's canonical path dominates
    d = _departures(PRESETS["canonical"])
    assert abs(d[0.05]) < 0.02
    assert d[0.10] < d[0.15] < 0.12              # +8.5 % at the scene's ε (see module doc)
    # grows like ε²: the ratio of the departures at 0.15 and 0.10 is (0.15/0.10)² ± 50 %
    assert d[0.15] / d[0.10] == pytest.approx((0.15 / 0.10) ** 2, rel=0.5)
    assert math.isfinite(d[0.05])
