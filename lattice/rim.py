"""The rim-contact law, defined once for both models, and the contact pattern it leaves.

The rim is the circle ρ = R in the plane z = 0.  A point at (x, y, z) with
ρ = sqrt(x² + y²) feels

    U = Cp · H(z) / (s⁸ + ξ⁸),     s² = (ρ − R)² + z²,

a smooth, short-ranged repulsive ring of finite height Cp/ξ⁸ acting only on the
sheet's side (z > 0) of the rim plane (PHYSICS.md §2).  Because the height is finite a
sheet pushed hard enough can pass through it; :func:`pierced` detects that.

Functions take points as an (M, 3) array and return per-point values, so the
lattice applies them to nodes and the FEM to quadrature points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["rim_energy", "rim_gradient", "rim_hessian", "rim_step", "pierced", "ContactPattern",
           "contact_pattern", "ring_height", "rim_barrier"]


def _q_parts(x, R):
    """ρ, s² = (ρ−R)² + z², and the active mask z > 0."""
    rho = np.hypot(x[:, 0], x[:, 1])
    q = (rho - R) ** 2 + x[:, 2] ** 2
    return rho, q, x[:, 2] > 0.0


def rim_energy(x: np.ndarray, R: float, Cp: float, xi: float) -> np.ndarray:
    """Rim energy of each point, shape (M,)."""
    _, q, act = _q_parts(x, R)
    return np.where(act, Cp / (q ** 4 + xi ** 8), 0.0)


def rim_gradient(x: np.ndarray, R: float, Cp: float, xi: float):
    """Per-point energy (M,) and gradient dU/dx (M, 3)."""
    rho, q, act = _q_parts(x, R)
    D = q ** 4 + xi ** 8
    U = np.where(act, Cp / D, 0.0)
    dphi = np.where(act, -4.0 * Cp * q ** 3 / D ** 2, 0.0)
    # ∇q = 2[(1 − R/ρ) x, (1 − R/ρ) y, z]; at ρ = 0 the term is irrelevant (U' ~ R⁻¹⁰)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(rho > 0, 1.0 - R / rho, 0.0)
    gq = 2.0 * np.stack([f * x[:, 0], f * x[:, 1], x[:, 2]], axis=1)
    return U, dphi[:, None] * gq


def rim_hessian(x: np.ndarray, R: float, Cp: float, xi: float) -> np.ndarray:
    """Per-point Hessian d²U/dx² (M, 3, 3)."""
    rho, q, act = _q_parts(x, R)
    D = q ** 4 + xi ** 8
    dphi = np.where(act, -4.0 * Cp * q ** 3 / D ** 2, 0.0)
    d2phi = np.where(act, -12.0 * Cp * q ** 2 / D ** 2 + 32.0 * Cp * q ** 6 / D ** 3, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        safe = rho > 0
        f = np.where(safe, 1.0 - R / rho, 0.0)
        g3 = np.where(safe, R / rho ** 3, 0.0)
    gq = 2.0 * np.stack([f * x[:, 0], f * x[:, 1], x[:, 2]], axis=1)
    Hq = np.zeros((len(x), 3, 3))
    xy = x[:, :2]
    Hq[:, :2, :2] = 2.0 * (f[:, None, None] * np.eye(2) + g3[:, None, None] * xy[:, :, None] * xy[:, None, :])
    Hq[:, 2, 2] = 2.0
    return d2phi[:, None, None] * gq[:, :, None] * gq[:, None, :] + dphi[:, None, None] * Hq


def rim_step(x: np.ndarray, R: float, Cp: float, xi: float) -> np.ndarray:
    """The energy each point gains at once when it rises through the rim plane: the
    step H(z) switches its rim term on at z = 0, worth Cp/((ρ − R)⁸ + ξ⁸) there."""
    rho = np.hypot(x[:, 0], x[:, 1])
    return Cp / ((rho - R) ** 8 + xi ** 8)


def rim_barrier(Cp: float, xi: float) -> dict:
    """Height Cp/ξ⁸ of the rim potential and the largest force it can exert on one point."""
    # |dU/ds| = 8 Cp s⁷/(s⁸+ξ⁸)² peaks at s⁸ = (7/9) ξ⁸
    s = xi * (7.0 / 9.0) ** 0.125
    fmax = 8.0 * Cp * s ** 7 / (s ** 8 + xi ** 8) ** 2
    return {"height": Cp / xi ** 8, "max_force": fmax, "at_distance": s}


def pierced(x: np.ndarray, R: float) -> np.ndarray:
    """Mask of points that have passed through the rim: outside the container (ρ > R) but
    below the rim plane.  A sheet that rests on the rim has none."""
    rho = np.hypot(x[:, 0], x[:, 1])
    return (rho > R) & (x[:, 2] < 0.0)


@dataclass(frozen=True)
class ContactPattern:
    """Where the sheet touches the rim, read from the sheet's height over the ring.

    Attributes
    ----------
    lobes : int
        Number of separate lifted arcs: 1 for a d-cone, 0 for a cone resting on the
        whole rim, −1 when the sheet is nowhere near the rim.
    buckle_azimuth : float
        Centre of the highest lifted arc (rad, in (−π, π]); NaN without one.
    lifted_width : float
        Angular width of that arc (rad).
    height : (nbins,) array
        Height of the sheet over the ring, z at ρ = R, per azimuthal bin.
    contact : (nbins,) bool
        Bins counted as resting on the rim.
    """

    lobes: int
    buckle_azimuth: float
    lifted_width: float
    height: np.ndarray
    contact: np.ndarray


def ring_height(x: np.ndarray, R: float, nbins: int, band: float = 2.0) -> np.ndarray:
    """Height of the surface at ρ = R in ``nbins`` azimuthal bins: per bin, a straight
    line z = c₀ + c₁(ρ − R) fitted to the points with |ρ − R| < ``band``; NaN for an
    empty bin."""
    rho = np.hypot(x[:, 0], x[:, 1])
    m = np.abs(rho - R) < band
    th = np.arctan2(x[m, 1], x[m, 0])
    b = np.floor((th + math.pi) / (2 * math.pi) * nbins).astype(int) % nbins
    u, z = rho[m] - R, x[m, 2]
    S = lambda w: np.bincount(b, w, nbins)  # noqa: E731
    n, su, suu, sz, suz = S(np.ones_like(u)), S(u), S(u * u), S(z), S(u * z)
    det = n * suu - su * su
    with np.errstate(invalid="ignore", divide="ignore"):
        c0 = np.where(det > 1e-12, (suu * sz - su * suz) / det, sz / n)
    return np.where(n > 0, c0, np.nan)


def contact_pattern(x: np.ndarray, R: float, a: float = 1.0, nbins: int | None = None,
                    rel_threshold: float = 0.25, min_lift: float = 1.0,
                    min_arc_bins: int = 2) -> ContactPattern:
    """Count the lifted arcs of the sheet over the rim.

    The height h(θ) of the sheet over the ring is taken per bin (:func:`ring_height`);
    the contact height h_c is its 10th percentile.  A bin is lifted when
    h > h_c + max(``min_lift``·a, ``rel_threshold``·(max h − h_c)); so an arc counts
    as a lobe when it rises a lattice spacing and a quarter of the main lobe's rise.
    Arcs narrower than ``min_arc_bins`` bins are not counted.  By default a bin spans
    about 3 lattice spacings of the rim.
    """
    if nbins is None:
        nbins = int(np.clip(round(2 * math.pi * R / (3 * a)), 12, 120))
    h = ring_height(x, R, nbins, band=2.0 * a)
    if np.all(np.isnan(h)):
        return ContactPattern(-1, math.nan, math.nan, h, np.zeros(nbins, bool))
    h = np.where(np.isnan(h), np.nanmax(h), h)
    hc = np.percentile(h, 10)
    thr = hc + max(min_lift * a, rel_threshold * (h.max() - hc))
    contact = h <= thr
    if contact.all():
        return ContactPattern(0, math.nan, 0.0, h, contact)
    # runs of lifted bins on the circle: rotate so that bin 0 is in contact
    shift = int(np.flatnonzero(contact)[0])
    lifted = ~np.roll(contact, -shift)
    edges = np.diff(np.concatenate([[0], lifted.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    widths = ends - starts
    keep = widths >= min_arc_bins
    lobes = int(keep.sum())
    if lobes == 0:
        return ContactPattern(0, math.nan, 0.0, h, contact)
    hr = np.roll(h, -shift)
    peak = [hr[s:e].max() if k else -np.inf for s, e, k in zip(starts, ends, keep)]
    w = int(np.argmax(peak))
    # azimuth: lift-weighted circular mean over the arc, finer than one bin
    idx = (np.arange(starts[w], ends[w]) + shift) % nbins
    centres = -math.pi + (idx + 0.5) * 2 * math.pi / nbins
    wt = h[idx] - thr
    az = math.atan2(float(np.sum(wt * np.sin(centres))), float(np.sum(wt * np.cos(centres))))
    return ContactPattern(lobes, az, widths[w] * 2 * math.pi / nbins, h, contact)
