"""The sweep report's text (``report.md``): the R_c exponents, the force table, the
minor radius, the FEM's analysis, past the literature, the rim curvature and the timing."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..measures.core_size import theory_scale
from ..models import FVK_MAX_EPS

__all__ = ["write_report", "carried_sections", "CARRIABLE"]

#: the FEM parts' sections in :func:`write_report`: (part, figure folder, the mesh its heading
#: names); each part's option is named as its folder (``--fem``, ``--shell``, ``--fem-fine``)
FEM_SECTIONS = (("fem", "fem", "the default mesh"),
                ("shell", "shell", "the Koiter shell, mesh 2.0"),
                ("fem_fine", "fem-fine", "the refined mesh: bulk s = 0.7, rim elements 0.25"))
#: the past-the-literature parts' section titles in :func:`write_report`
BEYOND_SECTIONS = (("beyond", "Past the literature, lattice"),
                   ("beyond_large", "Past the literature, lattice on the larger sheet"),
                   ("beyond_fem", "Past the literature, FEM"),
                   ("beyond_fem_fine", "Past the literature, FEM on refined meshes (bulk s = 0.7, "
                                       "rim elements 0.25)"))
#: the title of :func:`_size_section`, which follows the larger sheet's section
SIZE_TITLE = "Past the literature, lattice: the two sheets"
#: the parts whose sections a report can carry from an earlier one (:func:`carried_sections`):
#: the headings their sections start with in :func:`write_report`, and the option that
#: solves them again
CARRIABLE = {**{name: ((f"## The same analysis on the FEM, {mesh} (",), f"--{folder}")
                for name, folder, mesh in FEM_SECTIONS},
             **{name: ((f"## {title}: R = ",) + ((f"## {SIZE_TITLE} (",) if name == "beyond_large" else ()),
                       "--beyond") for name, title in BEYOND_SECTIONS}}


def carried_sections(old_report: str, solved) -> dict:
    """The sections of an earlier report's text ``old_report`` that belong to parts this
    run does not solve (not in ``solved``; :data:`CARRIABLE`), each ``{part: lines}``
    with a note under its heading saying it is carried unchanged and what solving it
    again cost in that run (the earlier report's timing).  The figures such a section
    names are those already in the report's folder."""
    sections, cur = [], None
    for line in old_report.split("\n"):
        if line.startswith("## "):
            cur = [line]
            sections.append(cur)
        elif cur is not None:
            cur.append(line)
    cost = {}
    timing = next((sec for sec in sections if sec[0] == "## Timing"), None)
    if timing is not None:
        body = "\n".join(timing[1:]).split("```")
        try:
            cost = json.loads(body[1]).get("stored_cost", {}) if len(body) > 2 else {}
        except ValueError:
            cost = {}
    out = {}
    for part, (heads, option) in CARRIABLE.items():
        if part in solved:
            continue
        mine = [sec for sec in sections if sec[0].startswith(heads)]
        if not mine:
            continue
        cpu = cost.get(part, {}).get("solver_cpu_s")
        note = (f"*Carried unchanged from the earlier report this one replaces: this run did not solve "
                f"this part, and its equilibria are not kept ({option} solves them again"
                + (f": {cpu:,.0f} s of solver CPU in that run" if isinstance(cpu, (int, float)) else "")
                + ").*")
        lines = []
        for sec in mine:
            lines += [sec[0], "", note] + sec[1:]
        out[part] = lines
    return out


def _size_section(s: dict) -> list[str]:
    L = [f"## {SIZE_TITLE} (R = {s['R_small']:g} and {s['R_large']:g}) "
         "carried to a fine lattice", "",
         "At equal R/h the continuum core is larger in lattice units on the larger sheet, so the two sheets' "
         "ratio R_c / h^{1/3}R^{2/3} differs by the lattice's discreteness alone.  Extrapolated as r∞ − c/R "
         "(and r∞ − c/R², the column after); two sheets cannot test the form.  Neighbouring rows share the "
         "smaller sheet's points, so the exponent's error is a lower bound.", ""]
    if "exponent" in s:
        e, q = s["exponent"], s["exponent_quadratic"]
        L += [f"R_c∞ ∼ h^p: p = {_fmt(e['exponent'], e['exponent_err'])} (c/R), "
              f"{_fmt(q['exponent'], q['exponent_err'])} (c/R²); Cerda et al. 1/3.", ""]
    L += ["| R/h | ratio, small sheet | ratio, large sheet | ratio∞ (c/R) | ± | ratio∞ (c/R²) |",
          "|---|---|---|---|---|---|"]
    for o in s["rows"]:
        L.append(f"| {o['R_over_h']:.0f} | {_fmt(o['ratio_small'])} | {_fmt(o['ratio_large'])} | "
                 f"{_fmt(o['ratio_inf'])} | {_fmt(o['ratio_inf_err'])} | {_fmt(o['ratio_inf_quadratic'])} |")
    L.append("")
    return L


def _fmt(v, e=None, nd=3):
    if v is None or not math.isfinite(v):
        return "–"
    return f"{v:.{nd}f}" + (f" ± {e:.{nd}f}" if e is not None and math.isfinite(e) else "")


def _checks_section(f: dict) -> list[str]:
    """A mesh model's mesh checks (:func:`comparisons.paper.analysis.fine_checks`) and what
    they say of its h exponent (:func:`comparisons.paper.analysis.exponent_shift`)."""
    L = []
    for c in f.get("checks", []):
        L.append(f"Mesh check ({c['check']}) at h = {c['h']:.4g}, R/h = {c['R'] / c['h']:.0f}, ε = {c['eps']:.2f}: "
                 f"F = {c['F']:.5g}, R_c = {_fmt(c['R_c'])} ± {_fmt(c['R_c_err'])}; on this plan's mesh "
                 f"F = {c['F_plan']:.5g}, R_c = {_fmt(c['R_c_plan'])} ± {_fmt(c['R_c_err_plan'])}.")
        L.append("")
    for x in f.get("exponent_shift", []):
        L += [f"R_c ∼ h^p between h = {x['h'][0]:.4g} and {x['h'][1]:.4g} at ε = {x['eps']:.2f} (two points): "
              f"p = {_fmt(x['p_plan_two_point'], x['p_plan_err'])} on this plan's mesh, "
              f"{_fmt(x['p_check_two_point'], x['p_check_err'])} on the check's: "
              f"the plan's h exponent shifts by {x['shift']:+.3f} on the finer mesh.", ""]
    return L


def _exponent_table(exps: dict) -> list[str]:
    L = ["| fit | exponent (asymptotes) | (asymptotes, whole triangles) | (direct hyperbola) | theory | points |",
         "|---|---|---|---|---|---|"]
    for name, e in exps.items():
        hyp = e.get("hyperbola_fit", {})
        wh = e.get("whole_triangle_fit", {})
        L.append(f"| {name} | {_fmt(e['exponent'], e['exponent_err'])} | "
                 f"{_fmt(wh.get('exponent', math.nan), wh.get('exponent_err'))} | "
                 f"{_fmt(hyp.get('exponent', math.nan), hyp.get('exponent_err'))} | {e['theory']:.3f} | {e['n']} |")
    return L


def _beyond_section(b: dict, title: str) -> list[str]:
    e = b["exponent"]
    L = [f"## {title}", "",
         f"R_c ∼ h^p: p = {_fmt(e['exponent'], e['exponent_err'])} (asymptotes), "
         f"{_fmt(b['whole_triangle_exponent']['exponent'], b['whole_triangle_exponent']['exponent_err'])} "
         "(asymptotes through whole triangles), "
         f"{_fmt(b['hyperbola_exponent']['exponent'], b['hyperbola_exponent']['exponent_err'])} "
         "(direct hyperbola); Cerda et al. 1/3.", "",
         "| h | R/h | F | R_c | ± | R_c (hyperbola) | R_c / h^{1/3}R^{2/3} | rim C / cone C | max|C|·a "
         "| converged | lobes |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in b["rows"] + b.get("checks", []):
        L.append(f"| {r['h']:.4g}{' (check: ' + r['check'] + ')' if 'check' in r else ''} | "
                 f"{r['R'] / r['h']:.0f} | {r['F']:.4g} | {_fmt(r['R_c'])} | "
                 f"{_fmt(r['R_c_err'])} | {_fmt(r['R_c_hyperbola'])} | "
                 f"{_fmt(r['R_c'] / theory_scale(r['h'], r['R']))} | {_fmt(r.get('C_rim_ratio', math.nan))} | "
                 f"{_fmt(r.get('max_C_a', math.nan))} | {r['converged']} | {r['lobes']} |")
    L.append("")
    if b.get("mesh_limit"):
        L += ["The bulk element size s → 0 (three finest s, Richardson; the order fitted, and the limits at "
              "orders 1 and 2 as the spread):", "",
              "| h | R/h | s | R_c | order | R_c (s → 0) | order 1 | order 2 | ratio (s → 0) | F's spread over the three s |",
              "|---|---|---|---|---|---|---|---|---|---|"]
        for m in b["mesh_limit"]:
            rc, F = m["R_c"], m["F"]
            if not np.all(np.isfinite(rc["y"])):
                L.append(f"| {m['h']:.4g} | {m['R'] / m['h']:.0f} | – | {rc.get('note', '')} | | | | | | |")
                continue
            dF = np.ptp(F["y"]) / np.mean(F["y"])
            L.append(f"| {m['h']:.4g} | {m['R'] / m['h']:.0f} | {', '.join(f'{v:g}' for v in sorted(m['s'], reverse=True))} | "
                     f"{', '.join(_fmt(v) for v in rc['y'])} | {_fmt(rc['p'], nd=2)} | {_fmt(rc['y_inf'])} | "
                     f"{_fmt(rc['y_inf_p1'])} | {_fmt(rc['y_inf_p2'])} | "
                     f"{_fmt(rc['y_inf'] / theory_scale(m['h'], m['R']))} | {_fmt(100 * dF, nd=2)} % |"
                     + (f" {rc['note']}" if rc.get("note") else ""))
        L.append("")
    return L


#: at most this many of the scenes whose solves differ are listed
MAX_REPEATED_ROWS = 12


def _repeated_section(rep: dict | None) -> list[str]:
    """The scenes solved more than once whose solves end in different certified states
    (:func:`comparisons.paper.analysis.repeated_scenes`); nothing where no scene is."""
    if not rep or not rep["n_differ"]:
        return []
    L = ["## One scene, two states", "",
         f"{rep['n_repeated']} scenes are solved more than once (on two chains, or on a chain's way up and down); "
         f"on {rep['n_differ']} of them the certified states differ (energies apart by more than "
         f"{rep['same_state_rtol']:g}): each solve is a local minimum reached along its own history, and the fits "
         "take each chain's own.", "",
         "| h | R | Rp | ε | solves (chain, way: E, F) | E spread | F spread |", "|---|---|---|---|---|---|---|"]
    for d in rep["differ"][:MAX_REPEATED_ROWS]:
        solves = "; ".join(f"{s['chain']} {s['branch']}: {s['E']:.6e}, {s['F']:.5e}" for s in d["solves"])
        L.append(f"| {d['h']:.4g} | {d['R']:g} | {d['Rp']:g} | {d['eps']:.2f} | {solves} | "
                 f"{100 * d['E_spread']:.3f} % | {100 * d['F_spread']:.2f} % |")
    if rep["n_differ"] > MAX_REPEATED_ROWS:
        L.append(f"| … {rep['n_differ'] - MAX_REPEATED_ROWS} more | | | | | | |")
    return L + [""]


def write_report(report: dict, timing: dict, out: Path, carried: dict | None = None) -> None:
    """``out/report.md`` from the analysis ``report`` and the run's ``timing``;
    ``carried``: sections of parts this run did not solve, from an earlier report
    (:func:`carried_sections`), each in its part's place."""
    carried = carried or {}
    L = [f"# d-cone core size and force equation ({report['plan']})", "",
         f"Base scene: {report['base']}.  {report['n_scenes']} equilibria stored of "
         f"{report.get('n_planned', '?')} planned "
         f"({report['n_unconverged']} not converged, {report['n_not_single_lobe']} not single-lobe).", "",
         "## R_c exponents (R_c ∼ h^p R^q Rp^λ; Cerda et al.: p = 1/3, q = 2/3, λ = 0)", ""]
    L += _exponent_table(report["exponents"])
    errors = ("Error bars: half the up/down (hysteresis) difference in quadrature with the "
              "asymptote fit's error; " if report.get("model", "lattice") == "lattice" else
              f"The model: {report['model']} (every scene solved afresh, no hysteresis): error bars are "
              "the asymptote fits' own; ")
    L += ["", errors + "the power-law error is the weighted fit's, scaled by the "
          "reduced χ² when above 1.", "", "## Force equation", "",
          (out / "force_table.md").read_text(), "",
          "(1−λ)/p is this project's B/p with B ≡ 1 − λ, not the published study's B/p (its B is a normalisation, "
          "h²/(2G₁κε); `python -m comparisons.reproduce` gives that column).  Under λ = 0: p and q as listed.  "
          "Cerda et al. with λ = 0: q/p = 2, (1−λ)/p = 3.", ""]
    L += _repeated_section(report.get("repeated"))
    if report.get("checks"):
        L += ["## Mesh checks", ""] + _checks_section(report)
    if "minor_radius" in report:
        L += ["## Minor radius (ε = 0.15)", "", "| h | R_c | minor radius | / R_c |", "|---|---|---|---|"]
        for m in report["minor_radius"]:
            L.append(f"| {m['h']:.4g} | {m['R_c']:.3f} | {m['radius']:.3f} | {m['radius_over_Rc']:.3f} |")
        L.append("")
    for name, folder, mesh in FEM_SECTIONS:
        if name not in report:
            L += carried.get(name, [])
            continue
        f = report[name]
        theory = (f"The geometrically exact Koiter shell, so at every ε of the lattice's plan (FvK's range ends "
                  f"at ε = {FVK_MAX_EPS:g})" if name == "shell" else "FvK, so only at the ε where its small slopes hold")
        L += [f"## The same analysis on the FEM, {mesh} ({f['plan']}: every scene solved afresh, "
              f"{f['n_scenes']} of {f.get('n_planned', '?')} planned equilibria, {f['n_unconverged']} not converged, "
              f"{f['n_not_single_lobe']} not single-lobe)", "",
              f"{theory}; no hysteresis (no "
              f"continuation), error bars are the fits' own.  Figures in {folder}/.", ""]
        L += _exponent_table(f["exponents"])
        L += ["", (out / folder / "force_table.md").read_text(), ""]
        L += _checks_section(f)
        if "mesh_change" in f:
            L += ["Change from the default mesh, over the scenes both hold (fine/default − 1):", "",
                  "| quantity | median | min | max | scenes |", "|---|---|---|---|---|"]
            for q, m in f["mesh_change"].items():
                L.append(f"| {q} | {_fmt(100 * m['median'], nd=1)} % | {_fmt(100 * m['min'], nd=1)} % | "
                         f"{_fmt(100 * m['max'], nd=1)} % | {m['n']} |")
            L.append("")
    for name, title in BEYOND_SECTIONS:
        if name in report:
            b = report[name]
            L += _beyond_section(b, f"{title}: R = {b['R']:g}, Rp = {b['Rp']:g}, ε = 0.15")
        else:
            L += carried.get(name, [])
        if name == "beyond_large" and "lattice_size" in report:
            L += _size_section(report["lattice_size"])
    if report.get("rim_curvature"):
        L += ["## Mean curvature on the rim (contact arc), as a fraction of the cone's", "",
              "| ε | median | min | max | h/R range | d(ratio)/d ln(h/R) |", "|---|---|---|---|---|---|"]
        for eps, v in report["rim_curvature"].items():
            L.append(f"| {eps} | {v['median']:.3f} | {v['min']:.3f} | {v['max']:.3f} | "
                     f"{v['h_over_R'][0]:.2g}…{v['h_over_R'][1]:.2g} | "
                     f"{_fmt(v['slope_vs_ln_h_over_R'], v['slope_err'])} |")
        L.append("")
    L += ["## Timing", "", "```", json.dumps(timing, indent=1), "```", ""]
    (out / "report.md").write_text("\n".join(L))
