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

__all__ = ["rim_energy", "rim_gradient", "rim_hessian", "rim_hessian_psd", "rim_step", "pierced", "ContactPattern",
           "contact_pattern", "ring_height", "ring_nbins", "ring_bin_centres", "rim_barrier"]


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
    g = np.empty((len(x), 3))
    g[:, 0] = dphi * (2.0 * (f * x[:, 0]))
    g[:, 1] = dphi * (2.0 * (f * x[:, 1]))
    g[:, 2] = dphi * (2.0 * x[:, 2])
    return U, g


def _phi_derivatives(q, act, Cp: float, xi: float):
    """φ'(q) and φ''(q) of the law φ = Cp/(q⁴ + ξ⁸), zero where inactive."""
    D = q ** 4 + xi ** 8
    dphi = np.where(act, -4.0 * Cp * q ** 3 / D ** 2, 0.0)
    d2phi = np.where(act, -12.0 * Cp * q ** 2 / D ** 2 + 32.0 * Cp * q ** 6 / D ** 3, 0.0)
    return dphi, d2phi


def rim_hessian(x: np.ndarray, R: float, Cp: float, xi: float) -> np.ndarray:
    """Per-point Hessian d²U/dx² (M, 3, 3)."""
    rho, q, act = _q_parts(x, R)
    dphi, d2phi = _phi_derivatives(q, act, Cp, xi)
    with np.errstate(divide="ignore", invalid="ignore"):
        safe = rho > 0
        f = np.where(safe, 1.0 - R / rho, 0.0)
        g3 = np.where(safe, R / rho ** 3, 0.0)
    gq = (2.0 * (f * x[:, 0]), 2.0 * (f * x[:, 1]), 2.0 * x[:, 2])
    # H = φ''∇q∇qᵀ + φ'∇²q, ∇²q = 2(f δᵢⱼ + g3 xᵢxⱼ) in the plane, 2 along z, 0 across;
    # entry by entry (three times faster than (M, 3, 3) broadcasts, the same numbers)
    out = np.empty((len(x), 3, 3))
    for i in range(3):
        di = d2phi * gq[i]
        for j in range(3):
            v = di * gq[j]
            if i < 2 and j < 2:
                h = g3 * x[:, i] * x[:, j]
                v += dphi * (2.0 * (h + f if i == j else h))
            elif i == j:
                v += dphi * 2.0
            out[:, i, j] = v
    return out


def rim_hessian_psd(x: np.ndarray, R: float, Cp: float, xi: float) -> np.ndarray:
    """The positive semidefinite part of :func:`rim_hessian` per point (M, 3, 3): its
    negative eigenvalues set to zero (the convexified Newton step's rim term), from the
    law's own eigenvectors instead of a numerical eigensolver.  U = φ(q) with
    q = (ρ − R)² + z², so H = φ''∇q∇qᵀ + φ'∇²q, ∇q = 2√q u and ∇²q = 2 in the plane of
    e_ρ and e_z, 2(1 − R/ρ) along e_θ: the eigenvectors are u = ((ρ − R)e_ρ + z e_z)/√q,
    w = (z e_ρ − (ρ − R)e_z)/√q and e_θ, with eigenvalues 4qφ'' + 2φ', 2φ' and
    2φ'(1 − R/ρ).  Zero below the rim plane, like the law; on the axis (ρ = 0, where e_ρ
    is not defined) the eigensolver's."""
    x = np.asarray(x, dtype=float)
    rho, q, act = _q_parts(x, R)
    dphi, d2phi = _phi_derivatives(q, act, Cp, xi)
    axis = rho <= 1e-12 * max(R, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        er = np.where(axis[:, None], np.array([1.0, 0.0]), x[:, :2] / rho[:, None])
        sq = np.sqrt(np.where(act, q, 1.0))
        f = np.where(axis, 0.0, 1.0 - R / rho)
    a, z = (rho - R) / sq, x[:, 2] / sq
    # the three eigenpairs, vectors by components (None: a component that is zero)
    pairs = ((np.maximum(4.0 * q * d2phi + 2.0 * dphi, 0.0), (a * er[:, 0], a * er[:, 1], z)),
             (np.maximum(2.0 * dphi, 0.0), (z * er[:, 0], z * er[:, 1], -a)),
             (np.maximum(2.0 * dphi * f, 0.0), (-er[:, 1], er[:, 0], None)))
    out = np.empty((len(x), 3, 3))
    for i in range(3):
        for j in range(3):
            terms = [(lam * v[i]) * v[j] for lam, v in pairs if v[i] is not None and v[j] is not None]
            out[:, i, j] = sum(terms[1:], terms[0])
    if axis.any():
        lam, V = np.linalg.eigh(rim_hessian(x[axis], R, Cp, xi))
        out[axis] = np.einsum("mij,mj,mkj->mik", V, np.maximum(lam, 0.0), V)
    return out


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
    """Where the sheet touches the rim and where it is lifted off, read from the sheet's
    height over the ring (:func:`contact_pattern`, the one definition the solvers and
    the measurements use).

    Attributes
    ----------
    lobes : int
        Number of lifted arcs that count as lobes: 1 for a d-cone, 0 for a cone resting
        on the whole rim, −1 when the sheet is nowhere near the rim.
    centre : float
        Centre of the main (highest) lifted arc (rad, in (−π, π]), whether or not it
        counts as a lobe; NaN when the ring is level (or empty).
    width : float
        Angular width of that arc (rad); NaN when the ring is level (or empty).
    height : (nbins,) array
        Height of the sheet over the ring, z at ρ = R, per azimuthal bin.
    contact : (nbins,) bool
        Bins not lifted (resting on the rim).
    """

    lobes: int
    centre: float
    width: float
    height: np.ndarray
    contact: np.ndarray

    @property
    def buckle_azimuth(self) -> float:
        """The main lobe's centre (rad); NaN without a lobe (the solvers' result)."""
        return self.centre if self.lobes >= 1 else math.nan

    @property
    def lifted_width(self) -> float:
        """The main lobe's width (rad); 0 without a lobe, NaN without a ring."""
        return self.width if self.lobes >= 1 else (0.0 if self.lobes == 0 else math.nan)


def ring_nbins(R: float, a: float = 1.0) -> int:
    """The default number of azimuthal ring bins: one per about 1.5 lattice spacings of
    rim, 24 to 360."""
    return int(np.clip(round(2 * math.pi * R / (1.5 * a)), 24, 360))


def ring_bin_centres(nbins: int) -> np.ndarray:
    """Azimuths (rad) of the centres of the ``nbins`` ring bins of :func:`ring_height`."""
    return -math.pi + (np.arange(nbins) + 0.5) * 2 * math.pi / nbins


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


def _fill_empty_bins(h: np.ndarray) -> np.ndarray:
    """The ring heights with each empty (NaN) bin given the height interpolated, along
    the circle, between the nearest non-empty bins on either side.

    A bin is empty where no point of the surface lies within the band about ρ = R.  At
    the centre of a lobe lifted steeply (ε = 0.25 on a thick sheet) the sheet turns up
    before it reaches the rim, so a run of bins there is empty between lifted ones and
    is lifted; a stray empty bin of a coarse mesh takes its neighbours' state.  (Taken
    as the lowest height, such a run split one lobe into two narrow ones.)"""
    empty = np.isnan(h)
    if not empty.any() or empty.all():
        return h
    n = len(h)
    idx = np.flatnonzero(~empty)
    # periodic interpolation: the known bins repeated one turn either side
    xs = np.concatenate([idx - n, idx, idx + n])
    ys = np.tile(h[idx], 3)
    out = h.copy()
    out[empty] = np.interp(np.flatnonzero(empty), xs, ys)
    return out


def contact_pattern(x: np.ndarray, R: float, a: float = 1.0, nbins: int | None = None,
                    rel_threshold: float = 0.25, min_lift: float = 1.0,
                    min_arc_bins: int = 4) -> ContactPattern:
    """The lifted arcs of the sheet over the rim: their number, the main one's centre
    and width (the one definition; :func:`comparisons.measures.profiles.lifted_centre` is its
    ``centre``).

    The height h(θ) of the sheet over the ring is taken per bin (:func:`ring_height`,
    ``nbins`` default :func:`ring_nbins`, band 2a; an empty bin takes the height
    interpolated between its nearest non-empty bins, :func:`_fill_empty_bins`);
    the contact height h_c is its 25th percentile.  A bin is lifted when h − h_c
    exceeds ``rel_threshold`` of the maximum of h − h_c; the lifted arcs are the runs of
    lifted bins on the circle.  The main arc is the one around the highest bin, its
    centre the circular mean of its bin centres weighted by h − h_c.  An arc counts as a
    lobe when it spans at least ``min_arc_bins`` bins (about 6a of rim by default) and
    rises more than ``min_lift``·a above h_c, so the ripple of a sheet resting on the
    whole rim is no lobe.
    """
    if nbins is None:
        nbins = ring_nbins(R, a)
    h = ring_height(x, R, nbins, band=2.0 * a)
    if np.all(np.isnan(h)):
        return ContactPattern(-1, math.nan, math.nan, h, np.zeros(nbins, bool))
    h = _fill_empty_bins(h)
    ex = h - np.percentile(h, 25)
    if not ex.max() > 0:
        return ContactPattern(0, math.nan, math.nan, h, np.ones(nbins, bool))
    i0 = int(np.argmax(ex))
    lifted = ex > rel_threshold * ex[i0]
    # runs of lifted bins on the circle: rotate so that bin 0 is in contact (one is: at
    # least a quarter of the bins have h ≤ h_c)
    shift = int(np.flatnonzero(~lifted)[0])
    lr = np.roll(lifted, -shift)
    edges = np.diff(np.concatenate([[0], lr.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    exr = np.roll(ex, -shift)
    lobes = int(sum(e - s >= min_arc_bins and exr[s:e].max() > min_lift * a for s, e in zip(starts, ends)))
    # the main arc, and its centre: the (h − h_c)-weighted circular mean, finer than a bin
    m = int(np.flatnonzero((starts <= (i0 - shift) % nbins) & ((i0 - shift) % nbins < ends))[0])
    arc = np.sort((np.arange(starts[m], ends[m]) + shift) % nbins)
    th = ring_bin_centres(nbins)
    centre = float(np.angle(np.sum(ex[arc] * np.exp(1j * th[arc]))))
    return ContactPattern(lobes, centre, len(arc) * 2 * math.pi / nbins, h, ~lifted)
