"""Seung–Nelson triangular spring lattice d-cone: the scene, the rim law, the solver."""

import logging

logging.getLogger(__name__).addHandler(logging.NullHandler())   # the CLIs configure logging

from .result import SolveResult  # noqa: E402
from .scene import PRESETS, Scene, SceneError, canonical
from .solve import solve     # the function: ``from lattice import Scene, solve``

__all__ = ["Scene", "SceneError", "PRESETS", "canonical", "solve", "SolveResult"]
