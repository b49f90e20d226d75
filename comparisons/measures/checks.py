"""Where a discretisation stops being a continuum sheet, measured on a solved surface:
the lattice's core curvature, the rim potential's resolution, the slopes outside the core
(what :mod:`comparisons.stability` probes), and the first crossing of a threshold.
"""

from __future__ import annotations

import math

import numpy as np

from .core_size import core_radius
from .curvature import triangle_curvature
from .surface import Surface

__all__ = ["core_curvature_check", "rim_resolution", "slope_check", "first_crossing",
           "CORE_WARN", "CORE_LIMIT", "RIM_RESOLVED"]

CORE_WARN = 0.3    # |C|·a above which a triangle is no longer a piece of a continuum sheet
CORE_LIMIT = 0.5   # PHYSICS.md §2: in the core |C|·a can approach 0.5
#: FEM rim-band element size over ξ above which the rim law is not resolved (measured by
#: the ``rim`` regime on the small preset; see the README)
RIM_RESOLVED = 2.0


def core_curvature_check(surface: Surface, warn: float = CORE_WARN, limit: float = CORE_LIMIT,
                         core: float = 0.5) -> dict:
    """How far from the tip the lattice is not a continuum sheet.

    From the common curvature fit (PHYSICS.md §4), over the inner region r < ``core``·R (the
    core and the inner cone; the sheet's bend over the rim, whose radius is set by ξ,
    is reported apart as ``max_curvature_a_outer``): max |C|·a, and the largest distance
    from the tip of a triangle with |C|·a > ``warn`` (``r_warn``) and > ``limit``
    (``r_limit``), in units of a.  Measurements at r < ``r_warn`` read the lattice, not
    the sheet.  ``status`` is "ok", "warn" (max above ``warn``) or "fail" (above
    ``limit``).
    """
    sc = surface.scene
    a = getattr(sc, "a", 1.0)
    C = np.abs(triangle_curvature(surface).C) * a
    r, _ = surface.polar
    ok = np.isfinite(C)
    inner = ok & (r < core * sc.R)
    cmax = float(C[inner].max()) if inner.any() else math.nan
    outer = ok & ~inner
    cout = float(C[outer].max()) if outer.any() else math.nan

    def reach(th):
        m = inner & (C > th)
        return float(r[m].max() / a) if m.any() else 0.0
    status = "fail" if cmax > limit else ("warn" if cmax > warn else "ok")
    return {"max_curvature_a": cmax, "max_curvature_a_outer": cout, "r_warn": reach(warn),
            "r_limit": reach(limit), "frac_warn": float(np.mean(C[inner] > warn)) if inner.any() else math.nan,
            "status": status,
            "message": (f"max |C|·a = {cmax:.3g} for r < {core:g} R; |C|·a > {warn:g} out to "
                        f"r = {reach(warn):.1f} a, > {limit:g} out to r = {reach(limit):.1f} a")}


def rim_resolution(surface: Surface, resolved: float = RIM_RESOLVED) -> dict:
    """Whether the discretisation resolves the rim potential of width ξ.

    ``element_size`` is the median edge length of the reference triangles with a vertex
    within 2ξ (at least a) of the rim ring; ``ratio`` = element_size/ξ.  The rim law acts
    over a band of a few ξ; an element much wider than that carries the contact on one
    row of vertices, whose rim force then jumps from node to node (``carriers_per_rad``:
    nodes carrying 1 % of the largest rim force, per radian of contact).
    """
    sc = surface.scene
    P = surface.reference
    rho = np.hypot(P[:, 0], P[:, 1])
    near = np.abs(rho - sc.R) < max(2.0 * sc.xi, sc.a)
    t = surface.triangles[np.any(near[surface.triangles], axis=1)]
    e = np.linalg.norm(P[t[:, [1, 2, 0]]] - P[t], axis=2).ravel()
    size = float(np.median(e)) if e.size else math.nan
    f = np.linalg.norm(surface.rim_force, axis=1)
    carriers = int(np.sum(f > 0.01 * f.max())) if f.max() > 0 else 0
    ratio = size / sc.xi
    return {"element_size": size, "xi": sc.xi, "ratio": ratio, "carriers": carriers,
            "carriers_per_rad": carriers / (2 * math.pi), "resolved": bool(ratio <= resolved),
            "message": (f"rim-band element size {size:.3g} = {ratio:.2g} ξ "
                        + ("(resolved)" if ratio <= resolved else f"> {resolved:g} ξ: the rim law is not resolved"))}


def slope_check(surface: Surface, r_min: float | None = None, warn: float = 0.3) -> dict:
    """The largest slope |∇z| of the sheet outside the core, r ≥ ``r_min`` (default
    2 R_c, :func:`comparisons.measures.core_size.core_radius`) and inside the rim: where FvK's
    small-slope strain ½∇w⊗∇w must hold for the d-cone's shape.  Per triangle from the
    linear interpolant of z over the reference positions; works on either model.

    (The FEM's own max|∇w| is taken over the whole plate and is set by the point load
    at the tip: 0.35 already at ε = 0.03 on a small scene, so it does not tell ε apart.)
    """
    sc = surface.scene
    r_min = 2.0 * core_radius(sc) if r_min is None else r_min
    P = surface.reference[surface.triangles]
    z = surface.positions[surface.triangles, 2]
    D = np.stack([P[:, 1, :2] - P[:, 0, :2], P[:, 2, :2] - P[:, 0, :2]], axis=1)
    dz = np.stack([z[:, 1] - z[:, 0], z[:, 2] - z[:, 0]], axis=1)
    g = np.linalg.solve(D, dz[..., None])[..., 0]
    slope = np.hypot(g[:, 0], g[:, 1])
    rr = np.hypot(*(P.mean(axis=1)[:, :2] - surface.reference[surface.tip, :2]).T)
    m = (rr >= r_min) & (rr <= sc.R)
    smax = float(slope[m].max()) if m.any() else math.nan
    return {"max_slope_outside_core": smax, "r_min": r_min, "small_slope": bool(smax <= warn),
            "message": f"max |∇z| = {smax:.3g} for {r_min:.3g} ≤ r ≤ R"
                       + ("" if smax <= warn else f" > {warn:g}: outside FvK's small-slope range")}


def first_crossing(x, y, level: float):
    """The x where y first reaches ``level`` (linear interpolation; x ascending in the
    order given).  None when it never does; x[0] when it already does at the start."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    for i in range(len(x)):
        if np.isfinite(y[i]) and y[i] >= level:
            if i == 0 or not np.isfinite(y[i - 1]):
                return float(x[i])
            return float(x[i - 1] + (level - y[i - 1]) * (x[i] - x[i - 1]) / (y[i] - y[i - 1]))
    return None
