"""The published lattice study's loading protocol, runnable: force control stepped until
the target ε is reached, each minimisation a nonlinear conjugate gradient started from
the previous configuration and stopped by the rule such codes used.

The study says: "we slowly adjust the pushing force until the desired ε value is
reached"; each minimisation starts from the previous configuration; the minimiser is
conjugate gradient; its stopping rule is not stated.  A CG code of that time stops on a
relative energy change per iteration (Numerical Recipes' ``frprmn`` ``ftol``, LAMMPS'
``etol``) or on an iteration budget.  :class:`PaperProtocol` names every choice, so a run
of it is reproducible and nothing is hidden; the project's certified path
(:func:`lattice.solve.solve`) stays the default answer, and this one exists to measure
how far a state stopped that way is from it.

Steps (every number is a field of :class:`PaperProtocol`):

1. the sheet starts on the one-lobe developable cone at ``start_eps`` (the certified
   path's own first state, :func:`lattice.solve.developable_state`), and a CG in
   displacement control at ``start_eps`` gives the first pushing force F₀ (its reaction);
2. then force control: CG at F_k from the last configuration; the tip depth it reaches
   gives ε_k = −z_tip/R; the next force is F_k·(target/ε_k) (:func:`_next_force`), its
   change capped at ``max_force_step`` of F;
3. stop when |ε_k − ε_target| <= ``eps_tol``, or after ``max_steps`` force steps.

The CG runs on the mirror-symmetric half sheet (``half``, buckle on +x): a whole-sheet
CG from this symmetric start stays symmetric to round-off, at twice the cost.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass

import numpy as np

from .energy import LatticeEnergy
from .minimize import Criterion, Objective, cg
from .result import SolveResult
from .rim import pierced
from .scene import Scene, SceneError
from .sheet import hexagon_sheet
from .solve import CURVATURE_WARN, analyse, developable_state, diagnostics

log = logging.getLogger(__name__)

__all__ = ["PaperProtocol", "solve_paper_protocol", "relax_at_force"]


@dataclass(frozen=True)
class PaperProtocol:
    """Every setting of one run of the published protocol.

    ``etol``: CG stops when one iteration changes the energy by 2|ΔE| <= etol(|E|+|E_old|)
    (0: rule off); ``ftol``: or when the largest force is below it (k a; 0: off);
    ``max_iter``: CG iterations per minimisation (the effort budget)."""

    etol: float = 1e-8
    ftol: float = 0.0
    max_iter: int = 20000
    eps_tol: float = 0.002
    start_eps: float = 0.05
    max_force_step: float = 0.25
    max_steps: int = 30
    half: bool = True

    def __post_init__(self):
        checks = {"etol": self.etol >= 0, "ftol": self.ftol >= 0, "max_iter": self.max_iter >= 1,
                  "eps_tol": self.eps_tol > 0, "start_eps": 0 < self.start_eps < 0.45,
                  "max_force_step": 0 < self.max_force_step <= 1, "max_steps": self.max_steps >= 1}
        for name, ok in checks.items():
            v = getattr(self, name)
            if not (ok and isinstance(v, (int, float)) and math.isfinite(v)):
                raise SceneError(f"paper protocol: {name} = {v!r} is out of range")
        if self.etol == 0 and self.ftol == 0 and self.max_iter > 10 ** 6:
            raise SceneError("paper protocol: with etol = 0 and ftol = 0 only max_iter stops CG; "
                             f"max_iter = {self.max_iter} is too large")

    def describe(self) -> str:
        rules = []
        if self.etol > 0:
            rules.append(f"2|dE| <= {self.etol:g} (|E|+|E_old|)")
        if self.ftol > 0:
            rules.append(f"max|force| <= {self.ftol:g} k a")
        rules.append(f"{self.max_iter} CG iterations")
        return ("paper protocol: force control stepped to |eps - target| <= "
                f"{self.eps_tol:g}, CG from the last state stopped at the first of: "
                + ", ".join(rules) + " (not certified)")


def _cg_at(energy: LatticeEnergy, X: np.ndarray, scene: Scene, p: PaperProtocol):
    template = X.copy()
    if energy.tip_z is not None:
        template[energy.tip] = (0.0, 0.0, energy.tip_z)

    def feasible(q):
        return not np.any(pierced(energy.full(q, template), scene.R))

    obj = Objective(lambda q: energy.fun_grad(q, template), lambda q: energy.hessian(q, template),
                    feasible, max_step=0.5 * scene.a)
    # the force tolerance: ftol, or (rule off) below anything CG reaches in its budget
    crit = Criterion(tol=p.ftol if p.ftol > 0 else 1e-300, gap_rtol=math.inf, require_minimum=False)
    r = cg(obj, energy.reduce(template), crit, max_iter=p.max_iter, etol=p.etol)
    if r.converged:
        # the force test alone (no energy gap, no Hessian test): not a certificate
        r.message = f"force test passed (max|force| <= {p.ftol:g})"
    return r, energy.full(r.q, template)


def _next_force(hist, target: float, max_step: float) -> float:
    """The next pushing force from the last (F, ε): F·(target/ε), the change capped at
    ``max_step``·F.  (F ∝ ε is the d-cone's response to within its logarithm.  A secant
    or regula falsi through earlier pairs does not work here: a stopped CG state
    remembers its path, so at one F its ε still creeps from step to step, and a bracket
    built from two such pairs can pin the force while ε drifts.)"""
    F_cur, e_cur = hist[-1]
    F_new = F_cur * target / max(e_cur, 1e-9)
    cap = max_step * F_cur
    return float(np.clip(F_new, F_cur - cap, F_cur + cap))


def _stopped_result(scene: Scene, sheet, energy: LatticeEnergy, X, r, *, criterion: str, half: bool,
                    converged: bool, message: str, tip_force: float, iterations: int, steps: list,
                    warnings: list, t0: float, a: dict | None = None) -> SolveResult:
    """The result of a state a CG stopped at: never certified (no Hessian test).
    ``a``: :func:`lattice.solve.analyse` of X, where the caller has it already."""
    a = analyse(energy, X) if a is None else a
    cp = a["contact"]
    return SolveResult(
        model="lattice", scene=scene, method="cg", criterion=criterion, half=half,
        converged=converged, message=message, positions=X.copy(), reference=sheet.ref.copy(),
        triangles=sheet.triangles, energy=a["energy"], tip_force=tip_force,
        rim_force=a["rim_force"], max_force=a["max_force"], energy_gap=r.gap, hessian_pd=False,
        min_eig=math.nan, balance=a["balance"], lobes=cp.lobes, buckle_azimuth=cp.buckle_azimuth,
        lifted_width=cp.lifted_width, pierced=a["pierced"], iterations=iterations,
        time_s=time.perf_counter() - t0, steps=steps, history=r.history, fields=a["fields"],
        warnings=warnings, eps=-float(X[sheet.centre, 2]) / scene.R,
        diagnostics=diagnostics(a, r.n_fev, r.n_hev, r.n_factor))


def solve_paper_protocol(scene: Scene, protocol: PaperProtocol = PaperProtocol(),
                         progress=None, max_time: float = math.inf) -> SolveResult:
    """Load ``scene`` (displacement control: its ε is the target) by the published
    protocol and return the state it stops at.

    ``converged`` is True when the target ε was reached within ``eps_tol``; the result is
    never certified (``hessian_pd`` False, ``energy_gap`` the Newton gap measured at the
    end), and its ``criterion`` says so.  ``steps`` lists every force step (F, ε reached,
    CG iterations, stop reason, largest force)."""
    if scene.control != "displacement":
        raise SceneError("paper protocol: give the target as eps (the protocol finds the force)")
    p = protocol
    if p.half and scene.buckle_azimuth != 0.0:
        raise SceneError(f"paper protocol: half = True needs buckle_azimuth = 0, "
                         f"got {scene.buckle_azimuth!r}")
    t0 = time.perf_counter()
    target = float(scene.eps)
    sheet = hexagon_sheet(scene.Rp, scene.a)
    start_eps = min(p.start_eps, target)
    X = developable_state(sheet, scene, start_eps)
    X[sheet.centre] = (0.0, 0.0, -start_eps * scene.R)
    energy = LatticeEnergy(sheet, scene, tip_z=-start_eps * scene.R, mirror=p.half)
    pattern = energy.pattern
    r, X = _cg_at(energy, X, scene, p)
    a = analyse(energy, X)
    F = float(a["tip_force"])
    steps = [{"control": "displacement", "eps": start_eps, "tip_force": F, "iterations": r.iterations,
              "message": r.message, "max_force": r.max_force, "time_s": time.perf_counter() - t0}]
    if progress:
        progress(steps[-1])
    hist = [(F, start_eps)]
    eps_k = start_eps
    total_it = r.iterations
    reached = abs(eps_k - target) <= p.eps_tol
    while not reached and len(steps) <= p.max_steps and time.perf_counter() - t0 < max_time:
        F_new = _next_force(hist, target, p.max_force_step)
        energy = LatticeEnergy(sheet, scene, force=F_new, pattern=pattern, mirror=p.half)
        r, X = _cg_at(energy, X, scene, p)
        total_it += r.iterations
        eps_k = -float(X[sheet.centre, 2]) / scene.R
        hist.append((F_new, eps_k))
        steps.append({"control": "force", "tip_force": F_new, "eps": eps_k, "iterations": r.iterations,
                      "message": r.message, "max_force": r.max_force, "time_s": time.perf_counter() - t0})
        if progress:
            progress(steps[-1])
        log.info("paper protocol step %d: F=%.6g eps=%.5f it=%d %s", len(steps), F_new, eps_k,
                 r.iterations, r.message)
        if np.any(pierced(X, scene.R)):
            break
        reached = abs(eps_k - target) <= p.eps_tol
    a = analyse(energy, X)
    warnings = []
    if not reached:
        warnings.append(f"paper protocol stopped at eps = {eps_k:.4g}, not within {p.eps_tol:g} "
                        f"of the target {target:g}")
    if a["pierced"]:
        warnings.append("the sheet has passed through the rim")
    if a["contact"].lobes != 1:
        warnings.append(f"contact pattern has {a['contact'].lobes} lifted lobes, not the single-lobe d-cone")
    if a["max_curvature_a"] > CURVATURE_WARN:
        warnings.append(f"max |C|·a = {a['max_curvature_a']:.3g} > {CURVATURE_WARN}")
    for w in warnings:
        log.warning(w)
    converged = bool(reached and not a["pierced"])
    msg = (f"target eps reached within {p.eps_tol:g} in {len(steps)} steps (CG: {r.message})"
           if reached else f"target not reached (CG: {r.message})")
    return _stopped_result(scene, sheet, energy, X, r, criterion=p.describe(), half=p.half,
                           converged=converged, message=msg, tip_force=a["tip_force"],
                           iterations=total_it, steps=steps, warnings=warnings, t0=t0, a=a)


def relax_at_force(start: SolveResult, budgets, etol: float = 0.0):
    """CG continued at the stopped state's own force, from its configuration: the
    snapshots after each of ``budgets`` (cumulative CG iterations, increasing) as
    results, so one run shows how every measurement moves as the effort grows from
    the protocol's stop towards equilibrium.  The force stays F (force control, as in
    the study); ε drifts as the state relaxes.  Each snapshot says where it stopped."""
    sc = start.scene
    half = bool(getattr(start, "half", True))
    sheet = hexagon_sheet(sc.Rp, sc.a)
    F = float(start.tip_force)
    energy = LatticeEnergy(sheet, sc, force=F, mirror=half)
    X = np.asarray(start.positions, float).copy()
    out, done = [], 0
    t0 = time.perf_counter()
    for b in budgets:
        p = PaperProtocol(etol=etol, max_iter=max(1, int(b) - done), half=half)
        r, X = _cg_at(energy, X, sc, p)
        done += r.iterations
        eps_k = -float(X[sheet.centre, 2]) / sc.R
        msg = f"CG at F = {F:.6g} continued to {done} iterations after the protocol's stop ({r.message})"
        out.append(_stopped_result(
            sc, sheet, energy, X, r, criterion="relaxation at fixed force (not certified)", half=half,
            converged=False, message=msg, tip_force=F, iterations=done,
            steps=[{"control": "force", "tip_force": F, "eps": eps_k, "iterations": done,
                    "message": r.message, "max_force": r.max_force}], warnings=[], t0=t0))
    return out
