"""``python -m lattice``: solve one scene with the Seung–Nelson lattice.

Examples
--------
python -m lattice --json                       # canonical scene, Newton
python -m lattice --preset small --method lbfgs --out out/small
python -m lattice --scene my.toml --eps 0.2 --tol 1e-9
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time

from .cli_args import add_scene_arguments, scene_from_args
from .minimize import METHODS, Criterion
from .scene import SceneError


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m lattice", description=__doc__.split("\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    add_scene_arguments(p)
    s = p.add_argument_group("solver")
    s.add_argument("--method", choices=METHODS, default="newton")
    s.add_argument("--tol", type=float, default=Criterion.tol, help="largest force allowed (k a)")
    s.add_argument("--gap-rtol", type=float, default=Criterion.gap_rtol,
                   help="largest Newton energy gap allowed, relative to |E|")
    s.add_argument("--d-eps", type=float, default=0.05, help="continuation step in eps")
    s.add_argument("--seed", type=float, default=0.2, help="one-lobe seed amplitude (a)")
    s.add_argument("--start", metavar="DIR", help="continue from the equilibrium saved in DIR")
    s.add_argument("--max-time", type=float, default=float("inf"), help="wall-time cap (s)")
    s.add_argument("--half", action="store_true",
                   help="mirror-symmetric half sheet (buckle on +x): half the linear algebra")
    o = p.add_argument_group("output")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--out", metavar="DIR", help="write lattice.npz/.json/.vtu into DIR")
    o.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        scene = scene_from_args(args)
    except SceneError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from .solve import solve

    def progress(rec):
        if not args.quiet:
            eps = f"{rec['eps']:.4f}" if rec["eps"] is not None else "-"
            print(f"  eps={eps} E={rec['energy']:.10g} F={rec['tip_force']:.6g} "
                  f"lobes={rec['lobes']} it={rec['iterations']} {rec['message']} "
                  f"[{rec['time_s']:.1f} s]", file=sys.stderr, flush=True)

    last = [time.perf_counter()]

    def on_iteration(rec):
        # a heartbeat for long runs (CG takes hours on the canonical sheet)
        if not args.quiet and time.perf_counter() - last[0] > 10.0:
            last[0] = time.perf_counter()
            print(f"    iteration {rec['it']}: E={rec['E']:.12g} max force {rec['max_force']:.2e}",
                  file=sys.stderr, flush=True)

    crit = Criterion(tol=args.tol, gap_rtol=args.gap_rtol)
    start = None
    if args.start:
        from .result import load_state
        start = load_state(args.start)
    r = solve(scene, method=args.method, crit=crit, d_eps=args.d_eps, seed=args.seed, start=start,
              max_time=args.max_time, progress=progress, on_iteration=on_iteration,
              half=args.half)
    out = r.summary()
    if args.out:
        out["files"] = r.save(args.out)
    if args.json:
        print(json.dumps(out, indent=1))
    else:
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
              f" max|C|a {r.max_curvature_a:.3f}")
        for w in r.warnings:
            print(f"  warning: {w}")
        if args.out:
            print(f"  wrote {', '.join(out['files'].values())}")
    return 0 if r.converged else 1


if __name__ == "__main__":
    sys.exit(main())
