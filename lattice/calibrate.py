r"""Continuum constants of the Seung–Nelson lattice, measured from the lattice itself.

The lattice energy (PHYSICS.md §2, :mod:`lattice.energy`)

.. math::

    E = \sum_{\rm bonds} \frac{k}{2}(|x_i - x_j| - a)^2
      + \sum_{\rm hinges} J\,(1 - n_1\cdot n_2)

is matched, for slowly varying deformations, to the continuum plate of PHYSICS.md §3,

.. math::

    f = \frac{Y h}{2(1-\nu^2)}\left[(1-\nu)\,e:e + \nu\,({\rm tr}\,e)^2\right]
      + \frac{\kappa}{2}\,(\Delta w)^2 + \kappa_G \det\nabla\nabla w ,

f an energy per unit *reference* area.  The four constants are measured here with
the library's own energy functions; nothing below assumes the answer.

Bending (κ, κ_G)
----------------
A patch is placed on a surface of curvature tensor C ∝ 1/ρ and the bending energy
per reference area f_b is read off.  A node carries area A₀ = (√3/2)a² and one bond
(hence one hinge) of each of the three lattice directions, so with Ē_d the mean
hinge energy of direction d,

.. math::  f_b = \frac{1}{A_0}\sum_{d=1}^{3} \bar E_d .

* **Cylinder** of radius ρ, the patch wrapped isometrically (arc length kept),
  axis at angle α to a bond: f_b = κ/(2ρ²).  A lattice translation maps to a
  rigid motion of the cylinder, so every hinge of one direction has the *same*
  energy: the measurement has no boundary effect at all.  Done for α = 0 (axis
  along a bond), α = 90° (axis perpendicular to a bond) and α = 15° (generic).
* **Saddle** z = (x² − y²)/(2ρ) and **sphere** of radius ρ (nodes lifted
  vertically onto it): the hinges whose midpoint lies within r₀ of the apex give
  f_b = −κ_G/ρ² (saddle: Δw = 0, det = −1/ρ²) and f_b = 2κ/ρ² + κ_G/ρ² (sphere).
  The saddle gives κ_G alone; the sphere, combined with κ, checks it.

Positions are prescribed, not relaxed in-plane: the wrap strains bonds only at
O((a/ρ)²) (chord against arc) or O((r/ρ)²) (vertical lift), and relaxing them changes f_b at
relative O((a/ρ)²) too, which the extrapolation below removes.

f_b ρ² is even in 1/ρ (a mirror image has the same energy), so
f_b ρ² = c₀ + c₁ (a/ρ)² + c₂ (a/ρ)⁴ + …; it is evaluated at several ρ and
extrapolated to ρ → ∞ by a polynomial fit in 1/ρ².  The finite size of the apex
disc contributes O((r₀/ρ)²), removed by the same extrapolation.

Closed form (small curvature).  Lift the lattice to z = ½ Xᵀ C X.  For the hinge
on edge e (unit ê, length a) with ŝ ⊥ ê in the plane, the two flat triangles
interpolate z linearly; their slopes differ only across the edge, by

.. math::

    \theta_e = \frac{z_u + z_v - z_p - z_q}{\sqrt3 a/2}
             = \frac{a}{2\sqrt3}\,(3 C_{ss} - C_{ee}) ,

exact for a quadratic z.  Summing J θ_e²/2 over the three directions (120° apart
in 2φ) gives

.. math::

    f_b = \frac{\sqrt3 J}{4}\,({\rm tr}\,C)^2 - \frac{2J}{\sqrt3}\,\det C ,
    \qquad
    \kappa = \frac{\sqrt3}{2} J, \quad
    \kappa_G = -\frac{2}{\sqrt3} J = -\frac{4}{3}\,\kappa ,

isotropic at this order.  κ agrees with Seung & Nelson, Phys. Rev. A 38, 1005
(1988).  κ_G is *not* −κ: in the sign convention of PHYSICS.md §3 the lattice has
κ_G/κ = −4/3, i.e. a "bending Poisson ratio" 1 + κ_G/κ = −1/3, unlike the
stretching Poisson ratio +1/3 (a continuum plate of one material would have
κ_G = −(1 − ν)κ = −(2/3)κ).  On a sphere the lattice therefore costs
2κ + κ_G = (2/3)κ per 1/ρ², a third of what κ alone predicts.

Stretching (Y h, ν)
-------------------
The triangular lattice is a Bravais lattice with every node a centre of inversion,
so a homogeneous strain is an exact equilibrium of the interior (no non-affine
relaxation; tested).  The energy per reference area of the deformation gradient F
is then that of one unit cell, W(F) = Σ_{d=1}^{3} (k/2)(|F b_d| − a)² / A₀, with
b_d the three bond vectors of a node.  With U = 1 + ε (ε symmetric):

* **uniaxial stress** along m: ε_mm = s held, ε_pp and ε_mp relaxed to zero
  stress (min over them); then W = (Yh/2) s² and ε_pp = −ν s;
* **biaxial** ε = s·1: W = Yh s²/(1 − ν), a second, independent ν.

Odd orders in s cancel in the average of ±s; the s² remainder is removed by
Richardson extrapolation from s and 2s.  The closed forms are the classical
ones: λ = μ = √3k/4, Yh = 4μ(λ+μ)/(λ+2μ) = 2k/√3, ν = λ/(λ+2μ) = 1/3.

Scaling.  κ, κ_G ∝ J and Yh ∝ k; none depends on a (J is an energy, k an energy
per length², Yh an energy per area).  The dimensionless numbers are measured once
(:func:`measure`, cached) and scaled by :func:`continuum_constants`.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import math
import sys
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root

from .energy import bend_energy, stretch_gradient
from .sheet import hexagon_sheet

__all__ = ["Calibration", "measure", "continuum_constants", "literature_constants",
           "closed_form_constants", "cylinder_wrap", "monge_lift", "sphere_lift",
           "bending_density", "bending_coefficient", "cylinder_kappa",
           "cell_energy_density", "uniaxial_stress", "biaxial_density", "report", "main"]

log = logging.getLogger(__name__)

SQRT3 = math.sqrt(3.0)

#: cylinder axis orientations (angle of the axis to a bond, degrees)
ORIENTATIONS = {"axis_along_bond": 0.0, "axis_perpendicular_to_bond": 90.0,
                "axis_at_15deg": 15.0}
#: radii (lattice spacings) used for the extrapolation ρ → ∞
RHOS = (12.0, 24.0, 48.0, 96.0)
#: apex disc radius (lattice spacings) for the sphere and the saddle
APEX_RADIUS = 2.0
#: strain amplitude of the stretch tests (and twice it, for Richardson)
STRAIN = 1e-3


# ------------------------------------------------------------------ references
def literature_constants(k: float = 1.0, J: float = 1.0) -> dict:
    """The mapping quoted in PHYSICS.md §2 (Seung & Nelson 1988): κ = √3J/2, Yh = 2k/√3,
    ν = 1/3.  The mapping gives no κ_G; the value listed, κ_G = −κ, is the expectation
    quoted for this discretisation "in some conventions" — the lattice does not
    follow it (see the module docstring)."""
    return {"kappa": SQRT3 / 2.0 * J, "kappa_G": -SQRT3 / 2.0 * J,
            "Yh": 2.0 / SQRT3 * k, "nu": 1.0 / 3.0}


def closed_form_constants(k: float = 1.0, J: float = 1.0) -> dict:
    """Small-curvature, small-strain closed forms derived in the module docstring:
    κ = √3J/2, κ_G = −2J/√3 (= −4κ/3), Yh = 2k/√3, ν = 1/3."""
    return {"kappa": SQRT3 / 2.0 * J, "kappa_G": -2.0 / SQRT3 * J,
            "Yh": 2.0 / SQRT3 * k, "nu": 1.0 / 3.0}


# ------------------------------------------------------------------- geometry
def _edge_direction_class(ref: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Lattice direction (0, 1, 2 for 0°, 60°, 120° mod 180°) of each reference edge."""
    d = ref[edges[:, 1]] - ref[edges[:, 0]]
    ang = np.arctan2(d[:, 1], d[:, 0]) % math.pi
    n = np.rint(ang / (math.pi / 3.0))
    if np.any(np.abs(ang - n * math.pi / 3.0) > 1e-9):
        raise ValueError("edges are not along the three triangular-lattice directions")
    return n.astype(int) % 3


def cylinder_wrap(ref: np.ndarray, rho: float, axis_deg: float = 0.0) -> np.ndarray:
    r"""Wrap the flat reference isometrically onto a cylinder of radius ``rho``.

    With m the axis direction (angle ``axis_deg`` to the x axis, a bond), p ⊥ m in
    the plane, s = X·m and t = X·p the arc length across the axis:

    .. math::  x = s\,m + \rho\sin(t/\rho)\,p + \rho\,(1 - \cos(t/\rho))\,\hat z .

    Parameters
    ----------
    ref : (N, 3) float
        Flat reference positions (z = 0).
    rho : float
        Cylinder radius, same units as ``ref``.
    axis_deg : float
        Angle of the axis to a bond, degrees.

    Returns
    -------
    (N, 3) float
    """
    al = math.radians(axis_deg)
    m = np.array([math.cos(al), math.sin(al), 0.0])
    p = np.array([-math.sin(al), math.cos(al), 0.0])
    s, t = ref @ m, ref @ p
    phi = t / rho
    return (s[:, None] * m + (rho * np.sin(phi))[:, None] * p
            + (rho * (1.0 - np.cos(phi)))[:, None] * np.array([0.0, 0.0, 1.0]))


def monge_lift(ref: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Lift the reference vertically onto z = ½ Xᵀ C X (C a symmetric 2×2 curvature
    tensor at the apex X = 0).  Returns (N, 3)."""
    C = np.asarray(C, dtype=float)
    X = ref[:, :2]
    x = ref.copy()
    x[:, 2] = 0.5 * np.einsum("ia,ab,ib->i", X, C, X)
    return x


def sphere_lift(ref: np.ndarray, rho: float) -> np.ndarray:
    """Lift the reference vertically onto the sphere of radius ``rho`` tangent to the
    plane at the origin, z = ρ − √(ρ² − |X|²).  Returns (N, 3)."""
    r2 = np.einsum("ia,ia->i", ref[:, :2], ref[:, :2])
    if np.any(r2 >= rho ** 2):
        raise ValueError(f"patch of radius {math.sqrt(r2.max()):.3g} does not fit on a sphere "
                         f"of radius {rho}")
    x = ref.copy()
    x[:, 2] = rho - np.sqrt(rho ** 2 - r2)
    return x


# -------------------------------------------------------------------- bending
def bending_density(sheet, x: np.ndarray, J: float = 1.0, select=None) -> tuple[float, np.ndarray]:
    r"""Bending energy per reference area, f_b = (1/A₀) Σ_d Ē_d.

    Parameters
    ----------
    sheet : Sheet
        Topology and reference positions (spacing ``sheet.a``).
    x : (N, 3) float
        Deformed positions.
    J : float
        Hinge coefficient.
    select : (H,) bool, optional
        Hinges to average over (default: all; every hinge is interior to the patch).

    Returns
    -------
    f_b : float
        Energy per reference area, A₀ = (√3/2) a² per node.
    spread : (3,) float
        Relative spread (max − min)/max over the selected hinges of each direction,
        zero where the hinges of a direction are congruent (and set to zero for a
        direction that does not bend, mean energy below 1e-9 of the largest).
    """
    h = sheet.hinges if select is None else sheet.hinges[select]
    cls = _edge_direction_class(sheet.ref, h[:, :2])
    e = bend_energy(x, h, J)
    means, spread = np.zeros(3), np.zeros(3)
    for d in range(3):
        ed = e[cls == d]
        if len(ed) == 0:
            raise ValueError(f"no selected hinge along lattice direction {d}")
        means[d] = ed.mean()
        spread[d] = (ed.max() - ed.min()) / max(abs(ed).max(), 1e-300)
    spread[means <= 1e-9 * means.max()] = 0.0
    A0 = SQRT3 / 2.0 * sheet.a ** 2
    return float(means.sum() / A0), spread


def _extrapolate(rhos, values, a: float = 1.0) -> tuple[float, float]:
    """Limit ρ → ∞ of values(ρ) = c₀ + c₁ (a/ρ)² + c₂ (a/ρ)⁴ + …

    Fits a polynomial in u = (a/ρ)² of degree len − 2 (one spare point) and, as the
    uncertainty, the change of c₀ when the smallest ρ and the top degree are dropped.
    """
    u = (a / np.asarray(rhos, dtype=float)) ** 2
    v = np.asarray(values, dtype=float)
    deg = len(u) - 2
    c0 = np.polyfit(u, v, deg)[-1]
    order = np.argsort(u)
    c0_low = np.polyfit(u[order][:-1], v[order][:-1], max(deg - 1, 1))[-1]
    return float(c0), float(abs(c0 - c0_low))


def cylinder_kappa(axis_deg: float, rhos=RHOS, J: float = 1.0, a: float = 1.0) -> dict:
    r"""κ from a patch wrapped onto cylinders, κ = lim_{ρ→∞} 2 ρ² f_b(ρ).

    Returns
    -------
    dict
        ``kappa`` (extrapolated), ``error`` (extrapolation uncertainty), ``raw``
        (2ρ² f_b at each ρ), ``rhos``, ``max_spread`` (largest relative spread of
        hinge energies within one direction: zero up to rounding, since a lattice
        translation is a rigid motion of the cylinder).
    """
    sheet = hexagon_sheet(4 * a, a)
    raw, spread = [], 0.0
    for rho in rhos:
        f, sp_ = bending_density(sheet, cylinder_wrap(sheet.ref, rho * a, axis_deg), J)
        raw.append(2.0 * (rho * a) ** 2 * f)
        spread = max(spread, float(sp_.max()))
    kappa, err = _extrapolate(np.asarray(rhos) * a, raw, a)
    return {"kappa": kappa, "error": err, "raw": raw, "rhos": list(rhos), "max_spread": spread}


def _apex_sheet(a: float, r0: float):
    """A hexagonal patch and the hinges whose edge midpoint lies within r0 of the
    apex node (a 6-fold symmetric set: every direction equally represented)."""
    sheet = hexagon_sheet((math.ceil(r0 / a - 1e-9) + 3) * a, a)
    mid = 0.5 * (sheet.ref[sheet.hinges[:, 0]] + sheet.ref[sheet.hinges[:, 1]])
    return sheet, np.hypot(mid[:, 0], mid[:, 1]) <= r0 + 1e-9


def bending_coefficient(shape: str | np.ndarray, rhos=RHOS, J: float = 1.0, a: float = 1.0,
                        r0: float = APEX_RADIUS) -> dict:
    r"""lim_{ρ→∞} ρ² f_b at the apex of a curved surface with curvature tensor Ĉ/ρ.

    Parameters
    ----------
    shape : "sphere", "saddle" or (2, 2) array Ĉ
        ``"sphere"``: nodes on the sphere of radius ρ (Ĉ = 1); ``"saddle"``:
        z = (x² − y²)/(2ρ) (Ĉ = diag(1, −1)); an array: z = ½ Xᵀ Ĉ X / ρ.
        The continuum prediction is (κ/2)(tr Ĉ)² + κ_G det Ĉ.
    rhos : sequence of float
        Radii in lattice spacings.
    r0 : float
        Apex disc radius (hinge midpoints), lattice spacings.

    Returns
    -------
    dict
        ``value`` (extrapolated ρ² f_b), ``error``, ``raw`` (ρ² f_b at each ρ).
    """
    sheet, sel = _apex_sheet(a, r0 * a)
    raw = []
    for rho in rhos:
        R = rho * a
        if isinstance(shape, str) and shape == "sphere":
            x = sphere_lift(sheet.ref, R)
        elif isinstance(shape, str) and shape == "saddle":
            x = monge_lift(sheet.ref, np.diag([1.0, -1.0]) / R)
        elif isinstance(shape, str):
            raise ValueError(f"unknown shape {shape!r}: use 'sphere', 'saddle' or a 2x2 array")
        else:
            x = monge_lift(sheet.ref, np.asarray(shape, dtype=float) / R)
        f, _ = bending_density(sheet, x, J, sel)
        raw.append(R ** 2 * f)
    value, err = _extrapolate(np.asarray(rhos) * a, raw, a)
    return {"value": value, "error": err, "raw": raw, "rhos": list(rhos)}


# ----------------------------------------------------------------- stretching
def _unit_cell(a: float):
    """The three bond vectors b_d of one node, taken from the lattice (0°, 60°, 120°),
    as a 4-point 'cell' (node at the origin + its three neighbours) and its bonds."""
    sheet = hexagon_sheet(2 * a, a)
    c = sheet.centre
    b = sheet.bonds[(sheet.bonds == c).any(axis=1)]
    other = np.where(b[:, 0] == c, b[:, 1], b[:, 0])
    vec = sheet.ref[other] - sheet.ref[c]
    ang = np.arctan2(vec[:, 1], vec[:, 0])
    keep = (ang > -1e-9) & (ang < math.pi - 1e-9)
    vec = vec[keep][np.argsort(ang[keep])]
    if len(vec) != 3:
        raise RuntimeError("the centre node does not have three bonds in [0, π)")
    X = np.vstack([np.zeros(3), vec])
    bonds = np.array([[0, 1], [0, 2], [0, 3]])
    return X, bonds


def cell_energy_density(eps: np.ndarray, k: float = 1.0, a: float = 1.0) -> tuple[float, np.ndarray]:
    r"""Stretching energy per reference area W of the homogeneous deformation
    x = (1 + ε) X, and its derivative ∂W/∂ε (the stress).

    .. math::  W = \frac{1}{A_0}\sum_{d=1}^{3}\frac{k}{2}(|(1+\varepsilon) b_d| - a)^2

    Parameters
    ----------
    eps : (2, 2) float
        Symmetric in-plane strain.

    Returns
    -------
    W : float
        Energy per reference area.
    sigma : (2, 2) float
        ∂W/∂ε_ab (symmetrised), from the exact bond gradient.
    """
    X, bonds = _unit_cell(a)
    U = np.eye(3)
    U[:2, :2] += np.asarray(eps, dtype=float)
    x = X @ U.T
    A0 = SQRT3 / 2.0 * a ** 2
    E, g = stretch_gradient(x, bonds, k, a)
    P = np.einsum("ia,ib->ab", g, X)[:2, :2] / A0
    return float(E / A0), 0.5 * (P + P.T)


def uniaxial_stress(s: float, load_deg: float = 0.0, k: float = 1.0, a: float = 1.0) -> dict:
    r"""Uniaxial stress along m (angle ``load_deg`` to a bond): ε_mm = s held, the
    transverse ε_pp and shear ε_mp relaxed to σ_pp = σ_mp = 0.

    Returns
    -------
    dict
        ``W`` energy per area, ``eps_pp`` transverse strain, ``eps_mp`` shear,
        ``residual`` largest remaining stress component.
    """
    al = math.radians(load_deg)
    m = np.array([math.cos(al), math.sin(al)])
    p = np.array([-math.sin(al), math.cos(al)])
    mm, pp, mp = np.outer(m, m), np.outer(p, p), np.outer(m, p) + np.outer(p, m)

    def strain(v):
        return s * mm + v[0] * pp + v[1] * mp

    def stress(v):
        _, sig = cell_energy_density(strain(v), k, a)
        return np.array([np.sum(sig * pp), np.sum(sig * mp)]) / k

    sol = root(stress, np.zeros(2), method="hybr", tol=1e-15)
    W, sig = cell_energy_density(strain(sol.x), k, a)
    resid = float(np.max(np.abs(stress(sol.x)))) * k
    if resid > 1e-12 * k:
        log.warning("uniaxial relaxation left a stress of %.3g k (s = %g)", resid, s)
    return {"W": W, "eps_pp": float(sol.x[0]), "eps_mp": float(sol.x[1]), "residual": resid}


def biaxial_density(s: float, k: float = 1.0, a: float = 1.0) -> float:
    """Energy per area of the isotropic strain ε = s·1 (continuum: Yh s²/(1 − ν))."""
    return cell_energy_density(s * np.eye(2), k, a)[0]


def _richardson(fun, s: float) -> float:
    """Even-in-s quantity q(s) = q₀ + c s² + …: q₀ ≈ (4 q(s) − q(2s))/3."""
    return (4.0 * fun(s) - fun(2.0 * s)) / 3.0


def _uniaxial_moduli(load_deg: float, s: float = STRAIN) -> tuple[float, float]:
    """(Yh, ν) for uniaxial stress along ``load_deg`` (k = a = 1)."""
    def yh(t):
        return (uniaxial_stress(t, load_deg)["W"] + uniaxial_stress(-t, load_deg)["W"]) / t ** 2

    def nu(t):
        return -(uniaxial_stress(t, load_deg)["eps_pp"] - uniaxial_stress(-t, load_deg)["eps_pp"]) / (2 * t)

    return _richardson(yh, s), _richardson(nu, s)


# ------------------------------------------------------------------ the measure
@dataclass(frozen=True)
class Calibration:
    """Measured constants of the lattice in units of J (κ, κ_G) and k (Yh), a = 1.

    Attributes
    ----------
    kappa : float
        Mean of the cylinder values over the orientations.
    kappa_by_orientation : dict
        κ from each cylinder axis orientation (see ``ORIENTATIONS``).
    kappa_G : float
        From the saddle, κ_G = −lim ρ² f_b.
    kappa_G_sphere : float
        From the sphere, κ_G = lim ρ² f_b − 2κ.
    Yh, nu : float
        Uniaxial stress along a bond: Yh = 2W/s², ν = −ε_pp/s.
    Yh_by_orientation, nu_by_orientation : dict
        The same along the other load directions.
    nu_biaxial : float
        ν = 1 − Yh s²/W_biaxial.
    uncertainty : dict
        Extrapolation uncertainties (ρ → ∞).
    max_hinge_spread : float
        Largest relative spread of hinge energies within one direction on a cylinder.
    """

    kappa: float
    kappa_by_orientation: dict
    kappa_G: float
    kappa_G_sphere: float
    Yh: float
    nu: float
    Yh_by_orientation: dict
    nu_by_orientation: dict
    nu_biaxial: float
    uncertainty: dict
    max_hinge_spread: float


@functools.lru_cache(maxsize=1)
def _plate_measurements() -> tuple:
    """What :func:`continuum_constants` needs, measured once (cached): the cylinders of
    every orientation, the saddle and the uniaxial stress along a bond; the rest of
    :func:`measure` (the sphere, the other load directions, the biaxial strain: checks
    of isotropy, 0.13 s of the 0.16 s) only where asked for."""
    cyl = {name: cylinder_kappa(deg) for name, deg in ORIENTATIONS.items()}
    kap = {name: c["kappa"] for name, c in cyl.items()}
    return cyl, kap, float(np.mean(list(kap.values()))), bending_coefficient("saddle"), _uniaxial_moduli(0.0)


@functools.lru_cache(maxsize=1)
def measure() -> Calibration:
    """Measure the dimensionless constants (k = J = a = 1) once; cached."""
    cyl, kap, kappa, saddle, along = _plate_measurements()
    sphere = bending_coefficient("sphere")
    kappa_G = -saddle["value"]
    kappa_G_sphere = sphere["value"] - 2.0 * kappa
    loads = {"along_bond": 0.0, "perpendicular_to_bond": 90.0, "at_15deg": 15.0}
    moduli = {name: (along if deg == 0.0 else _uniaxial_moduli(deg)) for name, deg in loads.items()}
    Yh, nu = moduli["along_bond"]
    B = _richardson(lambda t: (biaxial_density(t) + biaxial_density(-t)) / (2 * t ** 2), STRAIN)
    unc = {f"kappa_{n}": c["error"] for n, c in cyl.items()}
    unc["kappa_G"] = saddle["error"]
    unc["kappa_G_sphere"] = sphere["error"]
    cal = Calibration(
        kappa=kappa, kappa_by_orientation=kap, kappa_G=float(kappa_G),
        kappa_G_sphere=float(kappa_G_sphere), Yh=float(Yh), nu=float(nu),
        Yh_by_orientation={n: float(v[0]) for n, v in moduli.items()},
        nu_by_orientation={n: float(v[1]) for n, v in moduli.items()},
        nu_biaxial=float(1.0 - Yh / B), uncertainty=unc,
        max_hinge_spread=max(c["max_spread"] for c in cyl.values()))
    log.info("lattice calibration: kappa=%.8f J (%s), kappa_G=%.8f J (sphere %.8f), "
             "Yh=%.8f k, nu=%.8f (biaxial %.8f)", cal.kappa,
             ", ".join(f"{n} {v:.8f}" for n, v in kap.items()), cal.kappa_G,
             cal.kappa_G_sphere, cal.Yh, cal.nu, cal.nu_biaxial)
    return cal


def continuum_constants(k: float = 1.0, J: float = 1.0, a: float = 1.0) -> dict:
    r"""κ, κ_G, Yh, ν of the lattice with spring constant k, hinge coefficient J and
    spacing a, measured (:func:`measure`) and scaled: κ = κ̂ J, κ_G = κ̂_G J,
    Yh = Ŷ k, ν = ν̂ (none depends on a).

    Expected (module docstring): κ = √3J/2, κ_G = −2J/√3, Yh = 2k/√3, ν = 1/3.

    Returns
    -------
    dict
        ``kappa``, ``kappa_G`` (energy), ``Yh`` (energy/area), ``nu``.
    """
    for name, v in (("k", k), ("J", J), ("a", a)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be finite and > 0, got {v!r}")
    _, _, kappa, saddle, (Yh, nu) = _plate_measurements()      # measure()'s values, to the bit
    return {"kappa": kappa * J, "kappa_G": float(-saddle["value"]) * J, "Yh": float(Yh) * k, "nu": float(nu)}


def report() -> dict:
    """Everything the CLI shows, JSON-serialisable, in units of J and k (a = 1)."""
    c = measure()
    lit, closed = literature_constants(), closed_form_constants()
    meas = {"kappa": c.kappa, "kappa_G": c.kappa_G, "Yh": c.Yh, "nu": c.nu}
    out = dict(meas)
    out.update({
        "units": {"kappa": "J", "kappa_G": "J", "Yh": "k", "nu": "1",
                  "note": "kappa, kappa_G in units of the hinge coefficient J; Yh in units "
                          "of the spring constant k; independent of the spacing a"},
        "kappa_by_orientation": c.kappa_by_orientation,
        "kappa_G_sphere": c.kappa_G_sphere,
        "kappa_G_over_kappa": c.kappa_G / c.kappa,
        "Yh_by_orientation": c.Yh_by_orientation,
        "nu_by_orientation": c.nu_by_orientation,
        "nu_biaxial": c.nu_biaxial,
        "uncertainty": c.uncertainty,
        "literature": lit,
        "closed_form": closed,
        "ratio_to_literature": {key: meas[key] / lit[key] for key in meas},
        "notes": {
            "kappa_G": "measured kappa_G = -2J/sqrt(3) = -(4/3) kappa (saddle; the sphere agrees), "
                       "convention of PHYSICS.md §3: (kappa/2)(Lap w)^2 + kappa_G det(grad grad w). "
                       "The literature value listed, kappa_G = -kappa, does not hold.",
            "method": "kappa: cylinders (3 axis orientations), rho = %s a extrapolated to rho -> inf; "
                      "kappa_G: saddle and sphere apex (r0 = %g a); Yh, nu: homogeneous uniaxial "
                      "stress (transverse relaxed) and biaxial strain, s = %g and 2s, Richardson"
                      % (list(RHOS), APEX_RADIUS, STRAIN),
        },
    })
    return out


def _table(rep: dict) -> str:
    lit, closed = rep["literature"], rep["closed_form"]
    rows = [("kappa", "J"), ("kappa_G", "J"), ("Yh", "k"), ("nu", "")]
    lines = [f"{'quantity':<34}{'measured':>14}{'literature':>14}{'closed form':>14}{'meas/lit':>10}"]
    for key, unit in rows:
        name = f"{key} [{unit}]" if unit else key
        lines.append(f"{name:<34}{rep[key]:>14.8f}{lit[key]:>14.8f}{closed[key]:>14.8f}"
                     f"{rep[key] / lit[key]:>10.5f}")
    lines.append("")
    for n, v in rep["kappa_by_orientation"].items():
        lines.append(f"{'kappa ' + n:<34}{v:>14.8f}")
    lines.append(f"{'kappa_G from sphere':<34}{rep['kappa_G_sphere']:>14.8f}")
    lines.append(f"{'kappa_G / kappa':<34}{rep['kappa_G_over_kappa']:>14.8f}")
    for n, v in rep["Yh_by_orientation"].items():
        lines.append(f"{'Yh uniaxial ' + n:<34}{v:>14.8f}")
    for n, v in rep["nu_by_orientation"].items():
        lines.append(f"{'nu uniaxial ' + n:<34}{v:>14.8f}")
    lines.append(f"{'nu from biaxial / uniaxial':<34}{rep['nu_biaxial']:>14.8f}")
    lines.append("")
    lines.append("note: " + rep["notes"]["kappa_G"])
    return "\n".join(lines)


def main(argv=None) -> int:
    """``python -m lattice.calibrate [--json]``: measure and print the constants."""
    ap = argparse.ArgumentParser(prog="python -m lattice.calibrate",
                                 description="Measure the continuum constants of the Seung-Nelson lattice.")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("-v", "--verbose", action="store_true", help="log the measurement")
    args = ap.parse_args(argv)
    from .cli import run_main, setup_logging
    setup_logging(args)
    return run_main(_print_report, args)


def _print_report(args) -> int:
    rep = report()
    if args.json:
        print(json.dumps(rep, indent=2))
    else:
        print(_table(rep))
    return 0


if __name__ == "__main__":
    sys.exit(main())
