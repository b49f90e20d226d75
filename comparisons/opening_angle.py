"""The main job: solve a d-cone with every model available and compare its opening angle,
take-off points and rim-force peaks with the exact small-slope solution and experiment.

``python -m comparisons.opening_angle`` solves the canonical scene (PHYSICS.md §1).  The
scene options are every CLI's (``--scene FILE.toml``, ``--preset``, any field: ``--Rp --R
--k --J --h --eps --F --Cp --xi --buckle-azimuth --a``); choose models (``--models
lattice,auto``, the default: the lattice and the FEM the scene needs, the FvK plate
at small ε and the Koiter shell beyond, :func:`comparisons.models.choose_fem`; or any
registered model by name), print JSON (``--json``), write pictures of the solved scene (``--plot
DIR``; ``--plot-eps-series`` also solves the scene at ε = 0.10, 0.15, 0.20 for the ε → 0
figure, and says so first) and ParaView files (``--vtk DIR``); the models are solved
at once (``--jobs``, default 2: the FEM in this process, the lattice in a fresh one,
:func:`lattice.resources.map_processes`).  Exit status 0 when every
model converged, 1 when one did not, 2 on bad input.

The CLI is a thin layer over :func:`comparisons.measures.measurement.measure` (one surface
→ its measurements), :func:`solve_model` (scene → surface) and :func:`run` (scene, models →
report); its figures and files are drawn by :mod:`comparisons.plots`.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import time
from pathlib import Path

from lattice.cli import (EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, add_output_arguments, add_scene_arguments,
                         command, scene_from_args)
from lattice.resources import map_processes
from lattice.scene import OptionError, Scene, check_option

from . import models as registry
from .measures.measurement import measure
from .measures.surface import Surface
from .theory.dcone import EXPERIMENT_OPENING_DEG, exact_dcone

log = logging.getLogger(__name__)

__all__ = ["solve_model", "available_models", "resolve_models", "eps_series", "run", "format_table", "main", "EPS_SERIES"]

#: models the CLI solves at once (``--jobs``): the machine's cores, at most 2 (the
#: default models)
DEFAULT_JOBS = max(1, min(2, os.cpu_count() or 1))

#: the ε of the ε → 0 figure (``--plot-eps-series``)
EPS_SERIES = (0.10, 0.15, 0.20)


# ------------------------------------------------------------------ models
def available_models() -> list[str]:
    """What the main job solves by default (:data:`comparisons.models.DEFAULT_MODELS`: the
    lattice, and the FEM the scene needs, ``auto``); any of
    :func:`comparisons.models.choices` by ``--models``."""
    return list(registry.DEFAULT_MODELS)


#: ``--models`` entries as the models they mean for a scene (:func:`comparisons.models.resolve_all`)
resolve_models = registry.resolve_all


def solve_model(scene: Scene, model: str = "lattice", **kw):
    """Solve ``scene`` with ``model``; returns (result, Surface) (:func:`comparisons.models.solve_model`)."""
    return registry.solve_model(scene, model, **kw)


def eps_series(scene: Scene, model: str = "lattice", result=None, eps=EPS_SERIES) -> dict:
    """Surfaces of ``scene`` at several ε, ``{ε: Surface}``: ``result`` (the scene
    already solved) where its ε is one of them, every other ε solved here (lattice:
    continued from ``result`` when given).  Logs at WARNING level, before solving,
    which scenes it solves."""
    if scene.eps is None:
        raise OptionError("the ε series needs a scene under displacement control (--eps), not --F")
    out = {}
    todo = []
    for e in sorted(eps, key=lambda v: abs(v - scene.eps)):
        if result is not None and abs(e - scene.eps) < 1e-12:
            out[e] = Surface.from_result(result, model=model)
        else:
            todo.append(e)
    if todo:
        log.warning("ε series: solving %d more scene(s): %s at ε = %s (the scene's other fields "
                    "unchanged)", len(todo), model, ", ".join(f"{e:g}" for e in todo))
    start = result
    for e in todo:
        kw = {"from_state": start} if (start is not None and registry.get(model).continue_from) else {}
        log.info("ε series: solving %s at ε = %g", model, e)
        res, surf = solve_model(scene.replace(eps=e), model, **kw)
        out[e] = surf
    return dict(sorted(out.items()))


def theory_summary() -> dict:
    d = exact_dcone()
    return {"opening_angle_deg": d.opening_angle_deg, "theta_c_rad": d.theta_c, "n": d.n,
            "delta_ratio": d.delta_ratio, "experiment_opening_angle_deg": EXPERIMENT_OPENING_DEG}


def _solve_one(scene: Scene, name: str):
    """(result, surface, its measurements, error, seconds) of one model, measured where
    it was solved (a worker that is done early measures while the other model still
    solves); a failure is reported, not raised."""
    t0 = time.perf_counter()
    try:
        res, surf = solve_model(scene, name)
    except Exception as e:  # noqa: BLE001 - a failed model is reported, not fatal
        log.exception("model %s failed", name)
        return None, None, None, f"{type(e).__name__}: {e}", time.perf_counter() - t0
    seconds = time.perf_counter() - t0
    return res, surf, measure(surf).to_dict(), None, seconds


def run(scene: Scene, models=("lattice",), keep=False, jobs: int = 1) -> dict:
    """Solve ``scene`` with each model (registered names or ``auto``,
    :func:`resolve_models`), ``jobs`` of them at once in separate processes, and measure
    it.

    Returns the JSON report ``{"scene", "theory", "models": {name: measure(...)}}``, each
    entry with the model's ``theory`` where it has one (the FEM's ``"fvk"`` or
    ``"shell"``) and ``chosen_by`` where a rule chose it; with ``keep`` also
    ``"_surfaces"`` and ``"_results"`` (not JSON) for plots and files.
    """
    if check_option("jobs", jobs, low=1, inclusive=True) != int(jobs):
        raise OptionError(f"jobs must be a whole number, got {jobs!r}")
    report = {"scene": scene.to_dict(), "theory": theory_summary(), "models": {}}
    surfaces, results = {}, {}
    chosen = resolve_models(models, scene)
    for name, why in chosen:
        if why is not None:
            log.info("%s: %s", registry.get(name).label, why)
    # at once, one thread each: two models on the 2-core machine take the longer one's
    # time.  The last (by default the FEM) runs here, the others in fresh processes,
    # which know the registry's models, not ones registered at run time
    solved = map_processes(_solve_one, [(scene, name) for name, _ in chosen], int(jobs))
    for (name, why), (res, surf, m, error, seconds) in zip(chosen, solved):
        if error is not None:
            report["models"][name] = {"error": error, "converged": False, "time_s": seconds}
            continue
        if m["time_s"] is None:
            m["time_s"] = seconds
        m["warnings"] = list(getattr(res, "warnings", []))
        if "theory" in res.diagnostics:
            m["theory"] = res.diagnostics["theory"]
        if why is not None:
            m["chosen_by"] = why
        report["models"][name] = m
        surfaces[name], results[name] = surf, res
    if keep:
        report["_surfaces"], report["_results"] = surfaces, results
    return report


# ------------------------------------------------------------------ output
def _pm(v, s, fmt="{:.1f}"):
    if v is None:
        return "n/a"
    return (fmt.format(v) + " ± " + fmt.format(s)) if s is not None else fmt.format(v)


def _deg(rads):
    return "n/a" if rads is None or None in rads else ", ".join(f"{math.degrees(v):+.1f}°" for v in rads)


def format_table(report: dict) -> str:
    """A table a physicist reads at a glance: one column per model, then theory and experiment."""
    th = report["theory"]
    sc = report["scene"]
    names = list(report["models"])
    rows = [("opening angle, rim-force peaks [°]", lambda m: _pm(m.get("opening_angle_deg"), m.get("opening_angle_sigma_deg")),
             f"{th['opening_angle_deg']:.2f}", f"{th['experiment_opening_angle_deg']:.0f}"),
            ("opening angle, curvature profile [°]", lambda m: _pm(m.get("opening_angle_deg_curvature"), m.get("opening_angle_sigma_deg_curvature")),
             f"{th['opening_angle_deg']:.2f}", ""),
            ("opening angle, contact gap [°]", lambda m: _pm(m.get("opening_angle_deg_gap"), m.get("opening_angle_sigma_deg_gap")),
             f"{th['opening_angle_deg']:.2f}", ""),
            ("take-off azimuths, rim force", lambda m: _deg(m.get("takeoff_rad")),
             f"±{math.degrees(th['theta_c_rad']):.2f}°", ""),
            ("take-off azimuths, curvature", lambda m: _deg(m.get("takeoff_rad_curvature")), "", ""),
            ("take-off azimuths, contact gap", lambda m: _deg(m.get("takeoff_rad_gap")), "", ""),
            ("lifted arcs (rim force)", lambda m: str(m.get("lifted_arcs")), "1", "1"),
            ("one peak / uniform rim force", lambda m: _pm(m.get("delta_ratio"), None, "{:.3f}"),
             f"{th['delta_ratio']:.4f}", ""),
            ("C·r/ε on the contact arc", lambda m: _pm(m.get("contact_Cr_eps"), None, "{:.3f}"), "-1", ""),
            ("effective slope (d + h_c)/R", lambda m: _pm(m.get("eps_eff"), None, "{:.4f}"), "", ""),
            ("σ_rr exponent", lambda m: _pm(m.get("sigma_rr_exponent"), m.get("sigma_rr_exponent_err"), "{:.3f}"), "-1", ""),
            ("σ_θθ exponent (lifted centre)", lambda m: _pm(m.get("sigma_tt_exponent"), m.get("sigma_tt_exponent_err"), "{:.3f}"), "-2", ""),
            ("σ_θθ exponent (r.m.s. over all θ)", lambda m: _pm(m.get("sigma_tt_exponent_rms_all"), m.get("sigma_tt_exponent_rms_all_err"), "{:.3f}"), "", ""),
            ("stress fit range r [a]", lambda m: "{:.1f}…{:.1f}".format(*m["stress_fit_range"]), "", ""),
            ("force balance ∮σ_rr r sinβ dθ / F", lambda m: ("n/a" if not m.get("force_balance_ratio") else
                                                              f"{min(v for v in m['force_balance_ratio'] if v is not None):.3f}…"
                                                              f"{max(v for v in m['force_balance_ratio'] if v is not None):.3f}"), "1", ""),
            ("lattice cut: springs / F, hinges / F", lambda m: "n/a" if not m.get("cut_force_springs_ratio") else
             f"{min(m['cut_force_springs_ratio']):.3f}…{max(m['cut_force_springs_ratio']):.3f}, "
             f"{min(m['cut_force_hinges_ratio']):.3f}…{max(m['cut_force_hinges_ratio']):.3f}", "1, 0", ""),
            ("tip force F", lambda m: _pm(m.get("tip_force"), None, "{:.5g}"), "", ""),
            ("model's own C vs the fit (median rel. diff.)", lambda m: ", ".join(
                f"{v:.3g}" for v in (m.get("own_curvature_rel_diff") or {}).values() if v is not None) or "n/a", "", ""),
            ("max |C|·a", lambda m: _pm(m.get("max_curvature_a"), None, "{:.3f}"), "", ""),
            ("converged", lambda m: str(m.get("converged")), "", ""),
            ("time [s]", lambda m: _pm(m.get("time_s"), None, "{:.1f}"), "", "")]
    head = ["quantity"] + names + ["exact d-cone", "experiment"]
    table = []
    for label, get, theo, expt in rows:
        cells = [label]
        for n in names:
            m = report["models"][n]
            cells.append(m["error"][:40] if "error" in m else get(m))
        table.append(cells + [theo, expt])
    widths = [max(len(str(r[i])) for r in table + [head]) for i in range(len(head))]
    line = lambda r: "  ".join(str(c).ljust(w) for c, w in zip(r, widths))  # noqa: E731
    scene_txt = (f"scene: Rp={sc['Rp']:g} R={sc['R']:g} k={sc['k']:g} J={sc['J']:g} "
                 f"(h={math.sqrt(8 * sc['J'] / sc['k']) * sc.get('a', 1.0):.4g}) "
                 + (f"eps={sc['eps']:g}" if "eps" in sc else f"F={sc['F']:g}")
                 + f" Cp={sc['Cp']:g} xi={sc['xi']:g}")
    notes = [f"exact small-slope d-cone: theta_c = {th['theta_c_rad']:.6f} rad, n = {th['n']:.6f}",
             "θ = 0 is the centre of the lifted region, found from the solution; ± is the angular "
             "resolution and fit error"]
    for n in names:
        if report["models"][n].get("chosen_by"):
            notes.append(f"{n} = {registry.get(n).label}, chosen by {report['models'][n]['chosen_by']}")
        for w in report["models"][n].get("warnings", []):
            notes.append(f"{n}: {w}")
    return "\n".join([scene_txt, line(head), line(["-" * w for w in widths])]
                     + [line(r) for r in table] + [""] + notes)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m comparisons.opening_angle", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scene_arguments(p)
    p.add_argument("--models", type=str, default=None,
                   help=f"comma-separated, of {','.join(registry.choices())} (default: {','.join(available_models())}; "
                        f"auto: the FvK plate up to eps = {registry.FVK_MAX_EPS:g}, the Koiter shell beyond)")
    p.add_argument("--plot", type=str, default=None, metavar="DIR",
                   help="write PNG figures of the solved scene into DIR (solves nothing more)")
    p.add_argument("--plot-eps-series", action="store_true",
                   help=f"with --plot: also the ε → 0 figure, which solves the scene at the other "
                        f"ε of {', '.join(f'{e:g}' for e in EPS_SERIES)} with each model")
    p.add_argument("--vtk", type=str, default=None, metavar="DIR", help="write .vtu surfaces into DIR")
    p.add_argument("--jobs", type=int, default=DEFAULT_JOBS,
                   help="models solved at once, each in its own process (default: %(default)s, the "
                        "machine's cores up to 2)")
    add_output_arguments(p, json_help="print one JSON object instead of the table",
                         exit_status="exit status: 0 every model converged, 1 a model did not "
                                     "converge, 2 bad input")
    return p


def _main(ns) -> int:
    scene = scene_from_args(ns)
    models = available_models() if ns.models is None else [m.strip() for m in ns.models.split(",") if m.strip()]
    if ns.plot_eps_series and not ns.plot:
        raise OptionError("--plot-eps-series needs --plot DIR")
    if ns.plot_eps_series and scene.eps is None:
        raise OptionError("--plot-eps-series needs a scene under displacement control (--eps), not --F")
    resolve_models(models, scene)     # refuse an unknown name (or auto under force control) before solving
    report = run(scene, models, keep=bool(ns.plot or ns.vtk), jobs=ns.jobs)
    surfaces = report.pop("_surfaces", {})
    results = report.pop("_results", {})
    if ns.vtk:
        from .plots.vtk import write_vtk
        for name, s in surfaces.items():
            report["models"][name]["vtk"] = write_vtk(s, Path(ns.vtk) / f"dcone_{name}.vtu")
        from .plots.paraview import write_state
        report["paraview_state"] = str(write_state(Path(ns.vtk), names=list(surfaces)))
    if ns.plot:
        from .plots.dcone import make_all
        for name, s in surfaces.items():
            series = eps_series(scene, name, result=results.get(name)) if ns.plot_eps_series else None
            report["models"][name]["plots"] = make_all(s, Path(ns.plot), name, eps_surfaces=series)
        if len(surfaces) > 1:
            from .plots.dcone import plot_models_overlay
            report["overlay_plot"] = plot_models_overlay(surfaces, Path(ns.plot),
                                                         measurements={n: report["models"][n] for n in surfaces})
    if ns.json:
        print(json.dumps(report, indent=1, default=lambda o: o.item() if hasattr(o, "item") else str(o)))
    else:
        print(format_table(report))
    ok = all(m.get("converged") for m in report["models"].values())
    return EXIT_CERTIFIED if ok else EXIT_NOT_CERTIFIED


def main(argv=None) -> int:
    return command(build_parser, _main, argv)


if __name__ == "__main__":
    from lattice.cli import exit_now
    exit_now(main())      # no teardown of the modules (lattice.cli.exit_now)
