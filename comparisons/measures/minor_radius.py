r"""The minor radius of the crescent: the section of the d-cone through the tip along the
buckle direction, scaled by R_c (PHYSICS.md §4).

The vertical plane through the tip that contains the buckle direction e = (cos θ₀,
sin θ₀) (θ₀ the lifted centre, :func:`comparisons.measures.profiles.lifted_centre`) cuts every
triangle that straddles it in a segment; the end points, as (s, z) with s = (x − x_tip)·e,
trace the section exactly (piecewise linear between the lattice's nodes).  s > 0 runs up
the lifted ridge, s < 0 down the contact side.  In this frame (z up) the tip is the
lowest point of the section; the literature draws the scene mirrored (z → −z), where it
is the peak.

The crescent's minor radius is the radius of curvature of the section at its extreme of
curvature near the tip: a quadratic z = c₀ + c₁u + c₂u² (u = s − s*) fitted to the
section over |u| ≤ w (default w = max(R_c, 2a): along a lattice line the section
has a point per a) around the point s* of largest
curvature within |s| ≤ 3R_c, radius (1 + c₁²)^{3/2}/|2c₂|.  Scaled by R_c, the sections of
different thicknesses collapse if the core has one shape.
"""

from __future__ import annotations

import math

import numpy as np

from .profiles import lifted_centre
from .surface import Surface

__all__ = ["section", "minor_radius"]


def section(surface: Surface, theta0: float | None = None):
    """(s, z − z_tip) of the section through the tip along the buckle direction, sorted by s."""
    th0 = lifted_centre(surface) if theta0 is None else theta0
    e = np.array([math.cos(th0), math.sin(th0)])
    n = np.array([-e[1], e[0]])
    tip = surface.positions[surface.tip]
    P = surface.positions
    d = (P[:, :2] - tip[:2]) @ n
    pts = []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        a, b = surface.triangles[:, i], surface.triangles[:, j]
        cross = (d[a] * d[b] < 0)
        a, b = a[cross], b[cross]
        w = d[a] / (d[a] - d[b])
        pts.append(P[a] + w[:, None] * (P[b] - P[a]))
    on = np.abs(d) < 1e-12
    pts.append(P[on])
    X = np.concatenate(pts)
    s = (X[:, :2] - tip[:2]) @ e
    z = X[:, 2] - tip[2]
    key = np.round(s, 9)
    _, idx = np.unique(key, return_index=True)
    order = idx[np.argsort(s[idx])]
    return s[order], z[order]


def _quad(s, z):
    X = np.stack([np.ones_like(s), s, s * s], axis=1)
    c, *_ = np.linalg.lstsq(X, z, rcond=None)
    return c


def minor_radius(surface: Surface, R_c: float, theta0: float | None = None,
                 window: float | None = None) -> dict:
    """Radius of curvature of the section at its curvature extreme near the tip.

    Returns ``radius``, ``s_peak`` (where), ``radius_over_Rc``, and the section ``s``, ``z``.
    """
    a = getattr(surface.scene, "a", 1.0)
    if not (R_c > 0 and math.isfinite(R_c)):
        raise ValueError(f"R_c must be positive and finite, got {R_c!r}")
    s, z = section(surface, theta0)
    w = max(R_c, 2.0 * a) if window is None else window
    best = None
    for s0 in s[np.abs(s) <= 3 * R_c]:
        m = np.abs(s - s0) <= w
        if m.sum() < 3:       # three points fix the quadratic
            continue
        c = _quad(s[m] - s0, z[m])
        k = 2 * c[2] / (1 + c[1] ** 2) ** 1.5
        if best is None or abs(k) > abs(best[1]):
            best = (s0, k, c)
    if best is None:
        raise ValueError("the section has too few points near the tip for a curvature fit")
    s0, k, c = best
    rad = 1.0 / abs(k)
    return {"radius": float(rad), "s_peak": float(s0), "radius_over_Rc": float(rad / R_c),
            "curvature": float(k), "window": float(w), "s": s, "z": z}
