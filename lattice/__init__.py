"""Seung–Nelson triangular spring lattice d-cone: the scene, the rim law, the solver."""

from .scene import PRESETS, Scene, SceneError, canonical

__all__ = ["Scene", "SceneError", "PRESETS", "canonical"]
