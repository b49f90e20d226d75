"""Seung–Nelson triangular spring lattice d-cone: the scene, the rim law, the solver."""

import logging

logging.getLogger(__name__).addHandler(logging.NullHandler())   # the CLIs configure logging

# first of all: caps the OpenMP team of CHOLMOD before anything (scipy.optimize imports
# CHOLMOD too) loads the OpenMP runtime, which reads the cap only then (lattice.linsolve)
from . import linsolve  # noqa: E402,F401
from .result import SolveResult  # noqa: E402
from .scene import PRESETS, Scene, SceneError, canonical
from .solve import solve     # the function: ``from lattice import Scene, solve``

__all__ = ["Scene", "SceneError", "PRESETS", "canonical", "solve", "SolveResult"]
