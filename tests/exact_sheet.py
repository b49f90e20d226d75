"""The exact small-slope d-cone laid on the lattice's hexagon, for tests that need a
solver-free surface with a known answer: z = −d + ε ρ ψ(θ − θ₀), and the exact rim force
(n² per unit angle on the contact arc, n² tan θ_c at each take-off) lumped onto the ring
of nodes with |ρ − R| < 0.5."""

import math

import numpy as np

from comparisons.theory.dcone import exact_dcone
from lattice.sheet import hexagon_sheet

DC = exact_dcone()


def exact_dcone_sheet(scene, theta0: float):
    """(sheet, deformed positions, rim force per node) of the exact d-cone on ``scene``'s hexagon."""
    sh = hexagon_sheet(scene.Rp)
    X = sh.ref
    rho = np.hypot(X[:, 0], X[:, 1])
    th = np.arctan2(X[:, 1], X[:, 0]) - theta0
    x = X.copy()
    x[:, 2] = -scene.d + scene.eps * rho * DC.psi(th)
    ring = np.flatnonzero(np.abs(rho - scene.R) < 0.5)
    order = ring[np.argsort(th[ring] % (2 * math.pi))]
    t = th[order] % (2 * math.pi)
    dt = (np.roll(t, -1) - np.roll(t, 1)) % (2 * math.pi) / 2
    f = np.zeros_like(X)
    f[order, 2] = DC.rim_pressure(t) * dt
    for s in (-1, 1):
        k = order[np.argmin(np.abs(np.angle(np.exp(1j * (t - s * DC.theta_c)))))]
        f[k, 2] += DC.peak_weight
    return sh, x, f
