"""Core-size scaling, the force equation and the minor radius on parameter sweeps: the report.

The command line of :mod:`comparisons.paper` (``python -m comparisons.paper``): the plans
it runs (:mod:`comparisons.paper.plans`), in which order the sweep solves their chains
(:func:`comparisons.sweep.run_sweep`, or nothing with ``--analyse-only``), then the
analysis (:mod:`comparisons.paper.analysis`) and the report
(:mod:`comparisons.paper.report`).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from lattice.cli import (EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, add_output_arguments, run_main,
                         setup_logging)
from lattice.resources import lattice_nodes
from lattice.scene import OptionError

from ..sweep import Store, run_sweep
from .analysis import (analyse_beyond, analyse_plan, exponent_shift, fine_checks, measure_chain, mesh_change,
                       size_extrapolation, stored_cost)
from .plans import (BEYOND, BEYOND_FEM, BEYOND_FEM_CHECKS, BEYOND_FEM_FINE, BEYOND_FEM_FINE_CHECKS,
                    BEYOND_LARGE, FEM_FINE, FEM_FINE_CHECKS, FEM_FULL, FEM_QUICK, FULL, QUICK, SHELL, SHELL_CHECKS,
                    all_chains,
                    beyond_chains, plan_chains, unique_keys)
from .report import carried_sections, write_report

__all__ = ["build_parser", "main"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m comparisons.paper", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="the small-sheet plan (a few minutes); --plan quick")
    p.add_argument("--plan", choices=("full", "quick", "shell"), default=None,
                   help="the report's plan: full (the lattice on the canonical sheet, default), quick (the "
                        "lattice on the small sheet), shell (the Koiter shell's plan alone, the same analysis: "
                        "60 scenes, about 10 s of solver CPU each)")
    p.add_argument("--out", help="report folder (default paper_out, paper_quick or paper_shell)")
    p.add_argument("--scheduler", help="address of an existing dask scheduler")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    p.add_argument("--serial", action="store_true", help="solve in this process, no cluster")
    p.add_argument("--analyse-only", action="store_true",
                   help="solve nothing: write the report from the equilibria already stored "
                        "(an interrupted sweep; missing scenes are counted, not guessed)")
    p.add_argument("--fem", action=argparse.BooleanOptionalAction, default=None,
                   help="also the same analysis on the FEM (default: on for the full report, "
                        "off for --quick and --plan shell)")
    p.add_argument("--fem-fine", action="store_true",
                   help="also the FEM plan on the refined mesh (bulk s = 0.7, rim elements 0.25: "
                        "about 14,000 s of solver CPU, the default mesh's 540 s)")
    p.add_argument("--shell", action="store_true",
                   help="also the same analysis on the geometrically exact Koiter shell, at every eps of "
                        "the lattice's plan, where the FvK plate is outside its range (60 scenes of the "
                        "canonical sheet, about 10 s of solver CPU each)")
    p.add_argument("--carry", metavar="REPORT",
                   help="an earlier report.md of this command: the sections of the parts this run does not "
                        "solve (--fem-fine, --beyond, ...) are copied from it, each marked as carried, with "
                        "what solving it cost then (their figures must already be in --out)")
    p.add_argument("--retry-failed", action="store_true",
                   help="solve again the scenes stored as not converged (after a solver fix)")
    p.add_argument("--reproduce", action="store_true",
                   help="the published lattice study's numbers beside ours instead (comparisons.reproduce; "
                        "its own store in OUT/store, default OUT reproduce_out)")
    p.add_argument("--beyond", action="store_true",
                   help="also R/h up to 2000 (lattice: R = 70, Rp = 90 and R = 105, Rp = 130) and beyond (FEM, "
                        "canonical sheet, core-graded meshes)")
    add_output_arguments(p, json_help="print the timing and the report's folder as one JSON object "
                                      "(with --reproduce: the rows)",
                         exit_status="exit status: 0 every planned scene stored converged, 1 some "
                                     "failed, 2 bad input")
    return p


def main(argv=None) -> int:
    ns = build_parser().parse_args(argv)
    if ns.reproduce:
        from ..reproduce import main as reproduce_main
        args = ["--out", ns.out or "reproduce_out", "--workers", str(ns.workers)]
        args += ["--serial"] * ns.serial + ["--analyse-only"] * ns.analyse_only + ["--json"] * ns.json
        args += ["--quiet"] * ns.quiet + ["--verbose"] * ns.verbose
        return reproduce_main(args)
    setup_logging(ns)
    return run_main(_main, ns)


def _plan_name(ns) -> str:
    """The plan ``--plan``/``--quick`` ask for (both given and different: an OptionError)."""
    if ns.quick and ns.plan not in (None, "quick"):
        raise OptionError(f"--quick is --plan quick, not --plan {ns.plan}")
    return ns.plan or ("quick" if ns.quick else "full")


def _parts(ns) -> dict:
    """The report's parts the options ask for: ``{name: (plan, chains, priority)}`` in the
    report's order (priority None: the lattice plan's own order, :func:`_priority`)."""
    plan = {"full": FULL, "quick": QUICK, "shell": SHELL}[_plan_name(ns)]
    with_fem = ns.fem if ns.fem is not None else plan is FULL
    fem_plan = (FEM_QUICK if plan is QUICK else FEM_FULL) if with_fem else None
    parts = {"main": (plan, plan_chains(plan), None),
             "fem": (fem_plan, plan_chains(fem_plan) if fem_plan else None, 3000),
             "shell": (SHELL, plan_chains(SHELL) if ns.shell and plan is not SHELL else None, 3100),
             "fem_fine": (FEM_FINE, plan_chains(FEM_FINE) if ns.fem_fine else None, 2900),
             "fem_fine_checks": (None, {"h": {"check": tuple(c for c, _ in FEM_FINE_CHECKS)}} if ns.fem_fine
                                 else None, 2800),
             "shell_checks": (None, {"h": {"check": tuple(c for c, _ in SHELL_CHECKS)}}
                              if ns.shell or plan is SHELL else None, 3050)}
    if ns.beyond:
        extra_fem, extra_fine = plan_chains(BEYOND_FEM), plan_chains(BEYOND_FEM_FINE)
        extra_fem["h"]["check"] = tuple(c for c, _ in BEYOND_FEM_CHECKS)
        extra_fine["h"]["check"] = tuple(c for c, _ in BEYOND_FEM_FINE_CHECKS)
        parts.update({"beyond": (BEYOND, beyond_chains(), 4000),
                      "beyond_large": (BEYOND_LARGE, beyond_chains(BEYOND_LARGE), 3500),
                      "beyond_fem": (BEYOND_FEM, extra_fem, 5000),
                      "beyond_fem_fine": (BEYOND_FEM_FINE, extra_fine, 4500)})
    return {name: part for name, part in parts.items() if part[1]}


def _priority(parts: dict):
    """The order the sweep starts chains in: the FEM and past-the-literature chains (few,
    each the only source of its part of the report), then the lattice's R_c chains (h and
    R, up and down at the hysteresis ε: the core-size scaling), then the Rp chains, then
    the other ε's (force table only); within each, the costlier first (scenes × nodes).
    On the full plan the Rp chains' ε = 0.25 steps are the costliest solves (several step
    halvings), so they must not hold both workers before the core-size chains have run."""
    plan, chains, _ = parts["main"]
    rp = {c.name for c in all_chains({"Rp": chains["Rp"]})}
    special = {c.name: p for _, group, p in parts.values() if p is not None for c in all_chains(group)}

    def size(c):
        # within a class, the costlier first (scenes × nodes, in 1e5): the last chains
        # handed out are then the cheap ones, and the workers end close together (the
        # quick report's Rp chains in plan order put Rp = 44, 16 s, last: its workers
        # ended 7 s apart)
        return len(c.scenes) * lattice_nodes(c.scenes[0].Rp, c.scenes[0].a) / 1e5

    def priority(c):
        if c.name in special:
            return special[c.name] + len(c.scenes)
        if c.name in rp:
            return 1000 + size(c)
        return (2000 if c.scenes[0].eps in plan.eps_hysteresis else 0) + size(c)
    return priority


def _sweep(ns, parts: dict, todo: list, store: Store):
    """Solve what the parts need (nothing with ``--analyse-only``); the sweep's report."""
    from ..sweep import SweepReport, sweep_bar
    if ns.analyse_only:
        return SweepReport(records=[], wall_s=0.0, cpu_s=0.0)
    plan = parts["main"][0]
    with sweep_bar(ns, desc=f"paper sweep ({plan.name})") as on_stored:
        return run_sweep(todo, store.root, scheduler="serial" if ns.serial else ns.scheduler,
                         n_workers=ns.workers, on_stored=on_stored,
                         priority=_priority(parts), retry_failed=ns.retry_failed, then=measure_chain)


def _analyse(parts: dict, store: Store, out: Path, measured: dict | None = None) -> dict:
    """Every part analysed into ``out`` (the FEM's into ``out/fem``, ``out/fem-fine``,
    ``out/shell``); ``measured``: the rows the sweep's workers measured, by key."""
    plan, chains, _ = parts["main"]
    report = analyse_plan(plan, chains, store, out, measured)
    if "fem" in parts:
        fem_plan, fem_chains, _ = parts["fem"]
        report["fem"] = analyse_plan(fem_plan, fem_chains, store, out / "fem", measured)
    if "shell" in parts:
        report["shell"] = analyse_plan(SHELL, parts["shell"][1], store, out / "shell", measured)
    if "shell_checks" in parts:
        # the shell's mesh checks, in the shell's section (the main one under --plan shell)
        shell = report if plan is SHELL else report["shell"]
        shell["checks"] = checks = fine_checks(store, SHELL_CHECKS, SHELL)
        shell["exponent_shift"] = exponent_shift(checks)
    if "fem_fine" in parts:
        report["fem_fine"] = analyse_plan(FEM_FINE, parts["fem_fine"][1], store, out / "fem-fine", measured)
        report["fem_fine"]["checks"] = fine_checks(store)
        if "fem" in parts and parts["fem"][0] is FEM_FULL:
            report["fem_fine"]["mesh_change"] = mesh_change(report["fem"]["measured"],
                                                            report["fem_fine"]["measured"])
    if "beyond" in parts:
        report["beyond"] = analyse_beyond(BEYOND, parts["beyond"][1], store, out, measured)
        report["beyond_large"] = analyse_beyond(BEYOND_LARGE, parts["beyond_large"][1], store, out, measured)
        report["lattice_size"] = size_extrapolation(report["beyond"], report["beyond_large"])
        report["beyond_fem"] = analyse_beyond(BEYOND_FEM, parts["beyond_fem"][1], store, out / "fem", measured)
        report["beyond_fem_fine"] = analyse_beyond(BEYOND_FEM_FINE, parts["beyond_fem_fine"][1], store,
                                                   out / "fem", measured)
    return report


def _timing(ns, rep, parts: dict, todo: list, store: Store, times: tuple) -> dict:
    """What the run cost: the sweep's counts and times, the analysis's, and what the
    stored equilibria cost to compute."""
    t0, t1, c1, t2, c2 = times
    return {"plan": parts["main"][0].name, "scenes": len(rep.records), "computed": rep.count("computed"),
            "already_stored": rep.count("stored"), "failed": rep.count("failed"),
            "skipped": rep.count("skipped"), "sweep_wall_s": round(t1 - t0, 1),
            "sweep_solver_cpu_s": round(rep.cpu_s, 1), "analysis_wall_s": round(t2 - t1, 1),
            "analysis_cpu_s": round(c2 - c1, 1), "total_wall_s": round(t2 - t0, 1),
            "workers": "serial" if ns.serial else (ns.scheduler or f"LocalCluster({ns.workers})"),
            "analyse_only": bool(ns.analyse_only),
            "stored_of_planned": f"{len(store.keys() & set(unique_keys(todo)))}/{len(unique_keys(todo))}",
            "stored_cost": {name: stored_cost(all_chains(c), store) for name, (_, c, _) in parts.items()}}


def _carried(ns, parts: dict) -> dict:
    """The sections ``--carry`` copies (read before anything is solved, so a bad path
    costs nothing)."""
    if not ns.carry:
        return {}
    path = Path(ns.carry)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise OptionError(f"--carry {ns.carry}: cannot read it as a report ({getattr(e, 'strerror', None) or e})")
    if not text.startswith("# d-cone core size and force equation"):
        raise OptionError(f"--carry {ns.carry}: not a report.md written by python -m comparisons.paper")
    return carried_sections(text, set(parts))


def _main(ns) -> int:
    out = Path(ns.out or {"full": "paper_out", "quick": "paper_quick", "shell": "paper_shell"}[_plan_name(ns)])
    parts = _parts(ns)
    carried = _carried(ns, parts)
    out.mkdir(parents=True, exist_ok=True)
    if ns.beyond or "fem" in parts:
        (out / "fem").mkdir(exist_ok=True)
    if ns.fem_fine:
        (out / "fem-fine").mkdir(exist_ok=True)
    if ns.shell:
        (out / "shell").mkdir(exist_ok=True)
    store = Store(out / "store")
    todo = sum((all_chains(c) for _, c, _ in parts.values()), [])
    t0 = time.perf_counter()
    rep = _sweep(ns, parts, todo, store)
    t1, c1 = time.perf_counter(), time.process_time()
    report = _analyse(parts, store, out, {k: row for rows in rep.then.values() for k, row in rows.items()})
    t2, c2 = time.perf_counter(), time.process_time()
    timing = _timing(ns, rep, parts, todo, store, (t0, t1, c1, t2, c2))
    if carried:
        timing["carried_from_an_earlier_report"] = sorted(carried)
    (out / "timing.json").write_text(json.dumps(timing, indent=1))
    write_report(report, timing, out, carried)
    if ns.json:
        print(json.dumps({"report": str(out / "report.md"), "summary": rep.summary(), "timing": timing},
                         indent=1))
    else:
        print(f"report written to {out}/report.md; {rep.summary()}; total {t2 - t0:.0f} s")
    return EXIT_CERTIFIED if rep.count("failed") == 0 else EXIT_NOT_CERTIFIED
