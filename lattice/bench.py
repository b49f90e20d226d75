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
measured in the same run (exit status 1 when the check fails).  The last step ends in
the state of Newton's whole path from the flat sheet, so the peer's time on it is also
given against that path's: a lower bound on the whole path's ratio, since the peer would
have the first steps to do as well.  ``--json`` prints every row, the peer's included.

``--repeat N`` runs every method's full path N times: on a shared host one run's time can
be a third above another's for the same iterates, so the table gives the fastest run (its
solver and wall time) and the text and ``--json`` every run's, with their medians and
whether every run reached the same state (exit status 1 when not).

``--superlu`` also runs Newton's full path on the fallback factorisation, SuperLU
(``DCONE_SPARSE=superlu``, :mod:`lattice.linsolve`), as the row ``newton-superlu``: the
same iterates, so the same state, and its time as a ratio to CHOLMOD's in the same run.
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


def run_one(method: str, cap: float, tol: float, extra=(), env=None) -> dict:
    return _run_json([sys.executable, "-m", "lattice", "--json", "-q", "--method", method,
                      "--tol", str(tol), "--max-time", str(cap), *extra], env)


def run_peer(peer: str, start: str, cap: float, tol: float, extra=()) -> dict:
    """The peer (:mod:`lattice.lammps_peer`) on the last step from the equilibrium in
    ``start``, in its own process like every method."""
    return _run_json([sys.executable, "-m", f"lattice.{peer}_peer", "--json", "-q", "--start", start,
                      "--tol", str(tol), "--max-time", str(cap), *extra])


def peer_check(row: dict, newton: dict, full: dict | None = None) -> dict:
    """The peer's energy against Newton's on the same step, and its time as a ratio (a
    lower bound where the peer stopped unconverged, at its cap).  With ``full``, Newton's
    row for the whole path from the flat sheet, which ends in the same state: the peer's
    last step against Newton's whole path, a lower bound on the whole path's ratio (the
    peer would have the first steps to do as well)."""
    rel, agrees, ratio = _against(row, newton, PEER_RTOL)
    out = {"energy_rel_diff": rel, "energy_agrees": agrees, "energy_rtol": PEER_RTOL,
           "time_ratio_to_newton": ratio, "ratio_is_lower_bound": not row.get("converged"),
           "newton_time_s": newton.get("time_s"),
           "ok": agrees and bool(row.get("converged"))}
    if full and full.get("converged"):
        rel_full, _, ratio_full = _against(row, full, PEER_RTOL)
        if rel_full is not None and ratio_full is not None:
            out.update({"newton_full_path_time_s": full["time_s"],
                        "energy_rel_diff_to_full_path": rel_full,
                        "time_ratio_to_newton_full_path": ratio_full,
                        "full_path_ratio_is_lower_bound": True})
    return out


def _against(row: dict, ref: dict, rtol: float):
    """(energy difference relative to ``ref``'s, whether it is within ``rtol``, time
    ratio to ``ref``'s); None where a row lacks the number."""
    e, ne = row.get("energy", {}).get("total"), ref.get("energy", {}).get("total")
    rel = (e - ne) / abs(ne) if e is not None and ne else None
    ratio = row["time_s"] / ref["time_s"] if row.get("time_s") and ref.get("time_s") else None
    return rel, bool(rel is not None and abs(rel) <= rtol), ratio


def _run_json(cmd, env=None) -> dict:
    t0 = time.perf_counter()
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                         env=None if env is None else {**os.environ, **env})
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


#: how close repeated runs' energies must be: the same code on the same scene gives the
#: same iterates, so the same state to the bit; this only allows for round-off
REPEAT_RTOL = 1e-12


def repeated(runs: list) -> dict:
    """The fastest (solver time) of repeated runs of one method's full path, with every
    run's solver and wall times, their medians, and whether all reached its state."""
    import statistics
    best = dict(min(runs, key=lambda r: r.get("time_s", float("inf"))))
    if len(runs) == 1:
        return best
    times = [r.get("time_s", float("nan")) for r in runs]
    walls = [r.get("wall_s", float("nan")) for r in runs]
    same = all(r.get("converged") == best.get("converged") and _against(r, best, REPEAT_RTOL)[1] for r in runs)
    best["repeats"] = {"n": len(runs), "time_s": times, "wall_s": walls,
                       "time_s_median": statistics.median(times), "wall_s_median": statistics.median(walls),
                       "same_state": bool(same), "energy_rtol": REPEAT_RTOL}
    return best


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
    w = max([9, *map(len, rows)])
    head = (f"{'method':{w}} {'converged':9} {'time_s':>8} {'wall_s':>7} {'x CG':>7} {'f+g evals':>9} {'energy':>18} "
            f"{'tip_force':>12} {'max_force':>9} {'gap/E':>8} {'lobes':>5} {'peak_MB':>7}")
    lines = [head, "-" * len(head)]
    for m, r in rows.items():
        e = r.get("energy", {}).get("total", float("nan"))
        gap = r.get("energy_gap")
        gap_rel = gap / abs(e) if gap is not None and e else float("nan")
        ratio = (r["time_s"] / t_ref) if t_ref and "time_s" in r else float("nan")
        lines.append(f"{m:{w}} {str(r.get('converged')):9} {r.get('time_s', float('nan')):8.1f} "
                     f"{r.get('wall_s', float('nan')):7.1f} {ratio:7.3f} {r.get('n_fev', 0):9d} {e:18.12g} {r.get('tip_force', float('nan')):12.8g} "
                     f"{r.get('max_force', float('nan')):9.1e} {gap_rel:8.1e} {r.get('lobes', -9):5d} "
                     f"{r.get('peak_rss_mb', float('nan')):7.0f}")
    return "\n".join(lines)


#: how close the SuperLU row's energy must be to CHOLMOD's: the two factorisations give
#: the same Newton steps to round-off, so the same certified state
SUPERLU_RTOL = 1e-10


def superlu_check(row: dict, cholmod: dict) -> dict:
    """The SuperLU row's energy against CHOLMOD's, both certified, and its time ratio."""
    rel, agrees, ratio = _against(row, cholmod, SUPERLU_RTOL)
    return {"energy_rel_diff": rel, "energy_agrees": agrees, "energy_rtol": SUPERLU_RTOL,
            "time_ratio_to_cholmod": ratio,
            "ok": agrees and bool(row.get("converged")) and bool(cholmod.get("converged"))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m lattice.bench", description=__doc__.split("\n")[0])
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--cap", type=float, default=600.0, help="wall-time cap per method (s)")
    p.add_argument("--tol", type=float, default=1e-10, help="force tolerance of the criterion")
    p.add_argument("--peer", choices=PEERS, action="append", default=[],
                   help="also run this peer's own minimiser on the last step (optional dependency: "
                        "pip install '.[peer]')")
    p.add_argument("--superlu", action="store_true",
                   help="also run newton's full path on SuperLU (DCONE_SPARSE=superlu), the fallback "
                        "factorisation, timed against CHOLMOD's in the same run")
    p.add_argument("--repeat", type=int, default=1, metavar="N",
                   help="run each method's full path N times (a shared host's times vary): the table "
                        "gives the fastest run, the text and --json every run's times (default 1)")
    p.add_argument("--json", action="store_true")
    args, extra = p.parse_known_args(argv)
    from .cli import run_main
    return run_main(lambda a: _main(a, extra), args)


def _main(args, extra) -> int:
    from .scene import OptionError, check_option
    check_option("cap", args.cap)
    check_option("tol", args.tol)
    if args.repeat < 1:
        raise OptionError(f"--repeat must be a whole number >= 1, not {args.repeat}")
    methods = args.methods.split(",")
    bad = [m for m in methods if m not in METHODS]
    if bad:
        raise OptionError(f"--methods: unknown {', '.join(map(repr, bad))}; choose from {', '.join(METHODS)}")
    peers = list(dict.fromkeys(args.peer))
    if "lammps" in peers:
        from .lammps_peer import import_lammps
        import_lammps()                  # not installed: the message and exit 2, before any work
    from .linsolve import SPARSE_ENV, backend    # a bad DCONE_SPARSE was refused by run_main
    rows = {}
    for m in methods:
        runs = []
        for i in range(args.repeat):
            note = f", run {i + 1} of {args.repeat}" if args.repeat > 1 else ""
            print(f"full path: {m} (cap {args.cap:g} s{note}) ...", file=sys.stderr, flush=True)
            runs.append(run_one(m, args.cap, args.tol, extra))
        rows[m] = repeated(runs)
    sparse = {}
    if args.superlu:
        if backend() == "superlu":
            print("note: --superlu: every row already runs on SuperLU (CHOLMOD is not installed "
                  "or DCONE_SPARSE=superlu)", file=sys.stderr)
        else:
            print(f"full path: newton on SuperLU (cap {args.cap:g} s) ...", file=sys.stderr, flush=True)
            rows["newton-superlu"] = run_one("newton", args.cap, args.tol, extra, {SPARSE_ENV: "superlu"})
            ref = rows.get("newton") or run_one("newton", args.cap, args.tol, extra)
            rows.setdefault("newton", ref)
            sparse = superlu_check(rows["newton-superlu"], ref)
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
            checks[name] = peer_check(last[name], last["newton"], rows.get("newton"))
    same = all(r.get("repeats", {}).get("same_state", True) for r in rows.values())
    status = 0 if all(c["ok"] for c in checks.values()) and sparse.get("ok", True) and same else 1
    if args.json:
        print(json.dumps({"machine": machine(), "tol": args.tol, "cap_s": args.cap,
                          "full_path": rows, "last_step": last, "peers": checks, "superlu": sparse},
                         indent=1))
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
            rep = r.get("repeats")
            if rep:
                print(f"  {m}: {rep['n']} runs, solver {min(rep['time_s']):.2f}-{max(rep['time_s']):.2f} s "
                      f"(median {rep['time_s_median']:.2f}), wall {min(rep['wall_s']):.2f}-"
                      f"{max(rep['wall_s']):.2f} s (median {rep['wall_s_median']:.2f}); "
                      + ("the same state in every run" if rep["same_state"] else "RUNS DISAGREE on the state"))
    if sparse and sparse["energy_rel_diff"] is not None and sparse["time_ratio_to_cholmod"] is not None:
        print(f"\nnewton on SuperLU against CHOLMOD, full path, same run: energy "
              f"{sparse['energy_rel_diff']:+.2e} rel. ({'agrees' if sparse['energy_agrees'] else 'DISAGREES'} "
              f"to {SUPERLU_RTOL:g}); time {rows['newton-superlu']['time_s']:.2f} s = "
              f"{sparse['time_ratio_to_cholmod']:.2f} x CHOLMOD's {rows['newton']['time_s']:.2f} s; "
              f"{rows['newton-superlu'].get('n_factor', '?')} factorisations; "
              f"{'ok' if sparse['ok'] else 'CHECK FAILED'}")
    elif sparse:
        print(f"\nnewton on SuperLU: {rows['newton-superlu'].get('message')}; CHECK FAILED")
    for name, c in checks.items():
        r = last[name]
        rel, ratio = c["energy_rel_diff"], c["time_ratio_to_newton"]
        print(f"\n{name} against newton, same state, same run: energy "
              + (f"{rel:+.2e} rel. ({'agrees' if c['energy_agrees'] else 'DISAGREES'} to {PEER_RTOL:g})"
                 if rel is not None else "missing")
              + (f"; time {r['time_s']:.2f} s {'>=' if c['ratio_is_lower_bound'] else '='} {ratio:.1f} x "
                 f"newton's {c['newton_time_s']:.2f} s" if ratio is not None else "")
              + f"; {r.get('iterations', '?')} iterations; {'ok' if c['ok'] else 'CHECK FAILED'}")
        if "time_ratio_to_newton_full_path" in c:
            print(f"{name}'s last step alone against newton's whole path from the flat sheet (the same "
                  f"state, energy {c['energy_rel_diff_to_full_path']:+.2e} rel.): "
                  f">= {c['time_ratio_to_newton_full_path']:.0f} x newton's {c['newton_full_path_time_s']:.2f} s "
                  f"(a lower bound: {name} would have the first steps to do too)")
    return status


if __name__ == "__main__":
    sys.exit(main())
