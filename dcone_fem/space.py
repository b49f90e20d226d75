"""The discrete space of the plate: in-plane displacement u by P2 Lagrange, deflection w
by the Morley element, on one scikit-fem mesh and one quadrature rule.

DOF layout of the global vector U (length :attr:`PlateSpace.n`)::

    U = [ u₁ (P2 dofs) | u₂ (P2 dofs) | w (Morley dofs) ]

Morley dofs are the vertex values of w and, per edge, the normal derivative ∂w/∂n at the
edge midpoint, n the unit normal of scikit-fem's convention: for an interior edge with
vertices i < j, n = rot₋₉₀(p_i − p_j); on the border, the outward normal.

P2 for u makes sym∇u piecewise linear, the same degree as the Morley ∇w, so the
membrane strain e = sym∇u + ½∇w⊗∇w can vanish on a nearly developable shape (P1 u
locks: the sheet then cannot bend without stretching).

At every quadrature point the space hands the energy densities twelve quantities,

    Q = [u₁, ∂ₓu₁, ∂ᵧu₁,  u₂, ∂ₓu₂, ∂ᵧu₂,  w, ∂ₓw, ∂ᵧw, ∂ₓₓw, ∂ₓᵧw, ∂ᵧᵧw],

each linear in the element's 18 local dofs through the tables :attr:`Bu` (for each
u component) and :attr:`Bw`.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import scipy.sparse as sp

from lattice.sparse import ElementPattern

from lattice.scene import OptionError

__all__ = ["PlateSpace", "HessianPattern", "prolong", "QU1", "QU2", "QW", "NQ", "ELEMENTS"]

QU1, QU2, QW = slice(0, 3), slice(3, 6), slice(6, 12)
NQ = 12
#: the discretisations of w (and the membrane quadrature) and their standard-rule degree:
#: "morley" integrates every term on the 3-point degree-2 rule, which is exact for the
#: linear membrane stiffness of P2 u (its strain is linear), for the constant Morley
#: curvatures and for a pressure on the quadratic w, and under-integrates only the
#: quartic ½∇w⊗∇w part of the FvK membrane energy — the part that makes the
#: P2/Morley pair lock (membrane locking: a piecewise-quadratic ½∇w⊗∇w cannot be
#: matched by the piecewise-linear sym∇u, so a nearly isometric bending state is charged
#: spurious stretching).  "morley-full" is the same pair with the 6-point degree-4 rule,
#: which integrates the FvK energy exactly and locks; kept as the reference.
ELEMENTS = ("morley", "morley-full")
INTORDER = {"morley": 2, "morley-full": 4}


def facet_normals(m) -> np.ndarray:
    """Unit normal (2, F) of every edge of the scikit-fem mesh ``m``: (d_y, −d_x) of the
    edge vector d, turned outward on the border (away from the opposite vertex).  The
    orientation of the normal-derivative dofs of every element built on it (Morley,
    Argyris)."""
    lo, hi = m.p[:, m.facets[0]], m.p[:, m.facets[1]]
    d = lo - hi
    n = np.vstack([d[1], -d[0]]) / np.linalg.norm(d, axis=0)
    bf = m.boundary_facets()
    mid = 0.5 * (lo[:, bf] + hi[:, bf])
    cen = m.p[:, m.t[:, m.f2t[0, bf]]].mean(axis=1)
    flip = np.sum(n[:, bf] * (mid - cen), 0) < 0
    n[:, bf[flip]] *= -1
    return n


class PlateSpace:
    """Bases, DOF maps and quadrature tables of one mesh.

    Parameters
    ----------
    mesh : SheetMesh
        The checked mesh (``dcone_fem.mesh``).
    element : str
        Discretisation, one of :data:`ELEMENTS`: Morley w and P2 u, with the standard
        quadrature of degree :data:`INTORDER` [element].
    intorder : int, optional
        Override that degree (4: exact for the quartic membrane energy of the FvK
        strain; 2: the locking-free selective rule of ``"morley"``).
    rim_band : (R, halfwidth), optional
        Elements with a vertex within ``halfwidth`` of the circle ρ = R get a second,
        high-degree quadrature (``rim_intorder``) for the rim term: the rim law is a ring
        of width ξ, comparable to the elements, and a low-order rule makes the discrete
        energy corrugated (the sheet then slides over quadrature points, not over a ring).
    """

    def __init__(self, mesh, element: str = "morley", intorder: int | None = None, rim_band=None,
                 rim_intorder: int = 12):
        from skfem import Basis, ElementTriMorley, ElementTriP1, ElementTriP2
        if element not in ELEMENTS:
            raise OptionError(f"unknown element {element!r}; available: {ELEMENTS}")
        intorder = INTORDER[element] if intorder is None else int(intorder)
        self.intorder = intorder
        self.mesh, self.element = mesh, element
        m = mesh.skfem()
        self.skmesh = m
        # an ElementGlobal (Morley) instance must not be shared between meshes
        self.bu = Basis(m, ElementTriP2(), intorder=intorder)
        self.bw = Basis(m, ElementTriMorley(), intorder=intorder)
        self.bp1 = Basis(m, ElementTriP1(), intorder=intorder)
        self.nu_ = self.bu.N
        self.nw = self.bw.N
        self.n = 2 * self.nu_ + self.nw
        self.off_u1, self.off_u2, self.off_w = 0, self.nu_, 2 * self.nu_
        eu, ew = self.bu.element_dofs.T, self.bw.element_dofs.T   # (E, 6)
        self.edofs = np.hstack([eu, eu + self.nu_, ew + 2 * self.nu_]).astype(np.int64)  # (E, 18)
        self.Bu = np.stack([np.stack([np.asarray(b[0]), b[0].grad[0], b[0].grad[1]], -1)
                            for b in self.bu.basis], -1)              # (E, Q, 3, 6)
        self.Bw = np.stack([np.stack([np.asarray(b[0]), b[0].grad[0], b[0].grad[1], b[0].hess[0, 0],
                                      b[0].hess[0, 1], b[0].hess[1, 1]], -1)
                            for b in self.bw.basis], -1)              # (E, Q, 6, 6)
        self.P1 = np.stack([np.asarray(b[0]) for b in self.bp1.basis], -1)  # (E, Q, 3)
        self.dx = np.asarray(self.bu.dx)                               # (E, Q) weights
        xq = np.asarray(self.bu.global_coordinates())                      # (2, E, Q)
        self.Xq = np.moveaxis(xq, 0, -1)                               # (E, Q, 2)
        self.area_t = self.dx.sum(1)                                   # (T,)
        self.vu = np.asarray(self.bu.nodal_dofs[0])                    # u dof of each vertex
        self.vw = np.asarray(self.bw.nodal_dofs[0]) + self.off_w       # w dof of each vertex
        self.fw = np.asarray(self.bw.facet_dofs[0]) + self.off_w       # w dof of each edge
        self.tip = mesh.tip
        #: (E, 3) vertices of each element in the order of its local P1 basis functions;
        #: scikit-fem sorts each element's vertex indices, so this is not ``mesh.t``
        self.tri_local = np.ascontiguousarray(m.t.T)
        self._normals = None
        E = len(mesh.t)
        self.rim_std = np.ones(E, dtype=bool)      # elements whose rim term uses the basic rule
        self.rim_elems = np.zeros(0, dtype=np.int64)
        if rim_band is not None:
            R, hw = rim_band
            rho = np.hypot(mesh.p[:, 0], mesh.p[:, 1])[mesh.t]
            band = np.flatnonzero(np.any(np.abs(rho - R) < hw, axis=1)
                                  | ((rho.min(1) < R) & (rho.max(1) > R)))
            if len(band):
                self.rim_elems = band
                self.rim_std[band] = False
                ru = Basis(m, ElementTriP2(), intorder=rim_intorder, elements=band)
                rw = Basis(m, ElementTriMorley(), intorder=rim_intorder, elements=band)
                self.Ru = np.stack([np.asarray(b[0]) for b in ru.basis], -1)   # (Er, Qr, 6)
                self.Rw = np.stack([np.asarray(b[0]) for b in rw.basis], -1)
                self.rim_dx = np.asarray(ru.dx)
                self.rim_Xq = np.moveaxis(np.asarray(ru.global_coordinates()), 0, -1)
                self.rim_P1 = np.stack([np.asarray(b[0]) for b in
                                        Basis(m, ElementTriP1(), intorder=rim_intorder,
                                              elements=band).basis], -1)

    # -- evaluation -------------------------------------------------------------------
    def quantities(self, U: np.ndarray) -> np.ndarray:
        """The twelve quantities Q at every quadrature point, shape (E, Q, 12)."""
        return (self._operators["std"][0] @ U).reshape(self.dx.shape + (NQ,))

    def gather(self, G: np.ndarray) -> np.ndarray:
        """The dof vector Σ_points Gᵀ ∂Q/∂U of per-point derivatives G (E, Q, 12) with
        respect to the quantities (the transpose of :meth:`quantities`)."""
        return self._operators["std"][1] @ G.reshape(-1)

    def rim_positions(self, U: np.ndarray) -> np.ndarray:
        """Deformed positions (X + u, w) at the rim-band quadrature points (Er, Qr, 3)."""
        x = (self._operators["rim"][0] @ U).reshape(self.rim_dx.shape + (3,))
        x[..., :2] += self.rim_Xq
        return x

    def rim_gather(self, G: np.ndarray) -> np.ndarray:
        """The dof vector of per-point derivatives G (Er, Qr, 3) with respect to the
        displacements (u₁, u₂, w) at the rim-band points."""
        return self._operators["rim"][1] @ G.reshape(-1)

    @cached_property
    def _operators(self) -> dict:
        """The element tables as sparse maps from the dofs to the point quantities, and
        their transposes: ``std`` (E·Q·12, n) for :meth:`quantities`, ``rim``
        (Er·Qr·3, n) for :meth:`rim_positions` — one sparse product where three
        contractions and a bincount over the element dofs were."""
        def build(tables, elems, nk):
            E, Q = tables[0][0].shape[:2]
            row0 = (np.arange(E)[:, None] * Q + np.arange(Q)[None, :]) * nk           # (E, Q)
            r, c, v = [], [], []
            for B, k0, d0 in tables:                                                # B (E, Q, k, 6)
                k = B.shape[2]
                r.append(np.broadcast_to(row0[:, :, None, None] + k0 + np.arange(k)[:, None], B.shape).ravel())
                c.append(np.broadcast_to(self.edofs[elems][:, None, None, d0:d0 + 6], B.shape).ravel())
                v.append(B.ravel())
            A = sp.csr_matrix((np.concatenate(v), (np.concatenate(r), np.concatenate(c))),
                              shape=(E * Q * nk, self.n))
            return A, A.T.tocsr()
        out = {"std": build(((self.Bu, 0, 0), (self.Bu, 3, 6), (self.Bw, 6, 12)), slice(None), NQ)}
        if len(self.rim_elems):
            out["rim"] = build(((self.Ru[:, :, None], 0, 0), (self.Ru[:, :, None], 1, 6),
                                (self.Rw[:, :, None], 2, 12)), self.rim_elems, 3)
        return out

    def vertex_positions(self, U: np.ndarray) -> np.ndarray:
        """Deformed vertex positions (X + u, w), shape (N, 3)."""
        p = self.mesh.p
        return np.column_stack([p[:, 0] + U[self.off_u1 + self.vu], p[:, 1] + U[self.off_u2 + self.vu],
                                U[self.vw]])

    def facet_normals(self) -> np.ndarray:
        """Unit normal (2, F) of every edge in the Morley dof convention."""
        if self._normals is None:
            self._normals = facet_normals(self.skmesh)
        return self._normals

    def interpolate_w(self, f, grad_f) -> np.ndarray:
        """Morley dofs (length nw) of a smooth w: vertex values f(x, y) and the normal
        derivative grad_f(x, y) · n at edge midpoints."""
        m = self.skmesh
        out = np.zeros(self.nw)
        out[self.bw.nodal_dofs[0]] = f(m.p[0], m.p[1])
        mid = 0.5 * (m.p[:, m.facets[0]] + m.p[:, m.facets[1]])
        gx, gy = grad_f(mid[0], mid[1])
        n = self.facet_normals()
        out[self.bw.facet_dofs[0]] = gx * n[0] + gy * n[1]
        return out

    def interpolate_u(self, f) -> np.ndarray:
        """P2 dofs (length nu) of a scalar in-plane function f(x, y)."""
        x = self.bu.doflocs
        return f(x[0], x[1])

    def lump_to_vertices(self, fq: np.ndarray) -> np.ndarray:
        """Integrate per-quadrature-point densities (E, Q, c) against the P1 hat functions:
        (N, c) nodal values whose sum is the integral."""
        loc = np.einsum("eqc,eqa,eq->eac", fq, self.P1, self.dx)
        N = len(self.mesh.p)
        t = self.tri_local
        out = np.zeros((N, fq.shape[-1]))
        for a in range(3):
            np.add.at(out, t[:, a], loc[:, a])
        return out

    def per_triangle(self, dq: np.ndarray) -> np.ndarray:
        """Triangle averages of a density given at quadrature points (E, Q)."""
        return (dq * self.dx).sum(1) / self.area_t


class HessianPattern(ElementPattern):
    """Sparsity of the Hessian restricted to the free dofs, and where every local
    entry of the (E, 18, 18) element matrices lands in its CSR data (built once; the
    shared :class:`lattice.sparse.ElementPattern` on the element dofs)."""

    def __init__(self, space: PlateSpace, free: np.ndarray):
        super().__init__([space.edofs], free)

    def assemble(self, K: np.ndarray) -> sp.csr_matrix:
        return super().assemble([K])


def _grad_at(basis, dofs, x):
    """∇ of a field of ``basis`` at points x (2, n), each from the element that holds it
    (the Morley gradient jumps across edges, so no finite differences)."""
    cells = basis.mesh.element_finder(mapping=basis.mapping)(*x)
    pts = basis.mapping.invF(x[:, :, np.newaxis], tind=cells)
    g = np.zeros((2, x.shape[1]))
    for k in range(basis.Nbfun):
        phi = basis.elem.gbasis(basis.mapping, pts, k, tind=cells)[0]
        g += dofs[basis.element_dofs[k, cells]] * np.asarray(phi.grad)[:, :, 0]
    return g[0], g[1]


def prolong(U: np.ndarray, src: PlateSpace, dst: PlateSpace, mirror: bool = False) -> np.ndarray:
    """Transfer a dof vector from ``src`` to ``dst`` (another mesh of the same domain):
    u and w evaluated at the destination's P2 nodes and vertices, ∂ₙw from the source
    element's gradient at the destination's edge midpoints.  Used to restart Newton on a
    refined mesh from a coarse equilibrium.  Both meshes must cover the same polygon
    (two hexagon meshes do; two polygonal discs do not).

    ``mirror=True``: ``src`` is a half sheet y >= 0 and ``dst`` covers the full sheet; a
    destination point (x, y) takes the mirror-symmetric extension of the source state,
    u₁ and w from (x, |y|), u₂ and ∂ᵧw with the sign of y (:mod:`dcone_fem.symmetry`).
    On a destination mesh that is the half mesh plus its mirror image the transfer is
    exact."""
    Uu1, Uu2, Uw = U[:src.nu_], U[src.nu_:2 * src.nu_], U[src.off_w:]
    out = np.zeros(dst.n)

    def fold(x):
        # the sheet is star-shaped about the tip: pulling border points in by 1e-9 keeps
        # them inside the other mesh despite round-off
        x = x * (1.0 - 1e-9)
        sign = np.ones(x.shape[1])
        if mirror:
            sign = np.where(x[1] < 0, -1.0, 1.0)
            x = np.vstack([x[0], np.abs(x[1])])
        return x, sign

    x, sgn = fold(dst.bu.doflocs)
    Pu = src.bu.probes(x)
    out[:dst.nu_] = Pu @ Uu1
    out[dst.nu_:2 * dst.nu_] = sgn * (Pu @ Uu2)
    m = dst.skmesh
    w = np.zeros(dst.nw)
    w[dst.bw.nodal_dofs[0]] = src.bw.probes(fold(m.p)[0]) @ Uw
    mid, sgn = fold(0.5 * (m.p[:, m.facets[0]] + m.p[:, m.facets[1]]))
    gx, gy = _grad_at(src.bw, Uw, mid)
    n = dst.facet_normals()
    w[dst.bw.facet_dofs[0]] = gx * n[0] + sgn * gy * n[1]
    out[dst.off_w:] = w
    return out
