"""Where each method stops being trustworthy: the failure regimes of the cross-check, probed,
detected and tabulated.

``python -m comparisons.stability [--quick] [--out DIR] [--regimes a,b]`` runs on the
``small`` preset by default (Rp = 20, R = 13, h = 0.155: each solve takes seconds, so the
whole map runs in minutes; ``--preset``/scene options change it).  Regimes:

``core``          the lattice where |C|·a in the core approaches 0.5 (thin sheets, large ε):
                  max |C|·a and the radius out to which |C|·a > 0.3
                  (:func:`core_curvature_check`), against the solver's warning.
``fvk``           FvK's departure from the lattice as ε grows (0.05 … 0.35): opening angle
                  and tip force of both models, the FEM's max|∇w| and its slope warning.
``shell``         the Koiter shell in the thin limit: R/h up at fixed ε, each thickness on
                  a ladder of meshes: its mesh error (and locking's excess stretching), its
                  rim layer and core against the element sizes, and its state against the
                  lattice's.
``rim``           the rim potential too soft (the sheet passes through it: ``pierced``) and
                  unresolved by a coarse FEM mesh at the rim (:func:`rim_resolution`).
``minimiser``     nonlinear CG stalling at small J (not certified within a cap), and a
                  start without symmetry breaking landing on a multi-lobe state.
``continuation``  Newton without continuation (one load step, ``d_eps = ε``) at large ε,
                  from the developable one-lobe cone and from the axisymmetric push.

Each regime gives a table, the threshold where the method stops being trustworthy (or
that none was reached on the ladder) and how the toolkit reports it; ``--out DIR``
writes one PNG per regime and ``stability.json``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import math
import sys
import time
from pathlib import Path

import numpy as np

from lattice.cli import (EXIT_CERTIFIED, add_output_arguments, add_scene_arguments, progress_bar,
                         run_main, scene_from_args, setup_logging)
from lattice.resources import map_processes
from lattice.scene import OptionError, Scene

from .measures.checks import CORE_LIMIT, core_curvature_check, first_crossing, rim_resolution, slope_check
from .measures.measurement import measure
from .measures.surface import Surface
from .plots.stability import plot_regime

log = logging.getLogger(__name__)

__all__ = ["probe_core", "probe_fvk", "probe_shell", "shell_thresholds", "probe_rim", "probe_minimiser", "probe_continuation", "REGIMES", "run",
           "format_regime", "main"]


# ------------------------------------------------------------------ solving helpers
def _solve(model: str, scene, **kw):
    """Solve through the model registry (:mod:`comparisons.models`): (result, wall time)."""
    from .models import get
    t0 = time.perf_counter()
    res = get(model).solver()(scene, **kw)
    return res, time.perf_counter() - t0


def _lattice(scene, **kw):
    return _solve("lattice", scene, **kw)


def _fem(scene, **kw):
    return _solve("fem", scene, **kw)


def _angle(res, model):
    return measure(Surface.from_result(res, model=model)).to_dict()


def _num(v):
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else v


# ------------------------------------------------------------------ regimes
def probe_core(scene: Scene, quick: bool = False, hs=None, epss=None) -> dict:
    """Lattice core curvature over thickness (and ε): max |C|·a against the 0.5 limit."""
    if hs is None:
        hs = (0.3, 0.155, 0.07) if quick else (0.3, 0.2, 0.155, 0.1, 0.07, 0.05)
    if epss is None:
        epss = () if quick else (0.05, 0.25)
    cases = [(h, scene.eps) for h in hs] + [(scene.h, e) for e in epss]
    rows = []
    for h, eps in cases:
        sc = scene.replace(h=h, eps=eps)
        res, t = _lattice(sc)
        chk = core_curvature_check(Surface.from_result(res, model="lattice"))
        warned = any("|C|·a" in w for w in res.warnings)
        rows.append({"h": h, "eps": eps, "R_over_h": sc.R / h, "converged": res.converged,
                     "lobes": res.lobes, "max_curvature_a_solver": res.diagnostics["max_curvature_a"],
                     "max_curvature_a": chk["max_curvature_a"], "r_warn": chk["r_warn"],
                     "r_limit": chk["r_limit"], "status": chk["status"],
                     "max_curvature_a_outer": chk["max_curvature_a_outer"],
                     "solver_warned": warned, "time_s": t})
    at_eps = sorted([r for r in rows if r["eps"] == scene.eps], key=lambda r: r["R_over_h"])
    thr = first_crossing([r["R_over_h"] for r in at_eps], [r["max_curvature_a"] for r in at_eps],
                         CORE_LIMIT)
    return {"regime": "core", "title": "lattice core curvature |C|·a", "scene": scene.to_dict(),
            "rows": rows, "x": "R_over_h", "y": ["max_curvature_a", "r_warn"],
            "threshold": {"R_over_h_at_max_Ca_0.5": thr, "eps": scene.eps,
                          "text": (f"max |C|·a reaches {CORE_LIMIT} at R/h ≈ {thr:.0f} (ε = {scene.eps})"
                                   if thr is not None else f"max |C|·a stays below {CORE_LIMIT} on the ladder")},
            "detected_by": "the lattice result's diagnostics['max_curvature_a'] and its warning above 0.3 (lattice.solve); "
                           "core_curvature_check gives r_warn, the radius inside which the lattice "
                           "is not a continuum sheet"}


def _fvk_row(eps: float, sc: Scene, mesh_size: float, shell: bool) -> dict:
    """One ε of :func:`probe_fvk`: the lattice, the FvK plate and (``shell``) the Koiter
    shell on the same mesh, with their angles, tip forces and slopes."""
    rl, tl = _lattice(sc)
    try:
        rf, tf = _fem(sc, mesh_size=mesh_size)
    except Exception as e:  # noqa: BLE001 - a failed FEM is a row of the map
        return {"eps": eps, "fem_error": f"{type(e).__name__}: {e}", "lattice_converged": rl.converged}
    ml, mf = _angle(rl, "lattice"), _angle(rf, "fem")
    sl = slope_check(Surface.from_result(rl, model="lattice"))
    sf = slope_check(Surface.from_result(rf, model="fem"))
    al, af = ml["opening_angle_deg"], mf["opening_angle_deg"]
    row = {"eps": eps, "lattice_converged": rl.converged, "fem_converged": rf.converged,
           "lattice_lobes": rl.lobes, "fem_lobes": rf.lobes,
           "lattice_angle": al, "fem_angle": af,
           "d_angle": None if al is None or af is None else af - al,
           "lattice_F": rl.tip_force, "fem_F": rf.tip_force,
           "F_ratio": rf.tip_force / rl.tip_force,
           "fem_max_slope": rf.diagnostics["max_slope"],
           "lattice_slope_outside_core": sl["max_slope_outside_core"],
           "fem_slope_outside_core": sf["max_slope_outside_core"],
           "fem_slope_warned": any("small-slope" in w for w in rf.warnings),
           "time_s": tl + tf}
    if not shell:
        return row
    try:
        rs, ts = _solve("shell", sc, mesh_size=mesh_size)
    except Exception as e:  # noqa: BLE001 - a failed shell is a cell of the map
        row["shell_error"] = f"{type(e).__name__}: {e}"
        return row
    a_s = _angle(rs, "shell")["opening_angle_deg"]
    row.update({"shell_converged": rs.converged, "shell_lobes": rs.lobes, "shell_angle": a_s,
                "shell_F": rs.tip_force, "shell_F_ratio": rs.tip_force / rl.tip_force,
                "shell_d_angle": None if a_s is None or al is None else a_s - al,
                "fvk_vs_shell_F": rf.tip_force / rs.tip_force - 1.0,
                "fvk_vs_shell_angle": None if a_s is None or af is None else af - a_s,
                "shell_time_s": ts})
    row["shell_same_state"] = bool(row["lattice_converged"] and rs.converged
                                   and row["lattice_lobes"] == rs.lobes == 1)
    return row


def probe_fvk(scene: Scene, quick: bool = False, mesh_size: float = 1.5, epss=None, shell: bool = True) -> dict:
    """Lattice, FvK plate and Koiter shell over ε: where does FvK depart from the
    geometrically exact shell and from the lattice, and where does the shell depart from
    the lattice?  The FvK-against-shell departure (same mesh, same rim, same tip: the
    theory alone differs) is what ``--models auto`` (:func:`comparisons.models.choose_fem`)
    decides by."""
    from dcone_fem.solve import SLOPE_WARN
    if epss is None:
        epss = (0.05, 0.15, 0.25) if quick else (0.05, 0.10, 0.15, 0.20, 0.25, 0.30, 0.35)
    rows = [_fvk_row(eps, scene.replace(eps=eps), mesh_size, shell) for eps in epss]
    done = [r for r in rows if "fem_error" not in r]
    for r in done:
        r["same_state"] = bool(r["lattice_converged"] and r["fem_converged"]
                               and r["lattice_lobes"] == r["fem_lobes"] == 1)
    # a departure is only measured between the same single-lobe state of both models
    ok = [r for r in done if r["same_state"]]
    base = ok[0]["F_ratio"] if ok else math.nan
    for r in done:
        # the part of the disagreement that grows with ε: F ratio relative to the smallest ε
        r["F_ratio_drift"] = r["F_ratio"] / base - 1.0
        r["abs_d_angle"] = abs(r["d_angle"]) if r["d_angle"] is not None else math.nan
    x = [r["eps"] for r in ok]
    thr = {"eps_angle_3deg": first_crossing(x, [r["abs_d_angle"] for r in ok], 3.0),
           "eps_force_5pct": first_crossing(x, [abs(r["F_ratio"] - 1.0) for r in ok], 0.05),
           "eps_force_drift_5pct": first_crossing(x, [abs(r["F_ratio_drift"]) for r in ok], 0.05),
           "eps_slope_warn": first_crossing(x, [r["fem_max_slope"] for r in ok], SLOPE_WARN),
           "eps_slope_outside_core": first_crossing(x, [r["fem_slope_outside_core"] for r in ok], SLOPE_WARN)}
    txt = [f"{what}: " + ("not on the ladder" if thr[k] is None else f"from ε ≈ {thr[k]:.3g}")
           for k, what in (("eps_angle_3deg", "|Δ opening angle| > 3°"),
                           ("eps_force_5pct", "|F_FEM/F_lattice − 1| > 5 %"),
                           ("eps_force_drift_5pct", "F_FEM/F_lattice drifts > 5 % from its ε = "
                                                    f"{x[0] if x else 'n/a'} value"),
                           ("eps_slope_warn", f"FEM max|∇w| > {SLOPE_WARN} (solver warning)"),
                           ("eps_slope_outside_core", f"slope outside the core > {SLOPE_WARN}"))]
    sh = [r for r in ok if r.get("shell_same_state")]
    if shell:
        xs = [r["eps"] for r in sh]
        more = {"eps_fvk_vs_shell_force_2pct": (first_crossing(xs, [abs(r["fvk_vs_shell_F"]) for r in sh], 0.02),
                                                "|F_FvK/F_shell − 1| > 2 % (same mesh)"),
                "eps_fvk_vs_shell_angle_3deg": (first_crossing(xs, [abs(_nan(r["fvk_vs_shell_angle"])) for r in sh], 3.0),
                                                "|FvK − shell opening angle| > 3°"),
                "eps_shell_force_3pct": (first_crossing(xs, [abs(r["shell_F_ratio"] - 1.0) for r in sh], 0.03),
                                         "|F_shell/F_lattice − 1| > 3 %"),
                "eps_shell_angle_3deg": (first_crossing(xs, [abs(_nan(r["shell_d_angle"])) for r in sh], 3.0),
                                         "|shell − lattice opening angle| > 3°")}
        for k, (v, what) in more.items():
            thr[k] = v
            txt.append(f"{what}: " + ("not on the ladder" if v is None else f"from ε ≈ {v:.3g}"))
    other = [r["eps"] for r in done if not r["same_state"]]
    if other:
        txt.append("not compared (different or uncertified states: lattice/FEM lobes "
                   + ", ".join(f"{r['lattice_lobes']}/{r['fem_lobes']}" for r in done if not r["same_state"])
                   + f") at ε = {', '.join(f'{e:g}' for e in other)}")
    return {"regime": "fvk", "title": "FvK plate and Koiter shell (FEM) against the lattice over ε"
                                      if shell else "FvK (FEM) against the lattice over ε",
            "scene": scene.to_dict(), "mesh_size": mesh_size, "rows": rows, "x": "eps",
            "y": ["abs_d_angle", "F_ratio_drift", "fem_max_slope"],
            "threshold": {**thr, "text": "; ".join(txt)},
            "detected_by": "the FEM result's diagnostics['max_slope'] and its small-slope warning (dcone_fem.solve, "
                           f"max|∇w| > {SLOPE_WARN}: set by the tip, it fires at every ε); "
                           "slope_check() for the slope outside the core (not in the solver); "
                           "the FvK-against-shell departure for --models auto (comparisons.models.choose_fem); "
                           "the cross-model comparison (comparisons.crossmodel) for the size of the departure"}


def _nan(v):
    return math.nan if v is None else v


def probe_rim(scene: Scene, quick: bool = False, cps=None, h_rims=None) -> dict:
    """The rim too soft (lattice, Cp ladder) and unresolved (FEM, rim-band element size)."""
    from lattice.rim import rim_barrier
    if cps is None:
        cps = (1e-5, 1e-7) if quick else (1e-5, 1e-6, 3e-7, 1e-7, 1e-8)
    soft = []
    for cp in cps:
        sc = scene.replace(Cp=cp)
        res, t = _lattice(sc)
        fnode = float(np.linalg.norm(res.rim_force, axis=1).max())
        soft.append({"Cp": cp, "barrier_height": rim_barrier(cp, sc.xi)["height"],
                     "barrier_max_force": rim_barrier(cp, sc.xi)["max_force"],
                     "max_node_rim_force": fnode, "converged": res.converged, "pierced": res.pierced,
                     "lobes": res.lobes, "tip_force": res.tip_force, "message": res.message,
                     "time_s": t})
    need = soft[0]["max_node_rim_force"]
    held = [r["Cp"] for r in soft if not r["pierced"]]
    gave = [r["Cp"] for r in soft if r["pierced"]]
    # predicted: the rim gives way where its largest force falls below what the held
    # sheet asks of one node
    predicted = next((r["Cp"] for r in soft if r["barrier_max_force"] < need), None)
    coarse = []
    if h_rims is None:
        h_rims = (1.0, 3.0) if quick else (0.5, 1.0, 2.0, 3.0)
    try:
        from dcone_fem.mesh import hexagon_mesh, spec_for_scene
        from dcone_fem.solve import DconeProblem
        from dcone_fem.symmetry import on_mirror_line
    except Exception:  # noqa: BLE001
        hexagon_mesh = None
    if hexagon_mesh is not None:
        for hr in h_rims:
            spec = dataclasses.replace(spec_for_scene(scene, 1.5), h_rim=hr)
            try:
                # the mirror half whenever the buckle lies on the mirror line, as the
                # solver's own default (10x cheaper than the whole sheet)
                half = on_mirror_line(scene)
                pb = DconeProblem(scene, hr, mesh=hexagon_mesh(spec, half=half), half=half)
                res, t = _fem(scene, problem=pb)
            except Exception as e:  # noqa: BLE001 - a failed FEM is a row of the map
                coarse.append({"h_rim": hr, "error": f"{type(e).__name__}: {e}"})
                continue
            surf = Surface.from_result(res, model="fem")
            rr = rim_resolution(surf)
            m = _angle(res, "fem")
            coarse.append({"h_rim": hr, "ratio": rr["ratio"], "resolved": rr["resolved"],
                           "carriers": rr["carriers"], "converged": res.converged, "lobes": res.lobes,
                           "opening_angle_deg": m["opening_angle_deg"],
                           "opening_angle_deg_gap": m["opening_angle_deg_gap"],
                           "tip_force": res.tip_force, "time_s": t})
    fine = next((r for r in coarse if "error" not in r and r["converged"]), None)
    for r in coarse:
        if fine is not None and "error" not in r and r["opening_angle_deg"] is not None \
                and fine["opening_angle_deg"] is not None:
            r["d_angle_vs_finest"] = r["opening_angle_deg"] - fine["opening_angle_deg"]
            r["d_F_vs_finest"] = r["tip_force"] / fine["tip_force"] - 1.0
    bad = [r["ratio"] for r in coarse if "error" not in r and (
        r["lobes"] != 1 or not r["converged"] or abs(r.get("d_angle_vs_finest", 0.0)) > 3.0)]
    txt = (f"lattice: the rim holds at Cp ≥ {min(held):g}" if held else "lattice: the rim never holds")
    txt += (f", gives way (pierced) at Cp ≤ {max(gave):g}" if gave else ", never gives way on the ladder")
    txt += (f"; predicted from the barrier's largest force: Cp ≤ {predicted:g}" if predicted else "")
    txt += ("; FEM: results move by > 3° or change state from a rim-band element size of "
            f"{min(bad):.2g} ξ" if bad else "; FEM: no rim-band size on the ladder changed the result by > 3°")
    return {"regime": "rim", "title": "rim potential: too soft (lattice) and unresolved (FEM)",
            "scene": scene.to_dict(), "rows": soft, "rows_mesh": coarse, "x": "Cp",
            "y": ["max_node_rim_force", "barrier_max_force"],
            "threshold": {"Cp_held": min(held) if held else None, "Cp_pierced": max(gave) if gave else None,
                          "Cp_predicted": predicted, "fem_ratio_bad": min(bad) if bad else None,
                          "text": txt},
            "detected_by": "result.pierced (a node outside the rim below its plane) with converged = "
                           "False and a 'rim gave way' warning (lattice.solve, dcone_fem.solve); "
                           "rim_resolution() for the FEM's rim-band element size (not in the solver)"}


def probe_minimiser(scene: Scene, quick: bool = False, cap: float | None = None, js=None,
                    with_fem: bool | None = None) -> dict:
    """Nonlinear CG over J under a wall-time cap, against Newton; and multi-lobe landings."""
    cap = (8.0 if quick else 30.0) if cap is None else cap
    if js is None:
        js = (0.03, 0.003) if quick else (0.03, 0.01, 0.003, 0.001)
    with_fem = (not quick) if with_fem is None else with_fem
    rows = []
    for J in js:
        sc = scene.replace(J=J)
        rn, tn = _lattice(sc)
        rc, tc = _lattice(sc, method="cg", max_time=cap)
        frac = rc.steps[-1]["load_fraction"] if rc.steps else 0.0
        rows.append({"J": J, "h": sc.h, "cg_converged": rc.converged, "cg_message": rc.message,
                     "cg_time_s": tc, "cg_max_force": rc.max_force,
                     # an energy compares only at the same load: NaN when CG stopped short of it
                     "cg_energy_rel": (rc.energy["total"] / rn.energy["total"] - 1.0
                                       if frac >= 1.0 - 1e-12 else math.nan),
                     "cg_load_fraction": frac,
                     "newton_converged": rn.converged, "newton_time_s": tn,
                     "newton_energy": rn.energy["total"]})
    lobes = []
    variants = [("lattice, default (developable one-lobe start)", "lattice", {}),
                ("lattice, no symmetry breaking (seed = 0)", "lattice", {"seed": 0.0})]
    if with_fem:
        variants.append(("FEM, flat start with seed", "fem", {"mesh_size": 1.5, "start": "flat"}))
    ref_E = None
    for name, model, kw in variants:
        try:
            res, t = (_lattice if model == "lattice" else _fem)(scene, **kw)
        except Exception as e:  # noqa: BLE001
            lobes.append({"variant": name, "error": f"{type(e).__name__}: {e}"})
            continue
        if model == "lattice" and ref_E is None:
            ref_E = res.energy["total"]
        lobes.append({"variant": name, "model": model, "converged": res.converged, "lobes": res.lobes,
                      "energy": res.energy["total"],
                      "energy_rel_to_default": (res.energy["total"] / ref_E - 1.0) if model == "lattice" else None,
                      "warned": any("lobes" in w for w in res.warnings), "time_s": t})
    stalled = [r["J"] for r in rows if not r["cg_converged"]]
    certified = [r["J"] for r in rows if r["cg_converged"]]
    multi = [r["variant"] for r in lobes if r.get("lobes", 1) != 1]
    txt = (f"CG certifies within {cap:g} s at J ≥ {min(certified):g}" if certified
           else f"CG certifies at no J of the ladder within {cap:g} s (it reached load fraction "
                + ", ".join(f"{r['cg_load_fraction']:.2g}" for r in rows) + ")")
    if stalled:
        txt += f"; stalls (not certified) at J ≤ {max(stalled):g}"
    txt += "; multi-lobe landings: " + (", ".join(multi) if multi else "none")
    return {"regime": "minimiser", "title": "nonlinear CG over J; multi-lobe landings",
            "scene": scene.to_dict(), "cap_s": cap, "rows": rows, "rows_lobes": lobes, "x": "J",
            "y": ["cg_max_force", "cg_load_fraction"],
            "threshold": {"J_cg_certified_min": min(certified) if certified else None,
                          "J_cg_stalled_max": max(stalled) if stalled else None,
                          "multi_lobe": multi, "text": txt},
            "detected_by": "result.converged = False with the message ('time limit', 'continuation "
                           "stopped at load fraction …') and the certificate (max_force, energy_gap); "
                           "result.lobes != 1 with a warning"}


#: wall-time cap of one shell solve in the ``shell`` regime (s): a thin sheet's
#: continuation that wanders between states is a row that did not converge, not a hang
SHELL_CAP = 400.0


def _shell_cell(sc: Scene, s: float, lat, a_l) -> dict:
    """One (h, mesh) cell of :func:`probe_shell`: the Koiter shell at mesh size ``s``,
    against the lattice equilibrium ``lat`` of the same scene (its opening angle ``a_l``)."""
    from .measures.core_size import CoreSizeError, core_size
    rim = math.sqrt(sc.h * sc.R)
    row = {"h": sc.h, "R_over_h": sc.R / sc.h, "mesh_size": s, "rim_layer": rim, "rim_layer_per_element": rim / s}
    try:
        rs, ts = _solve("shell", sc, mesh_size=s, max_time=SHELL_CAP)
    except Exception as e:  # noqa: BLE001 - a failed shell is a cell of the map
        row["shell_error"] = f"{type(e).__name__}: {e}"
        return row
    surf = Surface.from_result(rs, model="shell")
    try:
        rc = core_size(surf).R_c
    except (CoreSizeError, ValueError, np.linalg.LinAlgError):
        rc = math.nan
    tip = rs.diagnostics.get("tip_size") or s / 4.0
    a_s = _angle(rs, "shell")["opening_angle_deg"]
    row.update({"converged": rs.converged, "lobes": rs.lobes, "lattice_lobes": lat.lobes,
                "tip_force": rs.tip_force, "energy": rs.energy["total"], "angle": a_s, "stretch_over_bend": rs.energy["stretch"] / rs.energy["bend"],
                "R_c": rc, "tip_element_over_R_c": tip / rc if rc > 0 else math.nan,
                "F_ratio_lattice": rs.tip_force / lat.tip_force,
                "d_angle_lattice": None if a_s is None or a_l is None else a_s - a_l,
                "iterations": rs.iterations, "time_s": ts})
    row["same_state_as_lattice"] = bool(rs.converged and lat.converged and rs.lobes == lat.lobes == 1)
    return row


#: the ε of the shell's stepped comparison path (:func:`_other_start`)
STEPPED_START = 0.10


def _other_start(sc: Scene, cont: dict) -> dict:
    """The shell at the mesh of ``cont`` (a cell of :func:`probe_shell`) from the other
    start than its default: where that default is one Newton solve from the developable
    cone at the full ε (ε ≤ :data:`dcone_fem.shell_solve.EPS_START`), the path that
    steps up from the cone at :data:`STEPPED_START`; beyond, that one solve.  Its lobes
    and energy against the default's: where the two differ the solve has landed on one
    of two states, and the lower energy says which is the minimum.  Nothing under force
    control (no ε to start at)."""
    from dcone_fem.shell_solve import EPS_START
    if sc.control != "displacement":
        return {}
    if sc.eps <= EPS_START:
        es, label = STEPPED_START, f"from the cone at ε = {STEPPED_START:g} in steps"
    else:
        es, label = sc.eps, "one solve from the cone at the full ε"
    try:
        r, t = _solve("shell", sc, mesh_size=cont["mesh_size"], max_time=SHELL_CAP, eps_start=es)
    except Exception as e:  # noqa: BLE001
        return {"other_start": label, "other_start_error": f"{type(e).__name__}: {e}"}
    return {"other_start": label, "other_converged": r.converged, "other_lobes": r.lobes,
            "other_energy_rel": r.energy["total"] / cont["energy"] - 1.0, "other_time_s": t}


def probe_shell(scene: Scene, quick: bool = False, hs=None, meshes=None) -> dict:
    """The Koiter shell in the thin limit: a thickness ladder (R/h up) at the scene's ε,
    each thickness on a ladder of mesh sizes, against the shell's finest mesh and the
    lattice.  Where does the shell fail?

    * **mesh / locking**: its tip force moves by more than 2 % (or its angle by more than
      3°) from mesh s to the finest mesh.  Membrane locking would show as a coarse mesh
      too stiff, with excess stretching energy (``stretch_excess``: its stretching/bending
      energy ratio over the finest mesh's, minus one) growing as h falls at fixed s.
    * **thin limit**: the rim's boundary layer √(hR) and the core R_c (measured,
      :func:`comparisons.measures.core_size.core_size`) shrink below the rim and tip
      elements (``rim_layer_per_element``, ``tip_element_over_R_c``).
    * **another state**: the shell lands on more lobes than the lattice's; at the
      finest mesh the shell from another start (:func:`_other_start`) says whether the
      state depends on the path, and which of two states is the lower.
    """
    if hs is None:
        hs = (scene.h, scene.h / 2.0) if quick else (0.3, 0.2, 0.155, 0.1, 0.07)
    if meshes is None:
        meshes = (2.0, 1.4) if quick else (2.0, 1.4, 1.0)
    meshes = sorted(meshes, reverse=True)
    rows = []
    for h in hs:
        sc = scene.replace(h=h)
        lat, _ = _lattice(sc)
        a_l = _angle(lat, "lattice")["opening_angle_deg"]
        cells = [_shell_cell(sc, s, lat, a_l) for s in meshes]
        fine = next((c for c in reversed(cells) if c.get("converged")), None)
        if fine is not None:
            fine.update(_other_start(sc, fine))
        for c in cells:
            if fine is None or "shell_error" in c:
                continue
            c["d_F_vs_finest"] = c["tip_force"] / fine["tip_force"] - 1.0
            c["d_angle_vs_finest"] = (None if c["angle"] is None or fine["angle"] is None
                                      else c["angle"] - fine["angle"])
            c["stretch_excess"] = c["stretch_over_bend"] / fine["stretch_over_bend"] - 1.0
            c["same_state_as_finest"] = bool(c["converged"] and c["lobes"] == fine["lobes"])
        rows += cells
    thr, txt = shell_thresholds(rows, meshes)
    return {"regime": "shell", "title": "Koiter shell (FEM): thin limit, mesh and locking", "scene": scene.to_dict(),
            "rows": rows, "x": "R_over_h", "y": ["d_F_vs_finest", "stretch_excess", "F_ratio_lattice"],
            "meshes": list(meshes),
            "threshold": {**thr, "text": "; ".join(txt)},
            "detected_by": "result.lobes and converged (every result); the mesh ladder's ΔF and "
                           "stretching-energy excess (not in the solver: a single solve cannot see its own "
                           "mesh error); the lattice's own limit is the core regime's |C|·a"}


def shell_thresholds(rows: list[dict], meshes) -> tuple[dict, list[str]]:
    """The ``shell`` regime's thresholds from its rows (:func:`probe_shell`): per coarser
    mesh, the smallest R/h from which it moves more than 2 % in F, 3° in the angle or
    changes state against the finest mesh (``R_over_h_mesh_<s>``, None: not on the
    ladder); the range of the stretching excess; the states unlike the lattice's; and
    the R/h from which the finest shell's F departs from the lattice's by 3 %."""
    meshes = sorted(meshes, reverse=True)
    done = [r for r in rows if "shell_error" not in r]
    txt, thr = [], {}
    for s in meshes[:-1]:
        sub = sorted([r for r in done if r["mesh_size"] == s and "d_F_vs_finest" in r], key=lambda r: r["R_over_h"])
        bad = [r for r in sub if not r["same_state_as_finest"] or abs(r["d_F_vs_finest"]) > 0.02
               or abs(_nan(r["d_angle_vs_finest"])) > 3.0]
        worst = max((abs(r["d_F_vs_finest"]) for r in sub), default=math.nan)
        thr[f"R_over_h_mesh_{s:g}"] = bad[0]["R_over_h"] if bad else None
        if not sub:
            txt.append(f"mesh {s:g}: no certified comparison with mesh {meshes[-1]:g}")
            continue
        txt.append(f"mesh {s:g} against {meshes[-1]:g}: " + (
            f"moves > 2 % in F, > 3° or changes state from R/h ≈ {bad[0]['R_over_h']:.0f}" if bad
            else f"within 2 % in F and 3° at every R/h (largest |ΔF| {100 * worst:.2g} %)"))
    exc = [r["stretch_excess"] for r in done if "stretch_excess" in r and r["mesh_size"] != meshes[-1]]
    if exc:
        txt.append(f"locking (excess stretching): the coarser meshes' stretching/bending energy ratio "
                   f"differs from the finest's by {100 * min(exc):+.2g} … {100 * max(exc):+.2g} %")
    other = sorted({(r["R_over_h"], r["lobes"], r["lattice_lobes"]) for r in done
                    if r["mesh_size"] == meshes[-1] and not r["same_state_as_lattice"]})
    if other:
        txt.append("not the one-lobe d-cone in both models (shell/lattice lobes) at R/h ≈ "
                   + ", ".join(f"{x:.0f} ({ls}/{ll})" for x, ls, ll in other))
    split = [r for r in done if r.get("other_converged") and r["other_lobes"] != r["lobes"]]
    if split:
        txt.append("the default start and another part: " + ", ".join(
            f"R/h ≈ {r['R_over_h']:.0f}: {r['lobes']} against {r['other_lobes']} lobes {r['other_start']}, "
            f"the latter's energy {100 * r['other_energy_rel']:+.2g} %" for r in split))
    same = sorted([r for r in done if r["mesh_size"] == meshes[-1] and r["same_state_as_lattice"]],
                  key=lambda r: r["R_over_h"])
    cross = first_crossing([r["R_over_h"] for r in same], [abs(r["F_ratio_lattice"] - 1.0) for r in same], 0.03)
    thr["R_over_h_shell_force_3pct"] = cross
    if same:
        txt.append("|F_shell/F_lattice − 1| > 3 %: " + ("not on the ladder" if cross is None else f"from R/h ≈ {cross:.0f}"))
    return thr, txt


def probe_continuation(scene: Scene, quick: bool = False, epss=None) -> dict:
    """Newton in one load step (the first step at ε) against quasi-static continuation
    in steps of 0.05 from the developable cone at 0.05."""
    if epss is None:
        epss = (0.25,) if quick else (0.15, 0.25, 0.35)
    rows = []
    for eps in epss:
        sc = scene.replace(eps=eps)
        rc, tc = _lattice(sc, eps_start=0.05)
        for name, kw in (("one step, developable start", {"eps_start": eps, "d_eps": eps, "d_eps_max": eps}),
                         ("one step, axisymmetric push (seed = 0)", {"d_eps": eps, "d_eps_max": eps, "seed": 0.0})):
            r1, t1 = _lattice(sc, **kw)
            dE = r1.energy["total"] / rc.energy["total"] - 1.0
            same = bool(r1.converged and rc.converged and r1.lobes == rc.lobes and abs(dE) < 1e-8)
            rows.append({"eps": eps, "protocol": name, "converged": r1.converged, "lobes": r1.lobes,
                         "pierced": r1.pierced, "iterations": r1.iterations, "time_s": t1,
                         "energy_rel_to_continuation": dE, "same_state": same,
                         "continuation_converged": rc.converged, "continuation_lobes": rc.lobes,
                         "continuation_iterations": rc.iterations, "continuation_time_s": tc,
                         "message": r1.message})
    txt = []
    for name in sorted({r["protocol"] for r in rows}):
        sub = [r for r in rows if r["protocol"] == name]
        bad = [r["eps"] for r in sub if not r["same_state"]]
        txt.append(f"{name}: " + (f"differs from continuation from ε = {min(bad):g}" if bad
                                  else f"same certified state as continuation up to ε = {max(r['eps'] for r in sub):g}"))
    return {"regime": "continuation", "title": "Newton without continuation", "scene": scene.to_dict(),
            "rows": rows, "x": "eps", "y": ["energy_rel_to_continuation", "time_s"],
            "threshold": {"text": "; ".join(txt)},
            "detected_by": "result.converged, lobes, energy (every result reports them, so a run "
                           "that lands elsewhere is seen against the continuation path's)"}


REGIMES = {"core": probe_core, "fvk": probe_fvk, "shell": probe_shell, "rim": probe_rim,
           "minimiser": probe_minimiser, "continuation": probe_continuation}


# ------------------------------------------------------------------ output
def _fmt(v):
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.4g}"
    s = str(v)
    return s if len(s) <= 48 else s[:45] + "..."


def _table(rows: list[dict]) -> str:
    if not rows:
        return "  (none)"
    keys = list(dict.fromkeys(k for r in rows for k in r))
    cells = [[_fmt(r.get(k, "")) for k in keys] for r in rows]
    w = [max(len(k), *(len(c[i]) for c in cells)) for i, k in enumerate(keys)]
    lines = ["  " + "  ".join(k.ljust(w[i]) for i, k in enumerate(keys))]
    lines += ["  " + "  ".join(c[i].ljust(w[i]) for i in range(len(keys))) for c in cells]
    return "\n".join(lines)


def format_regime(rep: dict) -> str:
    out = [f"== {rep['regime']}: {rep['title']}", _table(rep["rows"])]
    for extra in ("rows_mesh", "rows_lobes"):
        if rep.get(extra):
            out += [f"  -- {extra[5:]}", _table(rep[extra])]
    out += [f"  threshold: {rep['threshold']['text']}", f"  detected by: {rep['detected_by']}"]
    return "\n".join(out)


def _probe(name: str, scene: dict, quick: bool) -> dict:
    """One regime, timed (wall and this process's CPU)."""
    t0, c0 = time.perf_counter(), time.process_time()
    rep = REGIMES[name](Scene.from_dict(scene), quick=quick)
    rep["time_s"] = time.perf_counter() - t0
    rep["cpu_s"] = time.process_time() - c0
    return rep


def run(scene: Scene, regimes=None, quick: bool = False, out_dir=None, progress=None,
        jobs: int = 1) -> dict:
    """Probe the chosen regimes (default all); returns ``{name: report}``.

    ``jobs`` > 1 probes that many regimes at once, each in its own single-threaded
    process (the regimes share nothing)."""
    names = list(REGIMES) if regimes is None else list(regimes)
    bad = [n for n in names if n not in REGIMES]
    if bad:
        raise OptionError(f"unknown regime(s) {bad}; choose from {list(REGIMES)}")
    out = {}

    def done(n, rep):
        if out_dir is not None:
            Path(out_dir).mkdir(parents=True, exist_ok=True)
            # the figure's name, beside stability.json (a path would tie the JSON to this machine)
            rep["png"] = Path(plot_regime(rep, out_dir)).name
        out[n] = rep
        if progress:
            progress(rep)
    map_processes(_probe, [(n, scene.to_dict(), quick) for n in names], jobs,
                  on_done=lambda i, rep: done(names[i], rep))
    out = {n: out[n] for n in names}
    if out_dir is not None:
        (Path(out_dir) / "stability.json").write_text(json.dumps(out, indent=1, default=_json))
    return out


def _json(o):
    if hasattr(o, "item"):
        return o.item()
    return str(o)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m comparisons.stability", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scene_arguments(p)
    p.add_argument("--regimes", default=None, help=f"comma-separated, from {','.join(REGIMES)}")
    p.add_argument("--quick", action="store_true", help="short ladders")
    p.add_argument("--out", default="stability", metavar="DIR", help="PNG/JSON directory")
    p.add_argument("--jobs", type=int, default=1,
                   help="regimes probed at once, each in its own single-threaded process")
    add_output_arguments(p, json_help="print the JSON instead of the tables",
                         exit_status="exit status: 0 the map ran (its unconverged runs are what it "
                                     "measures), 2 bad input (e.g. an unknown regime)")
    return p


def _main(ns) -> int:
    if not ns.scene and not ns.preset:
        ns.preset = "small"       # the map's default scene: seconds per solve
    scene = scene_from_args(ns)
    regimes = None if ns.regimes is None else [r.strip() for r in ns.regimes.split(",") if r.strip()]
    bad = [r for r in (regimes or []) if r not in REGIMES]
    if bad:
        raise OptionError(f"unknown regime(s) {bad} in --regimes; choose from {','.join(REGIMES)}")
    t0 = time.perf_counter()
    names = list(REGIMES) if regimes is None else regimes
    with progress_bar(ns, total=len(names), desc="stability regimes", unit="regime") as bar:
        def progress(r):
            if not ns.json:
                bar.write(format_regime(r) + f"\n  [{r['time_s']:.0f} s]\n", file=sys.stdout)
            bar.update(1)
        rep = run(scene, regimes, ns.quick, ns.out, jobs=ns.jobs, progress=progress)
    if ns.json:
        print(json.dumps(rep, indent=1, default=_json))
    else:
        print(f"wrote {ns.out}/stability_*.png and stability.json in {time.perf_counter() - t0:.0f} s")
    return EXIT_CERTIFIED


def main(argv=None) -> int:
    ns = build_parser().parse_args(argv)
    setup_logging(ns)
    if not ns.verbose:
        # the solvers' warnings are the map's findings, reported in its tables: errors
        # only unless -v
        logging.getLogger().setLevel(logging.ERROR)
    return run_main(_main, ns)


if __name__ == "__main__":
    sys.exit(main())
