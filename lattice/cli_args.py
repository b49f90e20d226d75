"""Scene options shared by every command line of the toolkit.

One place defines how a scene is given on a command line (``--scene FILE.toml``, a
preset, and every scene field as an option), so ``python -m lattice``,
``python -m dcone_fem`` and the comparisons accept the same flags.
"""

from __future__ import annotations

import argparse
import dataclasses

from .scene import PRESETS, Scene, SceneError

__all__ = ["add_scene_arguments", "scene_from_args"]

_HELP = {
    "Rp": "hexagon side (lattice units)", "R": "rim radius", "k": "spring constant",
    "J": "bending coefficient", "eps": "deflection d/R (displacement control)",
    "F": "downward tip force (force control)", "Cp": "rim potential strength",
    "xi": "rim potential width", "buckle_azimuth": "azimuth of the seeded lobe (rad)",
    "a": "lattice spacing",
}


def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scene (defaults: the canonical scene, PHYSICS.md §1)")
    g.add_argument("--scene", metavar="FILE.toml", help="read the scene from a TOML file")
    g.add_argument("--preset", choices=sorted(PRESETS), help="start from a named scene")
    for f in dataclasses.fields(Scene):
        g.add_argument("--" + f.name.replace("_", "-"), dest=f.name, type=float, default=None,
                       help=_HELP.get(f.name, f.name))
    g.add_argument("--h", dest="h", type=float, default=None,
                   help="thickness h = a sqrt(8J/k); sets J")


def scene_from_args(args) -> Scene:
    """The scene: file or preset (else canonical), then any field given as an option."""
    if args.scene:
        base = Scene.load(args.scene)
    elif args.preset:
        base = PRESETS[args.preset]
    else:
        base = Scene()
    changes = {f.name: getattr(args, f.name) for f in dataclasses.fields(Scene)
               if getattr(args, f.name, None) is not None}
    if getattr(args, "h", None) is not None:
        if "J" in changes:
            raise SceneError("give either --J or --h, not both")
        changes["h"] = args.h
    return base.replace(**changes) if changes else base
