"""Minimisers on one energy and one convergence criterion.

The criterion certifies an equilibrium, not just a small gradient.  A state is an
equilibrium when

1. the largest force on a free coordinate, max|∂E/∂q|, is at most ``tol`` (k·a),
2. the Hessian there is positive definite (a minimum, not a saddle), and
3. the Newton estimate of the energy still to be released, ½ gᵀH⁻¹g, is at most
   ``gap_rtol``·|E|.

Walls.  An energy may jump where a coordinate crosses a surface (the rim law's step
H(z) at the rim plane: a node inside the rim that rises through z = 0 gains
Cp/(s⁸ + ξ⁸) at once).  A coordinate that sits at such a step with its force pushing it
across is held there by the step, as by a wall: the state is a local minimum although
that force is not zero.  ``Objective.walls(q, d)`` names the coordinates that sit at a
step which a move along d would cross.  Newton holds those of a rejected step fixed and
retries on the rest; the force test, the gap and the Hessian of the certificate are
those of the coordinates not held (held ones are those whose force points across their
step), and the result counts them (``n_held``).

(3) is what a small gradient alone misses: along the soft mode that sets the width of
the lifted lobe the Hessian eigenvalue is tiny, so a force of 1e-7 can still hide an
energy gap of percent size.  All three are checked with one sparse Cholesky
factorisation, the same for every method; CG and L-BFGS keep going while it fails.

Curved steps.  A thin sheet's Newton step is good for a displacement of about its
thickness: beyond it, the step's straight line leaves the curved valley of near-isometric
states (a flap turning about a line, a lobe widening), and the stretching it costs stops
the line search short.  Where the Hessian is positive definite, ``newton`` therefore
searches along the second-order curve q + αp + α²s through the Newton step p, with
s = −½ H⁻¹ ∂³E[p, p] (the same factor; the third derivative along p by central
differences of the gradient, two gradients) — the "geodesic acceleration" of
Levenberg–Marquardt, Halley's and Chebyshev's correction for minimisation: the quadratic
model's error along p corrected to second order.  The curve is used when |s| ≤
:data:`ACCEL_RATIO` |p| (beyond, the expansion is not to be trusted) and the straight
step is tried when the curve's search fails; the energy test is the same.  Where the
Hessian was regularised (shifted, or convexified by a model's shift policy), a full step
accepted whole is doubled while the energy keeps falling (:func:`_expand`): along a
direction the regularisation stiffened, the step it gives is too short.

Methods: ``newton`` (shifted Newton with a sparse Cholesky and a backtracking line
search along the curved step; the default), ``lbfgs`` (SciPy's L-BFGS-B, restarted while the certificate
fails) and ``cg`` (Polak–Ribière+ nonlinear conjugate gradient with a strong-Wolfe
line search: the literature's method, the reference).
"""

from __future__ import annotations

import logging
import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.optimize as so

from .linsolve import factor_spd
from .scene import check_option

log = logging.getLogger(__name__)

__all__ = ["Criterion", "Certificate", "Objective", "MinimizeResult", "certify", "minimize",
           "escape_saddle", "certify_or_escape", "saddle_message", "METHODS", "IdentityShift",
           "UNBOUNDED", "newton"]

METHODS = ("newton", "lbfgs", "cg")


@dataclass(frozen=True)
class Criterion:
    """Convergence criterion shared by all methods (see module docstring).

    ``require_minimum`` asks for the smallest Hessian eigenvalue (shift-invert
    Lanczos on the same factor) to be positive; intermediate continuation steps may
    drop it and accept any equilibrium.  ``shift`` regularises the factorisation of
    the certificate so that a numerically singular soft mode cannot fake a gap.
    """

    tol: float = 1e-10
    gap_rtol: float = 1e-10
    require_minimum: bool = True
    shift: float = 1e-12

    def __post_init__(self):
        check_option("tol", self.tol)
        check_option("gap_rtol", self.gap_rtol, allow_inf=True)     # inf: no Newton-gap test (CG)
        check_option("shift", self.shift, inclusive=True)

    @property
    def force_only(self) -> bool:
        """Whether the force test alone decides (no gap test, no minimum required):
        then a certificate needs no factorisation."""
        return not self.require_minimum and not math.isfinite(self.gap_rtol)

    def describe(self) -> str:
        s = (f"max|force| <= {self.tol:g} k*a, Newton energy gap 0.5 g^T H^-1 g <= "
             f"{self.gap_rtol:g} |E|")
        return s + (f", smallest Hessian eigenvalue > -{self.shift:g} max|H_ii| (zero to round-off)"
                    if self.require_minimum else "")


@dataclass(frozen=True)
class Certificate:
    ok: bool
    max_force: float
    gap: float
    min_eig: float
    pd: bool
    eigvec: np.ndarray | None = None
    #: the factor of H + shift·I at the certified point (None where H + shift did not
    #: factor); with CHOLMOD valid until the next factorisation of the same pattern
    factor: object = None


@dataclass
class Objective:
    """An energy of the free coordinates with exact derivatives.

    ``fun_grad(q) -> (E, g)``, ``hessian(q) -> sparse``; ``feasible(q) -> bool``
    rejects trial points that a line search must not accept (a sheet pushed through
    the rim), ``max_step`` caps the largest coordinate change of one step.
    """

    fun_grad: Callable
    hessian: Callable
    feasible: Callable = lambda q: True
    max_step: float = math.inf
    #: ``walls(q, d) -> bool mask`` over q, or None for an energy without steps (see
    #: the module docstring)
    walls: Callable | None = None


@dataclass
class MinimizeResult:
    q: np.ndarray
    converged: bool
    method: str
    message: str
    energy: float
    max_force: float
    gap: float
    hessian_pd: bool
    min_eig: float
    iterations: int
    n_fev: int
    n_hev: int
    n_factor: int
    time_s: float
    history: list = field(default_factory=list)
    #: bool mask over q of the coordinates held at an energy step at the end (not
    #: counted by the force test), or None
    held: np.ndarray | None = None
    #: the certificate's factor of the Hessian at q (Newton, converged; else None): a
    #: path-following predictor solves with it (see :class:`Certificate`)
    factor: object = None

    @property
    def n_held(self) -> int:
        return int(self.held.sum()) if self.held is not None else 0

    def after(self, earlier: "MinimizeResult") -> "MinimizeResult":
        """This result continued from ``earlier`` (the same step, started where it
        stopped): this one's state and certificate, both runs' counts, times and
        histories."""
        from dataclasses import replace
        return replace(self, iterations=earlier.iterations + self.iterations,
                       n_fev=earlier.n_fev + self.n_fev, n_hev=earlier.n_hev + self.n_hev,
                       n_factor=earlier.n_factor + self.n_factor, time_s=earlier.time_s + self.time_s,
                       history=list(earlier.history) + list(self.history))


def _lanczos_start(n: int) -> np.ndarray:
    """A fixed start vector for the Lanczos iteration, so that the eigenvector a saddle
    escape follows, and with it every result, is the same on every run (ARPACK's
    default start is random)."""
    return np.random.default_rng(12345).standard_normal(n)


def _hessian_scale(H) -> float:
    return max(1.0, float(np.max(np.abs(H.diagonal()))))


#: Lanczos vectors of the certificate's shift-invert iteration.  ARPACK's default (20)
#: builds 20 before it first tests convergence; the smallest eigenvalue of a d-cone's
#: Hessian, inverted, stands far above the rest, so 8 reach the same value (to the
#: tolerance 1e-8) in 9 solves instead of 21 (0.11 s against 0.22 s on the canonical
#: whole sheet, λ_min = 4.26388429e-10 both ways); a clustered spectrum only restarts
#: more often
CERTIFY_NCV = 8


def certify(obj: Objective, q, E, g, crit: Criterion, held=None) -> Certificate:
    """The certificate of ``crit`` at q: one factorisation, plus a few shift-invert
    Lanczos iterations on it when a minimum is required.  ``held`` (bool mask): the
    coordinates held at an energy step, left out of every test; a saddle's
    eigenvector is returned over all coordinates (zero on the held ones)."""
    import scipy.sparse.linalg as spla
    if crit.force_only:
        fmax = _forces(g, held)
        return Certificate(fmax <= crit.tol, fmax, math.nan, math.nan, False)
    H = obj.hessian(q)
    if held is not None and held.any():
        keep = ~held
        cert = certify(_Fixed(H[keep][:, keep]), None, E, g[keep], crit)
        if cert.eigvec is not None:
            v = np.zeros(len(g))
            v[keep] = cert.eigvec
            cert = Certificate(cert.ok, cert.max_force, cert.gap, cert.min_eig, cert.pd, v)
        return cert
    fmax = float(np.max(np.abs(g)))
    F = factor_spd(H, crit.shift)
    if F is None and not crit.require_minimum:
        # any equilibrium will do (an intermediate load step): the force test decides
        return Certificate(fmax <= crit.tol, fmax, math.nan, math.nan, False)
    if F is None:
        # not even H + shift is positive definite: a saddle; find its direction
        F2 = None
        mu = 1e-10
        while F2 is None and mu < 1e3:
            mu *= 10
            F2 = factor_spd(H, mu)
        op = spla.LinearOperator(H.shape, matvec=F2, dtype=float)
        w, v = spla.eigsh(H, k=1, sigma=-mu, which="LM", OPinv=op, tol=1e-8, maxiter=200,
                          v0=_lanczos_start(H.shape[0]))
        return Certificate(False, fmax, math.inf, float(w[0]), False, v[:, 0])
    gap = 0.5 * float(g @ F(g))
    lam, vec = math.nan, None
    if crit.require_minimum:
        op = spla.LinearOperator(H.shape, matvec=F, dtype=float)
        try:
            w, v = spla.eigsh(H, k=1, sigma=-crit.shift, which="LM", OPinv=op, tol=1e-8,
                              maxiter=200, v0=_lanczos_start(H.shape[0]), ncv=CERTIFY_NCV)
            lam, vec = float(w[0]), v[:, 0]
        except spla.ArpackNoConvergence:
            lam = math.nan
    # an eigenvalue within the shift (relative to the Hessian's diagonal) of zero is a
    # flat mode to round-off (a lobe rotation, say), not a saddle: H + shift is PD
    pd = (lam > -crit.shift * _hessian_scale(H)) if crit.require_minimum else True
    ok = fmax <= crit.tol and gap <= crit.gap_rtol * abs(E) and (pd or not crit.require_minimum)
    return Certificate(ok, fmax, gap, lam, bool(pd), vec, F)


class _Fixed:
    """An objective reduced to one given Hessian (for :func:`certify` on a subset)."""

    def __init__(self, H):
        self.H = H

    def hessian(self, q):
        return self.H


def certify_or_escape(obj: Objective, q, E, g, crit: Criterion, may_escape: bool, held=None):
    """At a point that passes the force test: its certificate, and where it is a saddle
    (and ``may_escape``), the state after stepping off along the negative mode.

    Returns ``(cert, escaped, attempted)``; ``escaped`` is ``(q, E, g)`` or None."""
    cert = certify(obj, q, E, g, crit, held)
    if cert.ok or cert.pd or cert.eigvec is None or not may_escape:
        return cert, None, False
    esc = escape_saddle(obj, q, E, cert.eigvec, obj.max_step)
    if esc is not None:
        log.info("saddle (lambda_min=%.3g): stepped off along its mode", cert.min_eig)
    return cert, esc, True


def saddle_message(cert: Certificate) -> str:
    return f"equilibrium is a saddle: smallest Hessian eigenvalue {cert.min_eig:.3g}"


def escape_saddle(obj, q, E, v, max_step):
    """Step off a saddle along its negative-curvature direction v (both signs tried)."""
    v = v / np.max(np.abs(v))
    best = None
    for sign in (1.0, -1.0):
        t = sign * max_step
        while abs(t) > 1e-6:
            qn = q + t * v
            if obj.feasible(qn):
                En, gn = obj.fun_grad(qn)
                if En < E and (best is None or En < best[1]):
                    best = (qn, En, gn)
                    break
            t *= 0.5
    return best


#: how a Newton result's message starts when no shift of the Hessian made it positive
#: definite: the energy is unbounded below there (a rim giving way) or NaN
UNBOUNDED = "Hessian shift exceeded"


@dataclass(frozen=True)
class IdentityShift:
    """How Newton makes an indefinite Hessian usable: factor H + μI, raising μ tenfold
    from ``mu_min`` until it factors (beyond ``mu_max`` the energy is taken to be
    unbounded below).  After a step taken uncut the shift relaxes tenfold (to 0 below
    ``mu_min``), after a cut step it grows fourfold, after a rejected one tenfold; a
    negligible shift is dropped, except right after a rejected step (from the same point
    the same unshifted step would be rejected again, for ever).  The lattice's choice,
    and the default: its coordinates are all positions of one scale."""

    mu_min: float = 1e-8
    mu_max: float = 1e6
    #: a line search gives up below this fraction of its first step
    alpha_floor: float = 1e-10

    def before(self, mu: float, rejected: bool) -> float:
        return 0.0 if mu <= 10.0 * self.mu_min and not rejected else mu

    def factor(self, H, q, keep, mu: float, count: list):
        """(factor, μ, kind) of the matrix the step is solved with.  After each failure
        the shifts below a Lanczos bound on H's negative eigenvalue
        (:class:`NegativeCurvatureBound`, tightened each time) are skipped: they
        cannot factor, so the μ found, and with it the step, is the full tenfold
        ladder's."""
        probe = None
        while True:
            count[0] += 1
            F = factor_spd(H, mu)
            if F is not None:
                return F, mu, "exact" if mu == 0.0 else "shifted"
            probe = NegativeCurvatureBound(H) if probe is None else probe
            floor = probe.extend()
            mu = max(10.0 * mu, self.mu_min)
            while mu < floor and mu <= self.mu_max:
                mu *= 10.0
            if mu > self.mu_max:
                raise FloatingPointError(f"{UNBOUNDED} {self.mu_max:g}: energy is unbounded or NaN")

    def rejected(self, mu: float) -> float:
        return max(10.0 * mu, self.mu_min)

    def accepted(self, mu: float, uncut: bool) -> float:
        if uncut:
            return 0.0 if mu <= self.mu_min else mu / 10.0
        return max(4.0 * mu, self.mu_min)


#: Lanczos steps a factorisation that failed adds to :class:`NegativeCurvatureBound`:
#: about 30 ms on the canonical half sheet, where a factorisation takes 0.12-0.2 s
LANCZOS_PROBE_STEPS = 100


class NegativeCurvatureBound:
    """A lower bound b ≥ 0 on −λ_min(H), tightened on demand: minus the smallest Ritz
    value of the Lanczos steps taken so far (fixed start, so every run is the same)
    where it is negative, else 0.  A Ritz value is never below the smallest eigenvalue
    (to round-off), so H + μI cannot be positive definite for μ < b."""

    def __init__(self, H):
        self.H, n = H, H.shape[0]
        v = _lanczos_start(n)
        self.v, self.v_prev = v / np.linalg.norm(v), np.zeros(n)
        self.alpha, self.beta, self.b = [], [], 0.0
        self.done = False
        self.bound = 0.0

    def extend(self, steps: int = LANCZOS_PROBE_STEPS) -> float:
        from scipy.linalg import eigh_tridiagonal
        for _ in range(steps):
            if self.done or len(self.alpha) >= self.H.shape[0]:
                break
            w = self.H @ self.v - self.b * self.v_prev
            a = float(self.v @ w)
            w -= a * self.v
            b = float(np.linalg.norm(w))
            if not (math.isfinite(a) and math.isfinite(b)):
                self.done = True
                return self.bound
            self.alpha.append(a)
            if b <= 1e-14 * max(1.0, abs(a)):      # an invariant subspace: exact
                self.done = True
                break
            self.beta.append(b)
            self.b, self.v_prev, self.v = b, self.v, w / b
        if self.alpha:
            theta = eigh_tridiagonal(np.array(self.alpha), np.array(self.beta[:len(self.alpha) - 1]),
                                     eigvals_only=True, select="i", select_range=(0, 0))[0]
            self.bound = max(self.bound, -float(theta))
        return self.bound


def _search(obj: Objective, q, E, g, p, fmax, kind, mu, alpha_floor, count, s=None):
    """Armijo backtracking along p from q (along the curve q + αp + α²s with ``s``),
    feasibility checked; near round-off, where the energy cannot decide, a full exact
    step that lowers the largest force is accepted.
    Returns (accepted, alpha, alpha0, qn, En, gn, dec, pmax)."""
    dec = -float(g @ p)
    pmax = float(np.max(np.abs(p if s is None else p + s)))
    # the step cap is a trust bound, not a failed line search
    alpha0 = min(1.0, obj.max_step / pmax) if pmax > 0 else 1.0
    alpha, qn, En, gn = alpha0, q, E, g
    while alpha > alpha_floor * alpha0:
        qn = q + alpha * p if s is None else q + alpha * p + alpha ** 2 * s
        if obj.feasible(qn):
            En, gn = obj.fun_grad(qn)
            count[0] += 1
            if En <= E - 1e-4 * alpha * dec or (
                    kind == "exact" and alpha == 1.0 and dec <= 1e-13 * abs(E)
                    and np.max(np.abs(gn)) < fmax):
                return True, alpha, alpha0, qn, En, gn, dec, pmax
        alpha *= 0.5 if alpha > 0.1 * alpha0 else 0.25
    return False, alpha, alpha0, qn, En, gn, dec, pmax


def _step(obj, shift, q, g, held, mu, counts):
    """The Newton step from q (held coordinates fixed): (p, μ, kind)."""
    H = obj.hessian(q)
    counts["hev"] += 1
    keep = None if held is None else ~held
    if keep is not None:
        H = H[keep][:, keep]
    F, mu, kind = shift.factor(H, q, keep, mu, counts["fac"])
    return _solve_free(F, g, keep), mu, kind, F


def _solve_free(F, b, keep):
    """F(b) on the coordinates ``keep`` (None: all), zero on the held ones, negated."""
    if keep is None:
        return -F(b)
    p = np.zeros_like(b)
    p[keep] = -F(b[keep])
    return p


#: the curved step is used while its second-order term s is at most this fraction of
#: the Newton step p (Transtrum and Sethna's bound on the geodesic acceleration, 0.75)
ACCEL_RATIO = 0.75


def acceleration(obj: Objective, q, g, p, F, held, count) -> np.ndarray | None:
    """The second-order term s = −½ H⁻¹ ∂³E[p, p] of the curved step (module
    docstring), or None where it exceeds :data:`ACCEL_RATIO` |p|.  ∂³E[p, p] =
    (g(q + hp) + g(q − hp) − 2g(q))/h², with the largest coordinate change hp of 1e-3
    (the round-off of a difference of gradients stays far below the term)."""
    pmax = float(np.max(np.abs(p)))
    if not pmax > 0.0:
        return None
    h = 1e-3 / pmax
    T = (obj.fun_grad(q + h * p)[1] + obj.fun_grad(q - h * p)[1] - 2.0 * g) / h ** 2
    count[0] += 2
    s = 0.5 * _solve_free(F, T, None if held is None else ~held)     # zero on the held ones
    ok = np.all(np.isfinite(s)) and np.linalg.norm(s) <= ACCEL_RATIO * np.linalg.norm(p)
    return s if ok else None


def _curved_search(obj, q, E, g, p, F, held, fmax, kind, mu, alpha_floor, count, accelerate):
    """The line search of one Newton step: along the curved step where the Hessian is
    positive definite (``kind`` exact) and its term is small (:func:`acceleration`),
    else, or where that fails, along the straight one.  Returns :func:`_search`'s tuple
    and whether the curve was taken."""
    s = acceleration(obj, q, g, p, F, held, count) if accelerate and kind == "exact" else None
    if s is not None:
        out = _search(obj, q, E, g, p, fmax, kind, mu, alpha_floor, count, s)
        if out[0]:
            return (*out, True)
    out = _search(obj, q, E, g, p, fmax, kind, mu, alpha_floor, count)
    if accelerate and kind != "exact" and out[0] and out[1] == 1.0:
        out = _expand(obj, q, p, out, count)
    return (*out, False)


#: doublings of a full regularised step tried while the energy keeps falling
MAX_EXPANSIONS = 6


def _expand(obj, q, p, out, count):
    """A full step taken with a regularised Hessian (shifted or convexified: where the
    energy is not convex, along a direction the model makes stiffer than it is) that
    was accepted whole: double it while the energy keeps falling, the step cap and the
    feasibility allowing (at most :data:`MAX_EXPANSIONS` times).  Returns
    :func:`_search`'s tuple for the longest such step."""
    accepted, alpha, alpha0, qn, En, gn, dec, pmax = out
    for _ in range(MAX_EXPANSIONS):
        t = 2.0 * alpha
        if t * pmax > obj.max_step:
            break
        q2 = q + t * p
        if not obj.feasible(q2):
            break
        E2, g2 = obj.fun_grad(q2)
        count[0] += 1
        if not E2 < En:
            break
        alpha, qn, En, gn = t, q2, E2, g2
    return accepted, alpha, alpha0, qn, En, gn, dec, pmax


def _forces(g, held):
    return float(np.max(np.abs(g if held is None else np.where(held, 0.0, g))))


def newton(obj: Objective, q0, crit: Criterion, max_iter=300, max_time=math.inf,
           callback=None, max_escapes=3, shift: IdentityShift | None = None,
           accelerate: bool = True) -> MinimizeResult:
    """Regularised Newton, the one Newton of every model: solve (H + shift) p = −g with a
    sparse Cholesky (the shift is 0 whenever H is positive definite, then the step is the
    exact Newton step; ``shift`` says how it is raised, :class:`IdentityShift` by
    default), Armijo backtracking with feasibility checks.  When the force test passes
    the certificate decides; at a saddle the iteration steps off along the negative
    direction (at most ``max_escapes`` times).  Coordinates at an energy step
    (``obj.walls``) that a rejected step would carry across are held from then on,
    while their force pushes across (module docstring).  A Hessian that no shift makes
    positive definite ends the run with a message starting :data:`UNBOUNDED`.
    ``accelerate``: search along the curved step (module docstring) where H is positive
    definite."""
    shift = IdentityShift() if shift is None else shift
    t0 = time.perf_counter()
    q = np.array(q0, dtype=float)
    E, g = obj.fun_grad(q)
    counts = {"fev": [1], "hev": 0, "fac": [0]}
    mu, hist, cert, held = 0.0, [], None, None
    converged, msg = False, "iteration limit"
    escapes = it = 0
    rejected = False
    for it in range(1, max_iter + 1):
        fmax = _forces(g, held)
        if fmax <= crit.tol:
            cert, esc, tried = certify_or_escape(obj, q, E, g, crit, escapes < max_escapes, held)
            counts["fac"][0] += not crit.force_only
            counts["hev"] += not crit.force_only
            escapes += tried
            if cert.ok:
                converged = True
                msg = "certified equilibrium" if cert.pd else "equilibrium (force test; minimum not required)"
                break
            if esc is not None:
                q, E, g = esc
                held = None
                continue
            if not cert.pd:
                msg = saddle_message(cert)
                break
        mu = shift.before(mu, rejected)
        try:
            p, mu, kind, F = _step(obj, shift, q, g, held, mu, counts)
        except FloatingPointError as e:
            msg = f"{e} at iteration {it}"
            break
        if not np.all(np.isfinite(p)):
            msg = "non-finite Newton step"
            break
        accepted, alpha, alpha0, qn, En, gn, dec, pmax, curved = _curved_search(
            obj, q, E, g, p, F, held, fmax, kind, mu, shift.alpha_floor, counts["fev"], accelerate)
        rec = {"it": it, "E": E, "max_force": fmax, "gap": 0.5 * dec, "mu": mu, "hessian": kind,
               "alpha": alpha if accepted else 0.0, "alpha0": alpha0, "step_max": pmax,
               "curved": curved, "dE": (En - E) if accepted else 0.0, "t": time.perf_counter() - t0}
        hist.append(rec)
        if callback is not None:
            callback(rec)
        rejected = not accepted
        if not accepted:
            new = _newly_held(obj, q, p, held)
            if new is not None:
                # the step would carry these across an energy step: hold them, retry
                held = new if held is None else held | new
                rejected = False
                log.info("newton: %d coordinates held at an energy step", int(held.sum()))
                continue
            mu = shift.rejected(mu)
            continue
        q, E, g = qn, En, gn
        if held is not None:
            # release those whose force no longer pushes across their step
            held &= obj.walls(q, -g)
            held = held if held.any() else None
        mu = shift.accepted(mu, alpha >= alpha0)
        if time.perf_counter() - t0 > max_time:
            msg = f"time limit {max_time:g} s"
            break
    return _newton_result(q, converged, msg, E, g, cert, held, it, counts, t0, hist)


def _newly_held(obj, q, p, held):
    """Coordinates a rejected step p would carry across an energy step, not yet held."""
    new = obj.walls(q, p) if obj.walls is not None else None
    if new is not None and held is not None:
        new &= ~held
    return new if new is not None and new.any() else None


def _newton_result(q, converged, msg, E, g, cert, held, it, counts, t0, hist) -> MinimizeResult:
    gap = cert.gap if cert is not None else math.inf
    pd = cert.pd if cert is not None else False
    lam = cert.min_eig if cert is not None else math.nan
    n_held = int(held.sum()) if held is not None else 0
    if n_held:
        msg += f" ({n_held} coordinate{'s' if n_held > 1 else ''} held at an energy step)"
    factor = cert.factor if converged and cert is not None and held is None else None
    return MinimizeResult(q, converged, "newton", msg, E, _forces(g, held), gap, pd, lam, it,
                          counts["fev"][0], counts["hev"], counts["fac"][0],
                          time.perf_counter() - t0, hist, held, factor)


class _Cache:
    """Remembers the last (q, E, g) so SciPy's separate f and f' calls cost one evaluation."""

    def __init__(self, obj):
        self.obj, self.q, self.n = obj, None, 0

    def __call__(self, q):
        if self.q is None or not np.array_equal(q, self.q):
            self.E, self.g = self.obj.fun_grad(q)
            self.q = q.copy()
            self.n += 1
        return self.E, self.g


def _certified_loop(step_run, obj, q0, crit, max_time, t0):
    """Run a first-order method until its force test passes, then certify; resume
    from there while the certificate fails.  ``step_run(q, remaining) -> (q, it, hist, msg)``.
    Returns (q, E, certificate or None, converged, message, iterations, history, n_certify)."""
    q = q0
    total_it, hist, ncert = 0, [], 0
    cert = None
    while True:
        remaining = max_time - (time.perf_counter() - t0)
        q, it, h, msg = step_run(q, remaining)
        total_it += it
        hist.extend(h)
        E, g = obj.fun_grad(q)
        if float(np.max(np.abs(g))) <= crit.tol:
            cert = certify(obj, q, E, g, crit)
            ncert += 1
            if cert.ok:
                return q, E, cert, True, "certified equilibrium", total_it, hist, ncert
            msg = (f"force test passed but energy gap {cert.gap:.3g} > {crit.gap_rtol:g}|E|"
                   if cert.pd else
                   f"force test passed at a saddle (smallest eigenvalue {cert.min_eig:.3g})")
            if it <= 1 or not cert.pd:
                return q, E, cert, False, msg + "; cannot improve further", total_it, hist, ncert
        if time.perf_counter() - t0 > max_time or "limit" in msg or "stalled" in msg:
            # report how far from certified the state is, even though it failed
            cert = certify(obj, q, E, g, crit)
            ncert += 1
            return q, E, cert, False, msg, total_it, hist, ncert


def _first_order_result(method, obj, out, nfev, t0):
    q, E, cert, ok, msg, it, hist, ncert = out
    g = obj.fun_grad(q)[1]
    return MinimizeResult(q, ok, method, msg, E, float(np.max(np.abs(g))),
                          cert.gap if cert else math.inf, cert.pd if cert else False,
                          cert.min_eig if cert else math.nan, it, nfev, ncert, ncert,
                          time.perf_counter() - t0, hist)


def lbfgs(obj: Objective, q0, crit: Criterion, max_iter=200000, max_time=math.inf,
          callback=None, maxcor=20) -> MinimizeResult:
    """SciPy L-BFGS-B (no bounds) with ``gtol`` = the force tolerance."""
    t0 = time.perf_counter()
    cache = _Cache(obj)
    state = {"it": 0}

    def run(q, remaining):
        h = []
        start = time.perf_counter()

        def cb(intermediate_result):
            state["it"] += 1
            rec = {"it": state["it"], "E": float(intermediate_result.fun),
                   "max_force": float(np.max(np.abs(cache.g))), "t": time.perf_counter() - t0}
            h.append(rec)
            if callback is not None:
                callback(rec)
            if time.perf_counter() - start > remaining:
                raise StopIteration

        r = so.minimize(cache, q, jac=True, method="L-BFGS-B", callback=cb,
                        options={"maxcor": maxcor, "ftol": 0.0, "gtol": crit.tol,
                                 "maxiter": max_iter, "maxfun": 10 * max_iter, "maxls": 40})
        msg = str(r.message)
        if time.perf_counter() - start > remaining:
            msg = "time limit"
        elif r.nit >= max_iter:
            msg = "iteration limit"
        elif not r.success:
            msg = "stalled: " + msg
        return r.x, r.nit, h, msg

    out = _certified_loop(run, obj, np.array(q0, float), crit, max_time, t0)
    return _first_order_result("lbfgs", obj, out, cache.n, t0)


def cg(obj: Objective, q0, crit: Criterion, max_iter=10 ** 7, max_time=math.inf,
       callback=None, etol: float = 0.0) -> MinimizeResult:
    """Polak–Ribière+ nonlinear conjugate gradient with a strong-Wolfe line search
    (Nocedal & Wright, Alg. 5.4), restarted along −g when the direction fails to descend.

    ``etol`` > 0 adds the stopping rule of the classic CG codes (Numerical Recipes'
    ``frprmn``, LAMMPS' ``etol``): stop when one iteration changes the energy by
    2|ΔE| <= etol (|E| + |E_old|).  It is the rule a first-order code stops on when no
    force tolerance is set; a state it stops at is reported (not certified) unless it
    also passes ``crit``."""
    t0 = time.perf_counter()
    cache = _Cache(obj)
    f = lambda q: cache(q)[0]      # noqa: E731
    fp = lambda q: cache(q)[1]     # noqa: E731
    state = {"it": 0}

    def run(q, remaining):
        start = time.perf_counter()
        h = []
        E, g = cache(q)
        d = -g
        it0 = state["it"]
        E_old = None
        while True:
            fmax = float(np.max(np.abs(g)))
            if fmax <= crit.tol:
                return q, state["it"] - it0, h, "force test passed"
            if state["it"] - it0 >= max_iter:
                return q, state["it"] - it0, h, "iteration limit"
            if time.perf_counter() - start > remaining:
                return q, state["it"] - it0, h, "time limit"
            gd = float(g @ d)
            if gd >= 0:
                d, gd = -g, -float(g @ g)
            dmax = float(np.max(np.abs(d)))
            # old_old_fval sets the first trial step from the last decrease (N&W 3.60)
            with warnings.catch_warnings():  # a failed search is handled below
                warnings.simplefilter("ignore", RuntimeWarning)
                alpha, *_rest = so.line_search(f, fp, q, d, gfk=g, old_fval=E, old_old_fval=E_old,
                                               c2=0.1, amax=obj.max_step / dmax, maxiter=30)
            if alpha is None:
                if np.array_equal(d, -g):
                    return q, state["it"] - it0, h, "stalled: line search failed along -g"
                d = -g
                continue
            qn = q + alpha * d
            En, gn = cache(qn)
            beta = max(0.0, float(gn @ (gn - g)) / float(g @ g))
            d = -gn + beta * d
            E_old = E
            q, E, g = qn, En, gn
            state["it"] += 1
            if etol > 0 and 2 * abs(E - E_old) <= etol * (abs(E) + abs(E_old)):
                if float(np.max(np.abs(g))) > crit.tol:
                    return q, state["it"] - it0, h, "energy-change limit (etol) reached"
            rec = {"it": state["it"], "E": E, "max_force": float(np.max(np.abs(g))),
                   "t": time.perf_counter() - t0}
            if state["it"] % 10 == 0 or rec["max_force"] <= crit.tol:
                h.append(rec)
            if callback is not None and state["it"] % 100 == 0:
                callback(rec)

    out = _certified_loop(run, obj, np.array(q0, float), crit, max_time, t0)
    return _first_order_result("cg", obj, out, cache.n, t0)


def minimize(obj: Objective, q0, method="newton", crit: Criterion = Criterion(), **kw):
    """Minimise with one of :data:`METHODS` under the shared criterion."""
    fn = {"newton": newton, "lbfgs": lbfgs, "cg": cg}.get(method)
    if fn is None:
        raise ValueError(f"unknown method {method!r}; choose one of {METHODS}")
    return fn(obj, q0, crit, **kw)
