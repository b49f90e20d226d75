"""Quasi-static loading of the FvK plate into the rim: continuation in ε, symmetry
breaking, Newton with a globalisation, and the certified result.

Protocol (the lattice's, :mod:`lattice.solve`): the flat sheet starts a rim width ξ
above the rim plane (the rim potential acts only for z > 0); the tip is lowered in
steps of ε, each step started from a predictor (a cone-shaped push on the first step,
then the secant through the last two equilibria) and minimised by shifted Newton with
an Armijo line search (:func:`lattice.minimize.newton`: the shift makes the step a
descent direction when the Hessian is indefinite, as it is while the cone buckles).
Until the contact pattern shows a lifted lobe, every predictor carries the lattice's
one-lobe seed (:func:`lattice.solve.seed_state`) at ``scene.buckle_azimuth``.  Steps
grow after quick convergence and are halved after a failure.

Fixed dofs: u(0) = 0 (the pusher sits on the axis), the tangential u₂ of the hexagon
vertex on +x (removes the rotation about z, a symmetry of the scene), and w(0) = −λd
under displacement control.  Under force control w(0) is free and loaded by λF.

Force control starts where displacement control does (``start="developable"``,
:meth:`PlatePath.follow`): the displacement-controlled path to ε₀ = ``eps_start`` from
the developable one-lobe cone; its equilibrium, whose tip reaction is F₀, is one under
the tip force F₀ too (the energies differ only in whether w(0) is held or loaded), and
the force goes on from λ₀ = F₀/F up to F (or down, where F₀ > F).  On the scene
Rp 10, R 6, J 0.003, mesh 1.0, at F = the tip force of ε = 0.1, it reaches that ε within
1.4·10⁻⁶ and one lobe in 22 Newton iterations; on the small preset (mesh 1.4, ε = 0.15)
within 6·10⁻¹² in 27.  From the flat sheet (``start="flat"``) the same solves ended on
two lobes (135 iterations) and three (54).

``half=True`` (the default whenever the buckle azimuth is 0 or π) solves the mirror
half y >= 0 (:mod:`dcone_fem.symmetry`): u₂ = 0 and
∂w/∂n = 0 on the mirror line, u₁(0) = 0; energies and forces are reported for the full
sheet and the result's surface is the half mesh plus its mirror image.  The half problem
has no lobe-rotation mode (the lobe stays on the mirror line), so its certificate says
"minimum among mirror-symmetric states".
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np

from lattice.minimize import Criterion, Objective
from lattice.protocol import (PREDICTORS, Assessment, LoadPath, PathEnd, PathState, follow_load, seed_state,
                              tangent_step)
from lattice.rim import contact_pattern, pierced
from lattice.resources import check_size, fem_vertices
from lattice.scene import OptionError, Scene, check_option
from lattice.logs import tagged

from .forms import PlateEnergy, RimLaw
from .material import Material, material_for_scene
from .mesh import hexagon_mesh, spec_for_scene
from .newton import UNBOUNDED, ConvexDiagonalShift
from lattice.result import SolveResult
from .space import PlateSpace, prolong
from .symmetry import Mirror, check_buckle_azimuth, mirror_fixed_dofs, on_mirror_line

log = logging.getLogger(__name__)

__all__ = ["solve", "fem_result", "DconeProblem", "MeshProblem", "FINAL_CRITERION", "STEP_CRITERION", "SLOPE_WARN",
           "DEFAULT_MESH_SIZE", "EPS_START"]

#: final state: largest gradient component (energy per dof unit) and Newton energy gap
FINAL_CRITERION = Criterion(tol=1e-8, gap_rtol=1e-10, require_minimum=True)
STEP_CRITERION = Criterion(tol=1e-6, gap_rtol=1e-7, require_minimum=False)
#: FvK is a small-slope theory: warn when max|∇w| exceeds this
SLOPE_WARN = 0.3
#: the ε of the plate's first step, the developable cone (the shell's is
#: :data:`dcone_fem.shell_solve.EPS_START`)
EPS_START = 0.05
#: the cheapest size of the mesh family (:func:`dcone_fem.mesh.spec_for_scene`) whose
#: canonical opening angle moves < 1° and tip force < 1 % against the next finer mesh
#: (refinement study 2.0, 1.4, 1.0, 0.7, 0.5: 97.85°, 97.60°, 97.17°, 96.48°, 96.85°;
#: F = 2.461, 2.391, 2.372, 2.372, 2.378 e-3)
DEFAULT_MESH_SIZE = 1.4


def held_load(pb, lam: float, load: Scene | None = None) -> tuple[dict, float]:
    """The held dofs and the tip force of the problem ``pb`` (its ``scene``,
    ``fixed_base``, ``tip_w``, ``copies``) at load fraction ``lam`` of the load of
    ``load`` (default ``pb.scene``; another load of the same sheet, such as the
    displacement-controlled start of a force-controlled path, :meth:`PlatePath.follow`):
    under displacement control the tip's w held at −λd and no force; under force control
    the force λF (the half sheet carries half of it)."""
    sc = pb.scene if load is None else load
    fixed = dict(pb.fixed_base)
    if sc.control == "displacement":
        fixed[pb.tip_w] = -lam * sc.d
        return fixed, 0.0
    return fixed, lam * sc.F / pb.copies


class MeshProblem:
    """What every FEM's d-cone problem has, whatever its discretisation: the scene, the
    mesh of its family (``mesh_size``, ``tip_size``, ``rim_size``: :func:`spec_for_scene`),
    the mirror half sheet (``half``, ``copies``: the full sheet is ``copies`` times the
    solved domain in energies and summed forces, ``mirror``: its reflection), the
    material, the rim law, the rim band of the quadrature and the pinned vertex on +x
    (its y held: the rotation about z).  A model's problem calls :meth:`_set_scene` first
    and builds its space on :attr:`mesh` with :meth:`rim_band`."""

    def _set_scene(self, scene: Scene, mesh_size: float, material: Material | None, mesh, half: bool,
                   tip_size: float | None, rim_size: float | None) -> None:
        self.scene, self.mesh_size, self.tip_size, self.rim_size = scene, mesh_size, tip_size, rim_size
        self.half = bool(half)
        if self.half:
            check_buckle_azimuth(scene)
        self.mesh = mesh if mesh is not None else hexagon_mesh(
            spec_for_scene(scene, mesh_size, tip_size, rim_size), half=self.half)
        self.material = material if material is not None else material_for_scene(scene)
        self.rim = RimLaw.from_scene(scene)
        p = self.mesh.p
        self.pin = int(np.argmin(np.hypot(p[:, 0] - scene.Rp, p[:, 1])))
        self.copies = 2.0 if self.half else 1.0
        self.mirror = Mirror(self.mesh.p, self.mesh.t) if self.half else None

    def rim_band(self) -> tuple[float, float]:
        """(ring radius, half width) of the rim-band quadrature: wherever the deformed
        sheet can come within ~3ξ of the ring."""
        sc = self.scene
        return sc.R, 3.0 * sc.xi + 2.0 * sc.a


class DconeProblem(MeshProblem):
    """The d-cone on one mesh as an FvK plate: space, material, rim, constraints, initial
    states."""

    def __init__(self, scene: Scene, mesh_size: float = DEFAULT_MESH_SIZE, element: str = "morley",
                 material: Material | None = None, mesh=None, half: bool = False,
                 tip_size: float | None = None, rim_size: float | None = None):
        self._set_scene(scene, mesh_size, material, mesh, half, tip_size, rim_size)
        self.space = sp_ = PlateSpace(self.mesh, element, rim_band=self.rim_band())
        tip = self.mesh.tip
        self.fixed_base = {int(sp_.off_u1 + sp_.vu[tip]): 0.0, int(sp_.off_u2 + sp_.vu[tip]): 0.0,
                           int(sp_.off_u2 + sp_.vu[self.pin]): 0.0}
        if self.half:
            self.fixed_base.update(mirror_fixed_dofs(sp_))
        self.tip_w = int(sp_.vw[tip])
        self._pattern = {}

    def energy(self, lam: float, load: Scene | None = None) -> PlateEnergy:
        """The energy at load fraction ``lam`` (tip held at −λd, or force λF) of the load
        of ``load`` (default the problem's scene; :func:`held_load`)."""
        fixed, force = held_load(self, lam, load)
        key = (self.scene if load is None else load).control
        e = PlateEnergy(self.space, self.material, rim=self.rim, fixed=fixed, tip_force=force,
                        pattern=self._pattern.get(key))
        self._pattern[key] = e.pattern
        return e

    def add_w(self, U: np.ndarray, f) -> np.ndarray:
        """U plus the deflection f(x, y) (Morley dofs by interpolation; ∇f by centred
        differences, exact enough for a predictor)."""
        h = 1e-6
        g = lambda x, y: ((f(x + h, y) - f(x - h, y)) / (2 * h),   # noqa: E731
                          (f(x, y + h) - f(x, y - h)) / (2 * h))
        U = U.copy()
        U[self.space.off_w:] += self.space.interpolate_w(f, g)
        return U

    def cone_push(self, U, dz, lift):
        """Lower the sheet inside the rim by ``dz``·(1 − ρ/R) and raise it by ``lift``·min(ρ/R, 1)."""
        R = self.scene.R
        def f(x, y):
            r = np.hypot(x, y)
            return -dz * np.clip(1 - r / R, 0, None) + lift * np.clip(r / R, 0, 1)
        return self.add_w(U, f)

    def seed(self, U, amplitude):
        """The lattice's one-lobe lift at the buckle azimuth (:func:`lattice.solve.seed_state`)."""
        sc = self.scene

        def f(x, y):
            X = np.column_stack([np.ravel(x), np.ravel(y), np.zeros(np.size(x))])
            return (seed_state(X, sc, amplitude)[:, 2]).reshape(np.shape(x))
        return self.add_w(U, f)

    def developable_cone(self, eps: float, lift: float, half_width: float = 1.2) -> np.ndarray:
        """A length-preserving one-lobe cone at deflection ``eps``, lifted by ``lift``.

        w = −εR + r ψ(θ) + lift, ψ = ε + A cos²(πΔθ/2φ) on the lifted arc |Δθ| < φ
        (Δθ from the buckle azimuth) and ε elsewhere, with A fixed by small-slope
        inextensibility ∫(ψ'² − ψ²) dθ = 0; u is the in-plane field that makes the FvK
        strain vanish: u_r = −½ r ψ², u_θ = r χ(θ), χ' = ½(ψ² − ψ'²).  The literature
        (PHYSICS.md §2) saw a non-developable start end in a three-lobe state and a
        developable one-lobe start reach the single-lobe d-cone."""
        sc, sp_ = self.scene, self.space
        phi = half_width
        ig, igg, igp = phi, 0.75 * phi, math.pi ** 2 / (4 * phi)      # ∫g, ∫g², ∫g'²
        c = igp - igg
        A = (2 * eps * ig + math.sqrt(4 * eps ** 2 * ig ** 2 + 8 * math.pi * eps ** 2 * c)) / (2 * c)
        th = np.linspace(-math.pi, math.pi, 4097)
        inside = np.abs(th) < phi
        g = np.where(inside, np.cos(math.pi * th / (2 * phi)) ** 2, 0.0)
        gp = np.where(inside, -(math.pi / (2 * phi)) * np.sin(math.pi * th / phi), 0.0)
        psi, psip = eps + A * g, A * gp
        chi = np.concatenate([[0.0], np.cumsum(0.5 * ((psi ** 2 - psip ** 2)[1:] + (psi ** 2 - psip ** 2)[:-1])
                                               * np.diff(th) * 0.5)])
        chi -= np.interp(0.0, th, chi)

        def local(x, y):
            r = np.hypot(x, y)
            t = np.arctan2(y, x)
            dt = np.arctan2(np.sin(t - sc.buckle_azimuth), np.cos(t - sc.buckle_azimuth))
            return r, t, dt

        def w(x, y):
            r, _, dt = local(x, y)
            return -eps * sc.R + r * np.interp(dt, th, psi) + lift

        def uxy(x, y):
            r, t, dt = local(x, y)
            ur = -0.5 * r * np.interp(dt, th, psi) ** 2
            ut = r * np.interp(dt, th, chi)
            return ur * np.cos(t) - ut * np.sin(t), ur * np.sin(t) + ut * np.cos(t)

        U = np.zeros(sp_.n)
        U[:sp_.nu_] = sp_.interpolate_u(lambda x, y: uxy(x, y)[0])
        U[sp_.nu_:2 * sp_.nu_] = sp_.interpolate_u(lambda x, y: uxy(x, y)[1])
        # the pin removes rotation: rotate the guess so that the pinned dof is zero
        U = self.add_w(U, w)
        return U

    def scale_cone(self, U, depth_old: float, depth_new: float, height: float) -> np.ndarray:
        """A predictor for a deeper d-cone: the state scaled about the rim contact height
        ``height`` so that the tip goes from −``depth_old`` to −``depth_new`` (w − h ↦
        s (w − h), s = (depth_new + h)/(depth_old + h)) and u by s² (a cone's in-plane
        displacement goes with the square of its slopes, u_r = −½ r ψ²)."""
        s = (depth_new + height) / (depth_old + height)
        sp_ = self.space
        out = U * (s * s)
        out[sp_.off_w:] = height + s * (U[sp_.off_w:] - height)
        # the Morley edge dofs are slopes: no offset
        out[sp_.fw] = s * U[sp_.fw]
        return out

    def vertices(self, U):
        return self.space.vertex_positions(U)

    def full_vertices(self, U):
        """Deformed vertices of the full sheet (the half's plus their mirror images)."""
        X = self.vertices(U)
        return self.mirror.points(X) if self.half else X

    def max_slope(self, U) -> float:
        Q = self.space.quantities(U)
        return float(np.sqrt(Q[..., 7] ** 2 + Q[..., 8] ** 2).max())


def _whole_sheet(pb, energy, U, held=None) -> dict:
    """The surface of the whole sheet at dofs ``U`` (the half's mirror image added); the
    rim's force includes its step's reaction on the dofs ``held`` there
    (:meth:`dcone_fem.forms.HeldDofsEnergy.wall_reactions`)."""
    X = pb.full_vertices(U)
    rim_f = energy.rim_forces(U)
    rim_f[:, 2] += energy.wall_reactions(U, held)
    fields = energy.fields(U)
    ref = np.column_stack([pb.mesh.p, np.zeros(len(pb.mesh.p))])
    tri = pb.mesh.t.copy()
    if pb.half:
        rim_f = pb.mirror.vertex_forces(rim_f)
        fields = pb.mirror.triangle_fields(fields)
        ref = pb.mirror.points(ref)
        tri = pb.mirror.triangles
    return {"positions": X, "reference": ref, "triangles": tri, "rim_force": rim_f, "fields": fields}


def _transferred(initial: SolveResult, pb: DconeProblem) -> np.ndarray:
    """The unknowns of ``initial`` (an FEM equilibrium of the same scene on another
    mesh) on ``pb``'s mesh: a half state extends to the full sheet by reflection; a full
    state restricts to the half (its asymmetric part is dropped by the mirror conditions)."""
    if initial.model != "fem" or initial.state is None or initial.scene != pb.scene:
        raise OptionError("initial must be an FEM result of the same scene, with its dofs (state)")
    d = initial.diagnostics
    src = DconeProblem(pb.scene, d["mesh_size"], d["element"], pb.material, half=initial.half,
                       tip_size=d.get("tip_size"), rim_size=d.get("rim_size"))
    return prolong(initial.state, src.space, pb.space, mirror=initial.half and not pb.half)


class PlatePath(LoadPath):
    """The plate's loading path (:mod:`lattice.protocol`): its energy per load step, its
    predictors (a developable cone or the transferred ``U_init`` first, then the cone
    rescaled or the secant; a cone-shaped push with the one-lobe seed from the flat
    sheet), Newton with the convexified shift, and its assessment of a step; under
    force control, the developable start through displacement control (:meth:`follow`).

    ``scene``: the load the path applies to the problem's sheet (default the problem's
    own scene); another load of the same sheet (every field but ε and F equal) is the
    displacement-controlled start of a force-controlled path."""

    grow_below = 8
    #: Newton's step cap (``Objective.max_step``) in lattice spacings a: no coordinate
    #: moves further in one step
    step_cap = 0.5

    def __init__(self, pb: DconeProblem, seed: float, developable: bool, U_init=None,
                 predictor: str = "tangent", scene: Scene | None = None):
        if scene is not None and scene.replace(F=1.0) != pb.scene.replace(F=1.0):
            raise ValueError("a load path's scene must be the problem's sheet (only ε or F may differ)")
        self.pb, self.scene, self.seed = pb, pb.scene if scene is None else scene, seed
        self.developable, self.U_init, self.predictor = developable, U_init, predictor
        self.last = None          # (energy, minimiser result) of the last equilibrium
        self.eps_steps = None     # (d_eps, d_eps_max) of set_steps, for a displacement start

    @classmethod
    def run(cls, pb, scene: Scene, seed: float, start: str, U_init, predictor: str, d_eps: float,
            d_eps_max: float, eps_start: float, crit: Criterion, step_crit: Criterion, max_time: float,
            progress, on_state, t0: float):
        """This class's path on the problem ``pb`` (the plate's, or a subclass's: the
        shell's), built and followed as every FEM solve does (:meth:`follow`): from the
        developable cone (``start="developable"``, its first step at ε = min(ε,
        ``eps_start``) under displacement control), from the transferred dofs ``U_init`` at
        the full load (a mesh-refinement restart), or from the flat sheet; returns (the
        path, its :class:`lattice.protocol.PathEnd`)."""
        target = scene.eps if scene.control == "displacement" else scene.F
        developable = start == "developable" and bool(target)
        lp = cls(pb, seed, developable=developable and U_init is None, U_init=U_init, predictor=predictor)
        lp.set_steps(d_eps, d_eps_max)
        path = PathState(np.zeros(pb.space.n), buckled=developable or U_init is not None)
        if U_init is not None:
            lp.dlam = 1.0
        elif developable and scene.control == "displacement":
            lp.dlam = min(1.0, eps_start / target)
        return lp, lp.follow(path, crit, step_crit, max_time, progress, on_state, t0, eps_start)

    def set_steps(self, d_eps: float, d_eps_max: float) -> None:
        """The protocol's steps (:meth:`lattice.protocol.LoadPath.set_steps`); ``d_eps`` and
        ``d_eps_max`` are also kept for the displacement-controlled start of a
        force-controlled path (:meth:`follow`)."""
        super().set_steps(d_eps, d_eps_max)
        self.eps_steps = (d_eps, d_eps_max)

    def energy(self, lam: float, final: bool):
        return self.pb.energy(lam, self.scene)

    def follow(self, path: PathState, crit: Criterion, step_crit: Criterion, max_time: float = math.inf,
               progress=None, on_state=None, t0: float | None = None, eps_start: float = EPS_START) -> PathEnd:
        """Follow the load from ``path`` (:func:`lattice.protocol.follow_load`, its
        arguments).  Under force control with the developable start (``developable``),
        the path begins as displacement control does at ε₀ = ``eps_start``: the same
        sheet's displacement-controlled path to ε₀ (the developable one-lobe cone at ε₀;
        where that step fails, the shorter steps of ``d_eps``/``d_eps_max``), solved to
        ``step_crit``.  Its end, an equilibrium with the tip held, whose reaction is the
        tip force F₀, is also an equilibrium with the tip loaded by F₀ (the two energies
        differ only in whether the tip's w is held or loaded), so it starts the
        force-controlled path at λ₀ = F₀/F, from which the force rises to F or, where
        F₀ > F, falls to it (:func:`lattice.protocol.toward_full`).  The start's records
        carry their ε and, as load fraction, their tip force over F; the counts and
        warnings are those of both parts.  A start that does not reach ε₀ ends the path
        there (its load fraction F_tip/F, so the verdict says where it stopped)."""
        sc = self.scene
        if not (self.developable and sc.control == "force"):
            return follow_load(self, path, crit, step_crit, max_time, progress, on_state, t0)
        t0 = time.perf_counter() if t0 is None else t0
        first = type(self)(self.pb, self.seed, developable=True, predictor=self.predictor,
                           scene=sc.replace(eps=eps_start))
        first.step_max_time, first.on_iteration = self.step_max_time, self.on_iteration
        if self.eps_steps is not None:
            first.set_steps(*self.eps_steps)
        first.dlam = 1.0

        def relabel(rec):
            rec["load_fraction"] = rec["tip_force"] / sc.F
            return rec
        e1 = follow_load(first, path, step_crit, step_crit, max_time,
                         None if progress is None else (lambda rec: progress(relabel(rec))),
                         None if on_state is None else (lambda rec, sheet: on_state(relabel(rec), sheet)), t0)
        for rec in e1.steps:
            relabel(rec)
        lam0 = e1.a.tip_force / sc.F
        if not (e1.complete and e1.r.converged and not e1.a.pierced):
            return PathEnd(e1.r, e1.energy, e1.a, lam0, e1.steps, e1.totals, e1.warnings)
        # the flat sheet as the equilibrium before it: predict() rescales the cone
        e2 = follow_load(self, PathState(e1.a.state, lam0, np.zeros_like(e1.a.state), 0.0, buckled=True),
                         crit, step_crit, max_time, progress, on_state, t0)
        return PathEnd(e2.r, e2.energy, e2.a, e2.lam, e1.steps + e2.steps,
                       {k: e1.totals[k] + e2.totals[k] for k in e2.totals}, e1.warnings + e2.warnings)

    def predict(self, path: PathState, lam_new: float, energy) -> np.ndarray:
        pb, sc, U, lam = self.pb, self.scene, path.X, path.lam
        q0 = None
        if self.predictor == "tangent" and lam > 0.0 and self.last is not None:
            e, r = self.last
            q0 = tangent_step(r, lambda l: pb.energy(l, sc).fun_grad(r.q)[1], lam, lam_new)
        if q0 is not None:
            U0 = self.last[0].full(q0)
        elif self.developable and path.lam_prev == 0.0 and lam > 0.0:
            # the last equilibrium came straight from the developable start: a secant
            # through the flat sheet would double its u (which goes as ε², not ε); its
            # depth scaled with the load (under force control: as if ε ∝ F)
            depth = -U[pb.tip_w]
            U0 = pb.scale_cone(U, depth, depth * lam_new / lam, sc.xi)
        elif path.secant(lam_new) is not None:
            U0 = path.secant(lam_new)
        elif self.U_init is not None and lam == 0.0:
            U0 = self.U_init.copy()
        elif self.developable and lam == 0.0:
            U0 = pb.developable_cone(lam_new * sc.eps, sc.xi)
        else:
            dz = (lam_new - lam) * (sc.d if sc.control == "displacement" else 0.005 * sc.R)
            U0 = pb.cone_push(U, dz, lift=sc.xi if lam == 0.0 else 0.0)
        if not path.buckled and self.seed > 0:
            U0 = pb.seed(U0, self.seed)
        U0[energy.fixed_idx] = energy.fixed_val
        if np.any(pierced(pb.vertices(U0), sc.R)):
            U0 = pb.cone_push(U, (lam_new - lam) * (sc.d or 0.0), 0.0)
            U0[energy.fixed_idx] = energy.fixed_val
        return U0

    def objective(self, energy, U0: np.ndarray):
        pb, R = self.pb, self.scene.R

        def feasible(q):
            return not np.any(pierced(pb.vertices(energy.full(q)), R))

        return (Objective(energy.fun_grad, energy.hessian, feasible, max_step=self.step_cap * self.scene.a,
                          walls=energy.walls), energy.reduce(U0), None)

    def minimiser_options(self, energy) -> dict:
        return {"shift": ConvexDiagonalShift(lambda q: energy.hessian(q, True)), "max_iter": 400}

    def assess(self, energy, r, context, lam: float) -> Assessment:
        pb, sc = self.pb, self.scene
        Un = energy.full(r.q)
        X = pb.full_vertices(Un)
        # no Hessian shift gives a descent the rim resists: the energy is unbounded below,
        # the sheet slides through the rim (the lattice reports the same)
        gave_way = not r.converged and r.message.startswith(UNBOUNDED)
        is_pierced = gave_way or bool(np.any(pierced(X, sc.R)))
        F_tip = (-pb.copies * energy.reaction(Un, pb.tip_w) if sc.control == "displacement"
                 else lam * sc.F)
        if r.converged and not is_pierced:
            self.last = (energy, r)
        return Assessment(Un, F_tip, pb.copies * r.energy, contact_pattern(X, sc.R, sc.a), is_pierced,
                          gave_way=gave_way, half_sheet=pb.half,
                          reason="the energy is unbounded below there; the rim potential cannot hold this load",
                          extra={"held": r.held})

    def surface(self, energy, a: Assessment) -> dict:
        return _whole_sheet(self.pb, energy, a.state, a.extra.get("held"))


def _check_options(seed, max_time, tip_size, rim_size, start, predictor, **positive) -> None:
    """Refuse, before any work, an option that would hang, run backwards or mean nothing."""
    for name, v in positive.items():
        check_option(name, v)
    check_option("seed", seed, inclusive=True)
    check_option("max_time", max_time, allow_inf=True)
    for name, v in (("tip_size", tip_size), ("rim_size", rim_size)):
        if v is not None:
            check_option(name, v)
    if start not in ("developable", "flat"):
        raise OptionError(f"start must be 'developable' or 'flat', got {start!r}")
    if predictor not in PREDICTORS:
        raise OptionError(f"predictor must be one of {', '.join(PREDICTORS)}, got {predictor!r}")


@tagged("fem")
def solve(scene: Scene, mesh_size: float = DEFAULT_MESH_SIZE, element: str = "morley",
          crit: Criterion = FINAL_CRITERION, step_crit: Criterion = STEP_CRITERION,
          d_eps: float = 0.01, d_eps_max: float = 0.04, seed: float = 0.2,
          max_time: float = math.inf, balance_rtol: float = 1e-5, progress=None,
          problem: DconeProblem | None = None, material: Material | None = None,
          start: str = "developable", eps_start: float = EPS_START,
          initial: SolveResult | None = None, half: bool | None = None,
          tip_size: float | None = None, rim_size: float | None = None, on_state=None,
          allow_large: bool = False, predictor: str = "tangent") -> SolveResult:
    """Load the plate to the scene's ε (or F) and certify the result.

    Options shared by every model (``crit``, ``step_crit``, ``d_eps``, ``d_eps_max``,
    ``seed`` — here of the ``"flat"`` start —, ``max_time``, ``balance_rtol``,
    ``predictor``, ``progress``, ``on_state``, ``allow_large``) mean what
    :mod:`lattice.protocol` says; the plate's own:

    Parameters
    ----------
    mesh_size : float
        Size s of the mesh family :func:`dcone_fem.mesh.spec_for_scene` (s on the rim
        band, s/4 at the tip, bulk growing at slope 0.1·s up to 3·s; lattice units).
    tip_size : float, optional
        Element size at the tip (default s/4): a finer core for thin sheets.
    rim_size : float, optional
        Element size on the rim band (default s): the rim's boundary layer on thin sheets.
    element : str
        Discretisation (:data:`dcone_fem.space.ELEMENTS`): ``"morley"`` (Morley w, P2 u,
        membrane energy on the 3-point rule, free of membrane locking) or
        ``"morley-full"`` (the same on the exact 6-point rule, which locks: tip force
        and stretching converge slowly from above).
    start : {"developable", "flat"}
        ``"developable"``: the first step is a length-preserving one-lobe cone at
        ε = min(ε, ``eps_start``) lifted by ξ (:meth:`DconeProblem.developable_cone`),
        then continuation; under force control the cone at ε₀ = ``eps_start``, its
        equilibrium's tip force F₀ then raised (or lowered) to F (module docstring,
        :meth:`PlatePath.follow`).  ``"flat"``: the lattice's protocol, the flat sheet
        lifted by ξ with the one-lobe seed until a lobe forms (on the canonical scene it
        ended in a three-lobe state; under force control on the small preset too).
    initial : SolveResult, optional
        An equilibrium of the same scene on another mesh: its dofs are transferred
        (:func:`dcone_fem.space.prolong`) and Newton starts from them at the full load
        (a mesh-refinement restart; no continuation).  A half-sheet result may start a
        full-sheet solve (its mirror extension), e.g. to test the symmetric state against
        the lobe-rotation mode that the half sheet excludes.
    half : bool or None
        Solve the mirror half y >= 0 (module docstring); needs ``buckle_azimuth`` 0 or π.
        The result describes the full sheet and has ``half=True``.  None (default): the
        half sheet whenever the buckle azimuth lies on the mirror line (then, with a
        ``problem``, that problem's choice).
    """
    t0 = time.perf_counter()
    _check_options(mesh_size=mesh_size, d_eps=d_eps, d_eps_max=d_eps_max, balance_rtol=balance_rtol,
                   eps_start=eps_start, seed=seed, max_time=max_time, tip_size=tip_size,
                   rim_size=rim_size, start=start, predictor=predictor)
    if problem is None:
        check_size(fem_vertices(scene, min(mesh_size, rim_size or mesh_size)),
                   f"the FEM mesh of Rp = {scene.Rp:g}, mesh size {mesh_size:g}", allow_large)
    if half is None:
        half = problem.half if problem is not None else on_mirror_line(scene)
    if problem is not None and problem.half != bool(half):
        raise OptionError(f"problem.half = {problem.half} but half = {half}")
    pb = problem if problem is not None else DconeProblem(scene, mesh_size, element, material,
                                                          half=half, tip_size=tip_size,
                                                          rim_size=rim_size)
    U_init = None if initial is None else _transferred(initial, pb)
    lp, end = PlatePath.run(pb, scene, seed, start, U_init, predictor, d_eps, d_eps_max, eps_start, crit,
                            step_crit, max_time, progress, on_state, t0)
    slope = pb.max_slope(end.a.state)
    extra = []
    if slope > SLOPE_WARN:
        extra.append(f"max |grad w| = {slope:.3g} > {SLOPE_WARN}: FvK (small-slope) is outside "
                     "its range; expect it to depart from the lattice")
    return fem_result("fem", pb, end, lp.surface(end.energy, end.a), t0,
                      crit.describe() + f", force balance <= {balance_rtol:g}", balance_rtol, "fvk",
                      {"theory": "fvk", "element": element, "mesh_size": float(pb.mesh_size),
                       "n_dofs": int(end.energy.n_free), **_mesh_sizes(pb), "max_slope": float(slope),
                       "material": pb.material.to_dict(), "mesh": pb.mesh.quality()}, extra)


def _mesh_sizes(pb) -> dict:
    """The tip and rim element sizes a problem was meshed with (None: the family's)."""
    return {"tip_size": None if pb.tip_size is None else float(pb.tip_size),
            "rim_size": None if pb.rim_size is None else float(pb.rim_size)}


def fem_result(model: str, pb, end, whole: dict, t0: float, criterion: str, balance_rtol: float,
               kinematics: str, diagnostics: dict, extra_warnings=()) -> SolveResult:
    """The certified result of an FEM's loading path (:class:`lattice.protocol.PathEnd`
    ``end`` on the problem ``pb``, its whole sheet ``whole``): the tip force against the
    total rim force (``balance``), the verdict, the energies of the whole sheet, the
    deflection reached, and the model's ``diagnostics``."""
    r, energy, Un, cp, F_tip = end.r, end.energy, end.a.state, end.a.contact, end.a.tip_force
    X, ref, tri, rim_f, fields = (whole[k] for k in ("positions", "reference", "triangles", "rim_force", "fields"))
    F_rim = float(rim_f[:, 2].sum())
    balance = abs(F_tip - F_rim) / abs(F_tip) if F_tip else abs(F_rim)
    converged, msg = end.verdict(balance, balance_rtol, list(extra_warnings))
    return SolveResult(
        model=model, scene=pb.scene, converged=converged, message=msg, positions=X, reference=ref,
        triangles=tri, tip_force=float(F_tip), rim_force=rim_f,
        energy={k: pb.copies * v for k, v in energy.terms_full(Un).items()}, lobes=cp.lobes,
        buckle_azimuth=cp.buckle_azimuth, lifted_width=cp.lifted_width, pierced=end.a.pierced,
        iterations=end.totals["it"], time_s=time.perf_counter() - t0, criterion=criterion,
        max_force=r.max_force, energy_gap=r.gap, min_eig=r.min_eig, hessian_pd=r.hessian_pd,
        balance=balance, eps=-float(X[pb.mesh.tip, 2]) / pb.scene.R, steps=end.steps, fields=fields,
        warnings=end.warnings, state=Un, half=pb.half, kinematics=kinematics, diagnostics=diagnostics)
