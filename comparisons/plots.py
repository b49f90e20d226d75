"""Figures and ParaView files of a measured d-cone (``--plot DIR``, ``--vtk DIR``).

Every figure carries the exact small-slope d-cone (Cerda & Mahadevan, PRL 80, 2358
(1998)) where it has a counterpart.  Profiles are shown as C·r/ε with ε = d/R (PHYSICS.md §4);
the effective slope ε_eff = (d + h_c)/R of the cone that actually rests on the rim
potential (h_c its contact height) is shown beside it, because the sheet does not touch
z = 0 but floats on the potential.
"""

from __future__ import annotations

import logging
import math
import os
from pathlib import Path

import numpy as np

from .angles import contact_lookup, rim_force_profile, takeoff_from_gap, takeoff_from_rim_force
from .curvature import triangle_curvature
from .profiles import azimuthal_profile, collapsed_profile, effective_eps, lifted_centre, ring_gap, wrap
from .stress import polar_stress, power_law_fit, radial_profile
from .surface import Surface
from .theory import exact_dcone, extrapolate_eps0

log = logging.getLogger(__name__)

__all__ = ["plot_profiles", "plot_eps_series", "plot_rim_force", "plot_stress",
           "render_3d", "make_all", "eps_series"]

EPS_SERIES = (0.10, 0.15, 0.20)


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _radii(surface: Surface, wanted=(30.0, 40.0, 50.0)):
    """The profile radii: 30, 40, 50 when the sheet reaches them (inradius − 2a), else the
    same fractions of R as 30, 40, 50 are of the canonical R = 38."""
    sc = surface.scene
    reach = sc.Rp * math.sqrt(3) / 2 - 2 * sc.a
    if max(wanted) <= reach:
        return list(wanted)
    return [w * sc.R / 38.0 for w in wanted if w * sc.R / 38.0 <= reach] or [0.8 * sc.R]


def plot_profiles(surface: Surface, out, name: str = "lattice", curvature=None) -> str:
    """C·r/ε at r = 30, 40, 50 with the exact solution."""
    plt = _plt()
    curv = triangle_curvature(surface) if curvature is None else curvature
    th0 = lifted_centre(surface)
    dc = exact_dcone()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for r in _radii(surface):
        p = azimuthal_profile(surface, r, th0, curv)
        ax.plot(np.degrees(p.theta), p.Cr_eps, ".-", ms=3, lw=0.8, label=f"{name}, r = {r:g}")
    tt = np.linspace(-math.pi, math.pi, 2001)
    ax.plot(np.degrees(tt), dc.curvature_profile(tt), "k-", lw=1.5, label="exact d-cone (ε → 0)")
    th, h = ring_gap(surface)
    hc = float(np.nanmedian(h[np.abs(wrap(th - th0)) > math.pi / 2]))
    eeff = surface.eps + hc / surface.scene.R
    ax.axhline(-eeff / surface.eps, color="gray", ls=":", lw=1,
               label=f"cone of slope ε_eff = (d + h_c)/R = {eeff:.3f}")
    ax.set_xlabel("θ (deg), 0 = centre of the lifted region")
    ax.set_ylabel("C·r / ε")
    ax.set_xlim(-180, 180)
    ax.set_title(f"Azimuthal curvature profile, ε = {surface.eps:.3g}")
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(out) / f"profile_{name}.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return str(path)


def eps_series(scene, model: str = "lattice", result=None, eps=EPS_SERIES) -> dict:
    """Surfaces at several ε (lattice: continuation from ``result`` when given)."""
    from .opening_angle import solve_model
    out = {}
    start = result
    for e in sorted(eps, key=lambda v: abs(v - (scene.eps or 0))):
        if result is not None and scene.eps is not None and abs(e - scene.eps) < 1e-12:
            out[e] = Surface.from_result(result, model=model)
            continue
        kw = {"start": start} if (model == "lattice" and start is not None) else {}
        log.info("ε series: solving %s at ε = %g", model, e)
        res, surf = solve_model(scene.replace(eps=e), model, **kw)
        out[e] = surf
    return dict(sorted(out.items()))


def plot_eps_series(surfaces: dict, out, name: str = "lattice") -> str:
    """Collapsed profiles C·r/ε at ε = 0.10, 0.15, 0.20 and their ε → 0 extrapolation
    (basis 1, ε², ε⁴) against the exact solution; left normalised by the nominal ε = d/R,
    right by the slope ε_eff = (d + h_c)/R of the cone resting on the rim potential (the
    contact height h_c makes ε_eff/ε = 1 + h_c/(εR) grow as ε → 0, which biases the
    nominal extrapolation)."""
    plt = _plt()
    dc = exact_dcone()
    eps = np.array(sorted(surfaces))
    tt = np.linspace(-math.pi, math.pi, 2001)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharey=True)
    for ax, eff in zip(axes, (False, True)):
        profs, ee = [], []
        for e in eps:
            s = surfaces[e]
            R = s.scene.R
            p = collapsed_profile(s, 0.5 * R, 0.9 * R)
            norm = effective_eps(s) if eff else s.eps
            profs.append(p.Cr / norm)
            ee.append(norm)
            ax.plot(np.degrees(p.theta), p.Cr / norm, ".-", ms=2, lw=0.7,
                    label=f"ε = {e:.2f}" + (f" (ε_eff = {norm:.3f})" if eff else ""))
        if len(eps) >= 3:
            a0 = extrapolate_eps0(np.array(ee), np.array(profs))
            ax.plot(np.degrees(p.theta), a0, "r-", lw=1.5, label="extrapolated to ε → 0")
        ax.plot(np.degrees(tt), dc.curvature_profile(tt), "k-", lw=1.5, label="exact d-cone")
        ax.set_xlabel("θ (deg)")
        ax.set_xlim(-180, 180)
        ax.legend(fontsize=7)
        ax.set_title(f"{name}: C·r/" + ("ε_eff, extrapolated in ε_eff" if eff else "ε, extrapolated in ε"))
    axes[0].set_ylabel("C·r / ε  (r from 0.5R to 0.9R)")
    fig.tight_layout()
    path = Path(out) / f"eps_extrapolation_{name}.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return str(path)


def plot_rim_force(surface: Surface, out, name: str = "lattice") -> str:
    """Rim force per unit angle, with the take-off peaks and the exact take-off azimuths."""
    plt = _plt()
    rf = rim_force_profile(surface)
    tf = takeoff_from_rim_force(rf)
    dc = exact_dcone()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.step(np.degrees(rf.theta), rf.per_angle, where="mid", lw=0.9, label=f"{name}: |f| per radian")
    far = contact_lookup(rf)(rf.theta)
    if far.any():
        ax.axhline(float(np.mean(rf.per_angle[far])), color="gray", ls=":", label="uniform level")
    for t in (tf.minus, tf.plus):
        if math.isfinite(t):
            ax.axvline(math.degrees(t), color="C1", ls="--", lw=1)
    for s in (-1, 1):
        ax.axvline(s * math.degrees(dc.theta_c), color="k", lw=1)
    ax.plot([], [], "C1--", label=f"measured peaks, opening {tf.opening_deg:.1f}°")
    ax.plot([], [], "k-", label=f"exact take-off, opening {dc.opening_angle_deg:.1f}°")
    ax.set_xlabel("θ (deg)")
    ax.set_ylabel("rim force per unit angle")
    ax.set_xlim(-180, 180)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = Path(out) / f"rim_force_{name}.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return str(path)


def plot_stress(surface: Surface, out, name: str = "lattice", fit_range=(0.3, 0.8)) -> str:
    """σ_rr (azimuthal mean), σ_θθ (mean over the central lifted arc, where the rim does
    not push, and r.m.s. over all θ) versus r, log–log, with power-law fits."""
    plt = _plt()
    R, a = surface.scene.R, surface.scene.a
    ps = polar_stress(surface)
    th0 = lifted_centre(surface)
    tg = takeoff_from_gap(surface, th0)
    half = 0.5 * min(abs(tg.minus), abs(tg.plus)) if math.isfinite(tg.opening) else 0.5
    edges = np.arange(0.05 * R, 1.3 * R, a)
    rp = radial_profile(ps, edges)
    rpf = radial_profile(ps, edges, np.abs(wrap(ps.theta - th0)) < half)
    m = (rp["r"] >= fit_range[0] * R) & (rp["r"] <= fit_range[1] * R)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for prof, key, lab, col in ((rp, "srr", "σ_rr (mean over θ)", "C0"),
                                (rpf, "stt", f"|σ_θθ| (mean over |θ| < {math.degrees(half):.0f}°, lifted)", "C3"),
                                (rp, "stt_rms", "σ_θθ (r.m.s. over all θ)", "C2")):
        y = np.abs(prof[key])
        ax.loglog(prof["r"], y, "o", ms=3, color=col, label=lab)
        f = power_law_fit(prof["r"][m], prof[key][m])
        if math.isfinite(f["exponent"]):
            rr = rp["r"][m]
            ax.loglog(rr, f["prefactor"] * rr ** f["exponent"], "-", color=col,
                      label=f"fit r^{f['exponent']:.2f}±{f['stderr']:.2f}")
    ax.axvspan(fit_range[0] * R, fit_range[1] * R, color="0.9", zorder=0, label="fit range")
    ax.axvline(R, color="k", ls=":", lw=1, label="rim")
    ax.set_xlabel("r (distance from the tip)")
    ax.set_ylabel("|stress| (force / length)")
    ax.legend(fontsize=7)
    ax.set_title(f"{name}: type II σ_rr ∝ 1/r, type I σ_θθ ∝ 1/r²")
    fig.tight_layout()
    path = Path(out) / f"stress_{name}.png"
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return str(path)


def render_3d(surface: Surface, out, name: str = "lattice", curvature=None) -> str:
    """Off-screen pyvista view of the d-cone coloured by C·r/ε (clipped)."""
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv
    curv = triangle_curvature(surface) if curvature is None else curvature
    r, _ = surface.polar
    t = surface.triangles
    faces = np.hstack([np.full((len(t), 1), 3), t]).ravel()
    mesh = pv.PolyData(surface.positions, faces)
    val = np.nan_to_num(curv.C * r / max(surface.eps, 1e-12))
    mesh.cell_data["C r / eps"] = np.clip(val, -10, 10)
    pl = pv.Plotter(off_screen=True, window_size=(1000, 800))
    pl.add_mesh(mesh, scalars="C r / eps", cmap="RdBu_r", clim=(-10, 10), show_edges=False)
    ang = np.linspace(0, 2 * np.pi, 361)
    R = surface.scene.R
    ring = np.stack([R * np.cos(ang), R * np.sin(ang), np.zeros_like(ang)], axis=1)
    pl.add_mesh(pv.lines_from_points(ring), color="black", line_width=3)
    pl.camera_position = "iso"
    pl.camera.elevation = 10
    path = Path(out) / f"dcone_3d_{name}.png"
    pl.screenshot(str(path))
    pl.close()
    return str(path)


def make_all(surface: Surface, out_dir, name: str = "lattice", result=None,
             with_eps_series: bool = True) -> list[str]:
    """Write every figure for one model; a figure that fails is logged and skipped."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    curv = triangle_curvature(surface)
    paths = []
    jobs = [lambda: plot_profiles(surface, out, name, curv), lambda: plot_rim_force(surface, out, name),
            lambda: plot_stress(surface, out, name), lambda: render_3d(surface, out, name, curv)]
    if with_eps_series and surface.scene is not None and surface.scene.eps is not None:
        jobs.append(lambda: plot_eps_series(eps_series(surface.scene, name, result), out, name))
    for job in jobs:
        try:
            paths.append(job())
        except Exception:  # noqa: BLE001 - one broken figure must not lose the others
            log.exception("a figure for %s failed", name)
    return paths
