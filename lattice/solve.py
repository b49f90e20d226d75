"""Quasi-static loading of the lattice sheet into the rim: continuation, symmetry
breaking, and the certified result.

The default protocol (as in the literature) starts from the flat sheet and raises the
load in steps, each minimised from the last equilibrium.  The first step, to
ε = min(ε, :data:`EPS_START`), maps the flat sheet isometrically onto a one-lobe cone
around the chosen buckle azimuth (:func:`developable_state`): that is the symmetry
breaking.  Later steps start from the
secant extrapolation of the last two equilibria (tried and measured: extrapolations
that keep lengths, by rescaling the cone or by carrying the relaxation over to a new
developable cone, cost 4-6x more Newton iterations on the canonical scene).  A step
that fails to certify is halved; a rim that gives way ends the path, reported.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import replace

import numpy as np

from .energy import LatticeEnergy, mirror_partners, triangle_fields
from .logs import tagged
from .minimize import Criterion, Objective, minimize
from .protocol import (PREDICTORS, Assessment, Linearisation, LoadPath, PathState, follow_load, seed_state,
                       tangent_step)
from .resources import check_size, lattice_nodes
from .result import SolveResult
from .rim import contact_pattern, pierced
from .scene import OptionError, Scene, check_option
from .sheet import Sheet, hexagon_sheet

log = logging.getLogger(__name__)

__all__ = ["solve", "seed_state", "flat_state", "developable_state", "analyse", "STEP_CRITERION", "EPS_START"]

#: the ε of the first load step from the flat sheet under displacement control, where
#: the sheet starts on the developable one-lobe cone (:func:`developable_state`): the
#: first step is at ε = min(ε, EPS_START), the later ones ``d_eps`` (as the FEM's
#: :data:`dcone_fem.solve.EPS_START` and :data:`dcone_fem.shell_solve.EPS_START`).
#: Measured against the first step at 0.05 (NOTES.md "Benchmark"): the same states
#: (energy to 1e-11 relative, the same lobe) on the canonical sheet at ε = 0.10 to
#: 0.30, at R = 30, 34, 45, J = 0.0005, 0.002 and Rp 40 R 25 (ε = 0.10 and 0.15) and on
#: the small preset and two of its variants, in fewer Newton
#: iterations (canonical 26 with 26 factorisations against 26 with 30; J = 0.0005 38
#: against 85 at ε = 0.10).  Not 0.15: one solve from the cone at ε = 0.15 lands on
#: another single-lobe state at R = 30 (0.014 % higher in energy, F 0.5 % lower), and
#: from 0.20 or 0.25 on the canonical sheet on lower ones than the loading path's
#: (0.22 %, 0.49 %); the loading path is the protocol's answer.
EPS_START = 0.10
#: Newton iterations allowed to the symmetric path's whole-sheet finish (every other
#: minimisation keeps Newton's 300).  Where the mirror-symmetric state is a saddle of the
#: whole sheet, Newton turns the lobe off the mirror along the lattice's slow mode in
#: full exact steps of 0.01-0.03 a: measured 146 (R = 45, ε = 0.10), 262 (J = 0.002,
#: ε = 0.15) and about 290 (R = 30, ε = 0.10, 0.30 rad off the mirror: one run stopped
#: at 300 iterations 5e-8 above the state another run certified), so 300 left such a
#: scene to the round-off.
FINISH_MAX_ITER = 1000
#: intermediate continuation steps are equilibria to this looser criterion
STEP_CRITERION = Criterion(tol=1e-7, gap_rtol=1e-7, require_minimum=False)
CURVATURE_WARN = 0.3   # max |C|·a above which the lattice is no continuum sheet


#: a start state is mirror-symmetric (y → −y) where every node lies within this distance
#: (in a) of its partner's image: the quick report's symmetric continued states are so to
#: 1e-13 to 6e-11 a (the solver's tolerance), its asymmetric ones are off by 1e-6 a or more
SYMMETRIC_START_TOL = 1e-9


def mirror_symmetric(X: np.ndarray, sheet: Sheet, tol: float = SYMMETRIC_START_TOL) -> bool:
    """Whether the positions X (N, 3) are their own mirror image under y → −y to ``tol`` a."""
    part = mirror_partners(sheet)
    return bool(np.max(np.abs(X - X[part] * (1.0, -1.0, 1.0))) <= tol * sheet.a)


def flat_state(sheet: Sheet) -> np.ndarray:
    return sheet.ref.copy()


#: half-width (rad) of the lifted arc of the lattice's developable start.  A solver
#: choice, not physics (the final states agree to 1e-12 in energy): the Newton
#: iterations of the first load step (ε = 0.05, half sheet) measured for 0.9 / 1.0 /
#: 1.1 / 1.2 rad on the canonical scene 21/17/22/27, the small preset 13/13/13/15,
#: J = 0.003 15/14/19/24, J = 0.0005 60/60/54/55, R = 30 23/16/21/27, R = 45 35/34/39/40,
#: Rp = 40, R = 25 17/16/17/22: 1.0 has the fewest in total (170 against 184, 185 and
#: 210 at 1.2, the small-slope theory's θ_c) and in every scene but the thinnest.  With
#: the first step at ε = 0.10 (:data:`EPS_START`; half sheet, 0.8 / 0.9 / 1.0 / 1.1 /
#: 1.2 rad): canonical 26/15/20/30/36, R = 30 36/20/19/27/33, J = 0.0005 51/50/37/51/61,
#: small preset 12/11/11/13/16: 1.0 still the fewest in total (87 against 96 at 0.9).
DEVELOPABLE_HALF_WIDTH = 1.0


def developable_state(sheet: Sheet, scene: Scene, eps: float, gap: float | None = None,
                      half_width: float = DEVELOPABLE_HALF_WIDTH) -> np.ndarray:
    """The flat sheet mapped isometrically onto a one-lobe cone with apex at the tip.

    The cone's generators make the angle ψ(θ) with the horizontal: ψ = ψ_c over the
    contact region, ψ = ψ_c + β(1 + cos(πθ/θ_w))/2 for |θ| < θ_w around the buckle
    azimuth.  β is fixed so the cone's trace on the unit sphere keeps the length 2π
    (∫ sqrt(cos²ψ + ψ'²) dθ = 2π), and material azimuths are mapped to θ by that arc
    length, so every generator and every circle about the tip keeps its length: the
    state is developable except at the apex.  ψ_c puts the contact region ``gap``
    above the rim (default ξ).  Such a start leads to the single-lobe d-cone, where a
    non-developable cone plus noise can end in a three-lobe state (PHYSICS.md §2).
    """
    from scipy.optimize import brentq

    gap = scene.xi if gap is None else gap
    d = eps * scene.R
    psi_c = math.atan((d + gap) / scene.R)
    th = np.linspace(-math.pi, math.pi, 4097)
    inside = np.abs(th) < half_width
    f = np.where(inside, 0.5 * (1 + np.cos(math.pi * th / half_width)), 0.0)
    df = np.where(inside, -0.5 * math.pi / half_width * np.sin(math.pi * th / half_width), 0.0)

    def arc(beta):
        psi = psi_c + beta * f
        ds = np.sqrt(np.cos(psi) ** 2 + (beta * df) ** 2)
        return np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(th))])

    beta = brentq(lambda b: arc(b)[-1] - 2 * math.pi, 0.0, 2.0) if eps > 0 else 0.0
    s = arc(beta) - math.pi          # material azimuth as a function of θ, in [−π, π]
    psi = psi_c + beta * f
    X = sheet.ref
    rho = np.hypot(X[:, 0], X[:, 1])
    phi = np.arctan2(X[:, 1], X[:, 0]) - scene.buckle_azimuth
    phi = np.arctan2(np.sin(phi), np.cos(phi))
    t = np.interp(phi, s, th)
    p = np.interp(t, th, psi)
    az = t + scene.buckle_azimuth
    out = np.empty_like(X)
    out[:, 0] = rho * np.cos(p) * np.cos(az)
    out[:, 1] = rho * np.cos(p) * np.sin(az)
    out[:, 2] = -d + rho * np.sin(p)
    return out


def _cone_predictor(X: np.ndarray, scene: Scene, dz: float, lift: float) -> np.ndarray:
    """Move the tip down by ``dz`` and the sheet inside the rim with it, as a cone
    hinged just above the rim; ``lift`` raises everything by a small amount so the
    flat sheet starts on the rim's side of the plane."""
    X = X.copy()
    rho = np.hypot(X[:, 0], X[:, 1])
    X[:, 2] += -dz * np.clip(1.0 - rho / scene.R, 0.0, None) + lift * np.clip(rho / scene.R, 0.0, 1.0)
    return X


def analyse(energy: LatticeEnergy, X: np.ndarray, held=None) -> dict:
    """Reactions, contact pattern and curvature of a configuration.  ``held``: the
    minimiser's coordinates held at the rim law's step (their reaction is the rim's)."""
    sc = energy.scene
    held_nodes = energy.held_nodes(held)
    rim_f = energy.rim_forces(X, held_nodes)
    F = energy.tip_force(X)
    Frim = float(rim_f[:, 2].sum())
    balance = abs(F - Frim) / abs(F) if F != 0 else abs(F - Frim)
    cp = contact_pattern(X, sc.R, sc.a)
    fields = triangle_fields(energy.sheet, X, sc.k, sc.J, rim=(sc.R, sc.Cp, sc.xi))
    curv = fields["curvature_model"]
    cmax = float(np.nanmax(np.abs(curv))) * sc.a if np.any(np.isfinite(curv)) else math.nan
    # how far from the tip the lattice stops being a continuum sheet: the largest
    # (reference) distance of a triangle with |C|·a above the warning level
    ref = energy.sheet.ref[energy.sheet.triangles].mean(axis=1)
    hot = np.abs(np.nan_to_num(curv)) * sc.a > CURVATURE_WARN
    r_warn = float(np.hypot(ref[hot, 0], ref[hot, 1]).max()) if hot.any() else 0.0
    # the largest force on the whole sheet's free coordinates (the half sheet's reduced
    # gradient weighs a node off the mirror line by √2)
    free = (energy.free_all if energy.mirror else energy.free).copy()
    free[3 * held_nodes + 2] = False
    fmax = float(np.max(np.abs(energy.gradient_full(X)[1].reshape(-1)[free])))
    return {"max_force": fmax, "rim_force": rim_f, "tip_force": F, "rim_total": Frim, "balance": balance,
            "contact": cp, "pierced": bool(np.any(pierced(X, sc.R))), "fields": fields,
            "max_curvature_a": cmax, "curvature_warn_radius": r_warn,
            "energy": energy.terms(X)}


class LatticePath(LoadPath):
    """The lattice's loading path (:mod:`lattice.protocol`): its energy per load step
    (on the mirror half sheet for the intermediate steps of a symmetric path), its
    predictors (module docstring) and its assessment of a step."""

    def __init__(self, scene: Scene, sheet: Sheet, method: str, seed: float, fresh: bool,
                 half: bool, symmetric_path: bool, predictor: str = "tangent",
                 symmetric_start: bool = False):
        self.scene, self.sheet, self.method, self.seed = scene, sheet, method, seed
        self.fresh, self.half = fresh, half
        # a symmetric path needs a mirror-symmetric loading: the developable start with
        # the buckle on the mirror line y = 0, or a mirror-symmetric start state under
        # displacement control, and the whole sheet to finish on
        self.symmetric_path = (symmetric_path and not half and (
            (self.developable and scene.buckle_azimuth == 0.0)
            or (symmetric_start and not fresh and scene.control == "displacement")))
        self.predictor = predictor
        self.pattern = None
        self.last = None          # (energy, minimiser result, template) of the last equilibrium

    @property
    def developable(self) -> bool:
        """Whether the path's first step starts on the developable one-lobe cone (from
        the flat sheet, under displacement control, with symmetry breaking on)."""
        return self.fresh and self.scene.control == "displacement" and self.seed > 0

    def energy(self, lam: float, final: bool, whole: bool = False) -> LatticeEnergy:
        """The energy at load fraction λ: on the mirror half sheet with ``half``, and
        on a symmetric path unless ``whole`` (its final step too with Newton, which
        :meth:`finish` certifies on the whole sheet; a first-order method's final
        step is solved on the whole sheet)."""
        sc = self.scene
        mirror = self.half or (self.symmetric_path and not whole and (not final or self.method == "newton"))
        load = {"tip_z": -lam * sc.d} if sc.control == "displacement" else {"force": lam * sc.F}
        energy = LatticeEnergy(self.sheet, sc, pattern=self.pattern, mirror=mirror, **load)
        self.pattern = energy.pattern
        return energy

    def criterion(self, crit: Criterion, final: bool, energy: LatticeEnergy) -> Criterion:
        """A symmetric path's final step on the half sheet needs only the force test
        there: :meth:`finish` certifies the whole sheet, its energy gap (the same as the
        half sheet's for a symmetric gradient) and its smallest eigenvalue, so a half
        sheet's certificate would be a factorisation spent twice."""
        if final and energy.mirror and not self.half:
            return replace(crit, require_minimum=False, gap_rtol=math.inf)
        return crit

    def finish(self, energy: LatticeEnergy, r, context, lam: float, crit: Criterion, max_time: float):
        """A symmetric path's final state, reached on the half sheet, is an equilibrium
        of the whole sheet too (its gradient is the mirror image of the half's): Newton
        on the whole sheet from there certifies it in one factorisation and Lanczos
        solve, or finds an asymmetric mode that lowers the energy and follows it."""
        if not energy.mirror or self.half:
            return energy, r, context
        whole = self.energy(lam, final=True, whole=True)
        obj, q0, ctx = self.objective(whole, energy.full(r.q, context[0]))
        more = {"max_iter": FINISH_MAX_ITER} if self.method == "newton" else {}
        r2 = minimize(obj, q0, self.method, crit, max_time=max_time, callback=self.on_iteration,
                      **self.minimiser_options(whole), **more)
        return whole, r2.after(r), ctx

    def predict(self, path: PathState, lam_new: float, energy: LatticeEnergy) -> np.ndarray:
        """The secant through the last two equilibria; on the first step from the flat
        sheet its isometric image on a one-lobe cone; else a cone-shaped push (seeded
        until a lobe forms)."""
        sc, X, lam = self.scene, path.X, path.lam
        X0 = self._tangent(lam, lam_new, energy) if self.predictor == "tangent" and lam > 0.0 else None
        X0 = path.secant(lam_new) if X0 is None else X0
        if X0 is None and lam == 0.0 and self.developable:
            X0 = developable_state(self.sheet, sc, lam_new * sc.eps)
        elif X0 is None:
            dz = (lam_new - lam) * (sc.d if sc.control == "displacement" else 0.005 * sc.R)
            X0 = _cone_predictor(X, sc, dz, lift=sc.xi if lam == 0.0 else 0.0)
            if not path.buckled and self.seed > 0:
                X0 = seed_state(X0, sc, self.seed)
        if energy.tip_z is not None:
            X0[energy.tip] = (0.0, 0.0, energy.tip_z)
        if np.any(pierced(X0, sc.R)):
            X0 = _cone_predictor(X, sc, (lam_new - lam) * (sc.d or 0.0), 0.0)
        return X0

    def linearise_start(self, path: PathState, step_lam: float) -> None:
        """Make the tangent predictor available from a restart: the Hessian at the
        stored equilibrium ``path.X`` (load fraction ``path.lam``), factored once, on the
        sheet of the first step (load fraction ``step_lam``).  A stored state where the
        Hessian is not positive definite keeps the secant."""
        from .linsolve import factor_spd
        e = self.energy(path.lam, final=step_lam >= 1.0 - 1e-12)
        q = e.reduce(path.X)
        F = factor_spd(e.hessian(q, path.X), 1e-12)
        if F is not None:
            self.last = (e, Linearisation(q, F), path.X)

    def _tangent(self, lam: float, lam_new: float, energy: LatticeEnergy) -> np.ndarray | None:
        """The Euler predictor from the last equilibrium (:func:`lattice.protocol.tangent_step`);
        the load is the held tip height or the tip force."""
        if self.last is None:
            return None
        e, r, template = self.last
        sc = self.scene

        def grad_at(l):
            moved = e.under_load(tip_z=-l * sc.d) if e.tip_z is not None else e.under_load(force=l * sc.F)
            return moved.fun_grad(r.q, template)[1]

        q0 = tangent_step(r, grad_at, lam, lam_new)
        if q0 is None:
            return None
        X0 = e.full(q0, template)
        if energy.tip_z is not None:
            X0[e.tip] = (0.0, 0.0, energy.tip_z)
        return X0

    def objective(self, energy: LatticeEnergy, X0: np.ndarray):
        R, blocked = self.scene.R, [0]

        def feasible(q):
            ok = not np.any(pierced(energy.full(q, X0), R))
            blocked[0] += not ok
            return ok

        obj = Objective(lambda q: energy.fun_grad(q, X0), lambda q: energy.hessian(q, X0),
                        feasible, max_step=0.5 * self.scene.a, walls=lambda q, d: energy.walls(q, X0, d))
        return obj, energy.reduce(X0), (X0, blocked)

    def assess(self, energy: LatticeEnergy, r, context, lam: float) -> Assessment:
        template, blocked = context
        Xn = energy.full(r.q, template)
        a = analyse(energy, Xn, r.held)
        # a minimiser that failed while its line searches were being stopped at the rim
        # is pushing the sheet through it: the rim cannot hold this load
        if not r.converged and blocked[0] > 0:
            a["pierced"] = True
        if r.converged and not a["pierced"]:
            self.last = (energy, r, template)
        return Assessment(Xn, a["tip_force"], a["energy"]["total"], a["contact"], a["pierced"],
                          gave_way=a["pierced"], half_sheet=energy.mirror, extra=a)

    def surface(self, energy: LatticeEnergy, a: Assessment) -> dict:
        return {"positions": a.state, "reference": self.sheet.ref, "triangles": self.sheet.triangles,
                "rim_force": a.extra["rim_force"], "fields": a.extra["fields"]}


def diagnostics(a: dict, n_fev: int, n_hev: int, n_factor: int) -> dict:
    """What only the lattice's result says: its evaluation counts and how far from the
    tip the lattice stops being a continuum sheet (:func:`analyse`)."""
    return {"n_fev": int(n_fev), "n_hev": int(n_hev), "n_factor": int(n_factor),
            "max_curvature_a": float(a["max_curvature_a"]),
            "curvature_warn_radius": float(a["curvature_warn_radius"])}


def check_solver_options(method: str, d_eps: float, d_eps_max: float, seed: float, max_time: float,
                         step_max_time: float, balance_rtol: float, eps_start: float = EPS_START) -> None:
    """Refuse, before any work, an option that would hang, run backwards or mean nothing."""
    from .minimize import METHODS
    if method not in METHODS:
        raise OptionError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    check_option("d_eps", d_eps)
    check_option("d_eps_max", d_eps_max)
    check_option("eps_start", eps_start)
    check_option("seed", seed, inclusive=True)
    check_option("max_time", max_time, allow_inf=True)
    check_option("step_max_time", step_max_time, allow_inf=True)
    check_option("balance_rtol", balance_rtol, allow_inf=True)     # inf: no force-balance test


def _bracket_force(scene: Scene, sheet: Sheet, method, step_crit, d_eps, d_eps_max, seed, max_time, half):
    """Under force control from the flat sheet: follow the load in displacement control
    until the tip force brackets F (the d-cone's F(ε) rises monotonically, so holding F
    from there lands on its branch); the last equilibrium, to start from."""
    t0 = time.perf_counter()
    eps, prev = 0.0, None
    while True:
        eps = min(eps + d_eps, 0.45)
        prev = solve(scene.replace(eps=eps), method, step_crit, start=prev, d_eps=d_eps,
                     d_eps_max=d_eps_max, seed=seed, step_crit=step_crit,
                     max_time=max_time - (time.perf_counter() - t0), sheet=sheet,
                     balance_rtol=math.inf, half=half)
        if not prev.converged or prev.tip_force >= scene.F or eps >= 0.45:
            return prev


def start_positions(start, scene: Scene) -> np.ndarray:
    """A stored equilibrium's positions as the start of ``scene``: where the rim has
    moved (R₀ → R), lowered by ε₀(R − R₀), ε₀ its slope.  A cone is scale-free: at the
    slope ε₀ the sheet meets a rim of radius R at the height −ε₀R of its tip, so the
    lowered state meets the new rim as the stored one met the old (its tip, held at
    −ε₀R₀, goes to −ε₀R); only the core, where the cone is rounded on the scale of h,
    and the lobe's azimuth are left to Newton.  Unlowered, the start had its tip moved
    alone by the whole change of depth: the quick report's R chains at ε = 0.10 and
    0.15 took 712 and 739 Newton iterations from it, 647 and 670 from the lowered one."""
    X = np.array(start.positions, float)
    R0 = float(start.scene.R) if getattr(start, "scene", None) is not None else scene.R
    eps0 = getattr(start, "eps", None)
    if R0 != scene.R and eps0 is not None and math.isfinite(eps0):
        X[:, 2] -= eps0 * (scene.R - R0)
    return X


def _start_path(start, sheet: Sheet, scene: Scene) -> PathState:
    """Where the path begins: the flat sheet, or ``start`` (an equilibrium of the same
    sheet, :func:`start_positions`) at its load fraction of this scene."""
    if start is None:
        return PathState(flat_state(sheet))
    if np.shape(start.positions) != (sheet.n_nodes, 3):
        raise OptionError(f"the start state has {len(start.positions)} nodes, but this scene's sheet "
                          f"(Rp = {scene.Rp:g}, a = {scene.a:g}) has {sheet.n_nodes}: it is a save of another sheet")
    lam = (start.eps / scene.eps if scene.control == "displacement" and scene.eps else
           (start.tip_force / scene.F if scene.F else 1.0))
    path = PathState(start_positions(start, scene), min(lam, 1.0), buckled=start.lobes >= 1)
    if 0.0 < path.lam < 1.0:
        # a restart knows one equilibrium: the secant through it and the flat sheet
        # (canonical, eps 0.10 -> 0.15: 164 Newton iterations against 273 from the
        # hinged-cone push)
        path.X_prev, path.lam_prev = flat_state(sheet), 0.0
    return path


@tagged("lattice")
def solve(scene: Scene, method: str = "newton", crit: Criterion = Criterion(),
          start: SolveResult | None = None, d_eps: float = 0.05, d_eps_max: float = 0.05,
          seed: float = 0.2, step_crit: Criterion = STEP_CRITERION, max_time: float = math.inf,
          step_max_time: float = math.inf, balance_rtol: float = 1e-6, progress=None,
          sheet: Sheet | None = None, on_iteration=None, half: bool = False,
          symmetric_path: bool = True, on_state=None, allow_large: bool = False,
          predictor: str = "tangent", eps_start: float = EPS_START) -> SolveResult:
    """Load the sheet quasi-statically to the scene's ε (or F) and certify the result.

    Options shared by every model (``crit``, ``step_crit``, ``d_eps``, ``d_eps_max``,
    ``seed``, ``max_time``, ``balance_rtol``, ``predictor``, ``progress``, ``on_state``,
    ``allow_large``, ``half``) mean what :mod:`lattice.protocol` says; the lattice's own:

    Parameters
    ----------
    method : {"newton", "lbfgs", "cg"}
        Minimiser for every continuation step.
    start : SolveResult, optional
        Continue from this equilibrium (same sheet and rim) instead of the flat sheet.
    step_max_time : float
        Wall-time cap (s) of one step.
    eps_start : float
        The ε of the first step from the flat sheet under displacement control, the
        developable cone at ε = min(ε, ``eps_start``) (:data:`EPS_START`); the later
        steps are ``d_eps``.
    on_iteration : callable, optional
        Passed to the minimiser: called with a dict (iteration, energy, largest force).
    symmetric_path : bool
        Solve the load steps of a mirror-symmetric loading (displacement control,
        buckle on +x, from the flat sheet, or continued from a ``start`` that is its own
        mirror image, :func:`mirror_symmetric`) on the half sheet, and then continue the
        final state on the whole sheet.  The seed and the predictors are symmetric and
        intermediate steps accept any equilibrium, so this is the path the whole sheet
        follows too (the same states to round-off on the canonical scene), at half the
        linear algebra; the final state is certified on the whole sheet (one
        factorisation where it is a minimum there), and where an asymmetric mode
        lowers the energy, Newton follows it on the whole sheet.
    """
    t0 = time.perf_counter()
    check_solver_options(method=method, d_eps=d_eps, d_eps_max=d_eps_max, seed=seed, max_time=max_time,
                         step_max_time=step_max_time, balance_rtol=balance_rtol, eps_start=eps_start)
    if sheet is None:
        check_size(lattice_nodes(scene.Rp, scene.a), f"the lattice of Rp = {scene.Rp:g}, a = {scene.a:g}", allow_large)
        sheet = hexagon_sheet(scene.Rp, scene.a)
    if scene.control == "force" and start is None:
        start = _bracket_force(scene, sheet, method, step_crit, d_eps, d_eps_max, seed,
                               max_time - (time.perf_counter() - t0), half)
    path = _start_path(start, sheet, scene)
    if predictor not in PREDICTORS:
        raise OptionError(f"predictor must be one of {', '.join(PREDICTORS)}, got {predictor!r}")
    lp = LatticePath(scene, sheet, method=method, seed=seed, fresh=start is None, half=half, predictor=predictor,
                     symmetric_path=symmetric_path,
                     symmetric_start=(start is not None and symmetric_path and not half
                                      and mirror_symmetric(path.X, sheet)))
    lp.set_steps(d_eps, d_eps_max)
    if lp.developable and scene.eps:
        lp.first_step = min(1.0, eps_start / scene.eps)
    lp.step_max_time, lp.on_iteration = step_max_time, on_iteration
    if predictor == "tangent" and start is not None and 0.0 < path.lam < 1.0:
        lp.linearise_start(path, min(1.0, path.lam + lp.dlam))
    end = follow_load(lp, path, crit, step_crit, max_time, progress, on_state, t0)
    r, energy, Xn, a, cp = end.r, end.energy, end.a.state, end.a.extra, end.a.contact
    totals, warnings = end.totals, end.warnings
    extra = []
    if a["max_curvature_a"] > CURVATURE_WARN:
        extra.append(f"max |C|·a = {a['max_curvature_a']:.3g} > {CURVATURE_WARN} out to r = "
                     f"{a['curvature_warn_radius']:.3g} a from the tip: the lattice is "
                     "not a continuum sheet in the core")
    converged, msg = end.verdict(a["balance"], balance_rtol, extra)
    eps_reached = -float(Xn[energy.tip, 2]) / scene.R
    criterion = crit.describe() + f", force balance <= {balance_rtol:g}"
    if half:
        criterion += " (mirror-symmetric states: the certificate covers symmetric perturbations)"
    return SolveResult(
        model="lattice", scene=scene, method=method, criterion=criterion, half=half,
        converged=converged, message=msg, positions=Xn, reference=sheet.ref.copy(),
        triangles=sheet.triangles, energy=a["energy"], tip_force=a["tip_force"],
        rim_force=a["rim_force"], max_force=a["max_force"], energy_gap=r.gap, hessian_pd=r.hessian_pd,
        min_eig=r.min_eig, balance=a["balance"], lobes=cp.lobes, buckle_azimuth=cp.buckle_azimuth,
        lifted_width=cp.lifted_width, pierced=end.a.pierced, iterations=totals["it"],
        time_s=time.perf_counter() - t0, steps=end.steps, history=r.history, fields=a["fields"],
        warnings=warnings, eps=eps_reached,
        diagnostics=diagnostics(a, totals["fev"], totals["hev"], totals["fac"]))
