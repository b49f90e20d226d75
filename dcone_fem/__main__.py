"""``python -m dcone_fem``: solve one d-cone scene with the FvK plate FEM.

Scene options are those of ``python -m lattice`` (every Scene field, ``--h``,
``--scene FILE.toml``, ``--preset``); plus ``--mesh-size``, ``--element`` and ``--half``/``--full``
(the mirror half-sheet, the default when the buckle azimuth is on the mirror line, or the
whole hexagon).  ``--json``
prints the result summary (keys as in the lattice CLI where they apply); ``--out DIR``
writes fem.npz / fem.json / fem.vtu.  Exit status 0 when converged, 2 when not.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys

from lattice.scene import PRESETS, Scene, SceneError

from .mesh import MeshError
from .solve import DEFAULT_MESH_SIZE, solve
from .space import ELEMENTS

try:   # the shared scene options of every CLI of the toolkit
    from lattice.cli_args import add_scene_arguments, scene_from_args
except ImportError:  # pragma: no cover - fallback with the same flags
    def add_scene_arguments(p):
        g = p.add_argument_group("scene")
        g.add_argument("--scene", metavar="FILE.toml")
        g.add_argument("--preset", choices=sorted(PRESETS))
        for f in dataclasses.fields(Scene):
            g.add_argument("--" + f.name.replace("_", "-"), dest=f.name, type=float, default=None)
        g.add_argument("--h", dest="h", type=float, default=None)

    def scene_from_args(args):
        base = Scene.load(args.scene) if args.scene else PRESETS.get(args.preset or "canonical")
        ch = {f.name: getattr(args, f.name) for f in dataclasses.fields(Scene)
              if getattr(args, f.name, None) is not None}
        if args.h is not None:
            ch["h"] = args.h
        return base.replace(**ch) if ch else base


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m dcone_fem", description=__doc__.splitlines()[0])
    add_scene_arguments(p)
    p.add_argument("--mesh-size", type=float, default=DEFAULT_MESH_SIZE,
                   help="size s of the graded mesh family: s on the rim band, s/4 at the tip, "
                        "at most 3s in the bulk (lattice units)")
    p.add_argument("--tip-size", type=float, default=None,
                   help="element size at the tip (default s/4): a finer core for thin sheets")
    p.add_argument("--rim-size", type=float, default=None,
                   help="element size on the rim band (default s): the rim's boundary layer, "
                        "of width ~ sqrt(hR), on thin sheets")
    p.add_argument("--element", choices=ELEMENTS, default="morley",
                   help="Morley w + P2 u; 'morley' integrates the membrane energy on the 3-point "
                        "rule (no membrane locking), 'morley-full' exactly on 6 points (locks)")
    sym = p.add_mutually_exclusive_group()
    sym.add_argument("--half", dest="half", action="store_const", const=True, default=None,
                     help="solve the mirror half y >= 0 (lobe on the mirror line: buckle azimuth 0 "
                          "or pi); results are reported for the full sheet.  Default: the half "
                          "whenever the buckle azimuth allows it")
    sym.add_argument("--full", dest="half", action="store_const", const=False,
                     help="solve the whole hexagon (the lobe may rotate off the mirror line)")
    p.add_argument("--start", choices=("developable", "flat"), default="developable",
                   help="first state: a length-preserving one-lobe cone, or the flat sheet "
                        "with the lattice's one-lobe seed")
    p.add_argument("--from", dest="from_dir", metavar="DIR",
                   help="restart from fem.npz/fem.json in DIR (same scene, another mesh): "
                        "transfer its dofs and solve at the full load")
    p.add_argument("--max-time", type=float, default=float("inf"), help="wall-time cap (s)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--out", metavar="DIR", help="write fem.npz, fem.json, fem.vtu here")
    p.add_argument("-v", "--verbose", action="store_true", help="log every continuation step")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        scene = scene_from_args(args)
        initial = None
        if args.from_dir:
            import types
            from .result import load_result
            prev = load_result(args.from_dir)
            if "dofs" not in prev["arrays"]:
                raise ValueError(f"{args.from_dir}/fem.npz holds no dofs to restart from")
            initial = types.SimpleNamespace(dofs=prev["arrays"]["dofs"], scene=prev["scene"],
                                            mesh_size=prev["meta"]["mesh_size"],
                                            tip_size=prev["meta"].get("tip_size"),
                                            rim_size=prev["meta"].get("rim_size"),
                                            element=prev["meta"]["element"],
                                            half=bool(prev["meta"].get("half", False)))
        res = solve(scene, mesh_size=args.mesh_size, element=args.element, max_time=args.max_time,
                    start=args.start, initial=initial, tip_size=args.tip_size,
                    rim_size=args.rim_size,
                    half=args.half if args.half is not None or initial is None else initial.half)
    except (SceneError, MeshError, ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    s = res.summary()
    if args.out:
        s["files"] = res.save(args.out)
    if args.json:
        print(json.dumps(s, indent=1))
    else:
        print(f"{'converged' if res.converged else 'NOT converged'}: {res.message}")
        print(f"  tip force {res.tip_force:.6g}, rim force {res.rim_force_total:.6g}, "
              f"lobes {res.lobes}, lifted width {s['lifted_width_deg']} deg")
        print(f"  {res.n_dofs} dofs, {res.iterations} Newton iterations, {res.time_s:.1f} s")
        for w in res.warnings:
            print(f"  warning: {w}")
    return 0 if res.converged else 2


if __name__ == "__main__":
    sys.exit(main())
