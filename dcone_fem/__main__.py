"""``python -m dcone_fem``: solve one d-cone scene with the FEM: the FvK plate, or the Koiter shell.

Scene options are those of ``python -m lattice`` (every Scene field, ``--h``,
``--scene FILE.toml``, ``--preset``); plus ``--theory`` (``fvk``, the default, or ``shell``:
the geometrically exact Koiter shell of :mod:`dcone_fem.shell_solve`), ``--mesh-size``,
``--element`` and ``--half``/``--full``
(the mirror half-sheet, the default when the buckle azimuth is on the mirror line, or the
whole hexagon).  ``--json``
prints the result summary (keys as in the lattice CLI where they apply); ``--out DIR``
writes fem.npz / fem.json / fem.vtu (shell.* with ``--theory shell``).  A progress bar over the load fraction goes to
stderr (``-q``: none); ``-v`` logs every continuation step, ``-vv`` the solver's debug
lines.  Exit status 0 when converged and certified, 1 when not, 2 on bad input.
"""

from __future__ import annotations

import argparse

from lattice.cli import (ContinuationBar, EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, add_output_arguments,
                         add_result_outputs, add_scene_arguments, add_solve_arguments, command,
                         report_result, scene_from_args)
from lattice.files import SaveError, StepWriter

from .mesh import MeshError
from .shell_transfer import RESTART_KEYS as SHELL_RESTART_KEYS
from .solve import DEFAULT_MESH_SIZE, solve
from .space import ELEMENTS


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m dcone_fem", description=__doc__.splitlines()[0])
    add_scene_arguments(p)
    p.add_argument("--theory", choices=("fvk", "shell"), default="fvk",
                   help="fvk: the Foppl-von Karman plate (Morley w, P2 u); shell: the geometrically "
                        "exact Koiter shell (Argyris C1 quintics for u and w; results in shell.*)")
    p.add_argument("--mesh-size", type=float, default=None,
                   help="size s of the graded mesh family: s on the rim band, s/4 at the tip, "
                        f"at most 3s in the bulk (lattice units; default {DEFAULT_MESH_SIZE:g} for fvk, "
                        "2 for shell)")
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
                   help="restart from the save in DIR (same scene and theory, another mesh: fem.npz/fem.json, "
                        "or shell.npz/shell.json with --theory shell): transfer its dofs to this mesh (the "
                        "shell's Argyris values, gradients and second derivatives at the vertices, normal "
                        "derivatives at the edge midpoints) and solve at the full load; a half-sheet save "
                        "may start a --full solve (its mirror image)")
    add_solve_arguments(p, "--from")
    add_result_outputs(add_output_arguments(p, json_help="print the summary as JSON"), "fem")
    return p


#: the saves ``--from`` reads, by model (their file stem), and what a restart needs of
#: their diagnostics: the mesh they were solved on
_RESTART_KEYS = {"fem": ("mesh_size", "element"), "shell": SHELL_RESTART_KEYS}
_THEORY_OF = {"fem": ("an FvK plate's", "--theory fvk"), "shell": ("a Koiter shell's", "--theory shell")}


def _restart(where, scene, force: bool, model: str = "fem"):
    """The save of ``model`` (``fem``: the FvK plate, ``shell``: the Koiter shell) in
    ``where`` to restart ``scene`` from on another mesh: refused (a SaveError naming
    it) when the folder is missing, holds only another theory's save, is damaged, not
    certified (unless ``force``), without dofs or the mesh they live on, or of another
    scene."""
    from pathlib import Path

    from lattice.result import load_state
    d = Path(where)
    if not d.is_dir():
        raise SaveError(f"--from {where}: no such directory")
    others = [m for m in _RESTART_KEYS if m != model and (d / f"{m}.json").is_file()]
    if not (d / f"{model}.json").is_file() and others:
        (there, flag), (here, _) = _THEORY_OF[others[0]], _THEORY_OF[model]
        raise SaveError(f"the save in {where} is {there} ({others[0]}.json, {flag}), not {here}: --from "
                        f"restarts the same theory on another mesh (here from {model}.npz/{model}.json)")
    prev = load_state(where, model, force)
    if prev.model != model or prev.state is None:
        raise SaveError(f"{where}/{model}.npz holds no dofs to restart from")
    if prev.scene != scene:
        a, b = prev.scene.to_dict(), scene.to_dict()
        diff = ", ".join(f"{k} {a.get(k)!r} there, {b.get(k)!r} here" for k in sorted(set(a) | set(b))
                         if a.get(k) != b.get(k))
        raise SaveError(f"the save in {where} is of another scene ({diff}): --from "
                        "restarts the same scene on another mesh")
    for k in _RESTART_KEYS[model]:
        if k not in prev.diagnostics:
            raise SaveError(f"{where}/{model}.json lacks {k!r}: not a saved "
                            f"{'FEM' if model == 'fem' else model} result")
    return prev


def _solve_shell(args, scene):
    """``--theory shell``: the Koiter shell (:func:`dcone_fem.shell_solve.solve`), its
    result and step writer."""
    from .shell_solve import DEFAULT_MESH_SIZE as SHELL_MESH_SIZE
    from .shell_solve import solve as shell_solve
    initial = _restart(args.from_dir, scene, args.force, "shell") if args.from_dir else None
    steps = StepWriter(args.steps, scene, "shell") if args.steps else None
    with ContinuationBar(args, "shell") as bar:
        res = shell_solve(scene, mesh_size=args.mesh_size or SHELL_MESH_SIZE, max_time=args.max_time,
                          start=args.start, tip_size=args.tip_size, rim_size=args.rim_size,
                          progress=bar.progress, on_state=steps, allow_large=args.allow_large, initial=initial,
                          half=args.half if args.half is not None or initial is None else initial.half)
    return res, steps


def _main(args) -> int:
    scene = scene_from_args(args)
    if args.theory == "shell":
        res, steps = _solve_shell(args, scene)
    else:
        initial = None
        if args.from_dir:
            initial = _restart(args.from_dir, scene, args.force)
        steps = StepWriter(args.steps, scene, "fem") if args.steps else None
        with ContinuationBar(args, "fem") as bar:
            res = solve(scene, mesh_size=args.mesh_size or DEFAULT_MESH_SIZE, element=args.element,
                        max_time=args.max_time, start=args.start, initial=initial, tip_size=args.tip_size,
                        rim_size=args.rim_size, progress=bar.progress, on_state=steps,
                        allow_large=args.allow_large,
                        half=args.half if args.half is not None or initial is None else initial.half)
    s = report_result(res, args, steps)
    if not args.json:
        print(f"{'converged' if res.converged else 'NOT converged'}: {res.message}")
        print(f"  tip force {res.tip_force:.6g}, rim force {res.rim_force_total:.6g}, "
              f"lobes {res.lobes}, lifted width {s['lifted_width_deg']} deg")
        print(f"  {res.diagnostics['n_dofs']} dofs, {res.iterations} Newton iterations, {res.time_s:.1f} s")
        for w in res.warnings:
            print(f"  warning: {w}")
    return EXIT_CERTIFIED if res.converged else EXIT_NOT_CERTIFIED


def main(argv=None) -> int:
    return command(build_parser, _main, argv, bad_input=(MeshError,))


if __name__ == "__main__":
    from lattice.cli import exit_now
    exit_now(main())      # no teardown of the modules (lattice.cli.exit_now)
