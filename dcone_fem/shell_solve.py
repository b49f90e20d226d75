r"""The geometrically exact Koiter shell (:mod:`dcone_fem.shell`) as a solver model: the
d-cone loaded into the rim through the project's protocol (:mod:`lattice.protocol`),
with the FvK plate's scene, rim law, tip, half/whole-sheet rule, continuation,
certificate and result type (:func:`solve` returns a
:class:`lattice.result.SolveResult` with ``model="shell"``).

What is the plate's, reused
---------------------------
* **Rim.**  :class:`dcone_fem.forms.RimLaw` (the lattice's law per area A₀) acts on the
  deformed position φ = X + u exactly as it acts on the plate's (X + u, w): E_r =
  ∫ U_rim(φ)/A₀ dA, integrated on the rim band (elements within 3ξ + 2a of the ring,
  or straddling it) with a degree-12 rule and elsewhere with the standard rule
  (:class:`dcone_fem.shell.ShellSpace` ``rim_band``); its Hessian's concave part is
  clipped in the convexified Newton matrix; the rim forces are −∂U_rim/∂φ/A₀ lumped
  with P1 hat functions (:meth:`ShellEnergy.rim_forces` to the vertices,
  :meth:`SurfaceSampler.rim_forces` to the result's surface points), so they sum to the
  total rim force.
* **Tip and pin.**  Under displacement control the tip vertex's position is held,
  φ(0) = (0, 0, −λd) (its u₁, u₂, w value dofs); under force control w(0) is free and
  loaded by λF (the half sheet by λF/2).  u₂ at the hexagon vertex on +x is pinned
  (the rotation about z).  The tip vertex also carries ∇φ and ∇∇φ (Argyris vertex
  dofs): they are **free** by default (``tip_dofs="free"``; the pusher holds a point,
  not a tangent plane, as the lattice's tip node and the plate's Morley vertex).
  ``tip_dofs="held"`` holds them at the flat sheet's values (∇φ = I, ∇∇φ = 0: a locally
  flat, unstretched tip).  A point value of an H² function is a continuous functional,
  a point gradient is not, so the held variant is a constraint the continuum does not
  have, which fades with the tip element size.  Measured on the small preset (mirror
  half): the free tip force is mesh-converged, 1.27005, 1.26997, 1.26993, 1.26991 e-2 at
  mesh 2.0, 1.4, 1.0, 0.7 (1·10⁻⁵ from 2.0 to 0.7); holding the tip raises it by
  +0.50 % (mesh 2.0) and +0.28 % (1.4) and the energy by +0.50 % and +0.29 %, with the
  opening angle unchanged (0.05°) — far beyond the mesh error, so the free tip is the
  discretisation of the continuum problem and the held one is not.
* **Half sheet.**  ``half=True`` (the default whenever the buckle azimuth is 0 or π,
  as for the plate) solves y >= 0 with :func:`dcone_fem.shell.mirror_fixed_dofs`
  (u₁, w even, u₂ odd on the mirror line), energies and summed forces doubled, the
  whole sheet's surface, rim forces and fields by reflection
  (:class:`dcone_fem.symmetry.Mirror`, as the plate's :func:`dcone_fem.solve._whole_sheet`).
  :func:`mirror_state` extends a half state to the whole sheet's Argyris dofs exactly
  (the tests check it is an equilibrium there with the reported numbers).
* **Continuation** (:class:`ShellPath`, the protocol's hooks): the first step from the
  flat sheet is the lattice's exact isometric one-lobe cone
  (:func:`lattice.solve.developable_state`) at ε = min(ε, ``eps_start``) (default
  :data:`EPS_START` = 0.25: the shell's equilibrium stays near that isometry, and one
  Newton solve from it reaches the continuation's state), put into the
  Argyris space (:meth:`ShellProblem.developable_cone`); then the Euler-tangent
  predictor (:func:`lattice.protocol.tangent_step`) from the last certificate's factor,
  the plate's rescaled cone or the secant where there is none; Newton is the shared
  one with the plate's shift policy (:class:`dcone_fem.newton.ConvexDiagonalShift`)
  handed the shell's convexified Hessian.  Force control starts as the plate's
  (:meth:`dcone_fem.solve.PlatePath.follow`): the displacement-controlled path to
  ε₀ = ``eps_start`` (default :data:`FORCE_EPS_START` = 0.10) from that cone, then the
  tip force from its reaction F₀ up (or down) to F.  Measured at F = the tip force of ε, from ε₀ = 0.05: on the scene Rp 10, R 6, J 0.003,
  mesh 1.0 (ε = 0.1) one lobe in 20 Newton iterations, that ε within 2·10⁻¹⁴; on the
  small preset, mesh 2.0 (ε = 0.15, F = 0.0127) one lobe in 25, within 4·10⁻⁹.  From the
  flat sheet the same solves ended on two lobes (144 and 141 iterations).
  ``start="flat"`` starts from the flat sheet lifted by ξ with a cone-shaped push and
  the lattice's one-lobe seed, as the plate.
* **Certificate and warnings**: :meth:`lattice.protocol.PathEnd.verdict` (criterion,
  force balance, rim held, full load; lobes ≠ 1, pierced).
* **Mesh-refinement restart** (``solve(initial=...)``; ``python -m dcone_fem --theory
  shell --from DIR``, a ``shell.*`` save): as the plate's, an equilibrium of the same
  scene on another mesh is moved to this one and Newton starts from it at the full load,
  without continuation.  :func:`dcone_fem.shell_transfer.transfer` evaluates the
  source's Argyris fields exactly — values, first and second derivatives at the
  destination's vertices, normal derivatives at its edge midpoints — so every quintic
  transfers exactly; the source mesh is rebuilt from the result's ``mesh_size``,
  ``tip_size``, ``rim_size`` and ``half`` (all in every shell save), a half-sheet
  result extends to a whole-sheet solve by its mirror image (u₁, w even, u₂ odd).  An
  FvK plate's result, one of another scene, or one whose dofs are not of the mesh it
  names is refused.  Measured on the scene Rp 10, R 6, J 0.003, ε 0.1 (mirror half):
  from mesh 1.0 (15 iterations, F = 2.39671·10⁻²) to 0.7, 3 Newton iterations (2.5–4.6 s)
  against 16 for the solve from the developable start (10–13 s; load ≈ 5), the same tip force
  2.39649·10⁻² to 1·10⁻¹³.  Restarted on the whole sheet (mesh 1.0, the half mesh and
  its image, where the mirrored state is an equilibrium to 2·10⁻¹³) the symmetric
  state is not a minimum: Newton leaves it (123 iterations) for a lobe at azimuth
  0.51 ≈ π/6, between two hexagon corners, with F = 2.3789·10⁻².

Unknowns.  Newton works on the Argyris dofs scaled to lengths (a derivative dof of
order k times h^k, :meth:`dcone_fem.shell.ShellSpace.dof_scales`): the step cap 0.5 a
and the force tolerance then mean the same for every dof (unscaled, the second
derivatives near the tip, ~1/r, made the cap cut the first Newton steps to 8 %: 40
iterations instead of 34 on the scene Rp 12, R 8, ε 0.05, mesh 1.0; scaled the other
way, 200).

Result.  The surface is :class:`SurfaceSampler`'s: each element split into n²
sub-triangles (n = ``surface_refine``, default ⌈mesh size⌉), φ evaluated exactly, so
that the measurements read a surface sampled about once per lattice spacing whatever
the element size (on the canonical scene at mesh 2.0 the vertices alone leave ring bins
empty and the contact pattern counts 2 lobes; sampled, 1).  ``fields`` are the names of
:data:`lattice.files.CELL_FIELDS` (all of them: the stress is the second
Piola–Kirchhoff resultant in the reference frame, the curvatures −tr b and det b in the
reference metric), sub-triangle averages; ``diagnostics`` as the FEM's (element
``"argyris"``, mesh size, free dofs, largest slope |∇w|, mesh quality, material) plus
``theory = "shell"``, ``tip_dofs``, ``surface_refine``, the largest tilt of the normal
(deg) and the evaluation counts.

Mesh size and cost (canonical scene, mirror half; wall time of ``python -m dcone_fem``
on the 2-core machine with other jobs running, load ≈ 5.5).  Tip force 2.26161, 2.26157,
2.26155 e-3 at mesh 2.0, 1.4, 1.0 (3·10⁻⁵ apart), rim-force opening angle 100.96°,
100.85°, 100.92°: the default is 2.0 (:data:`DEFAULT_MESH_SIZE`), 22 014 dofs, 38 Newton
iterations (21 of them in the first step, from the developable cone, as for the plate),
24–26 s, 0.48 GB peak (31 s and 0.62 GB at the same load before the energy, gradient,
Hessian assembly, pattern and tables were compiled, :mod:`dcone_fem.shell`); at 1.4:
41 545 dofs, 55 s, 0.67 GB.  The FvK plate at 2.0 in the same session: 5.2–6.8 s (the
shell costs 3.8–4.7× that); at its default 1.4, 9.3 s (load ≈ 2.2; F 3 % from its own
2.0 value).  Of the shell's solve the 41 sparse Cholesky factorisations take 55–60 %
(0.33–0.4 s each, :mod:`lattice.linsolve`), the Hessians 28 % (0.13–0.16 s each), the
51 energy and gradient evaluations 5 %, the setup (space, pattern, sampler) 0.3 s.
"""

from __future__ import annotations

import logging
import math
import time
from types import SimpleNamespace

import numpy as np

from lattice.logs import tagged
from lattice.minimize import Criterion
from lattice.protocol import Assessment, seed_state
from lattice.resources import check_size, fem_vertices
from lattice.result import SolveResult
from lattice.rim import rim_energy, rim_gradient
from lattice.scene import OptionError, Scene

from .material import Material
from .shell import NLOC, VERTEX_DOFS, ShellEnergy, ShellSpace, mirror_fixed_dofs
from .solve import (FINAL_CRITERION, STEP_CRITERION, MeshProblem, PlatePath, _check_options, _mesh_sizes,
                    fem_result, held_load)
from .symmetry import Mirror, on_mirror_line

log = logging.getLogger(__name__)

__all__ = ["DEFAULT_MESH_SIZE", "EPS_START", "FORCE_EPS_START", "MEMORY_FACTOR", "TIP_DOFS", "ShellPath", "ShellProblem",
           "SurfaceSampler", "default_refine", "mirror_state", "polar_to_cartesian", "solve"]

#: the default mesh size (:func:`dcone_fem.mesh.spec_for_scene`; module docstring)
DEFAULT_MESH_SIZE = 2.0
#: what the tip vertex's derivative dofs do (module docstring)
TIP_DOFS = ("free", "held")
#: the ε of the first step under displacement control, the developable cone at
#: ε = min(ε, EPS_START) (module docstring, Continuation).  The cone is an exact isometry,
#: so the shell's exact membrane strain vanishes on it and one Newton solve from it
#: reaches the continuation's state.  Measured against the start at 0.10 (then the
#: protocol's steps) on ten scenes: the canonical sheet at ε = 0.15, 0.20, 0.25 and at
#: J = 0.006; the small preset at 0.15, 0.25 and at J = 0.0003; Rp 12, R 8 at 0.12 on
#: mesh 1.0; and past 0.25, where the first step is at 0.25, the canonical sheet at 0.30
#: and the small preset at 0.35.  The same state on every one (energy to 1e-11, the same
#: lobes), in 195 Newton iterations against 243 (canonical: 17 against 20).  The plate
#: keeps 0.05 (:data:`dcone_fem.solve.EPS_START`): from the cone at 0.075 its canonical
#: first step already takes 24 iterations against 15.
EPS_START = 0.25
#: ε₀ of a force-controlled solve's start (the displacement path to ε₀, then the force,
#: :meth:`dcone_fem.solve.PlatePath.follow`): small, so that the force rises to F.  From
#: the cone at 0.25 the force falls to F instead, an unloading path, and costs more: on
#: the small preset at the tip force of ε = 0.15 (F = 0.0127), 32 Newton iterations
#: against 17 for the same state (ε within 1e-9).  Twice the plate's 0.05: from 0.10 the
#: displacement path gained on ten scenes (192 Newton iterations against 356; the same
#: state to 1e-11 on eight, and one lobe, as the lattice, on the other two, where the
#: start at 0.05 ended on two lobes (Rp 12, R 8: 0.14 % lower) and on three (small preset
#: at J = 0.0003: 1.0 % higher)).
FORCE_EPS_START = 0.10
#: the shell's memory against the plate's estimate (lattice.resources, per vertex of the
#: whole sheet): the canonical half solve peaks at 0.48 GB (mesh 2.0) and 0.67 GB (1.4),
#: the plate's estimate for the whole sheet being 0.46 and 0.68 GB; ×4 also covers the
#: whole sheet (about twice the half; not measured)
MEMORY_FACTOR = 4.0


def default_refine(mesh_size: float) -> int:
    """Sub-triangles per element edge of the result's surface: the smallest n with
    mesh_size / n <= 1 (a surface sampled about once per lattice spacing on the rim,
    as finely as the ring bins of the contact pattern and the measurements)."""
    return max(1, math.ceil(float(mesh_size) - 1e-9))


def polar_to_cartesian(x, y, F, Fr, Ft, Frr, Frt, Ftt):
    """(F, F_x, F_y, F_xx, F_xy, F_yy) of a field given by its polar derivatives at the
    points (x, y) (none at the origin); F… of shape (n,) or (n, k)."""
    r = np.hypot(x, y)
    c, s = x / r, y / r
    if np.ndim(F) == 2:
        r, c, s = r[:, None], c[:, None], s[:, None]
    Fx = Fr * c - Ft * s / r
    Fy = Fr * s + Ft * c / r
    Fxx = Frr * c * c - 2 * Frt * s * c / r + Ftt * s * s / r ** 2 + Fr * s * s / r + 2 * Ft * s * c / r ** 2
    Fyy = Frr * s * s + 2 * Frt * s * c / r + Ftt * c * c / r ** 2 + Fr * c * c / r - 2 * Ft * s * c / r ** 2
    Fxy = (Frr * s * c + Frt * (c * c - s * s) / r - Ftt * s * c / r ** 2 - Fr * s * c / r
           - Ft * (c * c - s * s) / r ** 2)
    return F, Fx, Fy, Fxx, Fxy, Fyy


class ShellProblem(MeshProblem):
    """The d-cone on one mesh with the Koiter shell: space, material, rim, constraints,
    initial states (the shell's :class:`dcone_fem.solve.DconeProblem`; the scene, mesh,
    material, rim and mirror half sheet are :class:`dcone_fem.solve.MeshProblem`'s)."""

    element = "argyris"

    def __init__(self, scene: Scene, mesh_size: float = DEFAULT_MESH_SIZE, material: Material | None = None,
                 mesh=None, half: bool = False, tip_size: float | None = None, rim_size: float | None = None,
                 tip_dofs: str = "free", intorder: int = 8, surface_refine: int | None = None):
        if tip_dofs not in TIP_DOFS:
            raise OptionError(f"tip_dofs must be one of {', '.join(TIP_DOFS)}, got {tip_dofs!r}")
        self.tip_dofs = tip_dofs
        self._set_scene(scene, mesh_size, material, mesh, half, tip_size, rim_size)
        self.space = ShellSpace(self.mesh, intorder, rim_band=self.rim_band())
        self._hold_tip_and_pin()
        if self.half:
            self.fixed_base.update(mirror_fixed_dofs(self.space))
        self.tip_w = self.space.tip_w
        self.dof_scale = self.space.dof_scales()
        self._sample_surface(surface_refine)
        self._pattern = {}

    def _hold_tip_and_pin(self) -> None:
        """The tip vertex's u₁, u₂ and the pin's u₂ held (:attr:`fixed_base`), the tip's
        derivative dofs (:attr:`tip_derivative_dofs`) too with ``tip_dofs="held"``."""
        sp_ = self.space
        self.tip = tip = int(self.mesh.tip)
        self.fixed_base = {int(sp_.vertex_dof(0, "u", tip)): 0.0, int(sp_.vertex_dof(1, "u", tip)): 0.0,
                           int(sp_.vertex_dof(1, "u", self.pin)): 0.0}
        #: the tip vertex's derivative dofs (all components)
        self.tip_derivative_dofs = np.array([sp_.vertex_dof(c, nm, tip) for c in range(3)
                                             for nm in VERTEX_DOFS[1:]], dtype=np.int64)
        if self.tip_dofs == "held":
            self.fixed_base.update({int(i): 0.0 for i in self.tip_derivative_dofs})

    def _sample_surface(self, surface_refine: int | None) -> None:
        """The sampled surface of the result (:class:`SurfaceSampler`, ``surface_refine``
        sub-triangles per element edge, default :func:`default_refine`), and its mirror."""
        self.surface_refine = (default_refine(self.mesh_size) if surface_refine is None else int(surface_refine))
        if self.surface_refine < 1:
            raise OptionError(f"surface_refine must be a whole number >= 1, got {surface_refine!r}")
        self.sampler = SurfaceSampler(self.space, self.surface_refine)
        self.surface_mirror = Mirror(self.sampler.reference, self.sampler.triangles) if self.half else None

    def energy(self, lam: float, load: Scene | None = None) -> ShellEnergy:
        """The energy at load fraction ``lam`` (tip held at −λd, or force λF) of the load
        of ``load`` (default the problem's scene; :func:`dcone_fem.solve.held_load`)."""
        sc = self.scene if load is None else load
        fixed, force = held_load(self, lam, load)
        e = ShellEnergy(self.space, self.material, fixed=fixed, tip_force=force, rim=self.rim,
                        pattern=self._pattern.get(sc.control), dof_scale=self.dof_scale)
        self._pattern[sc.control] = e.pattern
        return e

    # -- states ----------------------------------------------------------------------------
    def _regular_tip(self, U: np.ndarray) -> np.ndarray:
        """The tip vertex's derivative dofs set to the flat sheet's (a field singular at
        the apex, a cone, has no gradient there)."""
        U[self.tip_derivative_dofs] = 0.0
        return U

    def add_w(self, U: np.ndarray, f) -> np.ndarray:
        """U plus the deflection ``f(x, y)`` → (f, f_x, f_y, f_xx, f_xy, f_yy) (Argyris
        interpolation; the tip's derivative dofs untouched)."""
        sp_ = self.space
        keep = U[self.tip_derivative_dofs].copy()
        out = U.copy()
        with np.errstate(divide="ignore", invalid="ignore"):
            out[sp_.off_w:] += np.nan_to_num(sp_.interpolate(f), nan=0.0, posinf=0.0, neginf=0.0)
        out[self.tip_derivative_dofs] = keep
        return out

    def cone_push(self, U, dz, lift):
        """Lower the sheet inside the rim by ``dz``·(1 − ρ/R) and raise it by
        ``lift``·min(ρ/R, 1) (the plate's push; the cone's derivatives exact)."""
        R = self.scene.R
        a = (dz + lift) / R

        def f(x, y):
            r = np.hypot(x, y)
            inside = r < R
            z = np.zeros_like(r)
            F = np.where(inside, -dz + a * r, lift)
            Fr = np.where(inside, a, 0.0)
            return polar_to_cartesian(x, y, F, Fr, z, z, z, z)
        return self.add_w(U, f)

    def seed(self, U, amplitude, width: float = 0.6):
        """The lattice's one-lobe lift at the buckle azimuth (:func:`lattice.protocol.seed_state`:
        ``amplitude``·(ρ/R)·exp(−Δθ²/2w²)), values from it, derivatives of its formula."""
        sc = self.scene

        def f(x, y):
            X = np.column_stack([np.ravel(x), np.ravel(y), np.zeros(np.size(x))])
            F = seed_state(X, sc, amplitude, width)[:, 2]
            r = np.hypot(x, y)
            th = np.arctan2(y, x) - sc.buckle_azimuth
            dt = np.arctan2(np.sin(th), np.cos(th))
            g = np.exp(-0.5 * (dt / width) ** 2)
            gp, gpp = -dt / width ** 2 * g, (dt * dt / width ** 4 - 1.0 / width ** 2) * g
            A = amplitude / sc.R
            return polar_to_cartesian(x, y, F, A * g, A * r * gp, 0 * r, A * gp, A * r * gpp)
        return self.add_w(U, f)

    def developable_cone(self, eps: float, gap: float | None = None, samples: int = 512) -> np.ndarray:
        """The lattice's exact isometric one-lobe cone (:func:`lattice.solve.developable_state`)
        at deflection ``eps``, its contact region ``gap`` above the rim (default ξ), in
        the Argyris space.

        The vertex values are the lattice's positions themselves.  The state is a cone
        φ = ρ G(θ) − d e_z (θ the material azimuth), so its derivatives follow from
        G, G′, G″: G is sampled from the same function on the unit circle
        (``samples`` azimuths, coarser than its 4097-point table so that the table's
        linear interpolation does not show) and differentiated as a periodic cubic
        spline.  At the apex the cone has no gradient: the tip vertex's derivative
        dofs are the flat sheet's.  The interpolant's membrane energy is a small
        fraction of its bending energy (measured on the small preset, mesh 1.0:
        2.6·10⁻³ at ε = 0.05 and 8.7·10⁻³ at 0.15, all but 1·10⁻⁵ of the bending energy
        in the elements at the apex, r < 1)."""
        from scipy.interpolate import CubicSpline

        from lattice.solve import developable_state
        sc, sp_ = self.scene, self.space
        d = eps * sc.R
        p = sp_.p
        Xv = developable_state(SimpleNamespace(ref=np.column_stack([p, np.zeros(len(p))])), sc, eps, gap)
        th = -math.pi + 2 * math.pi * np.arange(samples + 1) / samples
        ring = np.column_stack([np.cos(th), np.sin(th), np.zeros_like(th)])
        G = developable_state(SimpleNamespace(ref=ring), sc, eps, gap)
        G[:, 2] += d
        G[-1] = G[0]
        spl = CubicSpline(th, G, bc_type="periodic")

        def comp(c):
            def f(x, y):
                r = np.hypot(x, y)
                t = np.arctan2(y, x)
                g, g1, g2 = spl(t)[:, c], spl(t, 1)[:, c], spl(t, 2)[:, c]
                F, Fx, Fy, Fxx, Fxy, Fyy = polar_to_cartesian(x, y, r * g - (d if c == 2 else 0.0), g,
                                                               r * g1, 0 * r, g1, r * g2)
                if c == 0:
                    F, Fx = F - x, Fx - 1.0
                elif c == 1:
                    F, Fy = F - y, Fy - 1.0
                return F, Fx, Fy, Fxx, Fxy, Fyy
            return f

        with np.errstate(divide="ignore", invalid="ignore"):
            U = np.nan_to_num(sp_.interpolate_map(comp(0), comp(1), comp(2)), nan=0.0, posinf=0.0, neginf=0.0)
        verts = np.arange(sp_.nv)
        for c in range(3):
            U[sp_.vertex_dof(c, "u", verts)] = Xv[:, c] - (p[:, c] if c < 2 else 0.0)
        return self._regular_tip(U)

    def scale_cone(self, U, depth_old: float, depth_new: float, height: float) -> np.ndarray:
        """The plate's predictor for a deeper d-cone (:meth:`dcone_fem.solve.DconeProblem.scale_cone`):
        w − h ↦ s (w − h) about the contact height h (its derivatives ↦ s·), u ↦ s² u."""
        s = (depth_new + height) / (depth_old + height)
        sp_ = self.space
        out = U * (s * s)
        out[sp_.off_w:] = s * U[sp_.off_w:]
        vals = sp_.vertex_dof(2, "u", np.arange(sp_.nv))
        out[vals] = height + s * (U[vals] - height)
        return out

    # -- geometry ------------------------------------------------------------------------------
    def vertices(self, U):
        """Deformed positions of the sampled surface's points (:class:`SurfaceSampler`;
        the mesh's vertices first)."""
        return self.sampler.positions(U)

    def full_vertices(self, U):
        """The sampled points of the full sheet (the half's plus their mirror images)."""
        X = self.vertices(U)
        return self.surface_mirror.points(X) if self.half else X

    def whole_sheet(self, energy: ShellEnergy, U, held=None) -> dict:
        """The whole sheet's sampled surface at dofs ``U``: positions, reference,
        triangles, rim force (with its step's reaction on the dofs ``held`` there, at
        the vertices, the first points), fields (the half's mirror image added, as the
        plate's :func:`dcone_fem.solve._whole_sheet`)."""
        s = self.sampler
        X, rim_f, fields = s.positions(U), s.rim_forces(energy, U), s.fields(energy, U)
        rim_f[:self.space.nv, 2] += energy.wall_reactions(U, held)
        ref = np.column_stack([s.reference, np.zeros(len(s.reference))])
        tri = s.triangles.copy()
        if self.half:
            mr = self.surface_mirror
            X, rim_f, fields = mr.points(X), mr.vertex_forces(rim_f), mr.triangle_fields(fields)
            ref, tri = mr.points(ref), mr.triangles
        return {"positions": X, "reference": ref, "triangles": tri, "rim_force": rim_f, "fields": fields}

    def max_slope(self, U) -> float:
        """The largest |∇w| at the quadrature points (the FvK plate's range indicator)."""
        Z = self.space.derivatives(U)
        return float(np.hypot(Z[..., 1, 2], Z[..., 2, 2]).max())

    def max_tilt_deg(self, U) -> float:
        """The largest angle between the deformed normal and e_z (deg)."""
        from .shell_density import curvatures
        n = curvatures(self.space.quantities(U))[0]
        return float(np.degrees(np.arccos(np.clip(n[..., 2], -1.0, 1.0)).max()))


class SurfaceSampler:
    """The shell's surface as the measurements read it: every element split into n²
    sub-triangles on the lattice of points λ = (1 − (i + j)/n, i/n, j/n), the quintic
    φ evaluated exactly there (the C⁰ continuity of the space makes the shared points
    agree), so that a coarse P5 mesh gives a finely sampled surface.

    Point numbering: the mesh's vertices first (same indices), then n − 1 points per
    edge, then the elements' interior points.  Per-triangle fields are sub-triangle
    averages on a degree-``field_order`` rule; rim forces are lumped to the points with
    the P1 hat functions of the sub-triangles (their sum is the total rim force)."""

    def __init__(self, space: ShellSpace, n: int, field_order: int = 6):
        from .shell import scalar_tables
        n = int(n)
        self.space, self.n = space, n
        ij = [(i, j) for j in range(n + 1) for i in range(n + 1 - j)]
        self.lid = {p: k for k, p in enumerate(ij)}
        lam = np.array([(1.0 - (i + j) / n, i / n, j / n) for i, j in ij])        # (L, 3)
        self.lam = lam
        self._number_points(ij)
        P = space.p[space.t]                                                 # (E, 3, 2)
        X = np.einsum("la,eac->elc", lam, P)
        ref = np.zeros((self.n_points, 2))
        ref[self.gid] = X
        self.reference = ref
        self.T0 = scalar_tables(space.coef, space.centre, space.scale, X)[:, :, 0, :]   # (E, L, 21)
        self._sub_triangles(P)
        self._sub_rule(field_order)
        self._lump = [self._rim_lumping(rule) for rule in space.rim_rules]

    def _number_points(self, ij) -> None:
        """:attr:`gid` (E, L), the global index of every element's lattice points (the
        mesh's vertices, then n − 1 points per edge, then the interior points), and
        :attr:`n_points`."""
        space, n = self.space, self.n
        m, t = space.skmesh, space.t
        E, nv, nf = len(t), space.nv, space.nf
        gid = np.empty((E, len(ij)), dtype=np.int64)
        ni = (n - 1) * (n - 2) // 2
        n_int = 0
        fac = m.facets
        t2f = m.t2f.T
        for k, (i, j) in enumerate(ij):
            if (i, j) == (0, 0):
                gid[:, k] = t[:, 0]
            elif (i, j) == (n, 0):
                gid[:, k] = t[:, 1]
            elif (i, j) == (0, n):
                gid[:, k] = t[:, 2]
            elif j == 0 or i + j == n or i == 0:
                # edge (a → b) of local vertices, s steps from a
                if j == 0:
                    a, b, s = 0, 1, i
                elif i + j == n:
                    a, b, s = 1, 2, j
                else:
                    a, b, s = 0, 2, j
                va, vb = t[:, a], t[:, b]
                f = np.full(E, -1, dtype=np.int64)
                for c in range(3):
                    cf = t2f[:, c]
                    hit = ((fac[0, cf] == va) & (fac[1, cf] == vb)) | ((fac[0, cf] == vb) & (fac[1, cf] == va))
                    f[hit] = cf[hit]
                steps = np.where(fac[0, f] == va, s, n - s)        # counted from facets[0, f]
                gid[:, k] = nv + f * (n - 1) + steps - 1
            else:
                gid[:, k] = nv + nf * (n - 1) + np.arange(E) * ni + n_int
                n_int += 1
        self.gid = gid
        self.n_points = nv + nf * (n - 1) + E * ni

    def _sub_triangles(self, P: np.ndarray) -> None:
        """The sub-triangles in local lattice indices (:attr:`sub`) and as counter-clockwise
        triangles of the points (:attr:`triangles`); P the elements' vertices (E, 3, 2)."""
        n, lid = self.n, self.lid
        sub = []
        for j in range(n):
            for i in range(n - j):
                sub.append((lid[(i, j)], lid[(i + 1, j)], lid[(i, j + 1)]))
                if i + j <= n - 2:
                    sub.append((lid[(i + 1, j)], lid[(i + 1, j + 1)], lid[(i, j + 1)]))
        sub = np.array(sub)                                                  # (S, 3)
        self.sub = sub
        ccw = ((P[:, 1, 0] - P[:, 0, 0]) * (P[:, 2, 1] - P[:, 0, 1])
               - (P[:, 1, 1] - P[:, 0, 1]) * (P[:, 2, 0] - P[:, 0, 0])) > 0
        tri = self.gid[:, sub]                                               # (E, S, 3)
        tri[~ccw] = tri[~ccw][:, :, [0, 2, 1]]
        self.triangles = tri.reshape(-1, 3)
        self.n_sub = len(sub)

    def _sub_rule(self, field_order: int) -> None:
        """A degree-``field_order`` rule on every sub-triangle, in the parent's reference
        coordinates (ξ, η) = (λ₁, λ₂): :attr:`sub_pts` (S, Qs, 2), :attr:`sub_w`."""
        from skfem.quadrature import get_quadrature
        from skfem.refdom import RefTri
        Xr, Wr = get_quadrature(RefTri, field_order)
        V = self.lam[self.sub][:, :, 1:]                                     # (S, 3, 2)
        self.sub_pts = (V[:, None, 0] + Xr[0][None, :, None] * (V[:, None, 1] - V[:, None, 0])
                        + Xr[1][None, :, None] * (V[:, None, 2] - V[:, None, 0]))   # (S, Qs, 2)
        self.sub_w = Wr / self.n ** 2                                        # × the parent's det
        self.field_order = field_order

    def _rim_lumping(self, rule):
        """A rim rule's points: the lattice points of the sub-triangle each lies in (Q_r, 3)
        and their P1 weights there (Q_r, 3)."""
        n, lid = self.n, self.lid
        xi = rule.P1[:, 1:] * n                                              # (Q_r, 2): (i + a, j + b)
        i0 = np.minimum(np.floor(xi[:, 0]), n - 1).astype(int)
        j0 = np.minimum(np.floor(xi[:, 1]), n - 1 - i0).astype(int)
        a, b = xi[:, 0] - i0, xi[:, 1] - j0
        up = a + b > 1.0
        pts = np.empty((len(xi), 3), dtype=np.int64)
        wts = np.empty((len(xi), 3))
        for q in range(len(xi)):
            i, j = i0[q], j0[q]
            if not up[q]:
                pts[q] = (lid[(i, j)], lid[(i + 1, j)], lid[(i, j + 1)])
                wts[q] = (1.0 - a[q] - b[q], a[q], b[q])
            else:
                pts[q] = (lid[(i + 1, j + 1)], lid[(i, j + 1)], lid[(i + 1, j)])
                wts[q] = (a[q] + b[q] - 1.0, 1.0 - a[q], 1.0 - b[q])
        return pts, wts

    def positions(self, U: np.ndarray) -> np.ndarray:
        """Deformed positions of the points (n_points, 3)."""
        x = np.matmul(self.T0, np.swapaxes(self.space.local(U), 1, 2))      # (E, L, 3)
        out = np.zeros((self.n_points, 3))
        out[self.gid] = x
        out[:, :2] += self.reference
        return out

    def rim_forces(self, energy: ShellEnergy, U: np.ndarray) -> np.ndarray:
        """The rim's force lumped to the points (n_points, 3)."""
        sp_, rim = self.space, energy.rim
        out = np.zeros((self.n_points, 3))
        if rim is None:
            return out
        for rule, (pts, wts) in zip(sp_.rim_rules, self._lump):
            if not len(rule.elems):
                continue
            x = sp_.rim_positions(U, rule)
            _, dU = rim_gradient(x.reshape(-1, 3), rim.R, rim.Cp, rim.xi)
            f = -dU.reshape(x.shape) / rim.area_per_node * rule.dx[..., None]     # (E_r, Q_r, 3)
            g = self.gid[rule.elems]                                              # (E_r, L)
            for k in range(3):
                idx = g[:, pts[:, k]]                                             # (E_r, Q_r)
                for c in range(3):
                    out[:, c] += np.bincount(idx.ravel(), (f[..., c] * wts[None, :, k]).ravel(), self.n_points)
        return out

    def fields(self, energy: ShellEnergy, U: np.ndarray, chunk: int = 512) -> dict:
        """Per-sub-triangle averages of the fields of :meth:`ShellEnergy.fields`
        (sub-triangle order: element by element)."""
        from .shell import _z_of, scalar_tables
        from .shell_density import bending_density, membrane_density
        sp_, rim = self.space, energy.rim
        E = len(sp_.t)
        S, Qs = self.sub_pts.shape[:2]
        names = ("stretch_density", "bend_density", "rim_density", "stress_xx", "stress_yy", "stress_xy",
                 "curvature_model", "gauss_model")
        out = {k: np.empty((E, S)) for k in names}
        loc = sp_.local(U)
        w = self.sub_w
        for e0 in range(0, E, chunk):
            e = np.arange(e0, min(E, e0 + chunk))
            P = sp_.p[sp_.t[e]]
            ref = self.sub_pts.reshape(1, S * Qs, 2)
            X = P[:, None, 0] + ref[..., 0, None] * (P[:, None, 1] - P[:, None, 0]) \
                + ref[..., 1, None] * (P[:, None, 2] - P[:, None, 0])           # (e, S·Qs, 2)
            T = scalar_tables(sp_.coef[e], sp_.centre[e], sp_.scale[e], X)     # (e, S·Qs, 6, 21)
            Z = np.matmul(T.reshape(len(e), -1, NLOC), np.swapaxes(loc[e], 1, 2)).reshape(len(e), S, Qs, 6, 3)
            z = _z_of(Z)
            Wm, _, _, N = membrane_density(z, energy.material, 0)
            Wb, _, _, b, _ = bending_density(z, energy.material, 0)

            def avg(v):
                return (v * w).sum(-1) / w.sum()
            out["stretch_density"][e] = avg(Wm)
            out["bend_density"][e] = avg(Wb)
            for i, k in enumerate(("stress_xx", "stress_yy", "stress_xy")):
                out[k][e] = avg(N[..., i])
            out["curvature_model"][e] = -avg(b[..., 0] + b[..., 1])
            out["gauss_model"][e] = avg(b[..., 0] * b[..., 1] - b[..., 2] ** 2)
            if rim is not None:
                x = Z[..., 0, :].copy()
                x[..., :2] += X.reshape(len(e), S, Qs, 2)
                ur = rim_energy(x.reshape(-1, 3), rim.R, rim.Cp, rim.xi).reshape(x.shape[:3])
                out["rim_density"][e] = avg(ur) / rim.area_per_node
            else:
                out["rim_density"][e] = 0.0
        ccw_order = {k: v.reshape(-1) for k, v in out.items()}
        return ccw_order


def mirror_state(U: np.ndarray, half: ShellSpace, full: ShellSpace) -> np.ndarray:
    """The mirror-symmetric extension of a half-sheet state ``U`` (on ``half``, y >= 0)
    to ``full``, the half mesh plus its image (:meth:`dcone_fem.symmetry.Mirror.full_mesh`:
    the half's vertices first, then the images): u₁, w even and u₂ odd under
    y → −y, so at an image vertex the dofs ∂_y, ∂_xy flip sign (u₁, w) or all others do
    (u₂), and an edge's normal derivative follows the reflected normal.  Exact: the
    extension is the whole sheet's Argyris function of the symmetric state."""
    mir = Mirror(half.p, half.t)
    if full.nv != mir.n_full or not np.allclose(full.p, mir.points(half.p)):
        raise ValueError("full is not the half mesh and its mirror image")
    src = np.empty(full.nv, dtype=np.int64)             # the half vertex each full vertex comes from
    src[:half.nv] = np.arange(half.nv)
    src[mir.image[mir.image >= half.nv]] = np.flatnonzero(mir.image >= half.nv)
    is_img = np.arange(full.nv) >= half.nv
    out = np.zeros(full.n)
    even = np.array([1.0, 1.0, -1.0, 1.0, -1.0, 1.0])
    key = {tuple(sorted(e)): i for i, e in enumerate(half.skmesh.facets.T.tolist())}
    ff = full.skmesh.facets
    hf = np.array([key[tuple(sorted((int(src[a]), int(src[b]))))] for a, b in ff.T])
    f_img = is_img[ff[0]] | is_img[ff[1]]
    n_src = half.normals[:, hf] * np.where(f_img, [[1.0], [-1.0]], 1.0)
    sgn_n = np.sign(np.sum(full.normals * n_src, 0))
    for c in range(3):
        par = -1.0 if c == 1 else 1.0                   # u₂ is odd
        flip = np.where(is_img[:, None], par * even[None, :], 1.0)
        vals = U[half.offsets[c] + 6 * src[:, None] + np.arange(6)[None, :]] * flip
        out[full.offsets[c]:full.offsets[c] + 6 * full.nv] = vals.ravel()
        out[full.offsets[c] + 6 * full.nv:full.offsets[c] + full.nc] = (
            U[half.offsets[c] + 6 * half.nv + hf] * sgn_n * np.where(f_img, par, 1.0))
    return out


class ShellPath(PlatePath):
    """The shell's loading path (:mod:`lattice.protocol`): the plate's
    (:class:`dcone_fem.solve.PlatePath`: energy per load step, predictors, objective,
    Newton with the convexified shift, assessment) on the shell's problem, whose
    developable start is the exact isometric cone, and the shell's whole-sheet surface."""

    #: the step cap, 2 a where the plate's is 0.5 a (:attr:`PlatePath.step_cap`): the
    #: cap bound the shell's Newton steps along its soft modes (lobe width, crescent),
    #: and at 2 a it takes 13 iterations against 17 on the canonical scene, 16 against
    #: 26 at ε = 0.20, 8 against 16 at J = 0.006, the same states (energies to 3e-11)
    #: on the thirteen scenes measured (NOTES.md).  The plate keeps 0.5 a: at 2 a its
    #: thin small preset (J = 0.0003) lands on another state, 0.46 % higher.
    step_cap = 2.0

    def surface(self, energy, a: Assessment) -> dict:
        return self.pb.whole_sheet(energy, a.state, a.extra.get("held"))


@tagged("shell")
def solve(scene: Scene, mesh_size: float = DEFAULT_MESH_SIZE,
          crit: Criterion = FINAL_CRITERION, step_crit: Criterion = STEP_CRITERION,
          d_eps: float = 0.01, d_eps_max: float = 0.04, seed: float = 0.2,
          max_time: float = math.inf, balance_rtol: float = 1e-5, progress=None,
          problem: ShellProblem | None = None, material: Material | None = None,
          start: str = "developable", eps_start: float | None = None, half: bool | None = None,
          tip_size: float | None = None, rim_size: float | None = None, on_state=None,
          allow_large: bool = False, predictor: str = "tangent", tip_dofs: str = "free",
          surface_refine: int | None = None, initial: SolveResult | None = None) -> SolveResult:
    """Load the Koiter shell to the scene's ε (or F) and certify the result.

    The options are those of :func:`dcone_fem.solve.solve` (mesh family, criteria,
    steps, seed, start, half/whole sheet, progress, step writer, memory check,
    predictor) less ``element``, plus ``tip_dofs`` (module docstring); ``eps_start``
    defaults to :data:`EPS_START`, 0.25, under displacement control (one step from the
    developable cone up to there) and to :data:`FORCE_EPS_START`, 0.10, under force
    control (the plate's is 0.05 for both).

    ``initial``: a shell equilibrium (``model="shell"``) of the same scene on another
    mesh, e.g. a coarser one: its Argyris dofs are transferred to this mesh
    (:func:`dcone_fem.shell_transfer.restart_state`: the source field's values, first and
    second derivatives at the vertices, its normal derivative at the edge midpoints)
    and Newton starts from them at the full load (a mesh-refinement restart; no
    continuation, ``start`` unused).  A half-sheet result may start a whole-sheet solve
    (its mirror extension); a whole-sheet one restricts to the half.  An FvK plate's
    result, one without dofs or of another scene is an OptionError.
    """
    from .shell_transfer import check_initial, restart_state
    t0 = time.perf_counter()
    if eps_start is None:
        eps_start = EPS_START if scene.control == "displacement" else FORCE_EPS_START
    _check_options(mesh_size=mesh_size, d_eps=d_eps, d_eps_max=d_eps_max, balance_rtol=balance_rtol,
                   eps_start=eps_start, seed=seed, max_time=max_time, tip_size=tip_size,
                   rim_size=rim_size, start=start, predictor=predictor)
    if tip_dofs not in TIP_DOFS:
        raise OptionError(f"tip_dofs must be one of {', '.join(TIP_DOFS)}, got {tip_dofs!r}")
    if initial is not None:
        check_initial(initial, scene)
    if problem is None:
        check_size(int(MEMORY_FACTOR * fem_vertices(scene, min(mesh_size, rim_size or mesh_size))),
                   f"the shell mesh of Rp = {scene.Rp:g}, mesh size {mesh_size:g}", allow_large)
    if half is None:
        half = problem.half if problem is not None else on_mirror_line(scene)
    if problem is not None and problem.half != bool(half):
        raise OptionError(f"problem.half = {problem.half} but half = {half}")
    pb = problem if problem is not None else ShellProblem(scene, mesh_size, material, half=half,
                                                          tip_size=tip_size, rim_size=rim_size,
                                                          tip_dofs=tip_dofs, surface_refine=surface_refine)
    U_init = None if initial is None else restart_state(initial, pb)
    lp, end = ShellPath.run(pb, scene, seed, start, U_init, predictor, d_eps, d_eps_max, eps_start, crit,
                            step_crit, max_time, progress, on_state, t0)
    Un = end.a.state
    criterion = crit.describe() + f", force balance <= {balance_rtol:g}"
    if pb.half:
        criterion += " (mirror-symmetric states: the certificate covers symmetric perturbations)"
    return fem_result("shell", pb, end, lp.surface(end.energy, end.a), t0, criterion, balance_rtol, "exact", {
        "theory": "shell", "element": pb.element, "mesh_size": float(pb.mesh_size),
        "n_dofs": int(end.energy.n_free), "tip_dofs": pb.tip_dofs, "surface_refine": pb.surface_refine,
        **_mesh_sizes(pb), "max_slope": pb.max_slope(Un), "max_tilt_deg": pb.max_tilt_deg(Un),
        "n_fev": int(end.totals["fev"]), "n_hev": int(end.totals["hev"]),
        "n_factor": int(end.totals["fac"]),
        "material": pb.material.to_dict(), "mesh": pb.mesh.quality()})
