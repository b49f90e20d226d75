"""The solver protocol every model follows: one continuation driver, shared by all.

A model is solved by loading its sheet quasi-statically into the rim: the load fraction
λ rises from the flat sheet (λ = 0) to the scene's ε or F (λ = 1) in steps (or falls to
it, from a start beyond the full load: :func:`toward_full`), each step
started from a predictor and minimised by one of :mod:`lattice.minimize`'s methods (the
one Newton, with the model's shift policy) under a criterion; a step that fails is
halved, a quickly converged one lets the next grow by 1.5×, a rim that gives way ends
the path.  The final state is certified by the final criterion and by force balance.

What a model provides, as a subclass of :class:`LoadPath` (the protocol):

- ``energy(lam, final)``: its energy at load fraction λ (tip held at −λd, or loaded by λF);
- ``predict(path, lam, energy)``: the start of the step (the model's shapes: a
  developable cone, a cone-shaped push, the one-lobe seed :func:`seed_state`; the secant
  through the last two equilibria is :meth:`PathState.secant`);
- ``objective(energy, start)``: energy, gradient and Hessian on its unknowns as a
  :class:`lattice.minimize.Objective`, the unknowns' start, and a context for ``assess``;
- ``minimiser_options(energy)``: keywords for the minimiser (e.g. the Newton shift policy);
- ``criterion(crit, final, energy)`` and ``finish(energy, r, context, lam, crit, max_time)``
  (optional): a final step solved on a reduced space is completed and certified on the
  whole one (the lattice's symmetric path: the half sheet, then one certificate of the
  whole sheet);
- ``assess(energy, r, context, lam)``: the whole state after the step, its tip force,
  energy, contact pattern and whether the rim held (:class:`Assessment`);
- ``surface(energy, assessment)``: the whole sheet's surface (positions, reference,
  triangles, rim force, fields) for a step writer.

Options every model's ``solve`` takes with the same meaning: ``crit``/``step_crit``
(the criterion of the final state and of the intermediate steps), ``d_eps``/``d_eps_max``
(the load step and the largest step in ε; under force control 5 % and 20 % of F), ``eps_start``
(the ε of the first step from the flat sheet under displacement control, where the
sheet starts on the developable one-lobe cone: each model's measured default,
:data:`lattice.solve.EPS_START`, :data:`dcone_fem.solve.EPS_START`,
:data:`dcone_fem.shell_solve.EPS_START`), ``seed`` (the
amplitude of the one-lobe seed at ρ = R, 0 to switch symmetry breaking off),
``max_time`` (wall-time cap of the path, s), ``balance_rtol`` (largest accepted
|F_tip − ΣF_rim,z| / F_tip), ``predictor`` (:data:`PREDICTORS`), ``progress`` (called with
each step's record), ``on_state`` (called as ``on_state(rec, surface)`` after each step
with the whole sheet's ``positions``, ``reference``, ``triangles``, ``rim_force`` and
``fields``: e.g. :class:`lattice.files.StepWriter`), ``allow_large`` (solve even when the
memory estimate of :mod:`lattice.resources` exceeds what the machine has; refused by
default before anything is built) and ``half`` (the mirror half sheet y ≥ 0, the buckle
on the mirror line; the result is the whole sheet, its certificate covers symmetric
perturbations).

:func:`follow_load` runs the loop and returns a :class:`PathEnd`, whose
:meth:`PathEnd.verdict` states whether the path converged, by which criterion, and why
not.  Symmetry handling (the mirror half sheet) and model-specific predictors stay in
the model's hooks.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .minimize import Criterion, MinimizeResult, minimize
from .rim import ContactPattern
from .scene import Scene

log = logging.getLogger(__name__)

__all__ = ["LoadPath", "PathState", "Assessment", "PathEnd", "follow_load", "seed_state", "LAM_END",
           "tangent_step", "toward_full", "Linearisation", "PREDICTORS"]

#: load-step predictors: the Euler step along the path's tangent from the last factor,
#: or the secant through the last two equilibria
PREDICTORS = ("tangent", "secant")

#: a load fraction within this of 1 is the full load
LAM_END = 1e-12
#: the smallest step (in ε, or in F's units) before a failing path gives up
MIN_STEP = 1e-4


def toward_full(lam: float, dlam: float) -> float:
    """The load fraction one step ``dlam`` from ``lam`` toward the full load 1, not past
    it: up from below (a path from the flat sheet), down from above (a path whose start
    lies beyond the full load: a force-controlled path started from a displacement-
    controlled equilibrium whose tip force exceeds F, :meth:`dcone_fem.solve.PlatePath.follow`)."""
    gap = 1.0 - lam
    return 1.0 if abs(gap) <= dlam else lam + math.copysign(dlam, gap)


def seed_state(X: np.ndarray, scene: Scene, amplitude: float, width: float = 0.6) -> np.ndarray:
    """Add a lift of the sheet centred on the buckle azimuth: ``amplitude``·(ρ/R)·
    exp(−Δθ²/2w²) on every point (zero at the tip), the shape of a one-lobe buckle.
    The symmetry-breaking seed of every model's flat start."""
    X = X.copy()
    rho = np.hypot(X[:, 0], X[:, 1])
    th = np.arctan2(X[:, 1], X[:, 0]) - scene.buckle_azimuth
    dth = np.arctan2(np.sin(th), np.cos(th))
    X[:, 2] += amplitude * (rho / scene.R) * np.exp(-0.5 * (dth / width) ** 2)
    return X


@dataclass
class Linearisation:
    """An equilibrium's unknowns ``q`` and a factor of the Hessian there: what
    :func:`tangent_step` needs (a converged :class:`lattice.minimize.MinimizeResult`
    carries both; a restart from a stored state factors once to make one)."""

    q: np.ndarray
    factor: Any


def tangent_step(r, grad_at, lam: float, lam_new: float, h: float = 1e-6):
    """The unknowns of the Euler predictor from the equilibrium ``r`` (at load fraction
    ``lam``; a converged minimiser result or a :class:`Linearisation`) to ``lam_new``:
    q + (dq/dλ)·Δλ with dq/dλ = −H⁻¹ ∂g/∂λ, solved with the factor of H at q (the
    certificate's: no new factorisation); ∂g/∂λ by central differences of
    ``grad_at(λ)``, the gradient at q under load λ.  None without a factor."""
    if r.factor is None:
        return None
    dg = (grad_at(lam + h) - grad_at(lam - h)) / (2.0 * h)
    return r.q - r.factor(dg) * (lam_new - lam)


@dataclass
class PathState:
    """Where the path stands: the last equilibrium ``X`` at ``lam``, the one before it,
    and whether a lobe has formed (then the predictors stop seeding one)."""

    X: np.ndarray
    lam: float = 0.0
    X_prev: np.ndarray | None = None
    lam_prev: float | None = None
    buckled: bool = False

    def secant(self, lam_new: float) -> np.ndarray | None:
        """The secant through the last two equilibria, evaluated at ``lam_new`` (None
        while there is only one)."""
        if self.X_prev is None or self.lam_prev is None or self.lam == self.lam_prev:
            return None
        return self.X + (self.X - self.X_prev) * ((lam_new - self.lam) / (self.lam - self.lam_prev))

    def advance(self, X: np.ndarray, lam: float, lobes: int) -> None:
        self.X_prev, self.lam_prev, self.X, self.lam = self.X, self.lam, X, lam
        self.buckled = self.buckled or lobes >= 1


@dataclass
class Assessment:
    """A state after one step, as the driver needs it: the model's whole unknowns
    ``state``, the tip force, the total energy, the contact pattern, whether the sheet
    passed through the rim (``pierced``) and whether the rim gave way (``gave_way``: no
    more load can be held; with ``reason``).  ``extra``: what else the model keeps."""

    state: np.ndarray
    tip_force: float
    energy: float
    contact: ContactPattern
    pierced: bool
    gave_way: bool = False
    reason: str = "the rim potential cannot hold this load"
    half_sheet: bool = False
    extra: dict = field(default_factory=dict)


class LoadPath:
    """The protocol of a model's loading path (module docstring).  Subclasses set
    ``scene``, ``method``, the first and largest step ``dlam``/``dlam_max`` (in load
    fraction), ``grow_below`` (a step converged in at most this many iterations lets
    the next grow) and ``step_max_time`` (s); ``first_step`` (load fraction, optional):
    a first step of its own length, after which the steps are ``dlam`` again (the
    lattice's start on the developable cone at :data:`lattice.solve.EPS_START`)."""

    scene: Scene
    method: str = "newton"
    predictor: str = "tangent"
    dlam: float = 0.05
    dlam_max: float = 0.05
    grow_below: int = 6
    first_step: float | None = None
    step_max_time: float = math.inf
    on_iteration = None

    def set_steps(self, d_eps: float, d_eps_max: float) -> None:
        """First and largest step: ``d_eps`` and ``d_eps_max`` in ε under displacement
        control; 5 % and 20 % of F under force control."""
        t = self.target
        if self.scene.control == "force":
            self.dlam, self.dlam_max = 0.05, 0.2
        else:
            self.dlam = d_eps / t if t else 1.0
            self.dlam_max = d_eps_max / t if t else 1.0

    @property
    def target(self) -> float | None:
        sc = self.scene
        return sc.eps if sc.control == "displacement" else sc.F

    def energy(self, lam: float, final: bool):
        raise NotImplementedError

    def predict(self, path: PathState, lam: float, energy) -> np.ndarray:
        raise NotImplementedError

    def objective(self, energy, start: np.ndarray):
        raise NotImplementedError

    def minimiser_options(self, energy) -> dict:
        return {}

    def criterion(self, crit: Criterion, final: bool, energy) -> Criterion:
        """The criterion the step at ``energy`` is minimised to (``crit``, the final or
        the step criterion); a model whose :meth:`finish` certifies the final state
        again on the whole space may drop the minimum test here."""
        return crit

    def finish(self, energy, r: MinimizeResult, context, lam: float, crit: Criterion, max_time: float):
        """After the final step converged: a model that solved it on a reduced space
        (the mirror half sheet of a symmetric path) continues on the whole space from
        the same state, to ``crit``; where the state is already an equilibrium there,
        that is one certificate.  Returns ``(energy, r, context)`` with ``r``'s counts
        and history covering both; by default nothing changes."""
        return energy, r, context

    def assess(self, energy, r: MinimizeResult, context, lam: float) -> Assessment:
        raise NotImplementedError

    def surface(self, energy, a: Assessment) -> dict:
        raise NotImplementedError


@dataclass
class PathEnd:
    """The last step of a path: its minimiser result ``r``, energy, assessment ``a``
    and load fraction ``lam``; every step's record, the summed minimiser counts and the
    warnings gathered on the way."""

    r: MinimizeResult
    energy: Any
    a: Assessment
    lam: float
    steps: list
    totals: dict
    warnings: list

    @property
    def complete(self) -> bool:
        return abs(1.0 - self.lam) <= LAM_END

    def verdict(self, balance: float, balance_rtol: float, extra_warnings=()) -> tuple[bool, str]:
        """(converged, message): converged when the last minimisation passed its
        criterion, the tip force balances the rim's to ``balance_rtol``, the rim held
        and the full load was reached.  Adds the end state's warnings and logs them."""
        r, a = self.r, self.a
        if a.pierced:
            self.warnings.append("the sheet has passed through the rim (points outside the rim below its plane)")
        if a.contact.lobes != 1:
            self.warnings.append(f"contact pattern has {a.contact.lobes} lifted lobes, not the single-lobe d-cone")
        self.warnings.extend(extra_warnings)
        for w in self.warnings:
            log.warning(w)
        converged = bool(r.converged and balance <= balance_rtol and not a.pierced and self.complete)
        msg = r.message
        if r.converged and balance > balance_rtol:
            msg += f"; force balance {balance:.2e} > {balance_rtol:g}"
        if not self.complete:
            msg += f"; continuation stopped at load fraction {self.lam:.4g}"
        return converged, msg


def _record(lp: LoadPath, lam: float, r: MinimizeResult, a: Assessment, t0: float) -> dict:
    sc = lp.scene
    return {"eps": lam * sc.eps if sc.eps is not None else None, "load_fraction": lam,
            "converged": r.converged, "message": r.message, "iterations": r.iterations,
            "energy": a.energy, "tip_force": a.tip_force, "max_force": r.max_force, "gap": r.gap,
            "lobes": a.contact.lobes, "lifted_width": a.contact.lifted_width, "pierced": a.pierced,
            "half_sheet": a.half_sheet, "time_s": time.perf_counter() - t0}


def _name_the_cap(r: MinimizeResult, step_max_time: float, remaining: float, max_time: float) -> MinimizeResult:
    """A step stopped by its time limit says which option set it: the path's
    ``max_time`` (of which the step had what was left, perhaps nothing) or the step's
    ``step_max_time``, not the seconds the step was given (a negative number where
    the path's time was spent before the step began)."""
    if not r.message.startswith("time limit"):
        return r
    from dataclasses import replace
    cap = f"step_max_time = {step_max_time:g} s" if step_max_time <= remaining else f"max_time = {max_time:g} s"
    return replace(r, message=f"time limit ({cap})")


def follow_load(lp: LoadPath, path: PathState, crit: Criterion, step_crit: Criterion,
                max_time: float = math.inf, progress=None, on_state=None, t0: float | None = None) -> PathEnd:
    """Raise the load from ``path`` to the full load (module docstring): the final step
    is minimised to ``crit``, the others to ``step_crit``; ``progress(rec)`` and
    ``on_state(rec, sheet)`` are called after every step."""
    t0 = time.perf_counter() if t0 is None else t0
    target = lp.target
    dlam = lp.first_step or lp.dlam
    steps, warnings, accepted = [], [], 0
    totals = {"it": 0, "fev": 0, "hev": 0, "fac": 0}
    end = None
    while abs(1.0 - path.lam) > LAM_END or end is None:
        lam = toward_full(path.lam, dlam) if target else 1.0
        final = abs(1.0 - lam) <= LAM_END
        energy = lp.energy(lam, final)
        obj, q0, context = lp.objective(energy, lp.predict(path, lam, energy))
        remaining = max_time - (time.perf_counter() - t0)
        r = minimize(obj, q0, lp.method, lp.criterion(crit if final else step_crit, final, energy),
                     max_time=min(lp.step_max_time, remaining), callback=lp.on_iteration,
                     **lp.minimiser_options(energy))
        r = _name_the_cap(r, lp.step_max_time, remaining, max_time)
        if final and r.converged:
            energy, r, context = lp.finish(energy, r, context, lam, crit,
                                           min(lp.step_max_time, max_time - (time.perf_counter() - t0)))
        for k, n in (("it", r.iterations), ("fev", r.n_fev), ("hev", r.n_hev), ("fac", r.n_factor)):
            totals[k] += n
        a = lp.assess(energy, r, context, lam)
        rec = _record(lp, lam, r, a, t0)
        steps.append(rec)
        if progress is not None:
            progress(rec)
        if on_state is not None:
            on_state(rec, lp.surface(energy, a))
        log.info("step %d: eps=%s lobes=%d E=%.10g F=%.6g it=%d %s (%.1fs)", len(steps), rec["eps"],
                 rec["lobes"], rec["energy"], rec["tip_force"], r.iterations, r.message, rec["time_s"])
        end = PathEnd(r, energy, a, lam, steps, totals, warnings)
        ok = r.converged and not a.pierced
        if a.gave_way:
            # a finite barrier that gave way: more load will not help, less is a new scene
            warnings.append(f"the rim gave way at load fraction {lam:.4g} (eps = {rec['eps']}): {a.reason}")
            break
        if not ok and time.perf_counter() - t0 <= max_time and not final:
            if a.pierced:
                warnings.append(f"sheet pierced the rim at load fraction {lam:.4g}; step halved")
            dlam *= 0.5
            if dlam * (target or 1.0) < MIN_STEP:
                break
            continue
        if not ok:
            break
        path.advance(a.state, lam, a.contact.lobes)
        accepted += 1
        if lp.first_step and accepted == 1:
            dlam = min(dlam, lp.dlam)         # after the first step of its own length
        elif r.iterations <= lp.grow_below:
            dlam = min(dlam * 1.5, lp.dlam_max)
    return end
