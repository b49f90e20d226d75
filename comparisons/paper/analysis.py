"""The analysis of the sweep report: every stored equilibrium measured (F, R_c, the
curvature on the rim), combined over the up and down branches, fitted (power laws of
R_c, the force equation), and the report's figures and tables written
(:func:`analyse_plan`, :func:`analyse_beyond`).  Nothing is solved: it reads the store.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np

from lattice import fits
from lattice.files import SaveError, json_default
from lattice.fits import richardson
from lattice.scene import Scene

from ..measures.core_size import CoreSizeError, core_size, theory_scale
from ..measures.curvature import triangle_curvature
from ..measures.minor_radius import minor_radius
from ..measures.profiles import lifted_centre, wrap
from ..measures.surface import Surface
from ..sweep import Store, chain_keys, scene_key, stored_record
from ..theory.force_equation import ForceSweep, analyse, table_csv, table_markdown, table_rows
from . import figures
from .plans import (BEYOND_FEM_CHECKS, BEYOND_FEM_FINE_CHECKS, FEM_FINE, FEM_FINE_CHECKS, Plan, all_chains,
                    chain_list, fem_settings, unique_keys)

log = logging.getLogger(__name__)

__all__ = ["measure_scene", "measure_chain", "rim_curvature", "stored_cost", "measure_chains", "mesh_change", "combine",
           "field_power_law", "power_law", "rim_table", "rp_series", "force_analyses", "analyse_plan",
           "analyse_beyond", "mesh_limit", "size_extrapolation", "fine_checks", "exponent_shift"]

def measure_scene(store: Store, key: str) -> dict:
    """F, R_c (±), max |C|·a of one stored equilibrium."""
    rec = store.load(key)
    sc = rec.scene
    row = {"key": key, "h": sc.h, "R": sc.R, "Rp": sc.Rp, "eps": sc.eps, "F": rec.tip_force,
           "E": rec.energy["total"], "converged": rec.converged, "lobes": rec.lobes,
           "max_C_a_lattice": stored_record(rec).get("max_curvature_a", math.nan),
           "solve_wall_s": stored_record(rec).get("solve_wall_s", math.nan),
           "solve_cpu_s": stored_record(rec).get("solve_cpu_s", math.nan),
           "R_c": math.nan, "R_c_err": math.nan, "R_c_hyperbola": math.nan, "R_c_whole": math.nan}
    if not rec.converged or rec.lobes != 1:
        return row
    surf = Surface.from_result(rec)
    cv = triangle_curvature(surf)
    r, _ = surf.polar
    a = sc.a
    for lo, name in ((0.0, "max_C_a"), (2.0 * a, "max_C_a_r2")):
        m = np.isfinite(cv.C) & (r >= lo)
        row[name] = float(np.max(np.abs(cv.C[m]))) * a if m.any() else math.nan
    row.update(rim_curvature(surf, cv))
    try:
        cs = core_size(surf, curvature=cv)
        row.update(R_c=cs.R_c, R_c_err=cs.sigma, R_c_hyperbola=cs.hyperbola.get("R_c", math.nan))
        # the same construction on whole triangles (no sub-element azimuth): the spread
        # between the two is the method's systematic error at the mesh's resolution
        row["R_c_whole"] = core_size(surf, curvature=cv, refine=False).R_c
    except CoreSizeError as e:
        log.warning("no R_c for %s: %s", key, e)
    return row


def rim_curvature(surf, cv, theta_min: float = 2.0) -> dict:
    """Mean curvature on the rim over the contact arc, as a fraction of the cone's.

    Triangles with |ρ − R| < a and |θ| > ``theta_min`` (beyond the take-off points,
    θ_c ≈ 1.2, with a margin); the circular cone resting on the rim has C = −ε/(R(1+ε²))
    there (r = R sqrt(1+ε²) from the tip).  A ratio near 0 is the proposal that the mean
    curvature vanishes on the rim (T. Liang & T. A. Witten, PRE 73, 046604 (2006)); 1 is
    the bare cone."""
    sc = surf.scene
    c = surf.centroids
    rho = np.hypot(c[:, 0], c[:, 1])
    _, tht = surf.polar
    th = wrap(tht - lifted_centre(surf))
    m = (np.abs(rho - sc.R) < sc.a) & (np.abs(th) > theta_min) & np.isfinite(cv.C)
    eps = surf.eps
    cone = -eps / (sc.R * (1 + eps * eps))
    if not m.any() or eps <= 0:
        return {"C_rim_ratio": math.nan, "C_rim_ratio_spread": math.nan}
    ratio = cv.C[m] / cone
    return {"C_rim_ratio": float(np.median(ratio)),
            "C_rim_ratio_spread": float(np.subtract(*np.percentile(ratio, [75, 25])))}


def stored_cost(chains, store: Store) -> dict:
    """What the stored equilibria of ``chains`` cost to compute, read from their files
    (so it adds up every session that computed them): the scenes, their solver CPU
    and wall time, and the longest chain's CPU (a sequential chain bounds the wall
    time however many workers run: on n workers the sweep takes at least
    max(longest chain, total / n))."""
    seen, cpu, wall, longest = set(), 0.0, 0.0, 0.0
    have = store.keys()          # the files (their metadata is all this reads: no check of the arrays)
    for c in chains:
        c_cpu = 0.0
        for k in chain_keys(c):
            if k not in have:
                break
            try:
                m = store.meta(k)
            except SaveError:
                break
            c_cpu += m.get("solve_cpu_s", 0.0)
            if k not in seen:
                seen.add(k)
                cpu += m.get("solve_cpu_s", 0.0)
                wall += m.get("solve_wall_s", 0.0)
        longest = max(longest, c_cpu)
    return {"scenes": len(seen), "solver_cpu_s": round(cpu, 1), "solver_wall_s": round(wall, 1),
            "longest_chain_cpu_s": round(longest, 1)}


def measure_chain(chain, store_dir) -> dict:
    """:func:`measure_scene` of every stored scene of ``chain``, by key: what a sweep's
    worker measures once its chains are solved while another worker still solves
    (:func:`comparisons.sweep.run_sweep`'s ``then``), instead of the analysis measuring
    every scene after the sweep, one after another."""
    store = Store(store_dir)
    return {k: measure_scene(store, k) for k in chain_keys(chain) if store.has(k)}


def measure_chains(chains: dict, store: Store, measured: dict | None = None) -> dict:
    """Per chain, the measured rows in chain order with the direction of travel;
    ``measured``: rows already measured (:func:`measure_chain`), by key."""
    measured = measured or {}
    out = {}
    for group, d in chains.items():
        for label, entry in d.items():
            cl = chain_list(entry)
            keys = [k for c in cl for k in chain_keys(c)]
            scenes = [sc for c in cl for sc in c.scenes]
            names = [c.name for c in cl for _ in c.scenes]
            rows = []
            for i, k in enumerate(keys):
                if k in measured:
                    row = dict(measured[k])
                elif store.has(k):
                    row = measure_scene(store, k)
                else:
                    continue
                sc = scenes[i]
                v = {"h": sc.h, "R": sc.R, "Rp": sc.eps}[group]
                first = [j for j, s in enumerate(scenes) if _val(s, group) == _val(sc, group)][0]
                row.update(chain=names[i], index=i, value=v, branch="up" if i == first else "down")
                rows.append(row)
            out[(group, label)] = rows
    return out


def mesh_change(coarse: dict, fine: dict) -> dict:
    """How F and R_c move from one FEM mesh to a finer one, over the scenes both hold.

    ``coarse`` and ``fine`` are :func:`measure_chains` outputs of the same plan on two
    meshes; scenes are matched by (h, R, Rp, ε).  Gives, per quantity, the median,
    min and max of fine/coarse − 1 and the number of scenes compared."""
    def by_scene(rows):
        return {(r["h"], r["R"], r["Rp"], r["eps"]): r for rs in rows.values() for r in rs
                if r["converged"] and r["lobes"] == 1}
    a, b = by_scene(coarse), by_scene(fine)
    out = {}
    for q in ("F", "R_c"):
        d = np.array([b[k][q] / a[k][q] - 1 for k in sorted(set(a) & set(b))
                      if math.isfinite(a[k][q]) and math.isfinite(b[k][q]) and a[k][q] != 0])
        out[q] = ({"median": float(np.median(d)), "min": float(d.min()), "max": float(d.max()), "n": int(d.size)}
                  if d.size else {"median": math.nan, "min": math.nan, "max": math.nan, "n": 0})
    return out


def _val(sc: Scene, group: str) -> float:
    return round({"h": sc.h, "R": sc.R, "Rp": sc.eps}[group], 9)


def combine(rows, field_: str, err_field: str | None = None):
    """Per parameter value: mean over the branches, hysteresis half-difference, fit error.

    Returns arrays (value, mean, hysteresis, fit_err, total_err); NaN rows dropped.
    """
    by = {}
    for r in rows:
        # only certified single-lobe d-cones count (a three-lobe state is another branch)
        if not (r["converged"] and r["lobes"] == 1) or not math.isfinite(r[field_]):
            continue
        by.setdefault(round(r["value"], 9), []).append(r)
    vals, mean, hyst, ferr = [], [], [], []
    for v in sorted(by):
        rs = by[v]
        y = np.array([r[field_] for r in rs])
        vals.append(v)
        mean.append(float(y.mean()))
        hyst.append(float(0.5 * np.ptp(y)) if len(y) > 1 else math.nan)
        if err_field:
            ferr.append(float(np.sqrt(np.mean([r[err_field] ** 2 for r in rs]))))
        else:
            ferr.append(0.0)
    vals, mean, hyst, ferr = map(np.array, (vals, mean, hyst, ferr))
    tot = np.sqrt(np.nan_to_num(hyst) ** 2 + ferr ** 2)
    return vals, mean, hyst, ferr, tot


def field_power_law(rows, field_: str) -> fits.PowerLaw:
    """:func:`power_law` of one measured field over the parameter values of ``rows``
    (:func:`combine`; points without a spread are fitted unweighted)."""
    x, y, _, _, tot = combine(rows, field_)
    return power_law(x, y, tot)


def power_law(x, y, yerr) -> fits.PowerLaw:
    """y = A x^k by a weighted line fit of ln y on ln x (errors σ_y/y; unweighted if any
    is not positive), over the points with x > 0 and a finite y > 0
    (:func:`lattice.fits.power_law` with ``negative="drop"``; NaN with fewer than 3
    points): the fit ``exponents.json`` and the report keep."""
    return fits.power_law(x, y, yerr, negative="drop")


def rim_table(rows) -> dict:
    """Median rim-curvature ratio per ε and its trend with ln(h/R)."""
    out = {}
    for eps in sorted({r["eps"] for r in rows}):
        rs = [r for r in rows if r["eps"] == eps and math.isfinite(r.get("C_rim_ratio", math.nan))]
        if len(rs) < 3:
            continue
        x = np.log([r["h"] / r["R"] for r in rs])
        y = np.array([r["C_rim_ratio"] for r in rs])
        fit = fits.line_fit(x, y) if np.ptp(x) > 0 else {"slope": math.nan, "slope_err": math.nan}
        out[f"{eps:.2f}"] = {"median": float(np.median(y)), "min": float(y.min()), "max": float(y.max()),
                             "h_over_R": [float(np.exp(x.min())), float(np.exp(x.max()))],
                             "slope_vs_ln_h_over_R": fit["slope"], "slope_err": fit["slope_err"]}
    return out


def rp_series(plan: Plan, rows: dict) -> dict:
    """R_c against Rp at each hysteresis ε of the plan: ``{"ε=0.15": (Rp, R_c, err, fit)}``."""
    series = {}
    for eps in plan.eps_hysteresis:
        pts = [(Rp, r) for (g, Rp), rs in rows.items() if g == "Rp" for r in rs
               if abs(r["eps"] - eps) < 1e-9 and math.isfinite(r["R_c"])]
        x = np.array([p[0] for p in pts])
        y = np.array([p[1]["R_c"] for p in pts])
        e = np.array([p[1]["R_c_err"] for p in pts])
        series[f"ε={eps:.2f}"] = (x, y, e, power_law(x, y, e))
    return series


def force_analyses(plan: Plan, rows: dict) -> list:
    """The force equation at each ε of the plan (:func:`comparisons.theory.force_equation.analyse`)
    from the measured rows: the R and h sweeps (combined over up/down branches) and the
    single-lobe converged Rp points."""
    analyses = []
    for eps in plan.eps_force:
        sw = {}
        for group, fixed in (("R", {"h": plan.base.h, "Rp": plan.base.Rp}),
                             ("h", {"R": plan.base.R, "Rp": plan.base.Rp})):
            x, y, hy, _, _ = combine(rows.get((group, eps), []), "F")
            err = hy if np.all(np.isfinite(hy)) and np.all(hy > 0) else None
            sw[group] = ForceSweep(group, x, y, fixed, err)
        pts = sorted((Rp, r["F"]) for (g, Rp), rs in rows.items() if g == "Rp" for r in rs
                     if abs(r["eps"] - eps) < 1e-9 and r["converged"] and r["lobes"] == 1)
        sw["Rp"] = ForceSweep("Rp", [p[0] for p in pts], [p[1] for p in pts],
                              {"h": plan.base.h, "R": plan.base.R})
        try:
            analyses.append(analyse(eps, sw["R"], sw["h"], sw["Rp"]))
        except ValueError as e:
            log.warning("force equation at eps=%.2f: %s", eps, e)
    return analyses


def _rc_exponents(plan: Plan, rows: dict, out: Path) -> dict:
    """R_c's power laws in h and R (each hysteresis ε) and in Rp, with their figures."""
    exps = {}
    for group, xlabel, k, fixed in (("h", "h", 1 / 3, f"R = {plan.base.R:g}"),
                                    ("R", "R", 2 / 3, f"h = {plan.base.h:.4g}")):
        series = {}
        for eps in plan.eps_hysteresis:
            x, y, hy, fe, tot = combine(rows[(group, eps)], "R_c", "R_c_err")
            fit = power_law(x, y, tot)
            series[f"ε={eps:.2f}"] = (x, y, tot, fit)
            exps[f"R_c~{group}^k, eps={eps:.2f}"] = {
                **fit, "theory": k, "values": x.tolist(), "R_c": y.tolist(), "hysteresis": hy.tolist(),
                "fit_err": fe.tolist(),
                "hyperbola_fit": field_power_law(rows[(group, eps)], "R_c_hyperbola"),
                "whole_triangle_fit": field_power_law(rows[(group, eps)], "R_c_whole")}
        figures.rc_plot(series, xlabel, k, out / f"rc_vs_{group}.png",
                        f"R_c vs {group} at {fixed}, Rp = {plan.base.Rp:g} ({plan.name} plan)",
                        model=figures.plan_model_text(plan))
    series = rp_series(plan, rows)
    for name, (x, y, e, fit) in series.items():
        exps[f"R_c~Rp^k, eps={name[2:]}"] = {**fit, "theory": 0.0, "values": x.tolist(), "R_c": y.tolist()}
    figures.rc_plot(series, "Rp", 0.0, out / "rc_vs_Rp.png",
                    f"R_c vs Rp at h = {plan.base.h:.4g}, R = {plan.base.R:g} ({plan.name} plan)",
                    model=figures.plan_model_text(plan))
    return exps


def _force_equation(plan: Plan, rows: dict, out: Path) -> tuple[list, list]:
    """The force equation at each ε: its table (``force_table.md``, ``.csv``) and figures;
    returns (the analyses, the table's rows)."""
    analyses = force_analyses(plan, rows)
    trows = table_rows(analyses)
    (out / "force_table.md").write_text(table_markdown(trows))
    (out / "force_table.csv").write_text(table_csv(trows))
    for kind, xl, yl in (("R", "ln R", "F·R"), ("h", "ln h", "F/h²"), ("Rp", "ln Rp", "F")):
        figures.force_plot(analyses, kind, xl, yl, out / f"force_{kind}.png", model=figures.plan_model_text(plan),
                           plan_name=plan.name)
    return analyses, trows


def _minor_radii(rows: dict, store: Store, out: Path) -> list | None:
    """The minor radius of four thicknesses at ε = 0.15 (up branch), with their sections'
    figure; None with fewer than four or when a section has too few points."""
    up = [r for r in rows[("h", 0.15)] if r["branch"] == "up" and math.isfinite(r["R_c"])] \
        if ("h", 0.15) in rows else []
    if len(up) < 4:
        return None
    pick = [up[i] for i in np.unique(np.linspace(0, len(up) - 1, 4).round().astype(int))]
    items = [(f"h={r['h']:.3g}", Surface.from_result(store.load(r["key"])), r["R_c"]) for r in pick]
    try:
        figures.plot_sections(items, out / "minor_radius.png")
        return [{"h": r["h"], "R_c": r["R_c"],
                 **{k: v for k, v in minor_radius(s, rc).items() if k not in ("s", "z")}}
                for r, (_, s, rc) in zip(pick, items)]
    except ValueError as e:
        log.warning("minor radius: %s", e)
        return None


#: the columns of ``rc_points.csv``
POINT_COLUMNS = ["chain", "index", "branch", "h", "R", "Rp", "eps", "F", "R_c", "R_c_err", "R_c_hyperbola",
                 "R_c_whole", "C_rim_ratio", "C_rim_ratio_spread", "max_C_a", "max_C_a_r2", "max_C_a_lattice",
                 "lobes", "converged", "solve_wall_s", "solve_cpu_s", "key"]


#: two solves of one scene whose energies differ by more than this (relative) are two
#: states, not one state to the certificate's tolerance (1e-10)
SAME_STATE_RTOL = 1e-6


def repeated_scenes(flat: list[dict]) -> dict:
    """The scenes a plan solves more than once (on two chains, or on a chain's way up
    and down), certified each time: how many, and those whose solves end in different
    states (energies apart by more than :data:`SAME_STATE_RTOL`), each with its solves'
    energies and tip forces and their relative spread, largest first."""
    groups: dict = {}
    for r in flat:
        if r["converged"]:
            scene = tuple(float(f"{r[c]:.12g}") for c in ("h", "R", "Rp", "eps"))
            groups.setdefault(scene, {})[r["key"]] = r
    repeated = {sc: list(rs.values()) for sc, rs in groups.items() if len(rs) > 1}
    differ = []
    for (h, R, Rp, eps), rs in repeated.items():
        E = [r["E"] for r in rs]
        F = [r["F"] for r in rs]
        spread = max(E) / min(E) - 1.0
        if spread > SAME_STATE_RTOL:
            differ.append({"h": h, "R": R, "Rp": Rp, "eps": eps, "E_spread": spread,
                           "F_spread": max(F) / min(F) - 1.0,
                           "solves": [{"chain": r["chain"], "branch": r["branch"], "E": r["E"], "F": r["F"],
                                       "lobes": r["lobes"]} for r in sorted(rs, key=lambda r: r["E"])]})
    differ.sort(key=lambda d: -d["E_spread"])
    return {"n_repeated": len(repeated), "n_differ": len(differ), "differ": differ,
            "same_state_rtol": SAME_STATE_RTOL}


def analyse_plan(plan: Plan, chains: dict, store: Store, out: Path, measured: dict | None = None) -> dict:
    """Measure every stored equilibrium (those of ``measured`` are, :func:`measure_chains`)
    and write the figures and tables."""
    rows = measure_chains(chains, store, measured)
    flat = [r for rs in rows.values() for r in rs]
    # the measured rows ride along for comparisons between plans (mesh_change)
    report = {"plan": plan.name, "model": plan.model, "base": plan.base.to_dict(), "measured": rows}
    exps = report["exponents"] = _rc_exponents(plan, rows, out)
    analyses, report["force_table"] = _force_equation(plan, rows, out)
    report["force_f_estimates"] = {a["eps"]: a["f_estimates_lambda0"] for a in analyses}
    minor = _minor_radii(rows, store, out)
    if minor is not None:
        report["minor_radius"] = minor
    # the lattice's reach, and the mean curvature on the rim against h/R
    figures.reach_plot(flat, out / "curvature_reach.png",
                       figures.plan_title(plan, "largest curvature × lattice spacing"))
    figures.rim_plot(flat, out / "rim_curvature.png",
                     figures.plan_title(plan, "mean curvature on the rim's contact arc"))
    report["rim_curvature"] = rim_table(flat)
    lines = [",".join(POINT_COLUMNS)] + [",".join(str(r.get(c, "")) for c in POINT_COLUMNS) for r in flat]
    (out / "rc_points.csv").write_text("\n".join(lines) + "\n")
    report["n_scenes"] = len({r["key"] for r in flat})
    report["n_planned"] = len(unique_keys(all_chains(chains)))
    report["n_unconverged"] = sum(not r["converged"] for r in flat)
    report["n_not_single_lobe"] = sum(r["lobes"] != 1 for r in flat)
    report["repeated"] = repeated_scenes(flat)
    (out / "exponents.json").write_text(json.dumps(exps, indent=1, default=json_default))
    return report


def analyse_beyond(plan: Plan, chains: dict, store: Store, out: Path, measured: dict | None = None) -> dict:
    """R_c against h at R/h = 1000 … 2000 and how large |C|·a gets."""
    measured = measure_chains(chains, store, measured)
    rows = measured[("h", 0.15)]
    x, y, _, fe, tot = combine(rows, "R_c", "R_c_err")
    fit = power_law(x, y, tot)
    series = {"ε=0.15": (x, y, tot, fit)}
    figures.rc_plot(series, "h", 1 / 3, out / f"rc_vs_h_{plan.name}.png",
                    f"R_c vs h at R = {plan.base.R:g}, Rp = {plan.base.Rp:g}: R/h = "
                    f"{plan.base.R / max(plan.h_values):.0f}…{plan.base.R / min(plan.h_values):.0f} ({plan.name} plan)",
                    model=figures.plan_model_text(plan))
    keep = ("h", "R", "F", "R_c", "R_c_err", "R_c_hyperbola", "R_c_whole", "max_C_a", "max_C_a_r2",
            "max_C_a_lattice", "converged", "lobes", "solve_cpu_s", "C_rim_ratio")
    labels = {c.name: label for c, label in BEYOND_FEM_CHECKS + BEYOND_FEM_FINE_CHECKS}
    checks = [{**{k: r.get(k) for k in keep}, "chain": r["chain"], "check": labels.get(r["chain"], "check")}
              for r in measured.get(("h", "check"), [])]
    return {"exponent": fit, "hyperbola_exponent": field_power_law(rows, "R_c_hyperbola"),
            "whole_triangle_exponent": field_power_law(rows, "R_c_whole"),
            "R": plan.base.R, "Rp": plan.base.Rp, "checks": checks,
            "mesh_limit": mesh_limit(plan, rows, checks),
            "rows": [{k: r.get(k) for k in keep} for r in rows]}


def mesh_limit(plan: Plan, rows: list[dict], checks: list[dict]) -> list[dict]:
    """The bulk element size s → 0 limit of R_c and F on a FEM plan, per h.

    The plan's own rows and those of its checks that differ from the plan's settings in
    ``mesh_size`` alone form a family in s; where it has three sizes, the three finest
    are extrapolated by :func:`lattice.fits.richardson` (R_c∞ at the
    fitted order, and at orders 1 and 2 as the spread)."""
    from dcone_fem.solve import DEFAULT_MESH_SIZE

    if plan.model != "fem":
        return []
    names = {c.name: c for c, _ in BEYOND_FEM_CHECKS + BEYOND_FEM_FINE_CHECKS}
    fam = {}
    s0 = plan.settings.get("mesh_size", DEFAULT_MESH_SIZE)
    for r in rows:
        if r["converged"] and r["lobes"] == 1:
            fam.setdefault(r["h"], {})[s0] = r
    for r in checks:
        c = names.get(r["chain"])
        if c is None or not (r["converged"] and r["lobes"] == 1):
            continue
        own = fem_settings(plan, c.scenes[0])
        if {k: v for k, v in c.settings.items() if k != "mesh_size"} == {k: v for k, v in own.items() if k != "mesh_size"}:
            fam.setdefault(r["h"], {})[c.settings.get("mesh_size", DEFAULT_MESH_SIZE)] = r
    out = []
    for h, by_s in sorted(fam.items()):
        if len(by_s) < 3:
            continue
        sizes = sorted(by_s)[:3]
        res = {"h": h, "R": plan.base.R, "s": sizes}
        for q in ("R_c", "F"):
            y = [by_s[v][q] for v in sizes]
            res[q] = richardson(sizes, y)
        res["R_c_err_finest"] = by_s[sizes[0]]["R_c_err"]
        out.append(res)
    return out


def size_extrapolation(small: dict, large: dict) -> dict:
    """The lattice's R_c at R/h = 1000 … 2000 carried to an infinitely fine lattice.

    ``small`` and ``large`` are :func:`analyse_beyond` outputs on two sheets (radii
    R₁ < R₂, lattice spacing a = 1 on both).  At equal R/h the continuum core is
    R₂/R₁ times larger in lattice units on the larger sheet, so the ratio
    r = R_c / h^{1/3}R^{2/3} of the two sheets differs only by the lattice's
    discreteness.  At each of the larger sheet's R/h inside the smaller one's range,
    the smaller sheet's r is interpolated (linearly in ln R/h, its error too) and r is
    extrapolated to R → ∞ as r∞ − c/R (the leading correction in a/R_c, R_c ∝ R at
    fixed R/h) and as r∞ − c/R² (a correction of second order); the difference is
    stated as the form's systematic error.  With two sheets the form cannot be tested.
    Neighbouring rows share the smaller sheet's points, so the exponent's error, from a
    fit that takes the rows as independent, is a lower bound."""
    R1, R2 = small["R"], large["R"]

    def arrays(b):
        rows = [r for r in b["rows"] if r["converged"] and r["lobes"] == 1 and math.isfinite(r["R_c"])]
        rows.sort(key=lambda r: r["R"] / r["h"])
        x = np.log([r["R"] / r["h"] for r in rows])
        scale = np.array([theory_scale(r["h"], r["R"]) for r in rows])
        return rows, x, np.array([r["R_c"] for r in rows]) / scale, np.array([r["R_c_err"] for r in rows]) / scale
    _, x1, r1, e1 = arrays(small)
    rows2, x2, r2, e2 = arrays(large)
    out = []
    for row, x, r, e in zip(rows2, x2, r2, e2):
        if x1.size < 2 or not (x1[0] - 1e-9 <= x <= x1[-1] + 1e-9):
            continue
        ri, ei = float(np.interp(x, x1, r1)), float(np.interp(x, x1, e1))
        lin = (R2 * r - R1 * ri) / (R2 - R1)
        lin_err = math.hypot(R2 * e, R1 * ei) / (R2 - R1)
        quad = (R2 ** 2 * r - R1 ** 2 * ri) / (R2 ** 2 - R1 ** 2)
        out.append({"h": row["h"], "R_over_h": float(math.exp(x)), "ratio_small": ri, "ratio_large": float(r),
                    "ratio_inf": lin, "ratio_inf_err": lin_err, "ratio_inf_quadratic": quad,
                    "R_c_inf": lin * theory_scale(row["h"], R2)})
    res = {"R_small": R1, "R_large": R2, "rows": out}
    if len(out) >= 3:
        h = np.array([o["h"] for o in out])
        scale = np.array([theory_scale(o["h"], R2) for o in out])
        # the error of R_c∞: the extrapolation's in quadrature with the two forms' difference
        err = np.hypot([o["ratio_inf_err"] for o in out],
                       [o["ratio_inf"] - o["ratio_inf_quadratic"] for o in out]) * scale
        res["exponent"] = power_law(h, [o["R_c_inf"] for o in out], err)
        res["exponent_quadratic"] = power_law(h, [o["ratio_inf_quadratic"] for o in out] * scale, err)
    return res


def fine_checks(store: Store, checks=FEM_FINE_CHECKS, plan: Plan = FEM_FINE) -> list[dict]:
    """The stored mesh checks of a mesh model's ``plan`` (default FEM_FINE's), each beside
    the same scene on the plan's mesh."""
    out = []
    for c, label in checks:
        sc = c.scenes[0]
        k, k_plan = chain_keys(c)[0], scene_key(sc, plan.model, plan.settings)
        if store.has(k) and store.has(k_plan):
            r, rp = measure_scene(store, k), measure_scene(store, k_plan)
            out.append({**r, "check": label, "F_plan": rp["F"], "R_c_plan": rp["R_c"], "R_c_err_plan": rp["R_c_err"]})
    return out


def exponent_shift(checks: list[dict]) -> list[dict]:
    """What the mesh checks (:func:`fine_checks`) at the two ends of the h ladder say of
    the plan's h exponent: at each ε with a check at two thicknesses h₁ < h₂, the
    two-point exponent ln(R_c(h₂)/R_c(h₁))/ln(h₂/h₁) on the plan's mesh and on the check's,
    and their difference (the plan mesh's bias of p, to first order)."""
    out = []
    for eps in sorted({round(c["eps"], 6) for c in checks}):
        at = sorted([c for c in checks if round(c["eps"], 6) == eps and c["R_c"] and c["R_c_plan"]
                     and math.isfinite(c["R_c"]) and math.isfinite(c["R_c_plan"])], key=lambda c: c["h"])
        if len(at) < 2:
            continue
        lo, hi = at[0], at[-1]
        dl = math.log(hi["h"] / lo["h"])
        p_plan = math.log(hi["R_c_plan"] / lo["R_c_plan"]) / dl
        p_check = math.log(hi["R_c"] / lo["R_c"]) / dl
        # each two-point exponent's error from its two R_c's relative errors
        e_plan = math.hypot(lo["R_c_err_plan"] / lo["R_c_plan"], hi["R_c_err_plan"] / hi["R_c_plan"]) / dl
        e_check = math.hypot(lo["R_c_err"] / lo["R_c"], hi["R_c_err"] / hi["R_c"]) / dl
        out.append({"eps": eps, "h": [lo["h"], hi["h"]], "p_plan_two_point": p_plan, "p_plan_err": e_plan,
                    "p_check_two_point": p_check, "p_check_err": e_check, "shift": p_check - p_plan})
    return out
