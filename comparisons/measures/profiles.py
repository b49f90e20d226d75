r"""Azimuthal profiles of the curvature, C·r and C·r/ε, at fixed distance r from the tip.

r is the 3-D distance of a triangle's centroid from the tip (the generator length of a
cone, equal to the reference distance for an inextensible sheet), θ its azimuth about
the z axis measured from the centre of the lifted region θ₀, which is found from the
solution (:func:`lifted_centre`), never assumed.  For an ideal d-cone (Cerda &
Mahadevan, PRL 80, 2358 (1998)) C·r depends on θ only, so the profiles at different r
collapse; on the contact arc C·r/ε is that of the circular cone, −1/sqrt(1+ε²).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from lattice.rim import contact_pattern, ring_bin_centres, ring_height, ring_nbins

from .curvature import Curvature, triangle_curvature
from .surface import Surface

log = logging.getLogger(__name__)

__all__ = ["Profile", "lifted_centre", "ring_gap", "azimuthal_profile", "wrap", "effective_eps",
           "profile_rms"]


def wrap(theta):
    """Angles folded into (−π, π]."""
    return np.angle(np.exp(1j * np.asarray(theta, float)))


def ring_gap(surface: Surface, nbins: int | None = None):
    """Height of the sheet over the rim ring, z at ρ = R, per azimuthal bin.

    Returns (θ_bin_centres, height) in the lab azimuth (not shifted); the bins and the
    per-bin line fit are :func:`lattice.rim.ring_height`'s (default
    :func:`lattice.rim.ring_nbins`), those of :func:`lattice.rim.contact_pattern`.
    """
    sc = surface.scene
    a = getattr(sc, "a", 1.0)
    if nbins is None:
        nbins = ring_nbins(sc.R, a)
    h = ring_height(surface.positions, sc.R, nbins, band=2.0 * a)
    return ring_bin_centres(nbins), h


def lifted_centre(surface: Surface, nbins: int | None = None) -> float:
    """Azimuth θ₀ of the centre of the (highest) lifted region (rad, lab frame): the main
    lifted arc's centre of :func:`lattice.rim.contact_pattern`, the one definition the
    solvers report as ``buckle_azimuth``.

    The sheet's height over the rim ring h(θ) is measured per bin (:func:`ring_gap`);
    the contact height h_c is its 25th percentile.  The lifted arc is the run of bins
    around the highest one where h − h_c exceeds a quarter of its maximum, and θ₀ is
    the circular mean of the bins of that arc weighted by (h − h_c).  Only that arc
    counts, so a state with several lobes still gets the centre of its main one, and a
    barely lifted sheet (no lobe for the solvers) still gets one.
    """
    sc = surface.scene
    cp = contact_pattern(surface.positions, sc.R, getattr(sc, "a", 1.0), nbins)
    if not math.isfinite(cp.centre):
        log.warning("no lifted region found over the rim; θ₀ = 0")
        return 0.0
    return cp.centre


def contact_height(surface: Surface, theta0: float | None = None, in_contact=None) -> float:
    """The contact height h_c: the height above the rim plane at which the sheet rides
    on the rim potential, the median ring height (:func:`ring_gap`) over the contact arc.
    ``in_contact(θ)`` (θ from the lifted centre) gives the arc, e.g. the rim force's
    (:func:`comparisons.measures.angles.contact_lookup`, as the measurement uses); default
    |θ| > π/2, which needs no rim-force profile."""
    th0 = lifted_centre(surface) if theta0 is None else theta0
    th, h = ring_gap(surface)
    rel = wrap(th - th0)
    arc = in_contact(rel) if in_contact is not None else np.abs(rel) > math.pi / 2
    return float(np.nanmedian(h[arc]))


def effective_eps(surface: Surface, theta0: float | None = None, in_contact=None) -> float:
    """Slope (d + h_c)/R of the cone that actually rests on the rim: the sheet floats on
    the rim potential at the contact height h_c (:func:`contact_height`), not on z = 0."""
    return surface.eps + contact_height(surface, theta0, in_contact) / surface.scene.R


@dataclass(frozen=True)
class Profile:
    """An azimuthal profile at radius ``r``.

    Attributes
    ----------
    r : float
        Radius (distance from the tip) of the band.
    theta : (nbins,) bin centres, θ = 0 at the centre of the lifted region.
    Cr : (nbins,) mean of C·r of the triangles in each bin (NaN where empty).
    Cr_eps : (nbins,) C·r/ε.
    count : (nbins,) triangles per bin.
    eps : float
    """

    r: float
    theta: np.ndarray
    Cr: np.ndarray
    Cr_eps: np.ndarray
    count: np.ndarray
    eps: float

    @property
    def dtheta(self) -> float:
        return float(self.theta[1] - self.theta[0])


def _bin(theta, values, nbins):
    b = np.floor((wrap(theta) + math.pi) / (2 * math.pi) * nbins).astype(int) % nbins
    cnt = np.bincount(b, minlength=nbins)
    s = np.bincount(b, values, minlength=nbins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(cnt > 0, s / np.maximum(cnt, 1), np.nan)
    centres = -math.pi + (np.arange(nbins) + 0.5) * 2 * math.pi / nbins
    return centres, mean, cnt


def azimuthal_profile(surface: Surface, r: float, theta0: float | None = None,
                      curvature: Curvature | None = None, nbins: int = 120,
                      band: float | None = None) -> Profile:
    """C·r versus θ over the triangles with |r_t − r| < ``band`` (default a).

    Parameters
    ----------
    r : float
        Distance from the tip.
    theta0 : float, optional
        Lab azimuth of θ = 0; default :func:`lifted_centre`.
    nbins : int
        Azimuthal bins over 2π (default 3° each).
    """
    if curvature is None:
        curvature = triangle_curvature(surface)
    if theta0 is None:
        theta0 = lifted_centre(surface)
    a = getattr(surface.scene, "a", 1.0)
    band = a if band is None else band
    rt, tht = surface.polar
    m = (np.abs(rt - r) < band) & np.isfinite(curvature.C)
    if not m.any():
        raise ValueError(f"no triangles at r = {r} ± {band}")
    centres, mean, cnt = _bin(tht[m] - theta0, curvature.C[m] * rt[m], nbins)
    eps = surface.eps
    return Profile(r=float(r), theta=centres, Cr=mean, Cr_eps=mean / eps, count=cnt, eps=eps)


def collapsed_profile(surface: Surface, r_lo: float, r_hi: float, theta0: float | None = None,
                      curvature: Curvature | None = None, nbins: int = 120) -> Profile:
    """C·r versus θ averaged over all triangles with r_lo ≤ r ≤ r_hi (the d-cone collapse)."""
    if curvature is None:
        curvature = triangle_curvature(surface)
    if theta0 is None:
        theta0 = lifted_centre(surface)
    rt, tht = surface.polar
    m = (rt >= r_lo) & (rt <= r_hi) & np.isfinite(curvature.C)
    centres, mean, cnt = _bin(tht[m] - theta0, curvature.C[m] * rt[m], nbins)
    eps = surface.eps
    return Profile(r=0.5 * (r_lo + r_hi), theta=centres, Cr=mean, Cr_eps=mean / eps, count=cnt, eps=eps)


__all__.append("collapsed_profile")


def profile_rms(ref: np.ndarray, other: np.ndarray) -> float:
    """RMS of ``other − ref`` over the bins where both are finite, relative to the peak
    |ref| (the value at the centre of the lifted region).  NaN without common bins."""
    ref, other = np.asarray(ref, float), np.asarray(other, float)
    ok = np.isfinite(ref) & np.isfinite(other)
    if ok.sum() < 3:
        return math.nan
    peak = float(np.nanmax(np.abs(ref)))
    return float(np.sqrt(np.mean((other[ok] - ref[ok]) ** 2)) / peak) if peak > 0 else math.nan
