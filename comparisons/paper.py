"""Core-size scaling, the force equation and the minor radius on parameter sweeps: the report.

``python -m comparisons.paper [--quick] [--out DIR] [--scheduler ADDR] [--workers N]``

runs the sweeps (:mod:`comparisons.sweep`; stored in ``OUT/store``, so a rerun only
analyses) and writes into ``OUT`` (default ``paper_out`` or ``paper_quick``):

- ``rc_vs_h.png``, ``rc_vs_R.png``, ``rc_vs_Rp.png``: R_c on log–log axes with power-law
  fits, at ε = 0.10 and 0.15; error bars from hysteresis (each value reached going up
  and coming down the chain, the bar is half the difference) combined in quadrature with
  the hyperbola fit's error;
- ``force_R.png``, ``force_h.png``, ``force_Rp.png``: F·R vs ln R, F/h² vs ln h, F vs ln Rp
  at ε = 0.10, 0.15, 0.20, 0.25 with their line fits;
- ``minor_radius.png``: the section through the tip along the buckle, scaled by R_c, for
  four thicknesses (ε = 0.15);
- ``curvature_reach.png``: max |C|·a against R/h (how far the lattice is a continuum);
- ``force_table.md``, ``force_table.csv`` (:mod:`comparisons.force_equation`),
  ``rc_points.csv``, ``exponents.json``, ``timing.json``, ``report.md``.

Plans.  Full: the canonical sheet (Rp = 60, R = 38, h = 0.102); h from 0.07 to 0.15 in
steps of ≈ 6 % at R = 38, R from 26 to 46 in steps of 2 at h = 0.102, Rp = 56, 60, 66, 72 (at Rp = 50 the rim,
5.3a from the edge, held three-lobe states at every ε)
at (h, R) = (0.102, 38).  Quick: a sheet of half the size (Rp = 30, R = 19, h = 0.155), h from 0.10 to
0.18 (≈ 7 % steps; at h = 0.22, R/h = 86, the down step from the turning point took
300 Newton iterations: the d-cone there is close to its buckling threshold), R from
11 to 21 in steps of 1, Rp = 30, 34, 38, 44 (at Rp = 26 the rim 3.5a from the edge gave
three-lobe states).  Chains along h and R run at every ε, up and back down at ε = 0.10 and 0.15
(hysteresis); the Rp chains load each sheet through the four ε.  Parameter steps are
small because a step in h or R at full load is one Newton solve from the neighbouring
equilibrium (:func:`comparisons.sweep._solve_continued` splits a failed step).
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lattice.cli import (EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, add_output_arguments, run_main,
                         setup_logging)
from lattice.scene import Scene

from .core_size import CoreSizeError, core_size, theory_scale
from .curvature import triangle_curvature
from .profiles import lifted_centre, wrap
from . import fits
from .force_equation import ForceSweep, analyse, table_csv, table_markdown, table_rows
from .minor_radius import minor_radius, plot_sections
from .plots import _plt
from .sweep import Chain, Store, chain_keys, continuation_chain, run_sweep, scene_key

log = logging.getLogger(__name__)

__all__ = ["Plan", "FULL", "QUICK", "BEYOND", "FEM_FINE", "mesh_change", "plan_chains", "beyond_chains", "measure_chains", "analyse_plan", "main"]

EPS_FORCE = (0.10, 0.15, 0.20, 0.25)
EPS_HYSTERESIS = (0.10, 0.15)


def _geom(lo, hi, ratio):
    n = max(2, int(math.ceil(math.log(hi / lo) / math.log(ratio))) + 1)
    return tuple(float(v) for v in np.round(np.geomspace(lo, hi, n), 5))


@dataclass(frozen=True)
class Plan:
    """What to sweep: the base scene, the values of h, R and Rp, and the ε's."""

    name: str
    base: Scene
    h_values: tuple
    R_values: tuple
    Rp_values: tuple
    eps_force: tuple = EPS_FORCE
    eps_hysteresis: tuple = EPS_HYSTERESIS
    settings: dict = field(default_factory=dict)
    #: "lattice": continuation chains along each parameter; "fem": every scene solved
    #: afresh (one chain per scene: the FEM does not continue from a stored state)
    model: str = "lattice"
    #: FEM only: the tip element size is min(s/4, tip_per_h · h) (None: s/4 always).
    #: Measured at R/h = 2000 (h = 0.019, R = 38): F = 1.646, 1.478, 1.509 e-4 at tip
    #: sizes 0.35, 0.1, 0.05; on the canonical h = 0.102, 0.35 and 0.1 agree to 0.05 %
    tip_per_h: float | None = None


FULL = Plan("full", Scene(Rp=60.0, R=38.0, J=0.0013, eps=0.15),
            h_values=_geom(0.07, 0.15, 1.065), R_values=tuple(float(r) for r in range(26, 47, 2)),
            Rp_values=(56.0, 60.0, 66.0, 72.0))
QUICK = Plan("quick", Scene(Rp=30.0, R=19.0, J=0.003, eps=0.15),
             h_values=_geom(0.10, 0.18, 1.07), R_values=tuple(float(r) for r in range(11, 22)),
             Rp_values=(30.0, 34.0, 38.0, 44.0))


def fem_settings(plan: Plan, sc: Scene) -> dict:
    """The FEM solve settings of one scene of ``plan`` (its tip size, see :class:`Plan`)."""
    st = dict(plan.settings)
    if plan.tip_per_h is not None:
        from dcone_fem.solve import DEFAULT_MESH_SIZE
        s = float(st.get("mesh_size", DEFAULT_MESH_SIZE))
        st["tip_size"] = round(min(0.25 * s, plan.tip_per_h * sc.h), 5)
    return st


def _fem_group(plan: Plan, scenes, name: str) -> tuple:
    return tuple(Chain(f"{name}-{i}", (sc,), model="fem", settings=fem_settings(plan, sc))
                 for i, sc in enumerate(scenes))


#: the FEM on the canonical sheet, at the ε where FvK's small slopes still hold (its tip
#: force is 3 % above the lattice's at ε = 0.10 and 8.5 % at 0.15, and the slopes pass 0.3
#: in the core; at 0.20 and beyond they reach 1, see the stability map)
FEM_FULL = Plan("fem", FULL.base, h_values=FULL.h_values, R_values=FULL.R_values,
                Rp_values=FULL.Rp_values, eps_force=(0.10, 0.15), model="fem")
FEM_QUICK = Plan("fem-quick", FULL.base, h_values=FULL.h_values[::3], R_values=FULL.R_values[::2],
                 Rp_values=FULL.Rp_values, eps_force=(0.10, 0.15), model="fem")


#: the FEM canonical plan on the refined mesh of the FEM beyond (bulk s = 0.7, rim
#: elements 0.25, the tip s/4): on the default mesh R_c is 2.56 and 1.99 on the plan's
#: thickest and thinnest sheets, on this one 2.31 and 1.69, so the default mesh's h
#: exponents are biased low.  About 260 s of solver CPU a scene (the default: 10 s)
FEM_FINE = Plan("fem-fine", FULL.base, h_values=FULL.h_values, R_values=FULL.R_values,
                Rp_values=FULL.Rp_values, eps_force=(0.10, 0.15), model="fem",
                settings={"mesh_size": 0.7, "rim_size": 0.25})


#: its mesh check: the plan's thinnest sheet at ε = 0.15 (R/h = 543, the finest core)
#: with the bulk refined once more
FEM_FINE_CHECKS = ((Chain("fem-fine05-check-h0.07", (FULL.base.replace(h=0.07),), model="fem",
                          settings={"mesh_size": 0.5, "rim_size": 0.25}), "s = 0.5, rim elements 0.25"),)


def plan_chains(plan: Plan) -> dict:
    """The chains of a plan: {"h": {eps: chains}, "R": {eps: chains}, "Rp": {Rp: chains}}.

    For the lattice each entry is one continuation :class:`Chain`; for the FEM it is a
    tuple of one-scene chains over the same values (no continuation, no hysteresis)."""
    out = {"h": {}, "R": {}, "Rp": {}}
    if plan.model == "fem":
        for eps in plan.eps_force:
            base = plan.base.replace(eps=eps)
            for group, vals in (("h", plan.h_values), ("R", plan.R_values)):
                out[group][eps] = _fem_group(plan, [base.replace(**{group: v}) for v in vals],
                                             f"{plan.name}-{group}-eps{eps:.2f}")
        for Rp in plan.Rp_values:
            out["Rp"][Rp] = _fem_group(plan, [plan.base.replace(Rp=Rp, eps=e) for e in plan.eps_force],
                                       f"{plan.name}-Rp{Rp:g}")
        return out
    for eps in plan.eps_force:
        hyst = eps in plan.eps_hysteresis
        base = plan.base.replace(eps=eps)
        out["h"][eps] = continuation_chain(base, "h", plan.h_values, name=f"{plan.name}-h-eps{eps:.2f}",
                                           hysteresis=hyst, settings=plan.settings)
        out["R"][eps] = continuation_chain(base, "R", plan.R_values, name=f"{plan.name}-R-eps{eps:.2f}",
                                           hysteresis=hyst, settings=plan.settings)
    for Rp in plan.Rp_values:
        sc = plan.base.replace(Rp=Rp)
        out["Rp"][Rp] = continuation_chain(sc, "eps", plan.eps_force, name=f"{plan.name}-Rp{Rp:g}",
                                           hysteresis=False, settings=plan.settings)
    return out


def _chain_list(entry) -> list[Chain]:
    return list(entry) if isinstance(entry, (list, tuple)) else [entry]


def all_chains(chains: dict) -> list[Chain]:
    return [c for group in chains.values() for e in group.values() for c in _chain_list(e)]


# ----------------------------------------------------------------- measurements
def measure_scene(store: Store, key: str) -> dict:
    """F, R_c (±), max |C|·a of one stored equilibrium."""
    rec = store.load(key)
    sc = rec.scene
    row = {"key": key, "h": sc.h, "R": sc.R, "Rp": sc.Rp, "eps": sc.eps, "F": rec.tip_force,
           "converged": rec.converged, "lobes": rec.lobes,
           "max_C_a_lattice": rec.meta.get("max_curvature_a", math.nan),
           "solve_wall_s": rec.meta.get("solve_wall_s", math.nan),
           "solve_cpu_s": rec.meta.get("solve_cpu_s", math.nan),
           "R_c": math.nan, "R_c_err": math.nan, "R_c_hyperbola": math.nan, "R_c_whole": math.nan}
    if not rec.converged or rec.lobes != 1:
        return row
    surf = rec.surface()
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


def _unique_keys(chains) -> set:
    return {k for c in chains for k in chain_keys(c)}


def stored_cost(chains, store: Store) -> dict:
    """What the stored equilibria of ``chains`` cost to compute, read from their files
    (so it adds up every session that computed them): the scenes, their solver CPU
    and wall time, and the longest chain's CPU (a sequential chain bounds the wall
    time however many workers run: on n workers the sweep takes at least
    max(longest chain, total / n))."""
    seen, cpu, wall, longest = set(), 0.0, 0.0, 0.0
    for c in chains:
        c_cpu = 0.0
        for k in chain_keys(c):
            if not store.has(k):
                break
            m = store.meta(k)
            c_cpu += m.get("solve_cpu_s", 0.0)
            if k not in seen:
                seen.add(k)
                cpu += m.get("solve_cpu_s", 0.0)
                wall += m.get("solve_wall_s", 0.0)
        longest = max(longest, c_cpu)
    return {"scenes": len(seen), "solver_cpu_s": round(cpu, 1), "solver_wall_s": round(wall, 1),
            "longest_chain_cpu_s": round(longest, 1)}


def measure_chains(chains: dict, store: Store) -> dict:
    """Per chain, the measured rows in chain order with the direction of travel."""
    out = {}
    for group, d in chains.items():
        for label, entry in d.items():
            cl = _chain_list(entry)
            keys = [k for c in cl for k in chain_keys(c)]
            scenes = [sc for c in cl for sc in c.scenes]
            names = [c.name for c in cl for _ in c.scenes]
            rows = []
            for i, k in enumerate(keys):
                if not store.has(k):
                    continue
                row = measure_scene(store, k)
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


def field_power_law(rows, field_: str) -> dict:
    """:func:`power_law` of one measured field over the parameter values of ``rows``
    (:func:`combine`; points without a spread are fitted unweighted)."""
    x, y, _, _, tot = combine(rows, field_)
    return power_law(x, y, tot)


def power_law(x, y, yerr) -> dict:
    """y = A x^k by a weighted line fit of ln y on ln x (errors σ_y/y; unweighted if any
    is not positive), over the points with x > 0 and a finite y > 0
    (:func:`comparisons.fits.power_law`): the record ``exponents.json`` and the report
    keep, ``exponent``, ``exponent_err``, ``prefactor``, ``chi2_red`` and ``n`` (only
    ``n`` and NaNs with fewer than 3 points)."""
    f = fits.power_law(x, y, yerr, negative="drop")
    if f.line is None:
        return {"exponent": math.nan, "exponent_err": math.nan, "prefactor": math.nan, "n": f.n}
    return {"exponent": f.exponent, "exponent_err": f.exponent_err,
            "prefactor": f.prefactor, "chi2_red": f.chi2_red, "n": f.n}


# ----------------------------------------------------------------- figures
def _model_text(model: str = "lattice", settings: dict | None = None) -> str:
    """The model of a plan as its figures name it, with the FEM's mesh."""
    from .plots import model_label
    if model != "fem":
        return model_label(model)
    st = settings or {}
    try:
        from dcone_fem.solve import DEFAULT_MESH_SIZE
    except Exception:  # noqa: BLE001 - the FEM package is optional for drawing
        DEFAULT_MESH_SIZE = math.nan
    mesh = f"mesh s = {st.get('mesh_size', DEFAULT_MESH_SIZE):g}"
    if "rim_size" in st:
        mesh += f", rim elements {st['rim_size']:g}"
    return f"{model_label(model)}, {mesh}"


def _plan_model_text(plan: Plan) -> str:
    return _model_text(plan.model, plan.settings)


def _plan_title(plan: Plan, what: str) -> str:
    """A plan figure's title: the model, what is drawn and the sheet swept."""
    b = plan.base
    parts = [f"{n} = {min(v):{f}}–{max(v):{f}}" for n, v, f in (("h", plan.h_values, ".3g"), ("R", plan.R_values, "g"),
                                                              ("Rp", plan.Rp_values, "g")) if v]
    eps = ", ".join(f"{e:g}" for e in sorted(set(plan.eps_force) | set(plan.eps_hysteresis)))
    return (f"{_plan_model_text(plan)}: {what}\n{plan.name} plan about Rp = {b.Rp:g}, R = {b.R:g}, "
            f"h = {b.h:.3g}: " + ", ".join(parts) + f"; ε = {eps}")


def _rc_plot(series, xlabel, theory_k, out, title, model: str | None = None):
    """R_c against one parameter on log–log axes, a power-law fit per ε and the Cerda et
    al. slope; ``model`` is named in the title, the axes carry several labelled ticks
    (:func:`comparisons.plots.log_ticks`) however narrow the range."""
    from .plots import LENGTH_UNIT, log_ticks
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.8), layout="constrained")
    xs, ys = [], []
    for lab, (x, y, e, fit) in series.items():
        pts = ax.errorbar(x, y, yerr=e, fmt="o", ms=4, capsize=2,
                          label=f"{lab}: exponent {fit['exponent']:.3f} ± {fit['exponent_err']:.3f}")
        xs.append(np.asarray(x, float))
        ys.append(np.asarray(y, float) - np.nan_to_num(np.asarray(e, float)))
        ys.append(np.asarray(y, float) + np.nan_to_num(np.asarray(e, float)))
        if math.isfinite(fit["exponent"]):
            xx = np.geomspace(min(x), max(x), 50)
            ax.plot(xx, fit["prefactor"] * xx ** fit["exponent"], "-", color=pts[0].get_color(), lw=1)
    if series and len(next(iter(series.values()))[0]):
        x0, y0 = next(iter(series.values()))[:2]
        xx = np.geomspace(min(x0), max(x0), 50)
        ax.plot(xx, np.median(y0) * (xx / np.median(x0)) ** theory_k, "k--", lw=1,
                label=f"theory: slope {theory_k:.3g} (Cerda et al.)")
    if any(np.sum(np.asarray(v[1]) > 0) for v in series.values()):
        ax.set_xscale("log")
        ax.set_yscale("log")
        x = np.concatenate(xs)
        x = x[np.isfinite(x) & (x > 0)]
        y = np.concatenate(ys)
        y = y[np.isfinite(y) & (y > 0)]
        if x.size:
            lo, hi = x.min() / 1.04, x.max() * 1.04
            ax.set_xlim(lo, hi)
            log_ticks(ax.xaxis, lo, hi)
        if y.size:
            lo, hi = y.min() / 1.05, y.max() * 1.05
            ax.set_ylim(lo, hi)
            log_ticks(ax.yaxis, lo, hi)
    else:
        ax.text(0.5, 0.5, "no stored single-lobe equilibria", ha="center", transform=ax.transAxes)
    ax.set_xlabel(f"{xlabel} [{LENGTH_UNIT}]")
    ax.set_ylabel(f"core radius R_c [{LENGTH_UNIT}]")
    ax.set_title((f"{model}: " if model else "") + title, fontsize=9, wrap=True)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.savefig(out, dpi=130, bbox_inches="tight")
    plt.close(fig)


#: the force figures' axes: (x label, y label with units, the held values' names)
FORCE_AXES = {"R": ("ln(R/a)", "F·R  [k·a²]", (("h", "h1"), ("Rp", "P1"))),
              "h": ("ln(h/a)", "F/h²  [k·a / a² = k/a]", (("R", "R2"), ("Rp", "P2"))),
              "Rp": ("ln(Rp/a)", "F  [k·a]", (("h", "h3"), ("R", "R3")))}
FORCE_Y = {"R": "F·R", "h": "F/h²", "Rp": "F"}
#: the force equation's line for each sweep (:mod:`comparisons.force_equation`)
FORCE_LAW = {"R": "F·R = α ln R + β, α = −G h² q", "h": "F/h² = α ln h + β, α = −G p/R",
             "Rp": "F = α ln Rp + β, α = G h² (1 − λ)/R"}


def _force_plot(analyses, kind, xlabel, ylabel, out, model: str | None = None, plan_name: str = ""):
    """One sweep of the force equation (``kind`` = "R", "h" or "Rp") at each ε: the
    measured points and the line the force equation predicts, fitted by least squares
    (:func:`comparisons.force_equation.analyse`, the report's force table), with the
    model, the held scene values and the units."""
    plt = _plt()
    xl, yl, held = FORCE_AXES.get(kind, (xlabel, ylabel, ()))
    fig, ax = plt.subplots(figsize=(8, 4.8), layout="constrained")
    for a in analyses:
        f = a["fits"][kind]
        pts = ax.errorbar(f["x"], f["y"], yerr=f["y_err"], fmt="o", ms=4, capsize=2,
                          label=f"ε = {a['eps']:.2f}: slope {f['slope']:.3g} ± {f['slope_err']:.2g}, "
                                f"intercept {f['intercept']:.4g}")
        xx = np.linspace(f["x"].min(), f["x"].max(), 20)
        ax.plot(xx, f["slope"] * xx + f["intercept"], "-", color=pts[0].get_color(), lw=1)
    var = {"R": "R", "h": "h", "Rp": "Rp"}.get(kind, kind)
    ax.plot([], [], "k-", lw=1, label=f"lines: the force equation {FORCE_LAW.get(kind, '')}\n"
                                      "(least-squares fit, the report's force table)")
    fixed = ""
    if analyses and held:
        fx = analyses[0].get("fixed", {})
        fixed = ", ".join(f"{n} = {fx[k]:.4g}" for n, k in held if k in fx)
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    head = f"{model}: " if model else ""
    ax.set_title(f"{head}{FORCE_Y.get(kind, ylabel)} against ln {var}" + (f" at {fixed}" if fixed else "")
                 + (f" ({plan_name} plan)" if plan_name else ""), fontsize=9)
    if not analyses:
        ax.text(0.5, 0.5, "no force-equation fit (too few stored scenes)", ha="center", transform=ax.transAxes)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.savefig(out, dpi=130, bbox_inches="tight")
    plt.close(fig)


def _reach_plot(rows, out, title: str | None = None):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    for key, lab, mk in (("max_C_a", "max |C|·a, all triangles", "o"),
                         ("max_C_a_r2", "max |C|·a, r ≥ 2a", "s")):
        x = np.array([r["R"] / r["h"] for r in rows if math.isfinite(r.get(key, math.nan))])
        y = np.array([r[key] for r in rows if math.isfinite(r.get(key, math.nan))])
        ax.plot(x, y, mk, ms=3, label=lab, alpha=0.7)
    ax.axhline(0.5, color="k", ls="--", lw=1, label="|C|·a = 0.5")
    if rows:
        ax.set_xscale("log")
        from .plots import log_ticks
        x = np.array([r["R"] / r["h"] for r in rows])
        if x.size:
            log_ticks(ax.xaxis, x.min() / 1.05, x.max() * 1.05)
            ax.set_xlim(x.min() / 1.05, x.max() * 1.05)
    ax.set_xlabel("R/h (dimensionless)")
    ax.set_ylabel("max |C|·a (dimensionless)")
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.savefig(out, dpi=130, bbox_inches="tight")
    plt.close(fig)


def _rim_plot(rows, out, title: str | None = None):
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    for eps in sorted({r["eps"] for r in rows}):
        rs = [r for r in rows if r["eps"] == eps and math.isfinite(r.get("C_rim_ratio", math.nan))]
        ax.errorbar([r["h"] / r["R"] for r in rs], [r["C_rim_ratio"] for r in rs],
                    yerr=[0.5 * r["C_rim_ratio_spread"] for r in rs], fmt="o", ms=3, capsize=1,
                    label=f"ε={eps:.2f}")
    ax.axhline(1.0, color="k", ls=":", lw=1, label="circular cone")
    ax.axhline(0.0, color="k", ls="--", lw=1, label="mean curvature cancelled")
    xs = [r["h"] / r["R"] for r in rows if math.isfinite(r.get("C_rim_ratio", math.nan))]
    if xs:
        from .plots import log_ticks
        ax.set_xscale("log")
        ax.set_xlim(min(xs) / 1.05, max(xs) * 1.05)
        log_ticks(ax.xaxis, min(xs) / 1.05, max(xs) * 1.05)
    ax.set_xlabel("h/R (dimensionless)")
    ax.set_ylabel("C on the rim (contact arc) / C of the cone")
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0)
    fig.savefig(out, dpi=130, bbox_inches="tight")
    plt.close(fig)


def _rim_table(rows) -> dict:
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


def _points_rows(plan: Plan, path) -> dict:
    """The measured rows of a written report, read back from its ``rc_points.csv``, in the
    layout of :func:`measure_chains` (``{(group, label): [row, …]}``), the chain of each
    row found among ``plan``'s chains by name."""
    import csv
    where = {}
    for group, d in plan_chains(plan).items():
        for label, entry in d.items():
            for c in _chain_list(entry):
                where[c.name] = (group, label)
    ints, bools = {"index", "lobes"}, {"converged"}
    out = {k: [] for k in set(where.values())}
    with open(path, newline="") as f:
        for rec in csv.DictReader(f):
            if rec["chain"] not in where:
                continue
            row = {}
            for k, v in rec.items():
                if k in bools:
                    row[k] = v == "True"
                elif k in ints:
                    row[k] = int(v)
                elif k in ("chain", "branch", "key"):
                    row[k] = v
                else:
                    row[k] = float(v) if v not in ("", "None") else math.nan
            group, label = where[rec["chain"]]
            row["value"] = {"h": row["h"], "R": row["R"], "Rp": row["eps"]}[group]
            out[(group, label)].append(row)
    return out


def replot(plan: Plan, out) -> dict:
    """Redraw a written report's R_c, force, curvature-reach and rim-curvature figures from
    its ``rc_points.csv`` (no store, nothing solved): the same series and fits as
    :func:`analyse_plan`.  Returns the refitted exponents and force-fit slopes, to be
    checked against the report's ``exponents.json`` and force table."""
    out = Path(out)
    rows = _points_rows(plan, out / "rc_points.csv")
    model = _plan_model_text(plan)
    exps = {}
    for group, xlabel, k, fixed in (("h", "h", 1 / 3, f"R = {plan.base.R:g}"),
                                    ("R", "R", 2 / 3, f"h = {plan.base.h:.4g}")):
        series = {}
        for eps in plan.eps_hysteresis:
            x, y, _, _, tot = combine(rows.get((group, eps), []), "R_c", "R_c_err")
            fit = power_law(x, y, tot)
            series[f"ε={eps:.2f}"] = (x, y, tot, fit)
            exps[f"R_c~{group}^k, eps={eps:.2f}"] = fit
        _rc_plot(series, xlabel, k, out / f"rc_vs_{group}.png",
                 f"R_c vs {group} at {fixed}, Rp = {plan.base.Rp:g} ({plan.name} plan)", model=model)
    series = rp_series(plan, rows)
    for name, (x, y, e, fit) in series.items():
        exps[f"R_c~Rp^k, eps={name[2:]}"] = fit
    _rc_plot(series, "Rp", 0.0, out / "rc_vs_Rp.png",
             f"R_c vs Rp at h = {plan.base.h:.4g}, R = {plan.base.R:g} ({plan.name} plan)", model=model)
    analyses = force_analyses(plan, rows)
    for kind, xl, yl in (("R", "ln R", "F·R"), ("h", "ln h", "F/h²"), ("Rp", "ln Rp", "F")):
        _force_plot(analyses, kind, xl, yl, out / f"force_{kind}.png", model=model, plan_name=plan.name)
    flat = [r for rs in rows.values() for r in rs]
    _reach_plot(flat, out / "curvature_reach.png", _plan_title(plan, "largest curvature × lattice spacing"))
    _rim_plot(flat, out / "rim_curvature.png", _plan_title(plan, "mean curvature on the rim's contact arc"))
    return {"exponents": exps,
            "force_slopes": {f"{a['eps']:.2f}": {k: a["fits"][k]["slope"] for k in ("R", "h", "Rp")}
                             for a in analyses}}


def _beyond_table(text: str, plan: Plan, title: str) -> tuple[list[dict], dict]:
    """A :func:`_beyond_section` read back: the plan's own rows (mesh checks left out, as
    :func:`analyse_beyond` fits them) in :func:`measure_chains`' layout, each row's
    printed R_c and ± strings kept, and the printed p and its error."""
    import re
    head = f"## {title}: R = {plan.base.R:g}, Rp = {plan.base.Rp:g}, ε = 0.15"
    lines = text.splitlines()
    if lines.count(head) != 1:
        raise ValueError(f"{plan.name}: {lines.count(head)} sections {head!r} in the report")
    sec = lines[lines.index(head) + 1:]
    sec = sec[:next((i for i, ln in enumerate(sec) if ln.startswith("## ")), len(sec))]
    m = [re.fullmatch(r"R_c ∼ h\^p: p = (-?\d+\.\d+) ± (\d+\.\d+) \(asymptotes\), .*", ln) for ln in sec]
    m = [v for v in m if v]
    if len(m) != 1:
        raise ValueError(f"{plan.name}: {len(m)} lines 'R_c ∼ h^p: p = …' in its section")
    cols = ["h", "R/h", "F", "R_c", "±", "R_c (hyperbola)", "R_c / h^{1/3}R^{2/3}", "rim C / cone C",
            "max|C|·a", "converged", "lobes"]
    start = next((i for i, ln in enumerate(sec) if ln.startswith("| h | R/h | F | R_c | ± |")), None)
    if start is None:
        raise ValueError(f"{plan.name}: no table in its section")
    by_h = {f"{v:.4g}": v for v in plan.h_values}
    num = (lambda s: math.nan if s == "–" else float(s))
    rows = []
    for ln in sec[start + 2:]:
        if not ln.startswith("|"):
            break
        # (the header's "max|C|·a" holds a bar, a row's cells do not)
        c = [s.strip() for s in ln.strip()[1:-1].split("|")]
        if len(c) != len(cols):
            raise ValueError(f"{plan.name}: a row of {len(c)} cells, not {len(cols)}: {ln!r}")
        if "(check:" in c[0]:
            continue
        if c[0] not in by_h:
            raise ValueError(f"{plan.name}: h = {c[0]} is not one of the plan's {sorted(by_h)}")
        if any(r["h"] == by_h[c[0]] for r in rows):
            raise ValueError(f"{plan.name}: h = {c[0]} twice (its chain reaches each h once)")
        h, R = by_h[c[0]], plan.base.R
        r = {"value": h, "h": h, "R": R, "F": float(c[2]), "R_c": num(c[3]), "R_c_err": num(c[4]),
             "converged": {"True": True, "False": False}[c[9]], "lobes": int(c[10]), "_printed": (c[3], c[4])}
        # the other columns are the same numbers: a shifted column or a wrong plan shows here
        if f"{R / h:.0f}" != c[1]:
            raise ValueError(f"{plan.name}: R/h printed {c[1]}, the plan's R/h at h = {c[0]} is {R / h:.0f}")
        if math.isfinite(r["R_c"]) and abs(r["R_c"] / theory_scale(h, R) - num(c[6])) > 1e-3:
            raise ValueError(f"{plan.name}: at h = {c[0]} R_c = {c[3]} is not the ratio column's {c[6]}")
        rows.append(r)
    if not rows:
        raise ValueError(f"{plan.name}: no rows of the plan in its table")
    return rows, {"exponent": m[0].group(1), "exponent_err": m[0].group(2)}


def _rounding_shift(rows: list[dict], fit: dict) -> dict:
    """How far the fit's exponent and its error can move when each printed R_c and ± moves
    by half its last digit (linear worst case, derivatives by finite differences)."""
    out = {"exponent": 0.0, "exponent_err": 0.0}
    for i, r in enumerate(rows):
        for k, s in zip(("R_c", "R_c_err"), r["_printed"]):
            if not math.isfinite(r[k]):
                continue
            half = 0.5 * 10.0 ** -(len(s.split(".")[1]) if "." in s else 0)
            d = 1e-4 * half
            moved = [dict(q, **({k: q[k] + d} if j == i else {})) for j, q in enumerate(rows)]
            x, y, _, _, tot = combine(moved, "R_c", "R_c_err")
            f = power_law(x, y, tot)
            for q in out:
                out[q] += abs(f[q] - fit[q]) / d * half
    return out


def replot_beyond(report_md, out_dir, strict: bool = True) -> dict:
    """Redraw the past-the-literature R_c figures (``rc_vs_h_beyond*.png``) from the tables
    of a written ``report.md`` (no store, nothing solved): the series and fit of
    :func:`analyse_beyond`, from the printed h, R_c and ± (one branch per h, so the ± is
    :func:`combine`'s total error), into ``out_dir`` and ``out_dir / "fem"``.

    Every section's refitted p and its error are checked against the printed ones before
    any figure is drawn.  The tables give R_c and ± to three decimals, which can move the
    fit by more than the last printed digit: with ``strict`` a refit that does not print
    as the report's raises; without, it is accepted if within half the last digit plus
    the shift the table's rounding allows (:func:`_rounding_shift`), and raises beyond.
    Returns per plan its figure, the printed and refitted exponents and that shift."""
    report_md, out_dir = Path(report_md), Path(out_dir)
    text = report_md.read_text()
    # the plans' report sections (write_report's titles, each followed by ": R = …, Rp = …,
    # ε = 0.15") and the folder of each one's figure (_main: out, or out / "fem")
    sections = ((BEYOND, "Past the literature, lattice", ""),
                (BEYOND_LARGE, "Past the literature, lattice on the larger sheet", ""),
                (BEYOND_FEM, "Past the literature, FEM", "fem"),
                (BEYOND_FEM_FINE, "Past the literature, FEM on refined meshes (bulk s = 0.7, rim elements 0.25)",
                 "fem"))
    done = {}
    for plan, title, sub in sections:
        rows, printed = _beyond_table(text, plan, title)
        x, y, _, _, tot = combine(rows, "R_c", "R_c_err")
        fit = power_law(x, y, tot)
        shift = _rounding_shift(rows, fit)
        for q in ("exponent", "exponent_err"):
            s = printed[q]
            nd = len(s.split(".")[1])
            if f"{fit[q]:.{nd}f}" == s:
                continue
            lim = 0.5 * 10.0 ** -nd + shift[q]
            msg = (f"{plan.name}: refitted {q} {fit[q]:.{nd + 2}f} prints as {fit[q]:.{nd}f}, the report "
                   f"says {s} (the table's rounding allows ± {shift[q]:.{nd + 1}f})")
            if strict or abs(fit[q] - float(s)) > lim:
                raise ValueError(msg)
            log.warning("%s: accepted", msg)
        done[plan.name] = {"path": out_dir / sub / f"rc_vs_h_{plan.name}.png", "plan": plan,
                           "series": {"ε=0.15": (x, y, tot, fit)}, "printed": printed, "fit": fit,
                           "rounding_shift": shift,
                           "exact": all(f"{fit[q]:.{len(printed[q].split('.')[1])}f}" == printed[q]
                                        for q in printed)}
    for d in done.values():
        plan = d.pop("plan")
        d["path"].parent.mkdir(parents=True, exist_ok=True)
        # the title and model text of analyse_beyond's figure
        _rc_plot(d.pop("series"), "h", 1 / 3, d["path"],
                 f"R_c vs h at R = {plan.base.R:g}, Rp = {plan.base.Rp:g}: R/h = "
                 f"{plan.base.R / max(plan.h_values):.0f}…{plan.base.R / min(plan.h_values):.0f} ({plan.name} plan)",
                 model=_plan_model_text(plan))
        d["path"] = str(d["path"])
    return done


# ----------------------------------------------------------------- analysis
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
    """The force equation at each ε of the plan (:func:`comparisons.force_equation.analyse`)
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


def analyse_plan(plan: Plan, chains: dict, store: Store, out: Path) -> dict:
    """Measure every stored equilibrium and write the figures and tables."""
    rows = measure_chains(chains, store)
    flat = [r for rs in rows.values() for r in rs]
    # the measured rows ride along for comparisons between plans (mesh_change)
    report = {"plan": plan.name, "base": plan.base.to_dict(), "measured": rows}
    # ---- R_c scaling
    exps = {}
    for group, xlabel, k, fixed in (("h", "h", 1 / 3, f"R = {plan.base.R:g}"),
                                    ("R", "R", 2 / 3, f"h = {plan.base.h:.4g}")):
        series = {}
        for eps in plan.eps_hysteresis:
            x, y, hy, fe, tot = combine(rows[(group, eps)], "R_c", "R_c_err")
            fit = power_law(x, y, tot)
            series[f"ε={eps:.2f}"] = (x, y, tot, fit)
            exps[f"R_c~{group}^k, eps={eps:.2f}"] = {**fit, "theory": k, "values": x.tolist(),
                                                    "R_c": y.tolist(), "hysteresis": hy.tolist(),
                                                    "fit_err": fe.tolist(),
                                                    "hyperbola_fit": field_power_law(rows[(group, eps)], "R_c_hyperbola"),
                                                    "whole_triangle_fit": field_power_law(rows[(group, eps)], "R_c_whole")}
        _rc_plot(series, xlabel, k, out / f"rc_vs_{group}.png",
                 f"R_c vs {group} at {fixed}, Rp = {plan.base.Rp:g} ({plan.name} plan)",
                 model=_plan_model_text(plan))
    series = rp_series(plan, rows)
    for name, (x, y, e, fit) in series.items():
        exps[f"R_c~Rp^k, eps={name[2:]}"] = {**fit, "theory": 0.0, "values": x.tolist(), "R_c": y.tolist()}
    _rc_plot(series, "Rp", 0.0, out / "rc_vs_Rp.png",
             f"R_c vs Rp at h = {plan.base.h:.4g}, R = {plan.base.R:g} ({plan.name} plan)",
             model=_plan_model_text(plan))
    report["exponents"] = exps
    # ---- force equation
    analyses = force_analyses(plan, rows)
    trows = table_rows(analyses)
    (out / "force_table.md").write_text(table_markdown(trows))
    (out / "force_table.csv").write_text(table_csv(trows))
    for kind, xl, yl in (("R", "ln R", "F·R"), ("h", "ln h", "F/h²"), ("Rp", "ln Rp", "F")):
        _force_plot(analyses, kind, xl, yl, out / f"force_{kind}.png", model=_plan_model_text(plan),
                    plan_name=plan.name)
    report["force_table"] = trows
    report["force_f_estimates"] = {a["eps"]: a["f_estimates_lambda0"] for a in analyses}
    # ---- minor radius: four thicknesses, eps = 0.15, up branch
    up = [r for r in rows[("h", 0.15)] if r["branch"] == "up" and math.isfinite(r["R_c"])] \
        if ("h", 0.15) in rows else []
    if len(up) >= 4:
        pick = [up[i] for i in np.unique(np.linspace(0, len(up) - 1, 4).round().astype(int))]
        items = [(f"h={r['h']:.3g}", store.load(r["key"]).surface(), r["R_c"]) for r in pick]
        try:
            plot_sections(items, out / "minor_radius.png")
            report["minor_radius"] = [{"h": r["h"], "R_c": r["R_c"],
                                       **{k: v for k, v in minor_radius(s, rc).items() if k not in ("s", "z")}}
                                      for r, (_, s, rc) in zip(pick, items)]
        except ValueError as e:
            log.warning("minor radius: %s", e)
    # ---- lattice reach, and the mean curvature on the rim against h/R
    _reach_plot(flat, out / "curvature_reach.png", _plan_title(plan, "largest curvature × lattice spacing"))
    _rim_plot(flat, out / "rim_curvature.png", _plan_title(plan, "mean curvature on the rim's contact arc"))
    report["rim_curvature"] = _rim_table(flat)
    cols = ["chain", "index", "branch", "h", "R", "Rp", "eps", "F", "R_c", "R_c_err", "R_c_hyperbola", "R_c_whole",
            "C_rim_ratio", "C_rim_ratio_spread", "max_C_a", "max_C_a_r2", "max_C_a_lattice", "lobes", "converged", "solve_wall_s",
            "solve_cpu_s", "key"]
    lines = [",".join(cols)] + [",".join(str(r.get(c, "")) for c in cols) for r in flat]
    (out / "rc_points.csv").write_text("\n".join(lines) + "\n")
    report["n_scenes"] = len({r["key"] for r in flat})
    report["n_planned"] = len(_unique_keys(all_chains(chains)))
    report["n_unconverged"] = sum(not r["converged"] for r in flat)
    report["n_not_single_lobe"] = sum(r["lobes"] != 1 for r in flat)
    (out / "exponents.json").write_text(json.dumps(exps, indent=1, default=float))
    return report


# ----------------------------------------------------------------- past the literature
#: R/h from 1000 to 2000 on a sheet large enough that R_c stays ~2a: R = 70, and Rp = 90
#: so that the rim stays 8a inside the hexagon's inradius (with Rp = 84, 2.7a, the chain
#: fell into three-lobe states from h = 0.052)
BEYOND = Plan("beyond", Scene(Rp=90.0, R=70.0, J=0.07 ** 2 / 8, eps=0.15),
              h_values=_geom(0.035, 0.07, 1.06)[::-1], R_values=(), Rp_values=(),
              eps_force=(0.15,), eps_hysteresis=())
#: the same on a sheet 1.5× larger (R = 105, Rp = 130, the rim again 7.6a inside the
#: inradius), so that at R/h = 2000 (h = 0.0525) the core is 1.5^{2/3} ≈ 1.3× larger in
#: lattice units at equal R/h, and the same h reached at R = 70 sits at R/h = 1333
BEYOND_LARGE = Plan("beyond-large", Scene(Rp=130.0, R=105.0, J=0.105 ** 2 / 8, eps=0.15),
                    h_values=_geom(0.0525, 0.105, 1.09)[::-1], R_values=(), Rp_values=(),
                    eps_force=(0.15,), eps_hysteresis=())


#: the FEM past the literature: the canonical sheet (R = 38) at R/h = 500 … 3000, the tip
#: element 2.5 h (so 0.05 at R/h = 2000), started from the developable one-lobe cone at
#: the full ε = 0.15: through the default ε = 0.05 start, h = 0.042 (R/h = 900) landed on
#: three lobes (F = 5.21e-4, 261 Newton iterations) and the full-depth start on the
#: single-lobe d-cone (F = 5.29e-4, 73 iterations)
BEYOND_FEM = Plan("beyond-fem", FULL.base, h_values=_geom(0.0127, 0.076, 1.25)[::-1], R_values=(),
                  Rp_values=(), eps_force=(0.15,), eps_hysteresis=(), model="fem", tip_per_h=2.5,
                  settings={"eps_start": 0.15})


def _beyond_fem_refined(kind: str, h: float, plan: Plan = BEYOND_FEM, **mesh) -> Chain:
    """One scene of ``plan``'s sheet at thickness h, its settings overridden by ``mesh``."""
    sc = FULL.base.replace(h=h)
    return Chain(f"beyond-fem-{kind}-h{h:g}", (sc,), model="fem",
                 settings={**fem_settings(plan, sc), **mesh})


#: the tip-mesh check of the FEM beyond: R/h = 2000 at half the tip element
BEYOND_FEM_CHECK = _beyond_fem_refined("check", 0.019, tip_size=round(0.5 * BEYOND_FEM.tip_per_h * 0.019, 5))


#: mesh checks of the FEM beyond, each a one-scene chain and its label in the report:
#: the tip at half size; the bulk at half size (s = 0.7, the tip unchanged), where R_c
#: fell below 0.5 (R/h ≥ 2450) and at R/h = 2000 where it did not; the rim band at
#: 0.25, a quarter of the rim boundary layer's width √(hR) = 0.85 … 1.14, where the
#: default rim elements of 1.4 do not resolve it (R/h ≥ 1100)
BEYOND_FEM_CHECKS = (
    (BEYOND_FEM_CHECK, "half the tip element"),
    *((_beyond_fem_refined("bulk", h, mesh_size=0.7), "bulk s = 0.7")
      for h in (0.0189, 0.01549, 0.0127)),
    *((_beyond_fem_refined("rim", h, rim_size=0.25), "rim elements 0.25")
      for h in (0.03431, 0.0189)),
)

#: the FEM beyond on refined meshes: bulk s = 0.7 and rim elements 0.25 together (each
#: refinement alone moved F by 5 … 23 % at R/h ≥ 1100), at R/h = 744 … 2450
BEYOND_FEM_FINE = Plan("beyond-fem-fine", FULL.base, h_values=(0.05107, 0.03431, 0.02306, 0.0189, 0.01549),
                       R_values=(), Rp_values=(), eps_force=(0.15,), eps_hysteresis=(), model="fem",
                       tip_per_h=2.5, settings={"eps_start": 0.15, "mesh_size": 0.7, "rim_size": 0.25})
#: its own mesh checks: R/h = 1108, 1648 and 2011 with the bulk refined once more (s = 0.5),
#: and all three twice more (s = 0.35; 460, 980 and 1,630 s of solver CPU).  At
#: R/h = 1108 R_c = 1.016, 0.881, 0.849 at s = 0.7, 0.5, 0.35 (differences shrinking 4×)
#: and F moves by 0.2 %; at 1648 R_c = 0.54, 0.50, 0.40 and at 2011 0.51, 0.45, 0.52,
#: each step within 1.5 combined errors (0.04 … 0.10): no s → 0 limit there.
#: And the same refined mesh on the canonical plan's thinnest and thickest sheets
#: (R/h = 543 and 253, tip s/4 as that plan's)
BEYOND_FEM_FINE_CHECKS = (
    *((_beyond_fem_refined(kind, h, BEYOND_FEM_FINE, mesh_size=s), f"s = {s:g}, rim elements 0.25")
      for kind, s in (("fine05", 0.5), ("fine035", 0.35)) for h in (0.03431, 0.02306, 0.0189)),
    *((Chain(f"fem-fine-check-h{h:g}", (FULL.base.replace(h=h),), model="fem",
             settings={"mesh_size": 0.7, "rim_size": 0.25}),
       "the canonical plan's sheet, s = 0.7, rim elements 0.25") for h in (0.07, 0.15)),
)


def beyond_chains(plan: Plan = BEYOND) -> dict:
    """One chain down in h (thick to thin: the flat start is easiest on the thickest)."""
    c = continuation_chain(plan.base.replace(h=plan.h_values[0]), "h", plan.h_values,
                           name=f"{plan.name}-h-eps0.15", hysteresis=False, settings=plan.settings)
    return {"h": {0.15: c}}


def analyse_beyond(plan: Plan, chains: dict, store: Store, out: Path) -> dict:
    """R_c against h at R/h = 1000 … 2000 and how large |C|·a gets."""
    measured = measure_chains(chains, store)
    rows = measured[("h", 0.15)]
    x, y, _, fe, tot = combine(rows, "R_c", "R_c_err")
    fit = power_law(x, y, tot)
    series = {"ε=0.15": (x, y, tot, fit)}
    _rc_plot(series, "h", 1 / 3, out / f"rc_vs_h_{plan.name}.png",
             f"R_c vs h at R = {plan.base.R:g}, Rp = {plan.base.Rp:g}: R/h = "
             f"{plan.base.R / max(plan.h_values):.0f}…{plan.base.R / min(plan.h_values):.0f} ({plan.name} plan)",
             model=_plan_model_text(plan))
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
    are extrapolated by :func:`comparisons.speed_accuracy.richardson` (R_c∞ at the
    fitted order, and at orders 1 and 2 as the spread)."""
    from dcone_fem.solve import DEFAULT_MESH_SIZE

    from .speed_accuracy import richardson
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
            try:
                res[q] = richardson(sizes, y)
            except ValueError as e:
                res[q] = {"note": str(e)}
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


def _size_section(s: dict) -> list[str]:
    L = [f"## Past the literature, lattice: the two sheets (R = {s['R_small']:g} and {s['R_large']:g}) "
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
            if "y" not in rc:
                L.append(f"| {m['h']:.4g} | {m['R'] / m['h']:.0f} | – | {rc.get('note', '')} | | | | | | |")
                continue
            dF = np.ptp(F["y"]) / np.mean(F["y"]) if "y" in F else math.nan
            L.append(f"| {m['h']:.4g} | {m['R'] / m['h']:.0f} | {', '.join(f'{v:g}' for v in sorted(m['s'], reverse=True))} | "
                     f"{', '.join(_fmt(v) for v in rc['y'])} | {_fmt(rc['p'], nd=2)} | {_fmt(rc['y_inf'])} | "
                     f"{_fmt(rc['y_inf_p1'])} | {_fmt(rc['y_inf_p2'])} | "
                     f"{_fmt(rc['y_inf'] / theory_scale(m['h'], m['R']))} | {_fmt(100 * dF, nd=2)} % |"
                     + (f" {rc['note']}" if rc.get("note") else ""))
        L.append("")
    return L


def write_report(report: dict, timing: dict, out: Path) -> None:
    L = [f"# d-cone core size and force equation ({report['plan']})", "",
         f"Base scene: {report['base']}.  {report['n_scenes']} equilibria stored of "
         f"{report.get('n_planned', '?')} planned "
         f"({report['n_unconverged']} not converged, {report['n_not_single_lobe']} not single-lobe).", "",
         "## R_c exponents (R_c ∼ h^p R^q Rp^λ; Cerda et al.: p = 1/3, q = 2/3, λ = 0)", ""]
    L += _exponent_table(report["exponents"])
    L += ["", "Error bars: half the up/down (hysteresis) difference in quadrature with the "
          "asymptote fit's error; the power-law error is the weighted fit's, scaled by the "
          "reduced χ² when above 1.", "", "## Force equation", "",
          (out / "force_table.md").read_text(), "",
          "(1−λ)/p is this project's B/p with B ≡ 1 − λ, not the published study's B/p (its B is a normalisation, "
          "h²/(2G₁κε); `python -m comparisons.reproduce` gives that column).  Under λ = 0: p and q as listed.  "
          "Cerda et al. with λ = 0: q/p = 2, (1−λ)/p = 3.", ""]
    if "minor_radius" in report:
        L += ["## Minor radius (ε = 0.15)", "", "| h | R_c | minor radius | / R_c |", "|---|---|---|---|"]
        for m in report["minor_radius"]:
            L.append(f"| {m['h']:.4g} | {m['R_c']:.3f} | {m['radius']:.3f} | {m['radius_over_Rc']:.3f} |")
        L.append("")
    for name, folder, mesh in (("fem", "fem", "the default mesh"),
                               ("fem_fine", "fem-fine", "the refined mesh: bulk s = 0.7, rim elements 0.25")):
        if name not in report:
            continue
        f = report[name]
        L += [f"## The same analysis on the FEM, {mesh} ({f['plan']}: every scene solved afresh, "
              f"{f['n_scenes']} of {f.get('n_planned', '?')} planned equilibria, {f['n_unconverged']} not converged, "
              f"{f['n_not_single_lobe']} not single-lobe)", "",
              "FvK, so only at the ε where its small slopes hold; no hysteresis (no "
              f"continuation), error bars are the fits' own.  Figures in {folder}/.", ""]
        L += _exponent_table(f["exponents"])
        L += ["", (out / folder / "force_table.md").read_text(), ""]
        for c in f.get("checks", []):
            L.append(f"Mesh check ({c['check']}) at h = {c['h']:.4g}, R/h = {c['R'] / c['h']:.0f}, ε = {c['eps']:.2f}: "
                     f"F = {c['F']:.5g}, R_c = {_fmt(c['R_c'])} ± {_fmt(c['R_c_err'])}; on this plan's mesh "
                     f"F = {c['F_plan']:.5g}, R_c = {_fmt(c['R_c_plan'])} ± {_fmt(c['R_c_err_plan'])}.")
            L.append("")
        if "mesh_change" in f:
            L += ["Change from the default mesh, over the scenes both hold (fine/default − 1):", "",
                  "| quantity | median | min | max | scenes |", "|---|---|---|---|---|"]
            for q, m in f["mesh_change"].items():
                L.append(f"| {q} | {_fmt(100 * m['median'], nd=1)} % | {_fmt(100 * m['min'], nd=1)} % | "
                         f"{_fmt(100 * m['max'], nd=1)} % | {m['n']} |")
            L.append("")
    for name, title in (("beyond", "Past the literature, lattice"),
                        ("beyond_large", "Past the literature, lattice on the larger sheet"),
                        ("beyond_fem", "Past the literature, FEM"),
                        ("beyond_fem_fine", "Past the literature, FEM on refined meshes (bulk s = 0.7, "
                                            "rim elements 0.25)")):
        if name in report:
            b = report[name]
            L += _beyond_section(b, f"{title}: R = {b['R']:g}, Rp = {b['Rp']:g}, ε = 0.15")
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


def _fine_checks(store: Store) -> list[dict]:
    """The stored mesh checks of FEM_FINE, each beside the same scene on the plan's mesh."""
    out = []
    for c, label in FEM_FINE_CHECKS:
        sc = c.scenes[0]
        k, k_plan = chain_keys(c)[0], scene_key(sc, "fem", FEM_FINE.settings)
        if store.has(k) and store.has(k_plan):
            r, rp = measure_scene(store, k), measure_scene(store, k_plan)
            out.append({**r, "check": label, "F_plan": rp["F"], "R_c_plan": rp["R_c"], "R_c_err_plan": rp["R_c_err"]})
    return out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m comparisons.paper", description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="the small-sheet plan (a few minutes)")
    p.add_argument("--out", help="report folder (default paper_out or paper_quick)")
    p.add_argument("--scheduler", help="address of an existing dask scheduler")
    p.add_argument("--workers", type=int, default=2, help="LocalCluster workers (default 2)")
    p.add_argument("--serial", action="store_true", help="solve in this process, no cluster")
    p.add_argument("--analyse-only", action="store_true",
                   help="solve nothing: write the report from the equilibria already stored "
                        "(an interrupted sweep; missing scenes are counted, not guessed)")
    p.add_argument("--fem", action=argparse.BooleanOptionalAction, default=None,
                   help="also the same analysis on the FEM (default: on for the full report, "
                        "off for --quick)")
    p.add_argument("--fem-fine", action="store_true",
                   help="also the FEM plan on the refined mesh (bulk s = 0.7, rim elements 0.25: "
                        "about 14,000 s of solver CPU, the default mesh's 540 s)")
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
        from .reproduce import main as reproduce_main
        args = ["--out", ns.out or "reproduce_out", "--workers", str(ns.workers)]
        args += ["--serial"] * ns.serial + ["--analyse-only"] * ns.analyse_only + ["--json"] * ns.json
        args += ["--quiet"] * ns.quiet + ["--verbose"] * ns.verbose
        return reproduce_main(args)
    setup_logging(ns)
    return run_main(_main, ns)


def _main(ns) -> int:
    from .sweep import sweep_bar
    plan = QUICK if ns.quick else FULL
    out = Path(ns.out or ("paper_quick" if ns.quick else "paper_out"))
    out.mkdir(parents=True, exist_ok=True)
    with_fem = ns.fem if ns.fem is not None else not ns.quick
    if ns.beyond or with_fem:
        (out / "fem").mkdir(exist_ok=True)
    if ns.fem_fine:
        (out / "fem-fine").mkdir(exist_ok=True)
    store = Store(out / "store")
    chains = plan_chains(plan)
    fem_plan = (FEM_QUICK if ns.quick else FEM_FULL) if with_fem else None
    fem_chains = plan_chains(fem_plan) if fem_plan else None
    fine_chains = plan_chains(FEM_FINE) if ns.fem_fine else None
    fine_checks = {"h": {"check": tuple(c for c, _ in FEM_FINE_CHECKS)}} if ns.fem_fine else None
    extra = beyond_chains() if ns.beyond else None
    extra_large = beyond_chains(BEYOND_LARGE) if ns.beyond else None
    extra_fem = plan_chains(BEYOND_FEM) if ns.beyond else None
    extra_fine = plan_chains(BEYOND_FEM_FINE) if ns.beyond else None
    if extra_fem:
        extra_fem["h"]["check"] = tuple(c for c, _ in BEYOND_FEM_CHECKS)
        extra_fine["h"]["check"] = tuple(c for c, _ in BEYOND_FEM_FINE_CHECKS)
    # the report's parts, with their priority (None: the lattice plan's own order, below)
    parts = [("lattice", chains, None), ("fem", fem_chains, 3000), ("fem_fine", fine_chains, 2900),
             ("fem_fine_checks", fine_checks, 2800),
             ("beyond", extra, 4000),
             ("beyond_large", extra_large, 3500), ("beyond_fem", extra_fem, 5000),
             ("beyond_fem_fine", extra_fine, 4500)]
    parts = [(name, c, p) for name, c, p in parts if c]
    todo = sum((all_chains(c) for _, c, _ in parts), [])
    t0 = time.perf_counter()
    # order: the FEM and past-the-literature chains (few, each the only source of its
    # part of the report), then the lattice's R_c chains (h and R, up and down at the
    # hysteresis ε: the core-size scaling), then the Rp chains, then the other ε's
    # (force table only).  On the full plan the Rp chains' ε = 0.25 steps are the
    # costliest solves (several step halvings), so they must not hold both workers
    # before the core-size chains have run.
    rp = {c.name for c in all_chains({"Rp": chains["Rp"]})}
    special = {c.name: p for _, group, p in parts if p is not None for c in all_chains(group)}

    def priority(c):
        if c.name in special:
            return special[c.name] + len(c.scenes)
        if c.name in rp:
            return 1000 + len(c.scenes)
        return (2000 if c.scenes[0].eps in plan.eps_hysteresis else 0) + len(c.scenes)
    if ns.analyse_only:
        from .sweep import SweepReport
        rep = SweepReport(records=[], wall_s=0.0, cpu_s=0.0)
    else:
        with sweep_bar(ns, desc=f"paper sweep ({plan.name})") as on_stored:
            rep = run_sweep(todo, store.root, scheduler="serial" if ns.serial else ns.scheduler,
                            n_workers=ns.workers, on_stored=on_stored,
                            priority=priority, retry_failed=ns.retry_failed)
    t1, c1 = time.perf_counter(), time.process_time()
    report = analyse_plan(plan, chains, store, out)
    if fem_chains:
        report["fem"] = analyse_plan(fem_plan, fem_chains, store, out / "fem")
    if fine_chains:
        report["fem_fine"] = analyse_plan(FEM_FINE, fine_chains, store, out / "fem-fine")
        report["fem_fine"]["checks"] = _fine_checks(store)
        if fem_chains and fem_plan is FEM_FULL:
            report["fem_fine"]["mesh_change"] = mesh_change(report["fem"]["measured"],
                                                            report["fem_fine"]["measured"])
    if extra:
        report["beyond"] = analyse_beyond(BEYOND, extra, store, out)
        report["beyond_large"] = analyse_beyond(BEYOND_LARGE, extra_large, store, out)
        report["lattice_size"] = size_extrapolation(report["beyond"], report["beyond_large"])
        report["beyond_fem"] = analyse_beyond(BEYOND_FEM, extra_fem, store, out / "fem")
        report["beyond_fem_fine"] = analyse_beyond(BEYOND_FEM_FINE, extra_fine, store, out / "fem")
    t2, c2 = time.perf_counter(), time.process_time()
    timing = {"plan": plan.name, "scenes": len(rep.records), "computed": rep.count("computed"),
              "already_stored": rep.count("stored"), "failed": rep.count("failed"),
              "skipped": rep.count("skipped"), "sweep_wall_s": round(t1 - t0, 1),
              "sweep_solver_cpu_s": round(rep.cpu_s, 1), "analysis_wall_s": round(t2 - t1, 1),
              "analysis_cpu_s": round(c2 - c1, 1), "total_wall_s": round(t2 - t0, 1),
              "workers": "serial" if ns.serial else (ns.scheduler or f"LocalCluster({ns.workers})"),
              "analyse_only": bool(ns.analyse_only),
              "stored_of_planned": f"{sum(store.has(k) for k in _unique_keys(todo))}/{len(_unique_keys(todo))}",
              "stored_cost": {name: stored_cost(all_chains(c), store) for name, c, _ in parts}}
    (out / "timing.json").write_text(json.dumps(timing, indent=1))
    write_report(report, timing, out)
    if ns.json:
        print(json.dumps({"report": str(out / "report.md"), "summary": rep.summary(), "timing": timing},
                         indent=1))
    else:
        print(f"report written to {out}/report.md; {rep.summary()}; total {t2 - t0:.0f} s")
    return EXIT_CERTIFIED if rep.count("failed") == 0 else EXIT_NOT_CERTIFIED


if __name__ == "__main__":
    raise SystemExit(main())
