"""Continuum constants of the plate, taken from the lattice (PHYSICS.md §2, §3).

The values are those the lattice itself measures
(``lattice.calibrate.continuum_constants``: κ, κ_G, Y·h, ν of the Seung–Nelson sheet),
so both models describe the same material; :attr:`Material.source` says so.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

log = logging.getLogger(__name__)

__all__ = ["Material", "material_for_scene", "plate_material"]



@dataclass(frozen=True)
class Material:
    """FvK plate constants.

    Attributes
    ----------
    kappa : float
        Bending modulus κ (energy).
    kappa_G : float
        Gaussian-curvature modulus κ_G (energy); −(1−ν)D for an isotropic plate.
    Yh : float
        2-D Young's modulus Y·h (energy per area).
    nu : float
        Poisson ratio of stretching.
    source : str
        Where the numbers came from.
    """

    kappa: float
    kappa_G: float
    Yh: float
    nu: float
    source: str = "given"

    def __post_init__(self):
        if not (self.kappa > 0 and self.Yh > 0 and -1 < self.nu < 0.5 + 1e-12):
            raise ValueError(f"unphysical plate constants: kappa={self.kappa!r}, Yh={self.Yh!r}, "
                             f"nu={self.nu!r}")

    def to_dict(self) -> dict:
        return {"kappa": self.kappa, "kappa_G": self.kappa_G, "Yh": self.Yh, "nu": self.nu,
                "source": self.source}


def plate_material(E: float, t: float, nu: float) -> Material:
    """An isotropic plate of Young's modulus E and thickness t: D = E t³/(12(1−ν²)),
    κ_G = −(1−ν) D, Y·h = E t."""
    D = E * t ** 3 / (12.0 * (1.0 - nu * nu))
    return Material(kappa=D, kappa_G=-(1.0 - nu) * D, Yh=E * t, nu=nu, source="isotropic plate")


def material_for_scene(scene) -> Material:
    """The plate constants of a scene's lattice (k, J, a), as the lattice measures them
    (:func:`lattice.calibrate.continuum_constants`)."""
    from lattice.calibrate import continuum_constants
    c = continuum_constants(scene.k, scene.J, a=scene.a)
    return Material(kappa=float(c["kappa"]), kappa_G=float(c["kappa_G"]), Yh=float(c["Yh"]),
                    nu=float(c["nu"]), source="lattice.calibrate.continuum_constants")
