r"""The geometrically exact Kirchhoff–Love (Koiter) shell, initially flat: its discrete
space and its energy with exact derivatives.

Model
-----
A flat reference plate Ω ⊂ R² is deformed by φ = X + (u₁, u₂, w): Ω → R³.  The energy is

.. math::

    E = \int_Ω W_m(∇φ) + W_b(∇φ, ∇∇φ)\,dA \;+\; \text{loads},

with the exact membrane strain E = ½(∇φᵀ∇φ − I) in W_m (plane-stress St Venant–
Kirchhoff, the FvK plate's constants Yh, ν) and the second fundamental form
b_αβ = ∂_αβφ · n in W_b = (κ/2)(tr b)² + κ_G det b (the FvK plate's κ, κ_G), see
:mod:`dcone_fem.shell_density`.  In the small-slope limit (w = O(δ), u = O(δ²)) both
densities reduce to the FvK plate's term by term, with relative corrections O(δ²)
(the test suite measures them).  Loads here: a point force F on the tip (+F·w(tip),
F downward, as :class:`dcone_fem.forms.PlateEnergy`), a dead pressure q (−q∫w dA), and
edge couples (:class:`EdgeCouple`, the work of a moment per unit length on a straight
edge); the rim contact, the plate's :class:`dcone_fem.forms.RimLaw` on the deformed
position φ (``ShellEnergy(rim=...)``, on the space's rim-band rule as the plate's).
The solver model (tip, half sheet, continuation, certificate, result) is
:mod:`dcone_fem.shell_solve`.

Discretisation: Argyris (C¹ quintic) for all three components of φ
----------------------------------------------------------------------
* **Conforming.**  The bending energy needs ∂_αβφ of *all three* components (the
  in-plane ones enter through ∂_αβφ·n once the sheet is tilted), so all three must be
  H²: a Morley w with P2 u (the FvK plate's pair) is not enough for a shell.  With
  Argyris for u₁, u₂ and w the discrete energy is the continuum energy restricted to a
  subspace of H²(Ω)³: no jump or penalty terms, no stabilisation parameter; a
  Ritz method, so (with exact quadrature) a discrete minimum energy bounds the
  continuum's from above.  The alternatives considered: C⁰ interior penalty on P2
  (a penalty parameter to choose, and jump terms of the nonlinear normal across
  edges), HHJ (Neunteufel–Schöberl: cheap and locking-free, but mixed: the moments are
  unknowns with normal–normal continuity, the Newton matrix is a saddle point, and the
  project's Newton — Cholesky of a shifted Hessian, a positive-definiteness
  certificate — is not built for that without hybridisation), Morley for all three
  components (nonconforming in the membrane term as well).
* **Accuracy per unknown.**  The interpolation error of P5 is O(h⁶) in φ and O(h⁴) in
  the curvatures, so on smooth regions few, large elements suffice (the isometric
  wraps of the tests: bending-energy error ∝ h⁶, 4·10⁻⁷ on a 12 × 4 cylinder mesh).
  About 9 dofs per vertex and component (6 vertex dofs, one per edge): 2.3× the FvK
  plate's dofs on the same mesh, and a denser Hessian (63 local dofs per triangle).
* **Locking.**  Membrane locking is a discrete space with too few (nearly)
  inextensional deformations; it fades quickly with the polynomial degree.  The
  interpolant of an exact isometry (cylinder, cone) carries a membrane energy 10⁻¹⁰ of
  its bending energy on the test meshes, so the space holds inextensional states to
  high accuracy.  In the d-cone's thin limit (the stability map's ``shell`` regime,
  small preset, R/h = 43 … 186 at ε = 0.15, meshes 2, 1.4 and 1) the tip force moves by
  at most 0.02 % and the stretching/bending energy ratio by 0.04 % from mesh 2 to 1:
  no locking there.  The quadrature (``intorder``, default 8: 16 points, exact for the
  quadratic-in-∇u membrane stiffness and the linear bending stiffness) integrates the
  nonlinear terms to within the discretisation error; it is not a reduced rule.
* **What scikit-fem supports.**  scikit-fem 12 ships ``ElementTriArgyris``, but as an
  ``ElementGlobal``: its basis comes from inverting, per triangle, the Vandermonde
  matrix of the *global* monomials xⁱyʲ (i + j ≤ 5).  On the d-cone's meshes
  (coordinates up to 60, elements down to 0.35) that matrix has condition numbers up to
  4·10¹⁷ (median 8·10¹⁵, measured on the canonical half mesh) and the basis loses its
  partition of unity at the 10⁻⁶ level.  This module therefore builds the same
  Argyris element itself, from the Vandermonde matrix of monomials in the triangle's
  *centred and scaled* coordinates ξ = (x − x_c)/s (condition numbers of order 10³–10⁴,
  independent of position and size), and uses scikit-fem for the mesh topology (facets,
  ``t2f``, ``f2t``) and the quadrature rules.  DOF layout of the global vector::

      U = [ u₁ (Argyris dofs) | u₂ | w ],   each  [ 6 per vertex | 1 per edge ]

  the six vertex dofs of each component in the order (u, u_x, u_y, u_xx, u_xy, u_yy)
  (:data:`VERTEX_DOFS`, index 6·v + k), then the normal derivative u_n at each edge
  midpoint (index 6·N_v + f), n the Morley convention of :mod:`dcone_fem.space`
  (n = rot₋₉₀(p_i − p_j) for edge i < j; outward on the border).

At every quadrature point the space gives, per component c, the six quantities
(u, u_x, u_y, u_xx, u_xy, u_yy), each linear in the element's 21 dofs of that
component through one table :attr:`ShellSpace.T` (E, Q, 6, 21); the densities see
z = (g₁, g₂, h₁₁, h₁₂, h₂₂) with g_α = e_α + ∂_α u, h = ∂∂u.

Boundary conditions by dof name (essential ones only; the rest is natural):

* clamped straight edge along y (:func:`clamp_dofs`): at its vertices the trace u, u_y,
  u_yy and the normal derivative u_x, u_xy of each component, and u_n on its edges
  (u_xx stays free); ``stretch_free=True`` leaves the normal in-plane component's normal
  derivative free (position and direction of the fibre held, not its length);
* mirror line y = 0 of a half sheet (:func:`mirror_fixed_dofs`): u₁ and w even —
  u_y = u_xy = 0 at the line's vertices and u_n = 0 on its edges; u₂ odd — u = u_x =
  u_xx = u_yy = 0 at the line's vertices.  These are exactly the conditions that make
  the half problem the mirror-symmetric subspace of the whole sheet's Argyris space
  (the tests solve both and compare; dropping any one of them shows).

Cost on the canonical half mesh (``hexagon_mesh(spec_for_scene(Scene(), 1.4),
half=True)``: 3032 triangles): 42 315 dofs (FvK: 18 585), 5.55 M Hessian nonzeros
(FvK: 0.62 M).  Compiled (numba, serial; ``ShellEnergy.compiled = False`` runs the
numpy references the tests compare them with): energy + gradient 0.04 s (numpy:
0.14 s); the Hessian 0.39 s, every element matrix (the point Hessian of
:func:`dcone_fem.shell_density.point_hessian_ws` contracted per element,
``_element_matrix``) and the rim term's (its 3×3 point Hessians clipped to their
positive parts in place, ``_psd3``) added straight into the pattern's CSR data, never
stored (the numpy element matrices alone take 1.1 s); a sparse Cholesky 1.2 s (FvK:
0.2 s).  The Hessian pattern (:class:`ShellPattern`) is built once per node (every dof
of a vertex or an edge has the same row) in 0.16 s instead of the shared sort's 3.3 s,
with the same arrays; the basis tables (:func:`scalar_tables`) are compiled too
(one BLAS product per element: 0.07 s for the space's; numpy: 0.13 s).  (Wall times on the 2-core machine with other
jobs running, load ≈ 7.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
from numba import njit

from lattice.rim import rim_energy, rim_gradient, rim_hessian
from lattice.sparse import ElementPattern

from .forms import HeldDofsEnergy
from .space import facet_normals
from .shell_density import (
    NZ,
    WORK_SHAPE,
    bending_density,
    bending_matrix,
    membrane_density,
    membrane_matrix,
    point_energy_grad,
    point_hessian_ws,
)

__all__ = ["VERTEX_DOFS", "EdgeCouple", "RimRule", "ShellEnergy", "ShellPattern", "ShellSpace",
           "boundary_facets_where", "clamp_dofs", "mirror_fixed_dofs", "scalar_tables"]

#: names of the six vertex dofs of each component (scikit-fem's Argyris names)
VERTEX_DOFS = ("u", "u_x", "u_y", "u_xx", "u_xy", "u_yy")
#: polynomial degree and local dofs per component
DEGREE, NLOC = 5, 21
_POW = np.array([(i, j) for i in range(DEGREE + 1) for j in range(DEGREE + 1 - i)])
#: power of the element scale s in each local dof (value 0, first derivatives 1, ...)
_DOF_ORDER = np.array([0, 1, 1, 2, 2, 2] * 3 + [1, 1, 1])


def _monomials(xi, eta):
    """Monomials ξⁱηʲ (i + j ≤ 5) and their derivatives up to second order:
    (…, 6, 21) in the order (value, ∂ξ, ∂η, ∂ξξ, ∂ξη, ∂ηη)."""
    i, j = _POW[:, 0], _POW[:, 1]
    xi, eta = xi[..., None], eta[..., None]

    px = np.concatenate([np.zeros(xi.shape), xi ** np.arange(DEGREE + 1)], -1)     # index k + 1: ξᵏ, 0: 0
    py = np.concatenate([np.zeros(eta.shape), eta ** np.arange(DEGREE + 1)], -1)

    def pw(x, k):
        return (px if x is xi else py)[..., np.maximum(k, -1) + 1]

    out = np.stack([pw(xi, i) * pw(eta, j),
                    i * pw(xi, i - 1) * pw(eta, j),
                    j * pw(xi, i) * pw(eta, j - 1),
                    i * (i - 1) * pw(xi, i - 2) * pw(eta, j),
                    i * j * pw(xi, i - 1) * pw(eta, j - 1),
                    j * (j - 1) * pw(xi, i) * pw(eta, j - 2)], -2)
    return out


def scalar_tables(coef, centre, scale, x):
    """Argyris basis functions of elements ``coef`` (E, 21, 21) (monomial coefficients in
    the scaled coordinates, columns = local dofs), centred at ``centre`` (E, 2) with
    scale ``scale`` (E,), evaluated at points x (E, P, 2): (E, P, 6, 21) with rows
    (value, ∂x, ∂y, ∂xx, ∂xy, ∂yy).  Compiled (:func:`_scalar_tables_numpy` is the
    reference)."""
    x = np.ascontiguousarray(x, dtype=float)
    return _scalar_tables_nb(np.ascontiguousarray(coef, dtype=float), np.ascontiguousarray(centre, dtype=float),
                             np.ascontiguousarray(scale, dtype=float), x)


def _scalar_tables_numpy(coef, centre, scale, x):
    """:func:`scalar_tables` in numpy (the reference of the compiled one)."""
    xi = (x - centre[:, None, :]) / scale[:, None, None]
    mono = _monomials(xi[..., 0], xi[..., 1])                   # (E, P, 6, 21)
    T = mono @ coef[:, None, :, :]                               # (E, P, 6, 21)
    s = scale[:, None, None, None]
    rows = np.array([0, 1, 1, 2, 2, 2])
    T = T * s ** (_DOF_ORDER[None, None, None, :] - rows[None, None, :, None])
    return T


#: the monomials' derivative factors: (i, j, i(i−1), ij, j(j−1)) of ξⁱηʲ
_MONO_FAC = np.array([_POW[:, 0], _POW[:, 1], _POW[:, 0] * (_POW[:, 0] - 1), _POW[:, 0] * _POW[:, 1],
                      _POW[:, 1] * (_POW[:, 1] - 1)], dtype=float)


@njit(cache=True)
def _scalar_tables_nb(coef, centre, scale, x):
    """:func:`scalar_tables`: per element the monomials' rows at all its points stacked,
    (6P, 21), times its coefficients (one BLAS product), then the scale factors."""
    E, P = x.shape[0], x.shape[1]
    T = np.empty((E, P, 6, NLOC))
    mono = np.empty((6 * P, NLOC))
    out = np.empty((6 * P, NLOC))
    px, py = np.zeros(DEGREE + 3), np.zeros(DEGREE + 3)          # index k + 2: ξᵏ; 0, 1: zero
    fac = np.empty((6, NLOC))                                    # s^(dof order − derivative order)
    sk = np.empty(5)                                             # s^k, k = −2 … 2
    rows = (0, 1, 1, 2, 2, 2)
    for e in range(E):
        s = scale[e]
        sk[0], sk[1], sk[2], sk[3], sk[4] = 1.0 / (s * s), 1.0 / s, 1.0, s, s * s
        for r in range(6):
            for c in range(NLOC):
                fac[r, c] = sk[_DOF_ORDER[c] - rows[r] + 2]
        for p in range(P):
            xi = (x[e, p, 0] - centre[e, 0]) / s
            eta = (x[e, p, 1] - centre[e, 1]) / s
            px[2], py[2] = 1.0, 1.0
            for k in range(3, DEGREE + 3):
                px[k], py[k] = px[k - 1] * xi, py[k - 1] * eta
            b = 6 * p
            for m in range(NLOC):
                i, j = _POW[m, 0], _POW[m, 1]
                mono[b, m] = px[i + 2] * py[j + 2]
                mono[b + 1, m] = _MONO_FAC[0, m] * px[i + 1] * py[j + 2]
                mono[b + 2, m] = _MONO_FAC[1, m] * px[i + 2] * py[j + 1]
                mono[b + 3, m] = _MONO_FAC[2, m] * px[i] * py[j + 2]
                mono[b + 4, m] = _MONO_FAC[3, m] * px[i + 1] * py[j + 1]
                mono[b + 5, m] = _MONO_FAC[4, m] * px[i + 2] * py[j]
        np.dot(mono, coef[e], out)
        for p in range(P):
            for r in range(6):
                for c in range(NLOC):
                    T[e, p, r, c] = out[6 * p + r, c] * fac[r, c]
    return T


def _skmesh(mesh):
    from skfem import MeshTri
    if isinstance(mesh, MeshTri):
        return mesh, None
    return mesh.skfem(), mesh


class ShellSpace:
    """Argyris C¹ quintics for u₁, u₂, w on one triangle mesh, with one quadrature rule.

    Parameters
    ----------
    mesh : SheetMesh or skfem.MeshTri
        A :mod:`dcone_fem.mesh` sheet mesh (its ``tip`` is kept) or a plain scikit-fem
        triangle mesh (the tip is then the vertex nearest the origin).
    intorder : int
        Degree of the triangle quadrature (scikit-fem's rules): 8 (16 points) by
        default, see the module docstring.
    rim_band : (R, halfwidth), optional
        As :class:`dcone_fem.space.PlateSpace`: the elements with a vertex within
        ``halfwidth`` of the circle ρ = R (or straddling it) integrate the rim term on a
        second rule of degree ``rim_intorder`` (the rim law is a ring of width ξ,
        comparable to the elements); every other element integrates it on the standard
        rule.  Both rules are kept as :attr:`rim_rules`.
    """

    def __init__(self, mesh, intorder: int = 8, rim_band=None, rim_intorder: int = 12):
        from skfem.quadrature import get_quadrature
        from skfem.refdom import RefTri
        m, sheet = _skmesh(mesh)
        self.skmesh, self.mesh = m, sheet
        self.intorder = int(intorder)
        p = m.p.T                                   # (N, 2)
        self.p = p
        nv, nf = p.shape[0], m.facets.shape[1]
        self.nv, self.nf = nv, nf
        self.nc = 6 * nv + nf                       # dofs per component
        self.n = 3 * self.nc
        self.offsets = (0, self.nc, 2 * self.nc)
        self.off_u1, self.off_u2, self.off_w = self.offsets
        self.tip = int(sheet.tip) if sheet is not None else int(np.argmin(np.hypot(p[:, 0], p[:, 1])))
        t = m.t.T                                   # (E, 3), scikit-fem's local order
        self.t = t
        t2f = m.t2f.T                               # (E, 3)
        E = t.shape[0]
        # -- local dofs of a component: 6 per vertex, then the 3 edges -------------------
        ldofs = np.concatenate([6 * t[:, [k]] + np.arange(6)[None, :] for k in range(3)] + [6 * nv + t2f], 1)
        self.ldofs = ldofs.astype(np.int64)         # (E, 21)
        self.edofs = np.hstack([self.ldofs + o for o in self.offsets])   # (E, 63)
        # -- facet normals (Morley convention) -------------------------------------------
        self.normals = facet_normals(self.skmesh)
        # -- element bases in centred, scaled coordinates ------------------------------
        P = p[t]                                    # (E, 3, 2)
        centre = P.mean(1)
        edges = np.stack([P[:, 1] - P[:, 0], P[:, 2] - P[:, 1], P[:, 0] - P[:, 2]], 1)
        scale = np.linalg.norm(edges, axis=2).max(1)
        self.centre, self.scale = centre, scale
        mids = 0.5 * (p[m.facets[0]] + p[m.facets[1]])              # (F, 2)
        A = np.zeros((E, NLOC, NLOC))
        xv = (P - centre[:, None]) / scale[:, None, None]
        mv = _monomials(xv[..., 0], xv[..., 1])                      # (E, 3, 6, 21)
        A[:, :18] = mv.reshape(E, 18, NLOC)
        xm = (mids[t2f] - centre[:, None]) / scale[:, None, None]    # (E, 3, 2)
        mm = _monomials(xm[..., 0], xm[..., 1])
        nrm = self.normals[:, t2f].transpose(1, 2, 0)                # (E, 3, 2)
        A[:, 18:] = nrm[..., 0, None] * mm[:, :, 1] + nrm[..., 1, None] * mm[:, :, 2]
        self.coef = np.linalg.inv(A)                                 # (E, 21, 21)
        # -- quadrature -------------------------------------------------------------
        Xr, Wr = get_quadrature(RefTri, self.intorder)               # (2, Q), (Q,)
        J0, J1 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
        self.Xq = P[:, None, 0] + Xr[0][None, :, None] * J0[:, None] + Xr[1][None, :, None] * J1[:, None]
        det = np.abs(J0[:, 0] * J1[:, 1] - J0[:, 1] * J1[:, 0])
        self.dx = det[:, None] * Wr[None, :]                         # (E, Q)
        self.area_t = 0.5 * det
        self.T = scalar_tables(self.coef, centre, scale, self.Xq)    # (E, Q, 6, 21)
        #: P1 hat functions (barycentric coordinates) of the local vertices at the points
        self.P1 = np.stack([1.0 - Xr[0] - Xr[1], Xr[0], Xr[1]], -1)  # (Q, 3)
        # -- the rim term's rules ------------------------------------------------------
        self.rim_std = np.ones(E, dtype=bool)
        self.rim_elems = np.zeros(0, dtype=np.int64)
        if rim_band is not None:
            R, hw = rim_band
            rho = np.hypot(p[:, 0], p[:, 1])[t]
            band = np.flatnonzero(np.any(np.abs(rho - R) < hw, axis=1)
                                  | ((rho.min(1) < R) & (rho.max(1) > R)))
            self.rim_elems = band
            self.rim_std[band] = False
        self.rim_intorder = int(rim_intorder)
        std = np.flatnonzero(self.rim_std)
        self.rim_rules = [RimRule(std, np.ascontiguousarray(self.T[std, :, 0, :]), self.dx[std],
                                  self.Xq[std], self.P1)]
        if len(self.rim_elems):
            b = self.rim_elems
            Xb, Wb = get_quadrature(RefTri, self.rim_intorder)
            Pb = P[b]
            Xqb = (Pb[:, None, 0] + Xb[0][None, :, None] * (Pb[:, None, 1] - Pb[:, None, 0])
                   + Xb[1][None, :, None] * (Pb[:, None, 2] - Pb[:, None, 0]))
            Tb = scalar_tables(self.coef[b], centre[b], scale[b], Xqb)[:, :, 0, :]
            self.rim_rules.append(RimRule(b, np.ascontiguousarray(Tb), det[b, None] * Wb[None, :], Xqb,
                                          np.stack([1.0 - Xb[0] - Xb[1], Xb[0], Xb[1]], -1)))

    @cached_property
    def vandermonde_cond(self) -> np.ndarray:
        """The 2-norm condition number of each element's Vandermonde matrix (E,) (that of
        its inverse, :attr:`coef`)."""
        return np.linalg.cond(self.coef)

    # -- dofs ----------------------------------------------------------------------------
    def vertex_dof(self, component: int, name: str, vertices) -> np.ndarray:
        """Global index of the vertex dof ``name`` (:data:`VERTEX_DOFS`) of ``component``
        (0: u₁, 1: u₂, 2: w) at ``vertices``."""
        return self.offsets[component] + 6 * np.asarray(vertices, dtype=np.int64) + VERTEX_DOFS.index(name)

    def facet_dof(self, component: int, facets) -> np.ndarray:
        """Global index of the edge-normal-derivative dof u_n of ``component`` on ``facets``."""
        return self.offsets[component] + 6 * self.nv + np.asarray(facets, dtype=np.int64)

    @property
    def tip_w(self) -> int:
        return int(self.vertex_dof(2, "u", self.tip))

    # -- interpolation -------------------------------------------------------------------
    def interpolate(self, f) -> np.ndarray:
        """Argyris dofs (length :attr:`nc`) of a smooth scalar field: ``f(x, y)`` returns
        the six arrays (f, f_x, f_y, f_xx, f_xy, f_yy) at the points."""
        m = self.skmesh
        out = np.zeros(self.nc)
        vals = f(m.p[0], m.p[1])
        for k in range(6):
            out[6 * np.arange(self.nv) + k] = np.broadcast_to(vals[k], (self.nv,))
        mid = 0.5 * (m.p[:, m.facets[0]] + m.p[:, m.facets[1]])
        v = f(mid[0], mid[1])
        out[6 * self.nv:] = v[1] * self.normals[0] + v[2] * self.normals[1]
        return out

    def interpolate_map(self, f1, f2, f3) -> np.ndarray:
        """Full dof vector of the displacement (u₁, u₂, w), each given as for
        :meth:`interpolate`."""
        return np.concatenate([self.interpolate(f) for f in (f1, f2, f3)])

    # -- evaluation ----------------------------------------------------------------------
    def local(self, U: np.ndarray) -> np.ndarray:
        """Element dofs (E, 3, 21)."""
        return U[self.edofs].reshape(-1, 3, NLOC)

    def derivatives(self, U: np.ndarray) -> np.ndarray:
        """(u, ∂ₓu, ∂ᵧu, ∂ₓₓu, ∂ₓᵧu, ∂ᵧᵧu) of each component at every quadrature
        point: (E, Q, 6, 3)."""
        ne, nq = self.dx.shape
        loc = np.swapaxes(self.local(U), 1, 2)                         # (E, 21, 3)
        return np.matmul(self.T.reshape(ne, nq * 6, NLOC), loc).reshape(ne, nq, 6, 3)

    def quantities(self, U: np.ndarray) -> np.ndarray:
        """The densities' z = (g₁, g₂, h₁₁, h₁₂, h₂₂) at every quadrature point (E, Q, 15)."""
        return _z_of(self.derivatives(U))

    def vertex_positions(self, U: np.ndarray) -> np.ndarray:
        """Deformed vertex positions X + u (N, 3)."""
        v = np.column_stack([U[self.vertex_dof(c, "u", np.arange(self.nv))] for c in range(3)])
        v[:, :2] += self.p
        return v

    def per_triangle(self, dq: np.ndarray) -> np.ndarray:
        """Triangle averages of a density given at the quadrature points (E, Q)."""
        return (dq * self.dx).sum(1) / self.area_t

    def dof_scales(self) -> np.ndarray:
        """h^−k for every dof (n,): k the order of its derivative (0 for the values, 1
        for the gradients and the edge normal derivatives, 2 for the second
        derivatives), h the mean length of the edges at the vertex, or the edge's
        length; as :class:`ShellEnergy` ``dof_scale`` it makes the unknown of a
        derivative dof ∂^k u the length h^k ∂^k u."""
        m = self.skmesh
        ln = np.linalg.norm(m.p[:, m.facets[0]] - m.p[:, m.facets[1]], axis=0)
        hv = (np.bincount(m.facets[0], ln, self.nv) + np.bincount(m.facets[1], ln, self.nv)) \
            / (np.bincount(m.facets[0], None, self.nv) + np.bincount(m.facets[1], None, self.nv))
        order = np.array([0, 1, 1, 2, 2, 2])
        one = np.concatenate([(hv[:, None] ** -order[None, :]).ravel(), 1.0 / ln])
        return np.tile(one, 3)

    def rim_positions(self, U: np.ndarray, rule: RimRule) -> np.ndarray:
        """Deformed positions φ = X + u at the points of one rim rule (E_r, Q_r, 3)."""
        loc = U[self.edofs[rule.elems]].reshape(-1, 3, NLOC)          # (E_r, 3, 21)
        x = np.matmul(rule.T0, np.swapaxes(loc, 1, 2))
        x[..., :2] += rule.Xq
        return x

    def lump(self, rule: RimRule, fq: np.ndarray, out: np.ndarray) -> None:
        """Add to ``out`` (N, c) the integrals of per-point densities ``fq`` (E_r, Q_r, c)
        of one rule against the P1 hat functions of the vertices (their sum is the
        integral: the hat functions are a partition of unity)."""
        loc = np.einsum("eqc,qa,eq->eac", fq, rule.P1, rule.dx)
        t = self.t[rule.elems]
        for a in range(3):
            np.add.at(out, t[:, a], loc[:, a])


@dataclass(frozen=True, eq=False)
class RimRule:
    """One quadrature rule of the rim term: its elements, the Argyris values there
    ``T0`` (E_r, Q_r, 21), the weights ``dx`` (E_r, Q_r), the reference points ``Xq``
    (E_r, Q_r, 2) and the P1 hat functions of the elements' vertices ``P1`` (Q_r, 3)."""

    elems: np.ndarray
    T0: np.ndarray
    dx: np.ndarray
    Xq: np.ndarray
    P1: np.ndarray


def _z_of(Z: np.ndarray) -> np.ndarray:
    z = Z[..., 1:6, :].reshape(Z.shape[:-2] + (NZ,)).copy()
    z[..., 0] += 1.0                # g₁ = e₁ + ∂₁u
    z[..., 4] += 1.0                # g₂ = e₂ + ∂₂u
    return z


def boundary_facets_where(space: ShellSpace, pred) -> np.ndarray:
    """Boundary facets whose two end points satisfy ``pred(x, y)`` (a bool array)."""
    m = space.skmesh
    bf = m.boundary_facets()
    a, b = m.p[:, m.facets[0, bf]], m.p[:, m.facets[1, bf]]
    return bf[pred(a[0], a[1]) & pred(b[0], b[1])]


def clamp_dofs(space: ShellSpace, facets, components=(0, 1, 2), stretch_free: bool = False) -> dict:
    """{dof: 0} clamping the axis-parallel straight boundary edges ``facets``: the trace
    φ = X (u and its tangential first and second derivatives at the edges' vertices) and
    the normal derivative ∂_nφ = n (u_n, and at the vertices ∂_n u and its tangential
    derivative) of every component in ``components``; the normal–normal second
    derivative stays free.

    ``stretch_free=True`` holds only the *direction* of the material fibre ∂_nφ (the
    Kirchhoff–Love clamp: position and normal held), not its length: the normal
    derivative of the normal in-plane component stays free.  Holding the length too
    pins the fibre's stretch at the edge, which the continuum energy does not see (it
    has no ∂_n of the stretch), so the discrete solution gets an element-wide boundary
    layer and converges only as O(h) (measured on the end-moment strip)."""
    m = space.skmesh
    facets = np.asarray(facets)
    verts = np.unique(m.facets[:, facets])
    d = m.p[:, m.facets[1, facets]] - m.p[:, m.facets[0, facets]]
    tol = 1e-12 * np.abs(d).max()
    if np.all(np.abs(d[0]) <= tol):             # edges along y: normal x
        trace, normal, ncomp = ("u", "u_y", "u_yy"), ("u_x", "u_xy"), 0
    elif np.all(np.abs(d[1]) <= tol):           # edges along x: normal y
        trace, normal, ncomp = ("u", "u_x", "u_xx"), ("u_y", "u_xy"), 1
    else:
        raise ValueError("clamp_dofs needs edges parallel to x or to y")
    fixed = {}
    for c in components:
        names = trace if (stretch_free and c == ncomp) else trace + normal
        for nm in names:
            fixed.update({int(i): 0.0 for i in space.vertex_dof(c, nm, verts)})
        if not (stretch_free and c == ncomp):
            fixed.update({int(i): 0.0 for i in space.facet_dof(c, facets)})
    return fixed


def mirror_fixed_dofs(space: ShellSpace) -> dict:
    """{dof: 0} of the mirror symmetry y → −y on the line y = 0 of a half mesh
    (module docstring): u₁, w even (u_y, u_xy at the vertices, u_n on the edges),
    u₂ odd (u, u_x, u_xx, u_yy at the vertices)."""
    scale = float(np.abs(space.p).max())
    fac = boundary_facets_where(space, lambda x, y: np.abs(y) <= 1e-12 * scale)
    if len(fac) == 0:
        raise ValueError("the half mesh has no edges on the mirror line y = 0")
    verts = np.unique(space.skmesh.facets[:, fac])
    fixed = {}
    for c in (0, 2):
        for nm in ("u_y", "u_xy"):
            fixed.update({int(i): 0.0 for i in space.vertex_dof(c, nm, verts)})
        fixed.update({int(i): 0.0 for i in space.facet_dof(c, fac)})
    for nm in ("u", "u_x", "u_xx", "u_yy"):
        fixed.update({int(i): 0.0 for i in space.vertex_dof(1, nm, verts)})
    return fixed


@dataclass
class EdgeCouple:
    """A dead couple of ``moment`` per unit reference length on the straight boundary
    edges ``facets``, about the edges' own axis: the potential −m ∫ θ ds, θ the angle of
    the material fibre ∂_nφ (n the reference outward normal, constant along the edge)
    in the plane spanned by n and e_z, counted from n towards +z.  θ is continued from
    ``theta_ref`` (branch cut at θ_ref ± π): set it to the last equilibrium's end angle
    while the end turns by more than π (:meth:`angles`).

    θ is the rotation about the edge's axis only: an end that tilts out of the (n, e_z)
    plane can pass the projection through zero and lower the potential by πm per unit
    length.  On a whole-width strip rolled by Newton steps of Δθ = π/2 this happens near
    θ = 2π; the mirror half strip (no twist, no lateral bending) follows the planar
    branch to the closed ring (tests/test_shell.py)."""

    space: ShellSpace
    facets: np.ndarray
    moment: float
    theta_ref: float = 0.0
    npoints: int = 6

    def __post_init__(self):
        sp_ = self.space
        m = sp_.skmesh
        f = np.asarray(self.facets, dtype=np.int64)
        self.facets = f
        self.elems = m.f2t[0, f]
        a, b = m.p[:, m.facets[0, f]].T, m.p[:, m.facets[1, f]].T        # (F, 2)
        x, w = np.polynomial.legendre.leggauss(self.npoints)
        s = 0.5 * (x + 1.0)
        pts = a[:, None] + s[None, :, None] * (b - a)[:, None]
        length = np.linalg.norm(b - a, axis=1)
        self.ds = 0.5 * w[None, :] * length[:, None]                      # (F, P)
        nrm = sp_.normals[:, f].T                                         # (F, 2) outward
        self.n = nrm
        e = self.elems
        T = scalar_tables(sp_.coef[e], sp_.centre[e], sp_.scale[e], pts)   # (F, P, 6, 21)
        self.Tn = nrm[:, None, 0, None] * T[:, :, 1] + nrm[:, None, 1, None] * T[:, :, 2]  # ∂_n

    def _ac(self, U):
        loc = self.space.local(U)[self.elems]                             # (F, 3, 21)
        dn = np.einsum("fpi,fci->fpc", self.Tn, loc)                      # ∂_n u (F, P, 3)
        n = self.n[:, None, :]
        a = 1.0 + n[..., 0] * dn[..., 0] + n[..., 1] * dn[..., 1]         # ∂_nφ · n
        c = dn[..., 2]                                                    # ∂_nφ · e_z
        return a, c

    def angles(self, U) -> np.ndarray:
        """θ at the edge quadrature points (F, P)."""
        a, c = self._ac(U)
        ca, sa = math.cos(self.theta_ref), math.sin(self.theta_ref)
        return self.theta_ref + np.arctan2(ca * c - sa * a, ca * a + sa * c)

    def energy(self, U, order: int = 0):
        """The potential; with ``order`` 1 also the local gradient (F, 63), with 2 also
        the local Hessians (F, 63, 63)."""
        th = self.angles(U)
        V = -self.moment * float(np.sum(th * self.ds))
        if order == 0:
            return V
        a, c = self._ac(U)
        r2 = a * a + c * c
        ta, tc = -c / r2, a / r2                                          # ∂θ/∂(a, c)
        n = self.n
        F = len(self.facets)
        # d(a, c)/d(local dofs): a ← n₁ ∂_n u₁ + n₂ ∂_n u₂, c ← ∂_n w
        wts = -self.moment * self.ds
        coef = np.zeros(a.shape + (3,))
        coef[..., 0] = ta * n[:, None, 0]
        coef[..., 1] = ta * n[:, None, 1]
        coef[..., 2] = tc
        g = np.einsum("fp,fpc,fpi->fci", wts, coef, self.Tn).reshape(F, 3 * NLOC)
        if order == 1:
            return V, g
        taa, tcc, tac = 2 * a * c / r2 ** 2, -2 * a * c / r2 ** 2, (c * c - a * a) / r2 ** 2
        Ja = np.zeros((F, 1, 3))
        Ja[:, 0, :2] = n
        Jc = np.array([0.0, 0.0, 1.0])
        JaJa = Ja[..., :, None] * Ja[..., None, :]                             # (F, 1, 3, 3)
        JaJc = Ja[..., :, None] * Jc[None, None, None, :]
        Hac = (taa[..., None, None] * JaJa + tcc[..., None, None] * np.outer(Jc, Jc)
               + tac[..., None, None] * (JaJc + np.swapaxes(JaJc, -1, -2)))
        K = np.einsum("fp,fpcd,fpi,fpj->fcidj", wts, Hac, self.Tn, self.Tn).reshape(F, 3 * NLOC, 3 * NLOC)
        return V, g, K


class ShellPattern(ElementPattern):
    """CSR pattern of the shell Hessian on the free dofs (the shared
    :class:`lattice.sparse.ElementPattern` on the (E, 63) element dofs, with the same
    arrays)."""

    def __init__(self, space: ShellSpace, free: np.ndarray):
        # the attributes of ElementPattern (one block), built without its sort of all
        # E·63² entries: every dof of a vertex or an edge (a node) has the same row, the
        # sorted free dofs of the node's elements, so the rows are built once per node
        # and the slots looked up in them (compiled)
        self.free = np.asarray(free, bool).copy()
        self.n_full = len(self.free)
        red = -np.ones(self.n_full, dtype=np.int64)
        red[self.free] = np.arange(int(self.free.sum()))
        self.n = int(self.free.sum())
        ed = red[space.edofs]                                       # (E, 63), −1 where fixed
        enodes = np.hstack([space.t, space.nv + space.skmesh.t2f.T]).astype(np.int64)   # (E, 6)
        indptr, indices, slots = _pattern_nb(ed, enodes, _LOCAL_NODE, space.nv + space.nf, self.n)
        self.indices = indices.astype(np.int32)
        self.indptr = indptr.astype(np.int32)
        self.nnz = int(indptr[-1])
        self.slots = [slots]

    def assemble(self, K: np.ndarray) -> sp.csr_matrix:
        return super().assemble([K])


#: the element node (0–2 its vertices, 3–5 its edges) of each of the 63 local dofs
_LOCAL_NODE = np.tile(np.r_[np.repeat(np.arange(3), 6), 3 + np.arange(3)], 3).astype(np.int64)


@njit(cache=True)
def _pattern_nb(ed, enodes, lnode, n_nodes, n):
    """CSR structure (indptr, indices sorted per row) of the Hessian of the elements'
    reduced dofs ``ed`` (E, m; −1 fixed) and the data slot of every local entry (E, m²,
    int32; −1 where its row or column is fixed).  ``enodes`` (E, k): each element's nodes;
    ``lnode`` (m,): the node (0…k−1) of each local dof; the rows of a node's dofs are
    alike: the free dofs of the elements at the node."""
    E, m = ed.shape
    k_nodes = enodes.shape[1]
    # node → (element, local node) incidence
    ptr = np.zeros(n_nodes + 1, np.int64)
    for e in range(E):
        for k in range(k_nodes):
            ptr[enodes[e, k] + 1] += 1
    for v in range(n_nodes):
        ptr[v + 1] += ptr[v]
    inc_e = np.empty(ptr[n_nodes], np.int64)
    inc_k = np.empty(ptr[n_nodes], np.int64)
    fill = ptr[:-1].copy()
    for e in range(E):
        for k in range(k_nodes):
            v = enodes[e, k]
            inc_e[fill[v]] = e
            inc_k[fill[v]] = k
            fill[v] += 1
    # each node's columns, sorted
    stamp = -np.ones(n, np.int64)
    cptr = np.zeros(n_nodes + 1, np.int64)
    for v in range(n_nodes):
        c = 0
        for p in range(ptr[v], ptr[v + 1]):
            e = inc_e[p]
            for j in range(m):
                d = ed[e, j]
                if d >= 0 and stamp[d] != v:
                    stamp[d] = v
                    c += 1
        cptr[v + 1] = cptr[v] + c
    cols = np.empty(cptr[n_nodes], np.int64)
    stamp[:] = -1
    for v in range(n_nodes):
        c = cptr[v]
        for p in range(ptr[v], ptr[v + 1]):
            e = inc_e[p]
            for j in range(m):
                d = ed[e, j]
                if d >= 0 and stamp[d] != v:
                    stamp[d] = v
                    cols[c] = d
                    c += 1
        cols[cptr[v]:cptr[v + 1]] = np.sort(cols[cptr[v]:cptr[v + 1]])
    # rows: the node of each free dof
    row_node = -np.ones(n, np.int64)
    for e in range(E):
        for i in range(m):
            r = ed[e, i]
            if r >= 0:
                row_node[r] = enodes[e, lnode[i]]
    indptr = np.zeros(n + 1, np.int64)
    for r in range(n):
        v = row_node[r]
        indptr[r + 1] = indptr[r] + cptr[v + 1] - cptr[v]
    if indptr[n] >= 2 ** 31:
        raise ValueError("more than 2**31 Hessian nonzeros")
    indices = np.empty(indptr[n], np.int64)
    for r in range(n):
        v = row_node[r]
        indices[indptr[r]:indptr[r + 1]] = cols[cptr[v]:cptr[v + 1]]
    # slots: within the row of node v, column d sits at pos[d]
    slots = np.full((E, m * m), -1, np.int32)
    pos = np.zeros(n, np.int64)
    for v in range(n_nodes):
        for c in range(cptr[v], cptr[v + 1]):
            pos[cols[c]] = c - cptr[v]
        for p in range(ptr[v], ptr[v + 1]):
            e, k = inc_e[p], inc_k[p]
            for i in range(m):
                r = ed[e, i]
                if lnode[i] != k or r < 0:
                    continue
                base = indptr[r]
                for j in range(m):
                    d = ed[e, j]
                    if d >= 0:
                        slots[e, i * m + j] = base + pos[d]
    return indptr, indices, slots


class ShellEnergy(HeldDofsEnergy):
    """Total energy of the Koiter shell on a :class:`ShellSpace` as a function of the
    free dofs, with the interface of :class:`dcone_fem.forms.PlateEnergy`:
    ``fun_grad(q)``, ``hessian(q, convex=False)`` (CSR on the free dofs), ``full``,
    ``reduce``, ``terms_full`` (keys stretch, bend, rim, load, total), ``reaction``,
    ``rim_forces``, ``fields``; fixed dofs as a dict {index: value}.

    Parameters
    ----------
    space : ShellSpace
    material : Material
        κ, κ_G, Yh, ν (:mod:`dcone_fem.material`).
    rim : dcone_fem.forms.RimLaw, optional
        The rim contact, the plate's law applied to the deformed position φ = X + u:
        E_r = ∫ U_rim(φ(X)) / A₀ dA on the space's :attr:`ShellSpace.rim_rules` (the
        rim band's high-degree rule, the standard rule elsewhere), exactly as
        :class:`dcone_fem.forms.PlateEnergy` integrates it on (X + u, w).  None: no rim.
    fixed : dict {dof index: value}
    tip_force : float
        Downward point force on the tip (potential +F·w(tip)).
    pressure : float
        Dead uniform pressure along +z (potential −q ∫ w dA).
    couples : sequence of EdgeCouple
    dof_scale : array (space.n,), optional
        The free unknowns q are the dofs divided by these, U = dof_scale · q (the
        objective's coordinates: ``full``, ``reduce``, ``fun_grad`` and ``hessian`` are
        in them; everything on full dof vectors is not).  :meth:`ShellSpace.dof_scales`
        makes the unknown of a derivative dof of order k a length, h^k ∂^k u (h the
        local mesh size), so that a Newton step cap and a force tolerance mean the same
        for every dof and the Hessian's diagonal spans decades less.
    """

    #: energy, gradient, element Hessians and the assembly by the compiled kernels (False:
    #: the numpy references, for the tests)
    compiled = True

    def __init__(self, space: ShellSpace, material, fixed: dict | None = None, tip_force: float = 0.0,
                 pressure: float = 0.0, couples=(), pattern: ShellPattern | None = None, rim=None,
                 dof_scale=None):
        self.space, self.material, self.rim = space, material, rim
        self.pressure = float(pressure)
        self.couples = list(couples)
        free = self._hold(space.n, fixed, tip_force)
        if pattern is None or not np.array_equal(pattern.free, free):
            pattern = ShellPattern(space, free)
        self.pattern = pattern
        self.tip_w = space.tip_w
        self.dof_scale = None if dof_scale is None else np.asarray(dof_scale, float)
        self._sq = None if dof_scale is None else self.dof_scale[free]
        #: the Voigt matrices of the compiled kernels, and each element's dof scales
        self._Dm, self._Kb = membrane_matrix(material), bending_matrix(material)
        self._se = (self.dof_scale[space.edofs] if self.dof_scale is not None
                    else np.ones(space.edofs.shape))

    # -- dof vectors ---------------------------------------------------------------------
    def full(self, q: np.ndarray) -> np.ndarray:
        U = np.empty(self.space.n)
        U[self.free] = q if self._sq is None else q * self._sq
        U[self.fixed_idx] = self.fixed_val
        return U

    def reduce(self, U: np.ndarray) -> np.ndarray:
        return U[self.free].copy() if self._sq is None else U[self.free] / self._sq

    # -- the rim ---------------------------------------------------------------------------
    def _rim(self, U: np.ndarray, order: int, convex: bool = False):
        """The rim term on every rim rule: order 0 the energy; 1 (energy, [(elems, local
        gradients (E_r, 63))]); 2 [(elems, local Hessians (E_r, 63, 63))] on the elements
        with an active point (z > 0; the law is zero below the rim plane), ``convex``:
        each point's 3×3 Hessian by its positive semidefinite part (the concave top
        of the ring), as the plate does."""
        if order == 2:
            return self._rim_element_hessians(U, convex)
        rim = self.rim
        s = 1.0 / rim.area_per_node
        E, out = 0.0, []
        for rule in self.space.rim_rules:
            if not len(rule.elems):
                continue
            x = self.space.rim_positions(U, rule)
            shp = x.shape[:2]
            flat = x.reshape(-1, 3)
            if order == 0:
                E += s * float(np.sum(rim_energy(flat, rim.R, rim.Cp, rim.xi).reshape(shp) * rule.dx))
                continue
            if order == 1:
                Uq, dU = rim_gradient(flat, rim.R, rim.Cp, rim.xi)
                E += s * float(np.sum(Uq.reshape(shp) * rule.dx))
                G = s * dU.reshape(shp + (3,)) * rule.dx[..., None]
                gl = np.matmul(np.swapaxes(rule.T0, 1, 2), G)                  # (E_r, 21, 3)
                out.append((rule.elems, np.swapaxes(gl, 1, 2).reshape(-1, 3 * NLOC)))
        return E if order == 0 else (E, out)

    def _vertex_heights(self) -> np.ndarray:
        return self.space.vertex_dof(2, "u", np.arange(self.space.nv))

    def _rim_heights(self, U: np.ndarray):
        """The points of every rim rule (:meth:`HeldDofsEnergy._rim_heights`): the
        height φ₃ there is the Argyris interpolant of the element's 21 dofs of u₃."""
        for rule in self.space.rim_rules:
            if not len(rule.elems):
                continue
            T = rule.T0
            dofs = self.space.edofs[rule.elems].reshape(-1, 3, NLOC)[:, 2]
            dofs = np.broadcast_to(dofs[:, None, :], T.shape)
            yield self.space.rim_positions(U, rule).reshape(-1, 3), dofs.reshape(-1, NLOC), T.reshape(-1, NLOC)

    def _rim_element_hessians(self, U: np.ndarray, convex: bool) -> list:
        """[(elements, K (A, 63, 63))]: the rim term's element Hessians by numpy, from
        :meth:`_rim_point_hessians` (``convex``: each point's by its positive
        semidefinite part; the compiled path's reference)."""
        out = []
        for rule, act_e, Hr in self._rim_point_hessians(U):
            if convex:
                lam, V = np.linalg.eigh(Hr)
                Hr = np.einsum("...ij,...j,...kj->...ik", V, np.maximum(lam, 0.0), V)
            T0 = rule.T0[act_e]                                              # (A, Q, 21)
            Tt = np.ascontiguousarray(np.swapaxes(T0, 1, 2))                 # (A, 21, Q)
            K = np.empty((len(act_e), 3, NLOC, 3, NLOC))
            for c in range(3):
                for d in range(c, 3):
                    Kcd = np.matmul(Tt, Hr[..., c, d, None] * T0)
                    K[:, c, :, d, :] = Kcd
                    if d != c:
                        K[:, d, :, c, :] = np.swapaxes(Kcd, 1, 2)
            out.append((rule.elems[act_e], K.reshape(-1, 3 * NLOC, 3 * NLOC)))
        return out

    def rim_forces(self, U: np.ndarray) -> np.ndarray:
        """Force of the rim on the sheet lumped to vertices (N, 3): −∂U_rim/∂φ per area
        A₀, integrated against the P1 hat functions on each rim rule (as
        :meth:`dcone_fem.forms.PlateEnergy.rim_forces`); their sum is the total rim force."""
        sp_, rim = self.space, self.rim
        out = np.zeros((sp_.nv, 3))
        if rim is None:
            return out
        for rule in sp_.rim_rules:
            if not len(rule.elems):
                continue
            x = sp_.rim_positions(U, rule)
            _, dU = rim_gradient(x.reshape(-1, 3), rim.R, rim.Cp, rim.xi)
            sp_.lump(rule, -dU.reshape(x.shape) / rim.area_per_node, out)
        return out

    def rim_density(self, U: np.ndarray) -> np.ndarray:
        """Rim energy per reference area, per triangle (T,)."""
        sp_, rim = self.space, self.rim
        out = np.zeros(len(sp_.t))
        if rim is None:
            return out
        for rule in sp_.rim_rules:
            if not len(rule.elems):
                continue
            x = sp_.rim_positions(U, rule)
            u = rim_energy(x.reshape(-1, 3), rim.R, rim.Cp, rim.xi).reshape(x.shape[:2])
            out[rule.elems] = (u * rule.dx).sum(1) / sp_.area_t[rule.elems] / rim.area_per_node
        return out

    # -- energy --------------------------------------------------------------------------
    def terms_full(self, U: np.ndarray) -> dict:
        """Energy by mechanism for a full dof vector (keys stretch, bend, rim, load, total)."""
        sp_ = self.space
        Z = sp_.derivatives(U)
        z = _z_of(Z)
        Wm = membrane_density(z, self.material, 0)[0]
        Wb = bending_density(z, self.material, 0)[0]
        e = {"stretch": float(np.sum(Wm * sp_.dx)), "bend": float(np.sum(Wb * sp_.dx)),
             "rim": self._rim(U, 0) if self.rim is not None else 0.0}
        load = self.tip_force_load * U[self.tip_w]
        if self.pressure:
            load -= self.pressure * float(np.sum(Z[..., 0, 2] * sp_.dx))
        load += sum(c.energy(U) for c in self.couples)
        e["load"] = load
        e["total"] = e["stretch"] + e["bend"] + e["rim"] + load
        return e

    def fun_grad_full(self, U: np.ndarray):
        """Total energy and its gradient with respect to every dof (fixed ones included)."""
        sp_ = self.space
        if self.compiled:
            En, loc = _energy_grad_nb(sp_.T, sp_.local(U), sp_.dx, self._Dm, self._Kb, self.pressure)
            E = float(np.sum(En))
        else:
            E, loc = self._elastic_fun_grad(U)
        for c in self.couples:
            Ec, gc = c.energy(U, 1)
            E += Ec
            np.add.at(loc, c.elems, gc)
        if self.rim is not None:
            Er, parts = self._rim(U, 1)
            E += Er
            for elems, gl in parts:
                loc[elems] += gl                                  # each rule's elements are distinct
        g = np.bincount(sp_.edofs.ravel(), loc.ravel(), minlength=sp_.n)
        E += self.tip_force_load * U[self.tip_w]
        g[self.tip_w] += self.tip_force_load
        self.n_fev += 1
        return E, g

    def _elastic_fun_grad(self, U: np.ndarray):
        """The membrane, bending and pressure terms in numpy (the compiled kernel's
        reference): energy and local gradients (E, 63)."""
        sp_ = self.space
        Z = sp_.derivatives(U)
        z = _z_of(Z)
        Wm, gm, _, _ = membrane_density(z, self.material, 1, full=False)
        Wb, gb, _, _, _ = bending_density(z, self.material, 1)
        gb[..., :6] += gm
        dx = sp_.dx
        E = float(np.sum((Wm + Wb) * dx))
        G = np.zeros(Z.shape)                                     # (E, Q, 6, 3)
        G[..., 1:6, :] = (gb * dx[..., None]).reshape(Z.shape[:2] + (5, 3))
        if self.pressure:
            E -= self.pressure * float(np.sum(Z[..., 0, 2] * dx))
            G[..., 0, 2] -= self.pressure * dx
        ne, nq = dx.shape
        loc = np.matmul(np.swapaxes(sp_.T.reshape(ne, nq * 6, NLOC), 1, 2), G.reshape(ne, nq * 6, 3))
        return E, np.swapaxes(loc, 1, 2).reshape(-1, 3 * NLOC)

    def point_hessians(self, U: np.ndarray, convex: bool = False) -> np.ndarray:
        """Hessian of the density in z at every quadrature point, times the weight
        (E, Q, 15, 15)."""
        z = self.space.quantities(U)
        H = bending_density(z, self.material, 2, convex)[2]
        H[..., :6, :6] += membrane_density(z, self.material, 2, convex, full=False)[2]
        H *= self.space.dx[..., None, None]
        return H

    def element_hessians(self, U: np.ndarray, convex: bool = False) -> np.ndarray:
        """Element matrices (E, 63, 63) in the local order (component, local dof).

        ``convex=True``: the modified Hessian for Newton steps far from a minimum — the
        membrane's geometric stiffness by the positive part of N, the bending part by its
        Gauss–Newton term (:mod:`dcone_fem.shell_density`), the rim law's 3×3 Hessian
        by its positive part; PSD when K is."""
        sp_ = self.space
        if self.compiled:
            K = _element_hessians_nb(sp_.T, sp_.local(U), sp_.dx, self._Dm, self._Kb, bool(convex))
        else:
            K = _contract(sp_.T, self.point_hessians(U, convex))   # the numpy reference
        for c in self.couples:
            np.add.at(K, c.elems, c.energy(U, 2)[2])             # an element may carry two edges
        if self.rim is not None and self.compiled:
            for rule, act, Hq in self._rim_point_hessians(U):
                K[rule.elems[act]] += _rim_hessians_nb(rule.T0, Hq, act, bool(convex))
        elif self.rim is not None:
            for elems, Kr in self._rim(U, 2, convex):
                K[elems] += Kr
        return K

    def _rim_point_hessians(self, U: np.ndarray):
        """[(rule, act, Hq)] for every rim rule with an active point (z > 0; the law is
        zero below the rim plane): ``act`` the rule's elements with one, ``Hq`` (A, Q, 3, 3)
        the rim law's Hessians at their points times the weights (zero where inactive)."""
        rim = self.rim
        out = []
        for rule in self.space.rim_rules:
            if not len(rule.elems):
                continue
            x = self.space.rim_positions(U, rule)
            act = np.flatnonzero(np.any(x[..., 2] > 0, axis=1))
            if not len(act):
                continue
            xa = x[act].reshape(-1, 3)
            Hr = np.zeros((len(xa), 3, 3))
            on = np.flatnonzero(xa[:, 2] > 0)
            Hr[on] = rim_hessian(xa[on], rim.R, rim.Cp, rim.xi)
            w = rule.dx[act] / rim.area_per_node
            out.append((rule, act, Hr.reshape(len(act), -1, 3, 3) * w[:, :, None, None]))
        return out

    # -- objective on free dofs ------------------------------------------------------------
    def fun_grad(self, q: np.ndarray):
        E, g = self.fun_grad_full(self.full(q))
        return E, (g[self.free] if self._sq is None else g[self.free] * self._sq)

    def hessian(self, q: np.ndarray, convex: bool = False):
        """The (convexified) Hessian on the free dofs, in the scaled unknowns (CSR):
        compiled, every element matrix added straight into the pattern's data."""
        U, pt = self.full(q), self.pattern
        slots = pt.slots[0]
        if not self.compiled:
            data = _assemble_nb(self.element_hessians(U, convex), slots, self._se, pt.nnz)
        else:
            sp_ = self.space
            data = np.zeros(pt.nnz)
            _hessian_data_nb(sp_.T, sp_.local(U), sp_.dx, self._Dm, self._Kb, bool(convex), slots, self._se, data)
            for c in self.couples:
                _scatter_nb(c.energy(U, 2)[2], c.elems, slots, self._se, data)
            if self.rim is not None:
                for rule, act, Hq in self._rim_point_hessians(U):
                    _rim_data_nb(rule.T0, Hq, act, bool(convex), rule.elems, slots, self._se, data)
        self.n_hev += 1
        return pt.matrix(data)

    # -- reactions and fields ----------------------------------------------------------------
    def fields(self, U: np.ndarray) -> dict:
        """Per-triangle fields with the FvK plate's names (:data:`lattice.files.CELL_FIELDS`):
        ``stretch_density``, ``bend_density``, ``rim_density`` (energy per reference
        area), ``stress_xx/yy/xy`` (second Piola–Kirchhoff resultant N),
        ``curvature_model`` = −tr b, ``gauss_model`` = det b (in the reference metric;
        the Gaussian curvature is det b / det(∇φᵀ∇φ))."""
        sp_ = self.space
        z = sp_.quantities(U)
        Wm, _, _, N = membrane_density(z, self.material, 0)
        Wb, _, _, b, _ = bending_density(z, self.material, 0)
        out = {"stretch_density": sp_.per_triangle(Wm), "bend_density": sp_.per_triangle(Wb),
               "rim_density": self.rim_density(U)}
        for i, k in enumerate(("stress_xx", "stress_yy", "stress_xy")):
            out[k] = sp_.per_triangle(N[..., i])
        out["curvature_model"] = -sp_.per_triangle(b[..., 0] + b[..., 1])
        out["gauss_model"] = sp_.per_triangle(b[..., 0] * b[..., 1] - b[..., 2] ** 2)
        return out


def _contract(T: np.ndarray, Hp: np.ndarray) -> np.ndarray:
    """K (E, 63, 63) = Σ_q Bᵀ H_q B, B the map from an element's dofs to z at point q
    (rows 1–5 of the tables T for each component), H_q the (15, 15) point Hessians
    (weights included); numpy batched products."""
    ne, nq = Hp.shape[:2]
    T5 = T[:, :, 1:6, :]                                      # (E, Q, 5, 21)
    Tt = np.ascontiguousarray(np.swapaxes(T5.reshape(ne, nq * 5, NLOC), 1, 2))   # (E, 21, Q·5)
    # z index = 3 r + c (r: derivative, c: component)  →  H[e, q, r, c, s, d]
    H6 = Hp.reshape(ne, nq, 5, 3, 5, 3)
    K = np.empty((ne, 3, NLOC, 3, NLOC))
    for c in range(3):
        for d in range(c, 3):
            Y = np.matmul(np.ascontiguousarray(H6[:, :, :, c, :, d]), T5)   # (E, Q, 5, 21)
            Kcd = np.matmul(Tt, Y.reshape(ne, nq * 5, NLOC))                # (E, 21, 21)
            K[:, c, :, d, :] = Kcd
            if d != c:
                K[:, d, :, c, :] = np.swapaxes(Kcd, 1, 2)
    return K.reshape(ne, 3 * NLOC, 3 * NLOC)


# -- compiled element kernels (numba) --------------------------------------------------------
# One element at a time, serial: on the shared 2-core machine a parallel loop over
# elements (colour by colour, so that no two threads add to one entry) lost to the
# serial one whenever other jobs ran (the waiting thread spins on the core the working
# one needs: 0.83 s against 0.47 s per Hessian at load 10), and two Python threads on a
# nogil kernel, each into its own copy of the data, gained nothing at load 5 (0.100 s
# against 0.091 s: one core free, and a second 23 MB array to clear and add).  The Hessian kernels
# accumulate the upper triangle and mirror it (exactly symmetric element matrices); the
# assembling ones add each element matrix, scaled by s_e s_eᵀ, straight into the CSR data
# through the pattern's slots, so the (E, 63, 63) element matrices are never stored.

@njit(cache=True, inline="always")
def _point_z(Te, q, loce, z):
    """z = (g₁, g₂, h₁₁, h₁₂, h₂₂) at point q of one element: tables Te (Q, 6, 21), dofs
    loce (3, 21)."""
    for r in range(5):
        for c in range(3):
            acc = 0.0
            for j in range(NLOC):
                acc += Te[q, 1 + r, j] * loce[c, j]
            z[3 * r + c] = acc
    z[0] += 1.0
    z[4] += 1.0


@njit(cache=True)
def _element_matrix(Te, loce, dxe, Dm, Kb, convex, Ke, z, H, Y, t5, wk):
    """Ke (63, 63) ← Σ_q Bᵀ H_q B of one element (B the map from its dofs to z at point
    q, H_q the point Hessian of :func:`dcone_fem.shell_density.point_hessian_ws`);
    z, H, Y (5, 3, 63), t5 (5, 21), wk: scratch."""
    for i in range(3 * NLOC):
        for j in range(3 * NLOC):
            Ke[i, j] = 0.0
    for q in range(dxe.shape[0]):
        _point_z(Te, q, loce, z)
        point_hessian_ws(z, Dm, Kb, convex, dxe[q], H, wk)
        for r in range(5):
            for j in range(NLOC):
                t5[r, j] = Te[q, 1 + r, j]
        # Y[r, c, 21 d + j] = Σ_s H[3r + c, 3s + d] T[1 + s, j]   (d >= c)
        for r in range(5):
            for c in range(3):
                a = 3 * r + c
                for d in range(c, 3):
                    h0, h1, h2, h3, h4 = H[a, d], H[a, 3 + d], H[a, 6 + d], H[a, 9 + d], H[a, 12 + d]
                    for j in range(NLOC):
                        Y[r, c, NLOC * d + j] = (h0 * t5[0, j] + h1 * t5[1, j] + h2 * t5[2, j]
                                                 + h3 * t5[3, j] + h4 * t5[4, j])
        # K[(c, i), col] += Σ_r T[1 + r, i] Y[r, c, col]   (upper triangle: col >= (c, i))
        for c in range(3):
            for i in range(NLOC):
                row = NLOC * c + i
                t0, t1, t2, t3, t4 = t5[0, i], t5[1, i], t5[2, i], t5[3, i], t5[4, i]
                for col in range(row, 3 * NLOC):
                    Ke[row, col] += (t0 * Y[0, c, col] + t1 * Y[1, c, col] + t2 * Y[2, c, col]
                                     + t3 * Y[3, c, col] + t4 * Y[4, c, col])
    for i in range(3 * NLOC):
        for j in range(i):
            Ke[i, j] = Ke[j, i]


@njit(cache=True, inline="always")
def _scatter(Ke, sl, se, data):
    """data[slot] += s_i s_j Ke[i, j] for one element (slot −1: a fixed row or column)."""
    m = se.shape[0]
    for i in range(m):
        si = se[i]
        for j in range(m):
            k = sl[i * m + j]
            if k >= 0:
                data[k] += Ke[i, j] * si * se[j]


@njit(cache=True)
def _element_hessians_nb(T, loc, dx, Dm, Kb, convex):
    """The compiled :meth:`ShellEnergy.element_hessians` (no couples, no rim): K (E, 63, 63)
    of the elements with dofs ``loc`` (E, 3, 21)."""
    ne = dx.shape[0]
    K = np.empty((ne, 3 * NLOC, 3 * NLOC))
    z, H, wk = np.empty(NZ), np.empty((NZ, NZ)), np.empty(WORK_SHAPE)
    Y, t5 = np.empty((5, 3, 3 * NLOC)), np.empty((5, NLOC))
    for e in range(ne):
        _element_matrix(T[e], loc[e], dx[e], Dm, Kb, convex, K[e], z, H, Y, t5, wk)
    return K


@njit(cache=True)
def _hessian_data_nb(T, loc, dx, Dm, Kb, convex, slots, se, data):
    """data += Σ_e (s_e s_eᵀ) ∘ K_e, the elastic element matrices of
    :func:`_element_hessians_nb` (never stored)."""
    Ke = np.empty((3 * NLOC, 3 * NLOC))
    z, H, wk = np.empty(NZ), np.empty((NZ, NZ)), np.empty(WORK_SHAPE)
    Y, t5 = np.empty((5, 3, 3 * NLOC)), np.empty((5, NLOC))
    for e in range(dx.shape[0]):
        _element_matrix(T[e], loc[e], dx[e], Dm, Kb, convex, Ke, z, H, Y, t5, wk)
        _scatter(Ke, slots[e], se[e], data)


@njit(cache=True)
def _energy_grad_nb(T, loc, dx, Dm, Kb, pressure):
    """Per element the energy Σ_q w_q (W_m + W_b − p w) (E,) and its gradient in the local
    dofs (E, 63), the elements' dofs ``loc`` (E, 3, 21)."""
    ne, nq = dx.shape
    En = np.zeros(ne)
    G = np.zeros((ne, 3 * NLOC))
    z, gz = np.empty(NZ), np.empty(NZ)
    for e in range(ne):
        Ge = G[e]
        for q in range(nq):
            _point_z(T[e], q, loc[e], z)
            En[e] += point_energy_grad(z, Dm, Kb, dx[e, q], gz)
            for c in range(3):
                g0, g1, g2, g3, g4 = gz[c], gz[3 + c], gz[6 + c], gz[9 + c], gz[12 + c]
                for j in range(NLOC):
                    Ge[NLOC * c + j] += (g0 * T[e, q, 1, j] + g1 * T[e, q, 2, j] + g2 * T[e, q, 3, j]
                                         + g3 * T[e, q, 4, j] + g4 * T[e, q, 5, j])
            if pressure != 0.0:
                wq = 0.0
                for j in range(NLOC):
                    wq += T[e, q, 0, j] * loc[e, 2, j]
                pw = pressure * dx[e, q]
                En[e] -= pw * wq
                for j in range(NLOC):
                    Ge[2 * NLOC + j] -= pw * T[e, q, 0, j]
    return En, G


@njit(cache=True, inline="always")
def _psd3(A, V):
    """A (3, 3) symmetric ← its positive semidefinite part, in place (unchanged when it
    is positive definite; otherwise its cyclic Jacobi eigendecomposition with the
    negative eigenvalues set to zero); V (3, 3) scratch."""
    d2 = A[0, 0] * A[1, 1] - A[0, 1] * A[0, 1]
    det = (A[0, 0] * (A[1, 1] * A[2, 2] - A[1, 2] * A[1, 2]) - A[0, 1] * (A[0, 1] * A[2, 2] - A[1, 2] * A[0, 2])
           + A[0, 2] * (A[0, 1] * A[1, 2] - A[1, 1] * A[0, 2]))
    if A[0, 0] > 0.0 and d2 > 0.0 and det > 0.0:
        return
    for i in range(3):
        for j in range(3):
            V[i, j] = 1.0 if i == j else 0.0
    for sweep in range(30):
        off = A[0, 1] * A[0, 1] + A[0, 2] * A[0, 2] + A[1, 2] * A[1, 2]
        dia = A[0, 0] * A[0, 0] + A[1, 1] * A[1, 1] + A[2, 2] * A[2, 2]
        if off <= 1e-36 * dia or off == 0.0:
            break
        for p in range(2):
            for q in range(p + 1, 3):
                apq = A[p, q]
                if apq == 0.0:
                    continue
                theta = 0.5 * (A[q, q] - A[p, p]) / apq
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(3):                    # A ← A P
                    akp, akq = A[k, p], A[k, q]
                    A[k, p], A[k, q] = c * akp - s * akq, s * akp + c * akq
                for k in range(3):                    # A ← Pᵀ A
                    apk, aqk = A[p, k], A[q, k]
                    A[p, k], A[q, k] = c * apk - s * aqk, s * apk + c * aqk
                for k in range(3):                    # V ← V P
                    vkp, vkq = V[k, p], V[k, q]
                    V[k, p], V[k, q] = c * vkp - s * vkq, s * vkp + c * vkq
    l0, l1, l2 = max(A[0, 0], 0.0), max(A[1, 1], 0.0), max(A[2, 2], 0.0)
    for i in range(3):
        for j in range(i, 3):
            v = l0 * V[i, 0] * V[j, 0] + l1 * V[i, 1] * V[j, 1] + l2 * V[i, 2] * V[j, 2]
            A[i, j] = v
            A[j, i] = v


@njit(cache=True, inline="always")
def _rim_matrix(T0e, Hqe, convex, Ke, Hp, V):
    """Ke (63, 63) ← Σ_q T0_q T0_qᵀ ⊗ H_q of one element: T0e (Q, 21) the values of the
    basis, Hqe (Q, 3, 3) the rim law's weighted point Hessians (``convex``: their
    positive semidefinite parts); Hp, V (3, 3) scratch.  Each (c, d) block is the
    symmetric Σ_q H_q[c, d] t tᵀ: its upper triangle is accumulated, then mirrored."""
    nq = T0e.shape[0]
    for i in range(3 * NLOC):
        for j in range(3 * NLOC):
            Ke[i, j] = 0.0
    for q in range(nq):
        for c in range(3):
            for d in range(3):
                Hp[c, d] = Hqe[q, c, d]
        if convex:
            _psd3(Hp, V)
        h00, h01, h02, h11, h12, h22 = Hp[0, 0], Hp[0, 1], Hp[0, 2], Hp[1, 1], Hp[1, 2], Hp[2, 2]
        if h00 == 0.0 and h01 == 0.0 and h02 == 0.0 and h11 == 0.0 and h12 == 0.0 and h22 == 0.0:
            continue
        for i in range(NLOC):
            ti = T0e[q, i]
            for j in range(i, NLOC):
                p = ti * T0e[q, j]
                Ke[i, j] += h00 * p
                Ke[i, NLOC + j] += h01 * p
                Ke[i, 2 * NLOC + j] += h02 * p
                Ke[NLOC + i, NLOC + j] += h11 * p
                Ke[NLOC + i, 2 * NLOC + j] += h12 * p
                Ke[2 * NLOC + i, 2 * NLOC + j] += h22 * p
    for c in range(3):                     # the blocks above the diagonal are symmetric too
        for d in range(c + 1, 3):
            for i in range(NLOC):
                for j in range(i):
                    Ke[NLOC * c + i, NLOC * d + j] = Ke[NLOC * c + j, NLOC * d + i]
    for i in range(3 * NLOC):
        for j in range(i):
            Ke[i, j] = Ke[j, i]


@njit(cache=True)
def _rim_hessians_nb(T0, Hq, act, convex):
    """The rim term's element matrices (A, 63, 63) of :func:`_rim_matrix` on the elements
    ``act`` of a rim rule (T0 its tables, Hq (A, Q, 3, 3) as ``act``)."""
    na = len(act)
    K = np.empty((na, 3 * NLOC, 3 * NLOC))
    Hp, V = np.empty((3, 3)), np.empty((3, 3))
    for a in range(na):
        _rim_matrix(T0[act[a]], Hq[a], convex, K[a], Hp, V)
    return K


@njit(cache=True)
def _rim_data_nb(T0, Hq, act, convex, elems, slots, se, data):
    """data += Σ (s_e s_eᵀ) ∘ K_e, K_e the rim matrices of :func:`_rim_matrix` on the
    elements ``act`` of a rim rule (``elems`` its elements, T0 its tables, Hq as ``act``)."""
    Ke = np.empty((3 * NLOC, 3 * NLOC))
    Hp, V = np.empty((3, 3)), np.empty((3, 3))
    for a in range(len(act)):
        r = act[a]
        _rim_matrix(T0[r], Hq[a], convex, Ke, Hp, V)
        _scatter(Ke, slots[elems[r]], se[elems[r]], data)


@njit(cache=True)
def _scatter_nb(K, elems, slots, se, data):
    """data += Σ_k (s_e s_eᵀ) ∘ K[k], e = elems[k] (repeats allowed)."""
    for k in range(len(elems)):
        e = elems[k]
        _scatter(K[k], slots[e], se[e], data)


def _assemble_nb(K, slots, scale_e, nnz):
    """CSR data of Σ_e (s_e s_eᵀ) ∘ K_e through the pattern's slot map (−1: fixed)."""
    data = np.zeros(nnz)
    _scatter_nb(K, np.arange(len(K)), slots, scale_e, data)
    return data
