"""Lattice versus FEM on the same scene: every PHYSICS.md §4 measurement, side by side, each
with a stated tolerance and the reason for it.

``python -m comparisons.crossmodel [scene options] [--mesh-size H] [--json]`` solves
one scene with the Seung–Nelson lattice and a continuum witness (``--witness auto``, the
default: the FvK plate where its slopes are small, the Koiter shell beyond,
:func:`comparisons.models.choose_fem`; or ``fem``, ``shell``), measures both
through the common surface (:func:`comparisons.measures.measurement.measure_model`) and compares

=======================  ==========  =========================================================
quantity                 tolerance   why this tolerance
=======================  ==========  =========================================================
opening angle (3 ways)   3°          the cross-check's target; each model's own resolution is ±1–2°
take-off azimuths        3° a side   the same 3°, from each model's own lifted centre
lifted centre (lab)      3°          the buckle direction: the same 3° (mirror-folded)
C·r/ε profiles           10 % peak   the cross-check's target: RMS difference over θ at r = 20…50
                                     (scaled by R/38 on other scenes), outside the core
tip force                5 %         the cross-check's target
peak/uniform rim force   20 %        no stated target; the peak integrates a boundary layer
                                     resolved by a few bins of ≈ 2a, which the two contact
                                     discretisations (nodes, quadrature points) resolve
                                     differently
σ_rr, σ_θθ exponents     0.15        the cross-check's target (and the stress measurement's tolerance on each)
membrane force balance   0.03        both models leave the same bending shear O(κε/r) out
                                     of ∮σ_rr r sinβ dθ, so their ratios to F must agree to
                                     the stress measurement's 3 % balance target at every sampled r
certificates             1e-5        each solver's own tip-versus-rim balance
=======================  ==========  =========================================================

Where a comparison fails, the report names the suspected physical cause from the
diagnostics the models report: FvK's small-slope assumption (max|∇w|), the lattice
spacing in the core (max |C|·a), the FEM mesh (the change to a second, coarser mesh,
with ``--mesh-check H2``), different equilibrium states (lobes, buckle azimuth) or fit
noise.  Tolerances are never widened to make a comparison pass.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from lattice.cli import (EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, add_output_arguments, add_scene_arguments,
                         command, scene_from_args)
from lattice.minimize import METHODS
from lattice.scene import OptionError, Scene

from . import models as registry
from .measures.core_size import core_radius
from .measures.measurement import measure_model, profile_radii
from .measures.profiles import profile_rms, wrap

log = logging.getLogger(__name__)

__all__ = ["Tolerance", "TOLERANCES", "solve_surface", "HalfUnsupported", "compare", "run",
           "format_table", "to_json", "main"]


@dataclass(frozen=True)
class Tolerance:
    """How close the two models must be on one quantity, and why."""

    value: float
    kind: str                # "abs" (same units as the quantity) or "rel" (of the lattice's)
    unit: str
    reason: str

    def within(self, lat: float, fem: float) -> tuple[float, bool]:
        """(difference, within tolerance); the difference is relative for ``rel``."""
        if lat is None or fem is None or not (math.isfinite(lat) and math.isfinite(fem)):
            return math.nan, False
        d = fem - lat
        if self.kind == "rel":
            d = d / abs(lat) if lat else math.inf
        return float(d), bool(abs(d) <= self.value)


TOLERANCES = {
    "opening_angle": Tolerance(3.0, "abs", "deg", "the cross-check's target; each model resolves its "
                               "take-off points to ±1–2° (angular bins)"),
    "takeoff": Tolerance(3.0, "abs", "deg", "the opening-angle target per side (θ from each "
                         "model's lifted centre), and for the lifted centre itself (lab frame)"),
    "profile": Tolerance(0.10, "abs", "of peak", "the cross-check's target: RMS of the C·r/ε difference "
                         "over θ relative to the peak value, outside the core"),
    "tip_force": Tolerance(0.05, "rel", "", "the cross-check's target"),
    "delta_ratio": Tolerance(0.20, "rel", "", "no stated target: the peak integrates a boundary "
                             "layer a few 2a-bins wide, discretised as nodes (lattice) or "
                             "quadrature points (FEM)"),
    "exponent": Tolerance(0.15, "abs", "", "the cross-check's target (the stress measurement's tolerance on each exponent)"),
    "membrane_balance": Tolerance(0.03, "abs", "of F", "both models leave the bending shear "
                                  "O(κε/r) out of the membrane balance; the stress measurement's 3 % balance target"),
    "certificate": Tolerance(1e-5, "abs", "of F", "the solvers' own tip-versus-rim balance "
                             "criterion (FEM 1e-5, lattice 1e-6)"),
}


# ------------------------------------------------------------------ solving
class HalfUnsupported(RuntimeError):
    """A solver asked for the mirror half-domain (``half=True``) that does not offer it."""


def solve_surface(scene: Scene, model: str, half: bool | None = None, **kw):
    """Solve ``scene`` with ``model`` (keywords go to that solver); returns (result, Surface).

    ``half`` asks for the mirror-symmetric half-domain (True), the whole sheet (False),
    or the solver's default (None).  A model registered without the half sheet
    (:mod:`comparisons.models`) gives the whole sheet; asked for the half it raises
    :class:`HalfUnsupported` rather than solving something else.
    """
    m = registry.get(model)
    if half and not m.half:
        raise HalfUnsupported(f"model {model!r} has no half= option (mirror half-domain); "
                              f"solve the full {model} sheet")
    return registry.solve_model(scene, model, half=half if m.half else None, **kw)


def _nan(v):
    return math.nan if v is None else float(v)


def _profiles_array(m: dict, key: str) -> np.ndarray:
    return np.array([_nan(v) for v in m["profiles"][key]["Cr_eps"]])


# ------------------------------------------------------------------ comparison
def _kind(quantity: str) -> str:
    for prefix, kind in (("opening", "angle"), ("takeoff", "takeoff"), ("lifted_centre", "takeoff"),
                         ("profile", "profile"),
                         ("tip_force", "force"), ("delta_ratio", "force"), ("sigma", "exponent"),
                         ("membrane", "balance"), ("certificate", "certificate")):
        if quantity.startswith(prefix):
            return kind
    return "other"


def _causes(quantity: str, lat: dict, fem: dict, coarse: dict | None, diff: float,
            a: float = 1.0) -> list[str]:
    """Suspected physical reasons for a disagreement, from what the models report; only
    the causes that can move this kind of quantity are considered."""
    kind = _kind(quantity)
    dl, df = lat.get("diagnostics", {}), fem.get("diagnostics", {})
    out = []
    if kind == "certificate":
        d = dl if quantity.endswith("lattice") else df
        return [f"the solver did not certify its equilibrium: {d.get('message', '')}"]
    if dl.get("lobes") != df.get("lobes"):
        out.append(f"different states: lattice {dl.get('lobes')} lobe(s), FEM {df.get('lobes')}")
    if quantity == "lifted_centre":
        az_l, az_f = dl.get("buckle_azimuth", math.nan), df.get("buckle_azimuth", math.nan)
        if math.isfinite(az_l) and math.isfinite(az_f) and abs(abs(az_l) - abs(az_f)) > math.radians(3):
            out.append(f"the lobes drifted differently off the mirror line: buckle azimuths "
                       f"lattice {math.degrees(az_l):+.1f}°, FEM {math.degrees(az_f):+.1f}° (the "
                       "lobe's azimuth is a soft mode pinned only by the hexagon's corners; the FEM "
                       "mesh is not mirror-symmetric)")
    slope = df.get("max_slope", math.nan)
    if df.get("theory", "fvk") == "fvk" and math.isfinite(slope) and slope > 0.3:
        out.append(f"FvK small-slope assumption: max|∇w| = {slope:.2f} (FvK keeps ½∇w⊗∇w and "
                   "∇∇w, exact only for slopes ≪ 1)")
    ca = dl.get("max_curvature_a", math.nan)
    if kind in ("force", "exponent", "profile", "angle") and math.isfinite(ca) and ca > 0.3:
        out.append(f"lattice spacing: max |C|·a = {ca:.2f} in the core, where the hinge energy "
                   "J(1 − n₁·n₂) is softer than its quadratic continuum limit")
    if kind in ("force", "angle", "takeoff"):
        hl, hf = lat.get("contact_height"), fem.get("contact_height")
        if hl is not None and hf is not None and abs(hl - hf) > 0.1 * a:
            out.append(f"different contact heights on the rim potential: lattice {hl:.3f}, FEM "
                       f"{hf:.3f} (nodes vs quadrature points in the rim law)")
    if kind in ("force", "exponent", "balance"):
        el_, ef_ = dl.get("energy", {}), df.get("energy", {})
        parts = []
        for term in ("stretch", "bend"):
            if el_.get(term) and ef_.get(term) and abs(ef_[term] / el_[term] - 1) > 0.2:
                txt = f"{term} {ef_[term] / el_[term]:.2f}×"
                if coarse is not None and coarse["diagnostics"]["energy"].get(term):
                    txt += f" (mesh {coarse['diagnostics']['mesh_size']:g}: " \
                           f"{coarse['diagnostics']['energy'][term] / el_[term]:.2f}×)"
                parts.append(txt)
        if parts:
            out.append("FEM energy terms against the lattice's: " + ", ".join(parts)
                       + "; a membrane energy falling with the mesh is an unresolved core")
    if kind == "exponent":
        el, ef = lat.get(quantity + "_err"), fem.get(quantity + "_err")
        if el is not None and ef is not None and math.isfinite(diff):
            comb = math.hypot(el, ef)
            if abs(diff) < 2 * comb:
                out.append(f"fit noise: the difference is within 2× the combined fit error ({comb:.2f})")
    if coarse is not None and kind != "profile" and quantity != "lifted_centre":
        v_f, v_c = _value(quantity, fem), _value(quantity, coarse)
        if v_f is not None and v_c is not None and math.isfinite(v_f) and math.isfinite(v_c):
            ch = v_f - v_c
            if kind == "force" and v_f:
                ch /= abs(v_f)
            h2, h1 = coarse["diagnostics"]["mesh_size"], df.get("mesh_size")
            if math.isfinite(diff) and abs(ch) >= 0.5 * abs(diff):
                out.append(f"FEM mesh: the FEM value changes by {ch:+.3g} between mesh sizes {h2:g} "
                           f"and {h1:g}, comparable to the disagreement {diff:+.3g}")
            else:
                out.append(f"FEM mesh, in part: the FEM value changes by {ch:+.3g} from mesh "
                           f"{h2:g} to {h1:g}, less than half the disagreement {diff:+.3g}")
    return out


def _value(quantity: str, m: dict):
    """The scalar a comparison reads from one model's measurements."""
    if quantity.startswith("takeoff_"):
        i = 0 if quantity.endswith("minus") else 1
        v = m["takeoff_rad"][i]
        return None if v is None else math.degrees(v)
    if quantity.startswith("profile_r") or quantity == "lifted_centre":
        return None
    if quantity.startswith("membrane_balance_"):
        i = int(quantity.rsplit("_", 1)[1])
        return m["force_balance_ratio"][i]
    return m.get(quantity)


def compare(lat: dict, fem: dict, coarse: dict | None = None, a: float = 1.0,
            axis: float = 0.0) -> list[dict]:
    """The comparisons of two models' :func:`~comparisons.measures.measurement.measure_model` dicts, one record each:
    ``quantity, lattice, fem, difference, tolerance, kind, unit, within, reason`` and, when
    not within, ``suspected_causes``.  ``coarse`` is the FEM on a coarser mesh, ``a`` the
    lattice spacing (the scale of a contact-height difference that counts), ``axis`` the
    scene's buckle azimuth (a mirror line when it is a multiple of 30°)."""
    rows = []

    def add(q, tol_key, lv, fv, diff=None, within=None):
        tol = TOLERANCES[tol_key]
        if diff is None:
            diff, within = tol.within(_nan(lv), _nan(fv))
        rec = {"quantity": q, "lattice": lv, "fem": fv, "difference": diff, "tolerance": tol.value,
               "kind": tol.kind, "unit": tol.unit, "within": bool(within), "reason": tol.reason}
        if not within:
            rec["suspected_causes"] = _causes(q, lat, fem, coarse, diff, a)
        rows.append(rec)

    for key in ("opening_angle_deg", "opening_angle_deg_curvature", "opening_angle_deg_gap"):
        add(key, "opening_angle", lat.get(key), fem.get(key))
    # take-off azimuths from each model's own lifted centre θ₀ (PHYSICS.md §1: θ = 0 there) ...
    for i, side in enumerate(("minus", "plus")):
        q = f"takeoff_{side}"
        tl, tf = lat["takeoff_rad"][i], fem["takeoff_rad"][i]
        add(q, "takeoff", None if tl is None else math.degrees(tl), None if tf is None else math.degrees(tf))
    # ... and θ₀ itself, the buckle direction, in the lab frame.  The scene is mirror-
    # symmetric about a buckle axis on a hexagon vertex or edge midpoint: lobes that
    # drift off it to +δ and to −δ are the same state, so compare |δ| there
    dl, df = wrap(lat["theta0_rad"] - axis), wrap(fem["theta0_rad"] - axis)
    on_mirror = abs(wrap(6.0 * axis)) < 1e-9
    mirrored = bool(on_mirror and dl * df < 0)
    if mirrored:
        df = -df
    d = math.degrees(float(df - dl))
    add("lifted_centre", "takeoff", math.degrees(float(dl)), math.degrees(float(df)), d,
        abs(d) <= TOLERANCES["takeoff"].value)
    rows[-1]["fem_mirrored"] = mirrored
    for key in sorted(set(lat["profiles"]) & set(fem["profiles"]), key=float):
        rms = profile_rms(_profiles_array(lat, key), _profiles_array(fem, key))
        add(f"profile_r{key}", "profile", None, None, rms,
            math.isfinite(rms) and rms <= TOLERANCES["profile"].value)
    add("tip_force", "tip_force", lat.get("tip_force"), fem.get("tip_force"))
    add("delta_ratio", "delta_ratio", lat.get("delta_ratio"), fem.get("delta_ratio"))
    add("sigma_rr_exponent", "exponent", lat.get("sigma_rr_exponent"), fem.get("sigma_rr_exponent"))
    add("sigma_tt_exponent", "exponent", lat.get("sigma_tt_exponent"), fem.get("sigma_tt_exponent"))
    for i, r in enumerate(lat.get("force_balance_r", [])):
        q = f"membrane_balance_{i}"
        add(q, "membrane_balance", _value(q, lat), _value(q, fem))
        rows[-1]["r"] = r
    for name, m in (("lattice", lat), ("fem", fem)):
        b = m.get("diagnostics", {}).get("balance", math.nan)
        tol = TOLERANCES["certificate"]
        add(f"certificate_balance_{name}", "certificate", b if name == "lattice" else None,
            b if name == "fem" else None, b, math.isfinite(b) and b <= tol.value)
    return rows


def run(scene: Scene, mesh_size: float | None = 1.0, element: str | None = None, method: str = "newton",
        half: bool | None = None, mesh_check: float | None = None, lattice_kw=None, fem_kw=None,
        witness: str = "fem") -> dict:
    """Solve ``scene`` with the lattice and a continuum witness, measure both, compare.

    ``witness``: the continuum model, ``"fem"`` (the FvK plate), ``"shell"`` (the Koiter
    shell) or ``"auto"`` (the one the scene needs, :func:`comparisons.models.choose_fem`);
    its entries are under ``"fem"`` whichever it is, and ``"witness"``,
    ``"witness_chosen_by"`` say which and why.  ``element``: the witness's element
    (None: its default); ``mesh_size`` likewise (None: the witness's default mesh, FvK
    1.4, shell 2.0).  ``half``: both models on the mirror half-domain (True), both on
    the whole sheet (False), or each solver's default (None; the result's
    ``diagnostics.half`` says).  Returns ``{"scene", "models": {"lattice": …, "fem": …[,
    "fem_coarse": …]}, "comparisons": [...], "n_within", "n_total"}`` (JSON-ready;
    profiles included).
    """
    name, why = registry.resolve(witness, scene)
    if element is not None and registry.get(name).unknown_options({"element": element}):
        raise OptionError(f"--element {element!r}: the {registry.get(name).label} has no element choice "
                          "(the FvK plate's elements: --witness fem)")
    fem_kw = {**(fem_kw or {}), **({} if element is None else {"element": element})}
    models = {}
    t0 = time.perf_counter()
    res_l, surf_l = solve_surface(scene, "lattice", half=half, method=method, **(lattice_kw or {}))
    models["lattice"] = measure_model(surf_l, res_l)
    log.info("lattice solved in %.1f s", time.perf_counter() - t0)
    t0 = time.perf_counter()
    mesh_kw = {} if mesh_size is None else {"mesh_size": mesh_size}
    res_f, surf_f = solve_surface(scene, name, half=half, **mesh_kw, **fem_kw)
    models["fem"] = measure_model(surf_f, res_f)
    log.info("%s solved in %.1f s", registry.get(name).label, time.perf_counter() - t0)
    coarse = None
    if mesh_check is not None:
        res_c, surf_c = solve_surface(scene, name, half=half, mesh_size=mesh_check, **fem_kw)
        coarse = models["fem_coarse"] = measure_model(surf_c, res_c)
    rows = compare(models["lattice"], models["fem"], coarse, scene.a, scene.buckle_azimuth)
    return {"scene": scene.to_dict(), "mesh_size": res_f.diagnostics.get("mesh_size", mesh_size),
            "element": res_f.diagnostics.get("element", element), "method": method,
            "witness": name, "witness_label": registry.get(name).label, "witness_chosen_by": why,
            "half": half, "core_radius_estimate": core_radius(scene),
            "profile_radii": profile_radii(scene), "models": models, "comparisons": rows,
            "n_within": sum(r["within"] for r in rows), "n_total": len(rows)}


# ------------------------------------------------------------------ output
def _fmt(v, unit=""):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    if isinstance(v, bool):
        return str(v)
    return f"{v:.4g}"


def format_table(report: dict) -> str:
    sc = report["scene"]
    lines = [f"scene: Rp={sc['Rp']:g} R={sc['R']:g} J={sc['J']:g} (h={Scene.from_dict(sc).h:.4g}, "
             f"R/h={sc['R'] / Scene.from_dict(sc).h:.0f}) eps={sc.get('eps')} ; FEM mesh "
             f"{report['mesh_size']:g} ({report['element']}), lattice {report['method']}",
             f"  FEM = {report.get('witness_label', 'FEM (FvK plate)')}"
             + (f", chosen by auto: {report['witness_chosen_by']}" if report.get("witness_chosen_by") else "")]
    for name in ("lattice", "fem"):
        d = report["models"][name]["diagnostics"]
        lines.append(f"  {name}: converged={report['models'][name]['converged']} lobes={d['lobes']} "
                     f"{'half' if d.get('half') else 'whole'} sheet "
                     f"dofs={d['n_dofs']} time={report['models'][name]['time_s']:.1f}s "
                     f"max|C|a={_fmt(d['max_curvature_a'])} max|grad w|={_fmt(d['max_slope'])}")
    head = f"{'quantity':34} {'lattice':>10} {'FEM':>10} {'diff':>10} {'tol':>8}  ok"
    lines += [head, "-" * len(head)]
    for r in report["comparisons"]:
        tol = f"{r['tolerance']:g}{'' if r['kind'] == 'abs' else ' rel'}"
        lines.append(f"{r['quantity']:34} {_fmt(r['lattice']):>10} {_fmt(r['fem']):>10} "
                     f"{_fmt(r['difference']):>10} {tol:>8}  {'yes' if r['within'] else 'NO'}")
    lines.append(f"\n{report['n_within']} of {report['n_total']} comparisons within tolerance")
    for r in report["comparisons"]:
        if not r["within"]:
            lines.append(f"- {r['quantity']}: " + ("; ".join(r.get("suspected_causes") or [])
                                                   or "no diagnostic points to a cause"))
    return "\n".join(lines)


def to_json(report: dict) -> str:
    """The report as one JSON object (numpy scalars as numbers, NaN as null)."""
    def clean(o):
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        if hasattr(o, "item"):
            o = o.item()
        if isinstance(o, float) and not math.isfinite(o):
            return None
        return o
    return json.dumps(clean(report), indent=1, allow_nan=False)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m comparisons.crossmodel",
                                description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scene_arguments(p)
    p.add_argument("--mesh-size", type=float, default=None,
                   help="FEM element size at the rim (the tip's is a quarter of it); default the "
                        "witness's own: 1.4 for the FvK plate, 2.0 for the shell")
    p.add_argument("--mesh-check", type=float, default=None, metavar="H2",
                   help="also solve the FEM at mesh size H2 to tell mesh error from model error")
    p.add_argument("--element", default=None, help="FEM element (default: the witness's own)")
    p.add_argument("--witness", default="auto", choices=("fem", "shell", "auto"),
                   help="the continuum model checked against the lattice: fem (the FvK plate), shell "
                        "(the Koiter shell) or auto (default: the FvK plate at small eps, the shell "
                        "beyond; comparisons.models.choose_fem)")
    p.add_argument("--method", default="newton", choices=METHODS, help="lattice minimiser")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--half", dest="half", action="store_const", const=True, default=None,
                   help="both models on the mirror half-domain")
    g.add_argument("--full", dest="half", action="store_const", const=False,
                   help="both models on the whole sheet (default: each solver's own default)")
    add_output_arguments(p, exit_status="exit status: 0 every comparison within its tolerance, "
                                        "1 some comparison outside it, 2 bad input")
    return p


def _main(ns) -> int:
    scene = scene_from_args(ns)
    if ns.element is not None:
        from dcone_fem.space import ELEMENTS
        if ns.element not in ELEMENTS:
            raise OptionError(f"--element: unknown element {ns.element!r}; available: {', '.join(ELEMENTS)}")
    report = run(scene, ns.mesh_size, ns.element, ns.method, ns.half, ns.mesh_check, witness=ns.witness)
    if ns.json:
        print(to_json(report))
    else:
        print(format_table(report))
    return EXIT_CERTIFIED if report["n_within"] == report["n_total"] else EXIT_NOT_CERTIFIED


def main(argv=None) -> int:
    return command(build_parser, _main, argv, bad_input=(HalfUnsupported,))


if __name__ == "__main__":
    sys.exit(main())
