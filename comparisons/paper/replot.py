"""Redraw a written report's figures from its tables (``rc_points.csv``, ``report.md``):
no store, nothing solved; the same series and fits as :mod:`comparisons.paper.analysis`,
checked against the report's printed numbers."""

from __future__ import annotations

import logging
import math
from pathlib import Path

from ..measures.core_size import theory_scale
from . import figures
from .analysis import combine, force_analyses, power_law, rp_series
from .plans import BEYOND, BEYOND_FEM, BEYOND_FEM_FINE, BEYOND_LARGE, Plan, chain_list, plan_chains

log = logging.getLogger(__name__)

__all__ = ["replot", "replot_beyond"]

def _points_rows(plan: Plan, path) -> dict:
    """The measured rows of a written report, read back from its ``rc_points.csv``, in the
    layout of :func:`measure_chains` (``{(group, label): [row, …]}``), the chain of each
    row found among ``plan``'s chains by name."""
    import csv
    where = {}
    for group, d in plan_chains(plan).items():
        for label, entry in d.items():
            for c in chain_list(entry):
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
    model = figures.plan_model_text(plan)
    exps = {}
    for group, xlabel, k, fixed in (("h", "h", 1 / 3, f"R = {plan.base.R:g}"),
                                    ("R", "R", 2 / 3, f"h = {plan.base.h:.4g}")):
        series = {}
        for eps in plan.eps_hysteresis:
            x, y, _, _, tot = combine(rows.get((group, eps), []), "R_c", "R_c_err")
            fit = power_law(x, y, tot)
            series[f"ε={eps:.2f}"] = (x, y, tot, fit)
            exps[f"R_c~{group}^k, eps={eps:.2f}"] = fit
        figures.rc_plot(series, xlabel, k, out / f"rc_vs_{group}.png",
                        f"R_c vs {group} at {fixed}, Rp = {plan.base.Rp:g} ({plan.name} plan)", model=model)
    series = rp_series(plan, rows)
    for name, (x, y, e, fit) in series.items():
        exps[f"R_c~Rp^k, eps={name[2:]}"] = fit
    figures.rc_plot(series, "Rp", 0.0, out / "rc_vs_Rp.png",
                    f"R_c vs Rp at h = {plan.base.h:.4g}, R = {plan.base.R:g} ({plan.name} plan)", model=model)
    analyses = force_analyses(plan, rows)
    for kind, xl, yl in (("R", "ln R", "F·R"), ("h", "ln h", "F/h²"), ("Rp", "ln Rp", "F")):
        figures.force_plot(analyses, kind, xl, yl, out / f"force_{kind}.png", model=model, plan_name=plan.name)
    flat = [r for rs in rows.values() for r in rs]
    figures.reach_plot(flat, out / "curvature_reach.png",
                       figures.plan_title(plan, "largest curvature × lattice spacing"))
    figures.rim_plot(flat, out / "rim_curvature.png",
                     figures.plan_title(plan, "mean curvature on the rim's contact arc"))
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
        figures.rc_plot(d.pop("series"), "h", 1 / 3, d["path"],
                        f"R_c vs h at R = {plan.base.R:g}, Rp = {plan.base.Rp:g}: R/h = "
                        f"{plan.base.R / max(plan.h_values):.0f}…{plan.base.R / min(plan.h_values):.0f} ({plan.name} plan)",
                        model=figures.plan_model_text(plan))
        d["path"] = str(d["path"])
    return done
