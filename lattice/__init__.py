"""Seung–Nelson triangular spring lattice d-cone: the scene, the rim law, the solver."""

from .result import LatticeResult
from .scene import PRESETS, Scene, SceneError, canonical
from .solve import solve     # the function: ``from lattice import Scene, solve``

__all__ = ["Scene", "SceneError", "PRESETS", "canonical", "solve", "LatticeResult"]
