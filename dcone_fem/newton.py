"""Newton's method for the plate energy, globalised by a convexified Hessian.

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

Line search, step cap, feasibility (no step through the rim) and the certificate
(:func:`lattice.minimize.certify`: max force, Newton energy gap, smallest eigenvalue,
with a step off a saddle along its negative mode) are the lattice's.
"""

from __future__ import annotations

import logging
import math
import time
from typing import Callable

import numpy as np

from lattice.linsolve import factor_spd
from lattice.minimize import (Criterion, MinimizeResult, Objective, certify_or_escape,
                              saddle_message)

log = logging.getLogger(__name__)

__all__ = ["newton"]


def _diag_positions(H):
    rows = np.repeat(np.arange(H.shape[0]), np.diff(H.indptr))
    pos = np.flatnonzero(rows == H.indices)
    if len(pos) != H.shape[0]:
        raise ValueError("Hessian pattern lacks diagonal entries")
    return pos


#: how a Newton result's message starts when no shift of the Hessian made it positive definite
UNBOUNDED = "Hessian shift exceeded"


def _factor(H, mu_start=0.0):
    """Factor H + μ·diag(H), raising μ from ``mu_start`` until positive definite."""
    if mu_start == 0.0:
        F = factor_spd(H, 0.0)
        if F is not None:
            return F, 0.0
        mu = 1e-6
    else:
        mu = mu_start
    dpos = _diag_positions(H)
    d0 = H.data[dpos].copy()
    scale = np.maximum(np.abs(d0), 1e-12 * np.max(np.abs(d0)))
    while mu <= 1e8:
        H.data[dpos] = d0 + mu * scale
        F = factor_spd(H, 0.0)
        if F is not None:
            return F, mu
        mu *= 10.0
    raise FloatingPointError(f"{UNBOUNDED} 1e8·diag: energy unbounded or NaN")


def newton(obj: Objective, q0, crit: Criterion, hessian_convex: Callable | None = None,
           max_iter: int = 400, max_time: float = math.inf, max_escapes: int = 3) -> MinimizeResult:
    """Minimise ``obj`` from ``q0`` until ``crit`` certifies the state (module docstring)."""
    t0 = time.perf_counter()
    q = np.array(q0, dtype=float)
    E, g = obj.fun_grad(q)
    nfev, nhev, nfac = 1, 0, 0
    hist, cert = [], None
    converged, msg = False, "iteration limit"
    escapes, it, mu = 0, 0, 0.0
    for it in range(1, max_iter + 1):
        fmax = float(np.max(np.abs(g)))
        if fmax <= crit.tol:
            cert, esc, tried = certify_or_escape(obj, q, E, g, crit, escapes < max_escapes)
            nfac += 1
            escapes += tried
            if cert.ok:
                converged, msg = True, "certified equilibrium"
                break
            if esc is not None:
                q, E, g = esc
                continue
            if not cert.pd:
                msg = saddle_message(cert)
                break
        kind = "exact"
        H = obj.hessian(q)
        nhev += 1
        F = factor_spd(H, 0.0) if mu == 0.0 else None
        nfac += 1
        if F is None:
            if hessian_convex is not None:
                H = hessian_convex(q)
                kind = "convex"
            try:
                F, mu = _factor(H, mu)
            except FloatingPointError as e:
                # no shift makes the Hessian positive definite: the energy is unbounded
                # below here (e.g. a soft rim giving way); stop and let the caller see it
                msg = f"{e} at iteration {it}"
                break
            nfac += 1
        p = -F(g)
        if not np.all(np.isfinite(p)):
            msg = "non-finite Newton step"
            break
        dec = -float(g @ p)
        pmax = float(np.max(np.abs(p)))
        alpha0 = min(1.0, obj.max_step / pmax) if pmax > 0 else 1.0
        alpha, accepted = alpha0, False
        while alpha > 1e-8 * alpha0:
            qn = q + alpha * p
            if obj.feasible(qn):
                En, gn = obj.fun_grad(qn)
                nfev += 1
                if En <= E - 1e-4 * alpha * dec or (
                        kind == "exact" and mu == 0.0 and alpha == 1.0 and dec <= 1e-13 * abs(E)
                        and np.max(np.abs(gn)) < fmax):
                    accepted = True
                    break
            alpha *= 0.5 if alpha > 0.1 * alpha0 else 0.25
        hist.append({"it": it, "E": float(E), "max_force": fmax, "gap": 0.5 * dec, "mu": mu,
                     "hessian": kind, "alpha": alpha if accepted else 0.0,
                     "t": time.perf_counter() - t0})
        if not accepted:
            mu = max(10.0 * mu, 1e-6)
            continue
        q, E, g = qn, En, gn
        mu = 0.0 if alpha == alpha0 or mu <= 1e-6 else mu / 10.0
        if time.perf_counter() - t0 > max_time:
            msg = f"time limit {max_time:g} s"
            break
    gap = cert.gap if cert is not None else math.inf
    return MinimizeResult(q, converged, "newton", msg, float(E), float(np.max(np.abs(g))), gap,
                          cert.pd if cert is not None else False,
                          cert.min_eig if cert is not None else math.nan, it, nfev, nhev, nfac,
                          time.perf_counter() - t0, hist)
