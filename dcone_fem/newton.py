"""How the one Newton (:func:`lattice.minimize.newton`) regularises the plate's Hessian.

The lattice's Newton (:func:`lattice.minimize.newton`) shifts an indefinite Hessian by
μ·I until it factors.  On the FEM that crawls: the dofs are of mixed kinds and sizes,
the Hessian diagonal spans decades, and a shift big enough to cure the indefiniteness
freezes the soft large-scale bending modes.  The indefiniteness has two known local
sources — compressive membrane stress (the buckling) and the concave top of the rim
law — so when the exact Hessian is not positive definite the step is taken with the
modified Hessian of :meth:`PlateEnergy.element_hessians` (``convex=True``), which
replaces exactly those two pieces by their positive parts per quadrature point.  It is
a descent direction by construction; the exact Hessian takes over (quadratic
convergence) as soon as it factors.  Only if even the modified matrix fails to factor is
a μ·diag(H) shift added.

The Newton iteration, line search, step cap, feasibility (no step through the rim) and
the certificate (:func:`lattice.minimize.certify`: max force, Newton energy gap, smallest
eigenvalue, with a step off a saddle along its negative mode) are the lattice's; this
module is only the shift policy the FEM hands to it (:class:`ConvexDiagonalShift`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from lattice.linsolve import factor_spd
from lattice.minimize import UNBOUNDED

__all__ = ["ConvexDiagonalShift", "UNBOUNDED"]


def _diag_positions(H):
    rows = np.repeat(np.arange(H.shape[0]), np.diff(H.indptr))
    pos = np.flatnonzero(rows == H.indices)
    if len(pos) != H.shape[0]:
        raise ValueError("Hessian pattern lacks diagonal entries")
    return pos


def _factor(H, mu_start, mu_min, mu_max):
    """Factor H + μ·diag(H), raising μ tenfold from ``mu_start`` (or, from 0, first μ = 0
    and then ``mu_min``) until positive definite."""
    if mu_start == 0.0:
        F = factor_spd(H, 0.0)
        if F is not None:
            return F, 0.0
        mu = mu_min
    else:
        mu = mu_start
    dpos = _diag_positions(H)
    d0 = H.data[dpos].copy()
    scale = np.maximum(np.abs(d0), 1e-12 * np.max(np.abs(d0)))
    while mu <= mu_max:
        H.data[dpos] = d0 + mu * scale
        F = factor_spd(H, 0.0)
        if F is not None:
            return F, mu
        mu *= 10.0
    raise FloatingPointError(f"{UNBOUNDED} {mu_max:g}·diag: energy unbounded or NaN")


@dataclass(frozen=True)
class ConvexDiagonalShift:
    """The FEM's shift policy for :func:`lattice.minimize.newton` (module docstring): the
    exact Hessian while it factors unshifted; otherwise ``hessian_convex(q)`` (the
    modified Hessian) plus μ·diag, μ from ``mu_min`` up to ``mu_max``.  μ grows tenfold
    after a rejected step and relaxes to 0 after an uncut one (tenfold after a cut one)."""

    hessian_convex: Callable | None = None
    mu_min: float = 1e-6
    mu_max: float = 1e8
    alpha_floor: float = 1e-8

    def before(self, mu: float, rejected: bool) -> float:
        return mu

    def factor(self, H, q, keep, mu: float, count: list):
        count[0] += 1
        if mu == 0.0:
            F = factor_spd(H, 0.0)
            if F is not None:
                return F, 0.0, "exact"
        kind = "shifted"
        if self.hessian_convex is not None:
            H, kind = self.hessian_convex(q), "convex"
            if keep is not None:
                H = H[keep][:, keep]
        F, mu = _factor(H, mu, self.mu_min, self.mu_max)
        count[0] += 1
        return F, mu, kind

    def rejected(self, mu: float) -> float:
        return max(10.0 * mu, self.mu_min)

    def accepted(self, mu: float, uncut: bool) -> float:
        return 0.0 if uncut or mu <= self.mu_min else mu / 10.0
