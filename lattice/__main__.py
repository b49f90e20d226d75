"""``python -m lattice``: solve one scene with the Seung–Nelson lattice.

Examples
--------
python -m lattice --json                       # canonical scene, Newton
python -m lattice --preset small --method lbfgs --out out/small
python -m lattice --scene my.toml --eps 0.2 --tol 1e-9 -v

A progress bar over the load fraction goes to stderr (``-q``: none); ``-v`` logs every
continuation step.  Exit status 0 when converged and certified, 1 when not, 2 on bad input.
"""

from __future__ import annotations

import argparse

from .cli import (ContinuationBar, EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, add_output_arguments,
                  add_result_outputs, add_scene_arguments, add_solve_arguments, command, report_result,
                  scene_from_args)
from .files import StepWriter
from .minimize import METHODS, Criterion
from .scene import OptionError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m lattice", description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_scene_arguments(p)
    s = p.add_argument_group("solver")
    s.add_argument("--method", choices=METHODS, default="newton")
    s.add_argument("--tol", type=float, default=Criterion.tol, help="largest force allowed (k a)")
    s.add_argument("--gap-rtol", type=float, default=Criterion.gap_rtol,
                   help="largest Newton energy gap allowed, relative to |E|")
    from .solve import EPS_START
    s.add_argument("--d-eps", type=float, default=0.05, help="continuation step in eps")
    s.add_argument("--eps-start", type=float, default=EPS_START,
                   help="eps of the first step from the flat sheet (the developable cone), "
                        "under displacement control; the later steps are --d-eps")
    s.add_argument("--seed", type=float, default=0.2, help="one-lobe seed amplitude (a)")
    s.add_argument("--start", metavar="DIR", help="continue from the equilibrium saved in DIR")
    add_solve_arguments(s, "--start")
    s.add_argument("--half", action="store_true",
                   help="mirror-symmetric half sheet (buckle on +x): half the linear algebra")
    s.add_argument("--whole-sheet-path", action="store_true",
                   help="load the whole sheet at every step (the quasi-static path of the whole "
                        "sheet, the paper sweeps' protocol) instead of the default symmetric path "
                        "(the load steps on the mirror half sheet, the final state on the whole: "
                        "about 3x cheaper, and on thin sheets it can end on the mirror-symmetric "
                        "branch above the whole sheet's state); each step's half_sheet in the --out JSON says which")
    add_result_outputs(add_output_arguments(p), "lattice")
    return p


def _main(args) -> int:
    scene = scene_from_args(args)
    if args.half and args.whole_sheet_path:
        raise OptionError("--half and --whole-sheet-path contradict each other: the first solves "
                          "the mirror half sheet only, the second the whole sheet at every step")
    if args.half and scene.buckle_azimuth != 0.0:
        raise OptionError(f"--half solves the mirror half y >= 0 with the buckle on the mirror line "
                          f"(buckle azimuth 0), got --buckle-azimuth {scene.buckle_azimuth:g}")
    from .solve import solve

    crit = Criterion(tol=args.tol, gap_rtol=args.gap_rtol)
    start = None
    if args.start:
        from .result import load_state
        start = load_state(args.start, force=args.force)
    steps = StepWriter(args.steps, scene, "lattice") if args.steps else None
    with ContinuationBar(args, "lattice") as bar:
        r = solve(scene, method=args.method, crit=crit, d_eps=args.d_eps, eps_start=args.eps_start, seed=args.seed,
                  start=start, max_time=args.max_time, progress=bar.progress,
                  on_iteration=bar.on_iteration, half=args.half, on_state=steps,
                  allow_large=args.allow_large, symmetric_path=not args.whole_sheet_path)
    out = report_result(r, args, steps)
    if not args.json:
        print(f"{'converged' if r.converged else 'NOT converged'}: {r.message}")
        print(f"  method {r.method}, {r.iterations} iterations, {r.time_s:.2f} s, {r.n_nodes} nodes")
        e = r.energy
        print(f"  energy total {e['total']:.10g} (stretch {e['stretch']:.6g}, bend {e['bend']:.6g},"
              f" rim {e['rim']:.6g})")
        print(f"  tip force {r.tip_force:.8g}, rim force {r.rim_force_total:.8g}, "
              f"balance {r.balance:.2e}")
        print(f"  max force {r.max_force:.2e}, energy gap {r.energy_gap:.2e}, "
              f"min eigenvalue {r.min_eig:.3g}")
        print(f"  lobes {r.lobes}, buckle azimuth {r.buckle_azimuth:.4f} rad, pierced {r.pierced},"
              f" max|C|a {r.diagnostics['max_curvature_a']:.3f}")
        for w in r.warnings:
            print(f"  warning: {w}")
        if args.out:
            print(f"  wrote {', '.join(out['files'].values())}")
    return EXIT_CERTIFIED if r.converged else EXIT_NOT_CERTIFIED


def main(argv=None) -> int:
    return command(build_parser, _main, argv)


if __name__ == "__main__":
    from .cli import exit_now
    exit_now(main())      # no teardown of the modules (lattice.cli.exit_now)
