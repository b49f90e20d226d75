"""dcone_fem: the d-cone as a Föppl–von Kármán plate by FEM (PHYSICS.md §3).

Same scene (:class:`lattice.scene.Scene`) and rim law (:mod:`lattice.rim`) as the
lattice; in-plane u by P2 Lagrange, deflection w by the Morley element (scikit-fem) on
gmsh hexagon meshes (``meshes/hexagon.py``), by default on the mirror half-sheet.  Files,
one concept each:

``mesh``      gmsh meshes: cache, loading, validation
``space``     dof layout, quadrature tables, interpolation
``material``  plate constants from the lattice calibration
``forms``     FvK energy densities, exact gradient and Hessian assembly
``_kernels``  compiled element-Hessian contraction (numba)
``symmetry``  the mirror half-sheet: its conditions and the full sheet it stands for
``newton``    Newton with a convexified Hessian and the lattice's certificate
``solve``     continuation in ε, one-lobe start, the certified result (:class:`lattice.result.SolveResult`)
``verify``    PHYSICS.md §6 plate checks (``python -m dcone_fem.verify --json``)
"""

import logging

logging.getLogger(__name__).addHandler(logging.NullHandler())   # the CLIs configure logging

from .solve import DconeProblem, solve  # noqa: E402

__all__ = ["solve", "DconeProblem"]
