"""``python -m lattice.bench``: the minimisers on the canonical scene, same criterion.

Each method runs in its own process (so its peak memory is its own) the full default
protocol: the flat sheet loaded to ε = 0.15 by continuation, every step minimised by
that method, the last one to the shared certified criterion.  Methods that cannot
certify within the wall-time cap are reported with how far they got (largest force,
Newton energy gap).  Times are ratios to the conjugate-gradient reference measured in
the same run.  Not a test: timings depend on the machine and its load.

``--peer lammps`` adds LAMMPS's own conjugate gradient on the identical lattice, rim and
tip (:mod:`lattice.lammps_peer`, the optional dependency group ``peer``) on the last
step, from the start Newton's last step has: it checks that LAMMPS reaches Newton's
energy to :data:`PEER_RTOL` relative and prints its time as a ratio to Newton's,
measured in the same run (exit status 1 when the check fails).  ``--json`` prints every
row, the peer's included.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

from .minimize import METHODS

#: the peers ``--peer`` runs, and the energy agreement with Newton each must reach
PEERS = ("lammps",)
PEER_RTOL = 1e-7


def run_one(method: str, cap: float, tol: float, extra=()) -> dict:
    return _run_json([sys.executable, "-m", "lattice", "--json", "-q", "--method", method,
                      "--tol", str(tol), "--max-time", str(cap), *extra])


def run_peer(peer: str, start: str, cap: float, tol: float, extra=()) -> dict:
    """The peer (:mod:`lattice.lammps_peer`) on the last step from the equilibrium in
    ``start``, in its own process like every method."""
    return _run_json([sys.executable, "-m", f"lattice.{peer}_peer", "--json", "-q", "--start", start,
                      "--tol", str(tol), "--max-time", str(cap), *extra])


def peer_check(row: dict, newton: dict) -> dict:
    """The peer's energy against Newton's on the same step, and its time as a ratio (a
    lower bound where the peer stopped unconverged, at its cap)."""
    e = row.get("energy", {}).get("total")
    ne = newton.get("energy", {}).get("total")
    rel = (e - ne) / abs(ne) if e is not None and ne else None
    ratio = row["time_s"] / newton["time_s"] if row.get("time_s") and newton.get("time_s") else None
    agrees = bool(rel is not None and abs(rel) <= PEER_RTOL)
    return {"energy_rel_diff": rel, "energy_agrees": agrees, "energy_rtol": PEER_RTOL,
            "time_ratio_to_newton": ratio, "ratio_is_lower_bound": not row.get("converged"),
            "newton_time_s": newton.get("time_s"),
            "ok": agrees and bool(row.get("converged"))}


def _run_json(cmd) -> dict:
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    out = p.stdout.read()
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    try:
        res = json.loads(out)
    except json.JSONDecodeError:
        res = {"converged": False, "message": f"process failed (status {status})"}
    res["wall_s"] = wall
    res["peak_rss_mb"] = usage.ru_maxrss / 1024.0
    return res


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    from .linsolve import backend
    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, sparse Cholesky: {backend()}"


def table(rows: dict, ref: str = "cg") -> str:
    t_ref = rows.get(ref, {}).get("time_s")
    head = (f"{'method':9} {'converged':9} {'time_s':>8} {'x CG':>7} {'f+g evals':>9} {'energy':>18} "
            f"{'tip_force':>12} {'max_force':>9} {'gap/E':>8} {'lobes':>5} {'peak_MB':>7}")
    lines = [head, "-" * len(head)]
    for m, r in rows.items():
        e = r.get("energy", {}).get("total", float("nan"))
        gap = r.get("energy_gap")
        gap_rel = gap / abs(e) if gap is not None and e else float("nan")
        ratio = (r["time_s"] / t_ref) if t_ref and "time_s" in r else float("nan")
        lines.append(f"{m:9} {str(r.get('converged')):9} {r.get('time_s', float('nan')):8.1f} "
                     f"{ratio:7.3f} {r.get('n_fev', 0):9d} {e:18.12g} {r.get('tip_force', float('nan')):12.8g} "
                     f"{r.get('max_force', float('nan')):9.1e} {gap_rel:8.1e} {r.get('lobes', -9):5d} "
                     f"{r.get('peak_rss_mb', float('nan')):7.0f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m lattice.bench", description=__doc__.split("\n")[0])
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--cap", type=float, default=600.0, help="wall-time cap per method (s)")
    p.add_argument("--tol", type=float, default=1e-10, help="force tolerance of the criterion")
    p.add_argument("--peer", choices=PEERS, action="append", default=[],
                   help="also run this peer's own minimiser on the last step (optional dependency: "
                        "pip install '.[peer]')")
    p.add_argument("--json", action="store_true")
    args, extra = p.parse_known_args(argv)
    from .cli import run_main
    return run_main(lambda a: _main(a, extra), args)


def _main(args, extra) -> int:
    from .scene import OptionError, check_option
    check_option("cap", args.cap)
    check_option("tol", args.tol)
    methods = args.methods.split(",")
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise OptionError(f"--methods: unknown {', '.join(map(repr, bad))}; choose from {', '.join(METHODS)}")
    peers = list(dict.fromkeys(args.peer))
    if "lammps" in peers:
        from .lammps_peer import import_lammps
        import_lammps()                  # not installed: the message and exit 2, before any work
    rows = {}
    for m in methods:
        print(f"full path: {m} (cap {args.cap:g} s) ...", file=sys.stderr, flush=True)
        rows[m] = run_one(m, args.cap, args.tol, extra)
    # the same state for every method: the last step from Newton's eps = 0.10 equilibrium
    with tempfile.TemporaryDirectory() as tmp:
        print("common start: newton to eps = 0.10 ...", file=sys.stderr, flush=True)
        run_one("newton", args.cap, args.tol, [*extra, "--eps", "0.10", "--out", tmp])
        last = {}
        # a peer is checked against Newton's last step, measured in the same run
        for m in methods + (["newton"] if peers and "newton" not in methods else []):
            print(f"last step: {m} (cap {args.cap:g} s) ...", file=sys.stderr, flush=True)
            last[m] = run_one(m, args.cap, args.tol, [*extra, "--start", tmp])
        checks = {}
        for peer in peers:
            name = f"{peer}-cg"
            print(f"last step: {name} (cap {args.cap:g} s) ...", file=sys.stderr, flush=True)
            last[name] = run_peer(peer, tmp, args.cap, args.tol, extra)
            checks[name] = peer_check(last[name], last["newton"])
    status = 0 if all(c["ok"] for c in checks.values()) else 1
    if args.json:
        print(json.dumps({"machine": machine(), "tol": args.tol, "cap_s": args.cap,
                          "full_path": rows, "last_step": last, "peers": checks}, indent=1))
        return status
    print(f"{machine()}\ncriterion: largest force {args.tol:g} k a, energy gap 1e-10 |E|, "
          f"min eigenvalue > -1e-12 max|H_ii|, force balance 1e-6; cap {args.cap:g} s per method")
    for title, rs in (("full path: flat sheet -> eps = 0.15 (canonical scene)", rows),
                      ("same state: eps = 0.10 equilibrium -> eps = 0.15", last)):
        print(f"\n{title}")
        print(table(rs))
        ne = rs.get("newton", {}).get("energy", {}).get("total")
        for m, r in rs.items():
            e = r.get("energy", {}).get("total")
            de = f"; energy - newton's = {(e - ne) / abs(ne):+.2e} rel." if ne and e and m != "newton" else ""
            print(f"  {m}: {r.get('message')}{de}")
    for name, c in checks.items():
        r = last[name]
        rel, ratio = c["energy_rel_diff"], c["time_ratio_to_newton"]
        print(f"\n{name} against newton, same state, same run: energy "
              + (f"{rel:+.2e} rel. ({'agrees' if c['energy_agrees'] else 'DISAGREES'} to {PEER_RTOL:g})"
                 if rel is not None else "missing")
              + (f"; time {r['time_s']:.2f} s {'>=' if c['ratio_is_lower_bound'] else '='} {ratio:.1f} x "
                 f"newton's {c['newton_time_s']:.2f} s" if ratio is not None else "")
              + f"; {r.get('iterations', '?')} iterations; {'ok' if c['ok'] else 'CHECK FAILED'}")
    return status


if __name__ == "__main__":
    sys.exit(main())
