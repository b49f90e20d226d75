r"""The exact small-slope d-cone (Cerda & Mahadevan) and the ε → 0 extrapolation.

A cone with its vertex at the tip is described by its generator slope ψ(θ):
z(r, θ) = −d + r ψ(θ) (z up, tip at −d, rim at z = 0, ρ = R).  For small slopes the
bending energy per unit ln(R_outer/R_c) is (κ/2)∫ φ² dθ with

.. math::  φ(θ) = ψ'' + ψ ,

r·Δz = φ, and the sheet is inextensible when the curve of generator directions on the
unit sphere keeps its length 2π, to second order

.. math::  \int_0^{2π} (ψ'^2 − ψ^2)\, dθ = 0 .

The rim imposes ψ ≥ ε (the sheet cannot pass below the rim, z(R) ≥ 0) with equality
on the contact arc.  Minimising with a multiplier σ for the length constraint gives
φ'' + (1 − σ)φ = 0 on the free arc, so with n² = 1 − σ and θ = 0 the centre of the
lifted arc (symmetric solution)

.. math::  ψ = A\cos θ + B\cos nθ \quad (|θ| < θ_c),\qquad ψ = ε \quad (|θ| ≥ θ_c).

The obstacle problem makes ψ of class C² at the take-off point (the third derivative
jumps: a point force), so ψ(θ_c) = ε, ψ'(θ_c) = 0, ψ''(θ_c) = 0.  The last two give

.. math::  n \cos nθ_c \sin θ_c − \sin nθ_c \cos θ_c = 0 \quad (\tan nθ_c = n\tan θ_c),

and then A = ε n² / ((n²−1) cos θ_c), B = −ε / ((n²−1) cos nθ_c).  The length
constraint, integrated in closed form,

.. math::  2\Big[-\tfrac{A^2}{2}\sin 2θ_c + B^2\Big(\tfrac{(n^2-1)θ_c}{2}
           − \tfrac{(n^2+1)\sin 2nθ_c}{4n}\Big) − 2AB\cos nθ_c \sin θ_c\Big]
           − 2(π − θ_c)ε^2 = 0 ,

fixes the pair (n, θ_c); ε drops out.  Literature: θ_c ≈ 1.21 rad, n ≈ 3.8
(E. Cerda & L. Mahadevan, PRL 80, 2358 (1998); E. Cerda, S. Chaieb, F. Melo &
L. Mahadevan, Nature 401, 46 (1999)).

Rim pressure.  The vertical force per unit angle that the rim exerts is proportional to
φ'' + n²φ (the Euler–Lagrange operator): zero on the free arc, n²ε on the contact arc,
and a δ-peak at each take-off point of weight equal to the jump of φ', n² ε tan θ_c.
The ratio of one peak to the whole uniform part is therefore

.. math::  \frac{n^2 ε \tan θ_c}{2(π − θ_c) n^2 ε} = \frac{\tan θ_c}{2(π − θ_c)} .

Curvature sign of the measurements (PHYSICS.md §4): C is measured with the downward normal,
so C·r/ε = −φ/ε: −1 on the contact arc, large and positive at θ = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

__all__ = ["DCone", "exact_dcone", "takeoff_condition", "length_constraint",
           "extrapolate_eps0", "EXPERIMENT_OPENING_DEG"]

#: opening angle of the lifted region measured on paper sheets (Cerda et al. 1999)
EXPERIMENT_OPENING_DEG = 130.0


def takeoff_condition(n: float, tc: float) -> float:
    """n cos(nθ_c) sin θ_c − sin(nθ_c) cos θ_c: zero when ψ' and ψ'' vanish together."""
    return n * math.cos(n * tc) * math.sin(tc) - math.sin(n * tc) * math.cos(tc)


def _coefficients(n: float, tc: float, eps: float = 1.0):
    A = eps * n * n / ((n * n - 1.0) * math.cos(tc))
    B = -eps / ((n * n - 1.0) * math.cos(n * tc))
    return A, B


def length_constraint(n: float, tc: float, eps: float = 1.0) -> float:
    """∫₀^{2π} (ψ'² − ψ²) dθ of the matched solution, in closed form (units of ε²)."""
    A, B = _coefficients(n, tc, eps)
    free = (-0.5 * A * A * math.sin(2 * tc)
            + B * B * (0.5 * (n * n - 1.0) * tc - (n * n + 1.0) * math.sin(2 * n * tc) / (4 * n))
            - 2.0 * A * B * math.cos(n * tc) * math.sin(tc))
    return 2.0 * free - 2.0 * (math.pi - tc) * eps * eps


def _n_of_tc(tc: float) -> float:
    """The root n ∈ (π/θ_c, 3π/(2θ_c)) of the take-off condition: the first free-arc
    mode with one interior curvature minimum on each side, nθ_c between π and 3π/2."""
    lo, hi = math.pi / tc + 1e-12, 1.5 * math.pi / tc - 1e-12
    return brentq(lambda n: takeoff_condition(n, tc), lo, hi, xtol=1e-15, rtol=1e-15, maxiter=200)


@dataclass(frozen=True)
class DCone:
    """The exact small-slope d-cone, per unit ε.

    Attributes
    ----------
    n : float
        Wavenumber of the free-arc mode.
    theta_c : float
        Half opening angle of the lifted arc (rad); the opening angle is 2θ_c.
    A, B : float
        ψ/ε = A cos θ + B cos nθ on |θ| < θ_c.
    """

    n: float
    theta_c: float
    A: float
    B: float

    @property
    def opening_angle(self) -> float:
        """2θ_c (rad)."""
        return 2.0 * self.theta_c

    @property
    def opening_angle_deg(self) -> float:
        return math.degrees(2.0 * self.theta_c)

    @property
    def delta_ratio(self) -> float:
        """Force in one take-off δ-peak over the whole uniform part: tan θ_c / (2(π − θ_c))."""
        return math.tan(self.theta_c) / (2.0 * (math.pi - self.theta_c))

    @property
    def uniform_pressure(self) -> float:
        """Rim force per unit angle on the contact arc, n² (units κ ε ln(·)/R)."""
        return self.n ** 2

    @property
    def peak_weight(self) -> float:
        """Weight of one take-off δ-peak, n² tan θ_c (same units)."""
        return self.n ** 2 * math.tan(self.theta_c)

    def _wrap(self, theta):
        t = np.abs(np.angle(np.exp(1j * np.asarray(theta, float))))
        return t, t < self.theta_c

    def psi(self, theta) -> np.ndarray:
        """Generator slope ψ(θ)/ε."""
        t, free = self._wrap(theta)
        return np.where(free, self.A * np.cos(t) + self.B * np.cos(self.n * t), 1.0)

    def dpsi(self, theta) -> np.ndarray:
        """ψ'(θ)/ε."""
        th = np.angle(np.exp(1j * np.asarray(theta, float)))
        t, free = self._wrap(th)
        return np.where(free, -self.A * np.sin(th) - self.n * self.B * np.sin(self.n * th), 0.0)

    def d2psi(self, theta) -> np.ndarray:
        """ψ''(θ)/ε."""
        t, free = self._wrap(theta)
        return np.where(free, -self.A * np.cos(t) - self.n ** 2 * self.B * np.cos(self.n * t), 0.0)

    def phi(self, theta) -> np.ndarray:
        """φ/ε = (ψ'' + ψ)/ε = r·Δz/ε with z up."""
        t, free = self._wrap(theta)
        return np.where(free, (1.0 - self.n ** 2) * self.B * np.cos(self.n * t), 1.0)

    def curvature_profile(self, theta) -> np.ndarray:
        """C·r/ε in the measurement convention (downward normal): −φ/ε."""
        return -self.phi(theta)

    def rim_pressure(self, theta) -> np.ndarray:
        """The regular part of the rim force per unit angle, n² on contact, 0 free."""
        t, free = self._wrap(theta)
        return np.where(free, 0.0, self.n ** 2)

    def residuals(self) -> dict:
        """The conditions the solution must satisfy; all ≈ 0."""
        tc = self.theta_c
        return {"psi_minus_eps": float(self.A * math.cos(tc) + self.B * math.cos(self.n * tc) - 1.0),
                "dpsi": float(-self.A * math.sin(tc) - self.n * self.B * math.sin(self.n * tc)),
                "d2psi": float(-self.A * math.cos(tc) - self.n ** 2 * self.B * math.cos(self.n * tc)),
                "length": float(length_constraint(self.n, tc)),
                "takeoff": float(takeoff_condition(self.n, tc))}


def exact_dcone() -> DCone:
    """Solve the matching and length conditions for (n, θ_c).

    Along the take-off curve n(θ_c) (the root with π < nθ_c < 3π/2) the length
    constraint changes sign once in θ_c ∈ (0.9, 1.5); Brent's method finds it to
    machine precision.
    """
    g = lambda tc: length_constraint(_n_of_tc(tc), tc)  # noqa: E731
    tc = brentq(g, 0.9, 1.5, xtol=1e-15, rtol=1e-15, maxiter=200)
    n = _n_of_tc(tc)
    A, B = _coefficients(n, tc)
    return DCone(n=n, theta_c=tc, A=A, B=B)


def extrapolate_eps0(eps, profiles) -> np.ndarray:
    """Extrapolate profiles measured at several ε to ε = 0 (PHYSICS.md §4).

    Each θ-bin is fitted with y = a₀ + a₁ε² + a₂ε⁴ (least squares; exact for three ε)
    and a₀ is returned.

    Parameters
    ----------
    eps : (m,) array, m ≥ 3
    profiles : (m, nθ) array of C·r/ε on a common θ grid (NaN bins stay NaN)
    """
    eps = np.asarray(eps, float)
    Y = np.asarray(profiles, float)
    if Y.ndim != 2 or len(eps) != Y.shape[0] or len(eps) < 3:
        raise ValueError(f"need ≥ 3 profiles on one grid, got eps {eps.shape}, profiles {Y.shape}")
    V = np.stack([np.ones_like(eps), eps ** 2, eps ** 4], axis=1)
    coef, *_ = np.linalg.lstsq(V, np.nan_to_num(Y), rcond=None)
    a0 = coef[0]
    return np.where(np.isnan(Y).any(axis=0), np.nan, a0)
