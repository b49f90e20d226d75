"""Every measurement of one surface: :func:`measure` returns a :class:`Measurement`
(also ``comparisons.measure``); :func:`measure_model` adds the C·r/ε profiles and the
solver's diagnostics that the cross-model comparison and the speed–accuracy chart read.

Typed attributes for code (``m.opening_angle_deg``) and a read-only mapping for JSON
and tables (``m["opening_angle_deg"]``, ``m.to_dict()``).  Every number is a plain float
or None where it could not be measured (JSON has no NaN).  Angles: degrees for opening
angles, radians for azimuths; lengths in a; forces in k a (PHYSICS.md §4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from lattice.fits import Record

from .angles import (contact_lookup, delta_ratio, lifted_arcs, rim_force_profile, takeoff_from_curvature,
                     takeoff_from_gap, takeoff_from_rim_force)
from .core_size import core_radius
from .curvature import triangle_curvature
from .profiles import azimuthal_profile, collapsed_profile, contact_height, lifted_centre
from .stress import STRESS_FIT_RANGE, force_balance, lattice_cut_forces, polar_stress, stress_fits
from .surface import Surface

__all__ = ["Measurement", "measure", "measure_model", "profile_radii", "lifted_sector", "stress_sector",
           "COLLAPSE_RANGE", "BALANCE_RADII", "CANONICAL_RADII", "PROFILE_BINS", "PROFILE_BAND"]

#: r-range of the curvature collapse, in units of R (the stress fits: stress.STRESS_FIT_RANGE)
COLLAPSE_RANGE = (0.5, 0.9)
BALANCE_RADII = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8)
#: canonical radii of the C·r/ε profiles the models are compared on (the cross-check's: r = 20 … 50
#: on R = 38), scaled by R/38 on other scenes (:func:`profile_radii`)
CANONICAL_RADII = (20.0, 30.0, 40.0, 50.0)
CANONICAL_R = 38.0
PROFILE_BINS = 72          # 5° bins: the FEM's elements at r ≈ 30 span ≈ 5 a
PROFILE_BAND = 1.5         # half width of the radial band, in units of a

Num = float | None


@dataclass(frozen=True)
class Measurement(Record):
    """Every measurement the opening-angle job reports for one surface (:func:`measure`)."""

    converged: bool
    time_s: Num
    tip_force: Num
    theta0_rad: float                     # centre of the lifted region
    opening_angle_deg: Num                # from the rim-force take-off peaks (the main value)
    opening_angle_sigma_deg: Num
    takeoff_rad: list                     # [left, right] rim-force peaks about θ0
    opening_angle_deg_curvature: Num      # from the collapsed C·r/ε profile
    opening_angle_sigma_deg_curvature: Num
    takeoff_rad_curvature: list
    opening_angle_deg_gap: Num            # from the rim contact gap
    opening_angle_sigma_deg_gap: Num
    takeoff_rad_gap: list
    delta_ratio: Num                      # one take-off peak over the uniform rim force
    delta_ratio_sides: list
    lifted_arcs: int
    rim_force_total_z: Num
    contact_height: Num                   # height above the rim plane where the sheet rides (a)
    eps: Num
    eps_eff: Num                          # (d + contact height)/R
    contact_Cr_eps: Num
    collapse_range: list                  # r-range of the curvature collapse (a)
    stress_fit_range: list                # r-range of the stress power laws (a)
    sigma_rr_exponent: Num
    sigma_rr_exponent_err: Num
    sigma_tt_exponent: Num
    sigma_tt_exponent_err: Num
    sigma_tt_sign: float
    sigma_tt_sector_rad: float
    sigma_tt_exponent_rms_all: Num
    sigma_tt_exponent_rms_all_err: Num
    force_balance_r: list
    force_balance_ratio: list
    cut_force_springs_ratio: list | None  # lattice only: the springs' and hinges' share of the cut force
    cut_force_hinges_ratio: list | None
    max_curvature_a: Num
    own_curvature_rel_diff: dict          # the model's own curvature against the common one


def _f(v):
    v = float(v)
    return v if math.isfinite(v) else None


def stress_sector(t_gap) -> float:
    """The half width of the lifted sector on which σ_θθ is fitted: half the smaller
    contact-gap take-off azimuth (0.5 rad without one).  Type I σ_θθ ∝ κ/r² balances the
    normal force where the rim does not push, so it is fitted on the central half of the
    lifted arc (its mean over all θ vanishes, see :mod:`comparisons.measures.stress`)."""
    return 0.5 * min(abs(t_gap.minus), abs(t_gap.plus)) if math.isfinite(t_gap.opening) else 0.5


def lifted_sector(surface: Surface) -> tuple[float, float]:
    """θ₀ and the half width of the lifted sector on which σ_θθ is fitted, found exactly as
    :func:`measure` finds them (the contact gap's take-off, with the contact arc from the
    rim force)."""
    th0 = lifted_centre(surface)
    rf = rim_force_profile(surface, th0)
    tg = takeoff_from_gap(surface, th0, in_contact=contact_lookup(rf))
    return th0, stress_sector(tg)


def _takeoff_fields(t, suffix: str = "") -> dict:
    return {f"opening_angle_deg{suffix}": _f(t.opening_deg), f"opening_angle_sigma_deg{suffix}": _f(t.sigma_deg),
            f"takeoff_rad{suffix}": [_f(t.minus), _f(t.plus)]}


def _rim_fields(surface: Surface, th0: float, curv, R: float) -> tuple[dict, object]:
    """The opening angle three ways, the peak/uniform ratio, the contact height and the
    collapsed profile on the contact arc; also returns the contact-gap take-off (for the
    σ_θθ sector)."""
    rf = rim_force_profile(surface, th0)
    t_force = takeoff_from_rim_force(rf)
    ratio = delta_ratio(rf, t_force)
    in_contact = contact_lookup(rf)
    t_gap = takeoff_from_gap(surface, th0, in_contact=in_contact)
    prof = collapsed_profile(surface, COLLAPSE_RANGE[0] * R, COLLAPSE_RANGE[1] * R, th0, curv)
    t_curv = takeoff_from_curvature(prof, in_contact=in_contact)
    # the sheet rests on the rim potential at a height h_c above the rim plane, so the
    # contact cone's slope is (d + h_c)/R, not ε
    hc = contact_height(surface, th0, in_contact)
    eps = surface.eps
    eps_eff = eps + hc / R
    contact = prof.Cr_eps[in_contact(prof.theta)]
    return {**_takeoff_fields(t_force), **_takeoff_fields(t_curv, "_curvature"), **_takeoff_fields(t_gap, "_gap"),
            "delta_ratio": _f(ratio["ratio"]),
            "delta_ratio_sides": [_f(ratio["ratio_left"]), _f(ratio["ratio_right"])],
            "lifted_arcs": lifted_arcs(rf),
            "rim_force_total_z": _f(rf.total_z),
            "contact_height": _f(hc),
            "eps": _f(eps),
            "eps_eff": _f(eps_eff),
            "contact_Cr_eps": _f(np.nanmedian(contact)),
            "collapse_range": [COLLAPSE_RANGE[0] * R, COLLAPSE_RANGE[1] * R]}, t_gap


def _stress_fields(surface: Surface, th0: float, half_lift: float, R: float) -> dict:
    """The stress exponents with their fit errors and the force balance ratios."""
    ps = polar_stress(surface)
    sf = stress_fits(surface, th0, half_lift, ps=ps)
    fit_rr, fit_tt, fit_tt_rms = sf["sigma_rr"], sf["sigma_tt"], sf["sigma_tt_rms"]
    fb = force_balance(surface, [f * R for f in BALANCE_RADII], ps=ps)
    cut = lattice_cut_forces(surface, fb["r"]) if surface.model == "lattice" else None
    return {"stress_fit_range": [STRESS_FIT_RANGE[0] * R, STRESS_FIT_RANGE[1] * R],
            "sigma_rr_exponent": _f(fit_rr["exponent"]),
            "sigma_rr_exponent_err": _f(fit_rr.exponent_err),
            "sigma_tt_exponent": _f(fit_tt["exponent"]),
            "sigma_tt_exponent_err": _f(fit_tt.exponent_err),
            "sigma_tt_sign": fit_tt["sign"],
            "sigma_tt_sector_rad": half_lift,
            "sigma_tt_exponent_rms_all": _f(fit_tt_rms["exponent"]),
            "sigma_tt_exponent_rms_all_err": _f(fit_tt_rms.exponent_err),
            "force_balance_r": [float(v) for v in fb["r"]],
            "force_balance_ratio": [_f(v) for v in fb["ratio"]],
            "cut_force_springs_ratio": None if cut is None else [_f(v) for v in cut["springs_ratio"]],
            "cut_force_hinges_ratio": None if cut is None else [_f(v) for v in cut["hinges_ratio"]]}


def _own_curvature(surface: Surface, curv) -> dict:
    """A model's own curvature (FEM: −Δw) against the common fit, PHYSICS.md §4: the
    median relative difference."""
    own = {}
    for key in ("curvature_model",):
        if key in surface.fields:
            c_own = np.asarray(surface.fields[key], float)   # same sign convention (PHYSICS.md §4)
            ok = np.isfinite(c_own) & np.isfinite(curv.C)
            if ok.any():
                own[key] = _f(np.median(np.abs(c_own[ok] - curv.C[ok])) / np.median(np.abs(curv.C[ok])))
    return own


def measure(surface: Surface, curvature=None) -> Measurement:
    """Every PHYSICS.md §4 measurement of one surface that the opening-angle job reports.

    Returns a :class:`Measurement` (typed attributes, and a read-only JSON-ready
    mapping): opening angle and take-off azimuths by the rim force (main value), the
    curvature profile and the contact gap, each with its uncertainty; the rim-force
    peak/uniform ratio; the contact height and effective slope; stress exponents with fit
    errors and the force balance ratios; max |C|·a.
    """
    sc = surface.scene
    R, a = sc.R, sc.a
    curv = triangle_curvature(surface) if curvature is None else curvature
    th0 = lifted_centre(surface)
    rim, t_gap = _rim_fields(surface, th0, curv, R)
    stress = _stress_fields(surface, th0, stress_sector(t_gap), R)
    Cabs = np.abs(curv.C[np.isfinite(curv.C)])
    return Measurement(converged=bool(surface.converged), time_s=_f(surface.time_s),
                       tip_force=_f(surface.tip_force), theta0_rad=th0, **rim, **stress,
                       max_curvature_a=_f(Cabs.max() * a) if Cabs.size else None,
                       own_curvature_rel_diff=_own_curvature(surface, curv))


def profile_radii(scene) -> list[float]:
    """Radii of the C·r/ε comparison: 20 … 50 on the canonical R = 38, scaled by R/38;
    only those at least 2 R_c from the tip (:func:`comparisons.measures.core_size.core_radius`)
    and whose band (± 1.5 a) lies inside the hexagon's inradius."""
    s = scene.R / CANONICAL_R
    inr = scene.Rp * math.sqrt(3.0) / 2.0
    rc = core_radius(scene)
    return [s * r for r in CANONICAL_RADII if 2.0 * rc <= s * r <= inr - PROFILE_BAND * scene.a]


def _profiles(surface: Surface, th0: float, curv) -> dict:
    """The C·r/ε profiles at :func:`profile_radii`, JSON-ready."""
    profs = {}
    for r in profile_radii(surface.scene):
        try:
            p = azimuthal_profile(surface, r, th0, curv, nbins=PROFILE_BINS,
                                  band=PROFILE_BAND * surface.scene.a)
        except ValueError:
            continue
        profs[f"{r:.4g}"] = {"r": r, "theta": p.theta.tolist(),
                             "Cr_eps": [None if not math.isfinite(v) else float(v) for v in p.Cr_eps]}
    return profs


def _diagnostics(result) -> dict:
    """What the solver reports about its own solution: certificate, lobes, slopes, core
    curvature, energies."""
    d = result.diagnostics
    return {
        "lobes": int(result.lobes),
        "buckle_azimuth": float(result.buckle_azimuth),
        "balance": float(result.balance),
        "theory": d.get("theory"),
        "max_slope": float(d.get("max_slope", math.nan)),
        "max_curvature_a": float(d.get("max_curvature_a", math.nan)),
        "mesh_size": float(d.get("mesh_size", math.nan)),
        "n_dofs": int(d.get("n_dofs", 0) or 3 * len(result.positions)),
        "energy": {k: float(v) for k, v in result.energy.items()},
        "half": bool(result.half),
        "message": str(result.message),
        "warnings": list(result.warnings),
    }


def measure_model(surface: Surface, result=None) -> dict:
    """:func:`measure` plus what a comparison between models needs: the C·r/ε profiles at
    :func:`profile_radii` (``"profiles"``), and, given the
    solver's ``result``, its own diagnostics (``"diagnostics"``: certificate, lobes,
    slopes, core curvature, energies)."""
    curv = triangle_curvature(surface)
    m = measure(surface, curv).to_dict()
    m["profiles"] = _profiles(surface, m["theta0_rad"], curv)
    if result is not None:
        m["diagnostics"] = _diagnostics(result)
    return m
