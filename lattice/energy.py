r"""Energy terms of the Seung–Nelson lattice, with exact gradients and Hessians.

.. math::

    E = \sum_{\rm bonds} \frac{k}{2}(|x_i - x_j| - a)^2
      + \sum_{\rm hinges} J (1 - n_1\cdot n_2)
      + \sum_i U_{\rm rim}(x_i) + F z_0

(Seung & Nelson, Phys. Rev. A 38, 1005 (1988); PHYSICS.md §2).  Each term is a pure
function of the (N, 3) positions, vectorised over bonds or hinges; its Hessian comes
as dense local blocks (B, 6, 6) or (H, 12, 12) that :class:`LatticeEnergy` scatters
into one sparse matrix over the free degrees of freedom.
"""

from __future__ import annotations

import copy
import math
import threading

import numpy as np
import scipy.sparse as sp

from .resources import run_pair
from .rim import rim_energy, rim_gradient, rim_hessian, rim_step
from .scene import OptionError, Scene
from .sparse import ElementPattern
from .sheet import Sheet
from .stress import reference_stress

try:  # the compiled assembly; the vectorised reference below is used without numba
    from . import _kernels
except ImportError:  # pragma: no cover
    _kernels = None

__all__ = ["stretch_energy", "stretch_gradient", "stretch_hessian",
           "bend_energy", "bend_gradient", "bend_hessian", "LatticeEnergy",
           "hinge_angles", "triangle_fields", "mirror_partners"]


def _skew(v):
    """[v]_× for an (M, 3) array: (M, 3, 3) with [v]_× w = v × w."""
    S = np.zeros(v.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -v[..., 2], v[..., 1]
    S[..., 1, 0], S[..., 1, 2] = v[..., 2], -v[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -v[..., 1], v[..., 0]
    return S


# --------------------------------------------------------------------- stretching
def stretch_energy(x, bonds, k, a):
    """Energy of each bond, (k/2)(r − a)², shape (B,)."""
    d = x[bonds[:, 1]] - x[bonds[:, 0]]
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    return 0.5 * k * (r - a) ** 2


def stretch_gradient(x, bonds, k, a):
    """Total stretching energy and its gradient (N, 3)."""
    d = x[bonds[:, 1]] - x[bonds[:, 0]]
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    E = 0.5 * k * np.sum((r - a) ** 2)
    f = (k * (r - a) / r)[:, None] * d
    g = np.zeros_like(x)
    g[:, 0] = np.bincount(bonds[:, 1], f[:, 0], len(x)) - np.bincount(bonds[:, 0], f[:, 0], len(x))
    g[:, 1] = np.bincount(bonds[:, 1], f[:, 1], len(x)) - np.bincount(bonds[:, 0], f[:, 1], len(x))
    g[:, 2] = np.bincount(bonds[:, 1], f[:, 2], len(x)) - np.bincount(bonds[:, 0], f[:, 2], len(x))
    return E, g


def stretch_hessian(x, bonds, k, a):
    """Local Hessians (B, 6, 6) over (x_i, x_j): [[K, −K], [−K, K]],
    K = k[(1 − a/r) I + (a/r) ê êᵀ]."""
    d = x[bonds[:, 1]] - x[bonds[:, 0]]
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    e = d / r[:, None]
    K = k * ((1.0 - a / r)[:, None, None] * np.eye(3) + (a / r)[:, None, None] * e[:, :, None] * e[:, None, :])
    H = np.empty((len(bonds), 6, 6))
    H[:, :3, :3] = K
    H[:, 3:, 3:] = K
    H[:, :3, 3:] = -K
    H[:, 3:, :3] = -K
    return H


# ----------------------------------------------------------------------- bending
def _hinge_geometry(x, hinges):
    P, Q, U, V = (x[hinges[:, i]] for i in range(4))
    m1 = np.cross(Q - P, U - P)      # triangle (p, q, u)
    m2 = np.cross(P - Q, V - Q)      # triangle (q, p, v)
    s1 = np.sqrt(np.einsum("ij,ij->i", m1, m1))
    s2 = np.sqrt(np.einsum("ij,ij->i", m2, m2))
    n1, n2 = m1 / s1[:, None], m2 / s2[:, None]
    c = np.einsum("ij,ij->i", n1, n2)
    return P, Q, U, V, n1, n2, s1, s2, c


def bend_energy(x, hinges, J):
    """Energy of each hinge, J(1 − n₁·n₂), shape (H,)."""
    *_, c = _hinge_geometry(x, hinges)
    return J * (1.0 - c)


def hinge_angles(x, hinges):
    """Signed dihedral angle of each hinge (rad): positive where the sheet bends
    towards −z (the sign that makes a cone resting on the rim negative, PHYSICS.md §4)."""
    P, Q, U, V, n1, n2, s1, s2, c = _hinge_geometry(x, hinges)
    e = Q - P
    e /= np.linalg.norm(e, axis=1)[:, None]
    s = np.einsum("ij,ij->i", np.cross(n1, n2), e)
    return np.arctan2(s, c)


def bend_gradient(x, hinges, J):
    """Total bending energy and its gradient (N, 3)."""
    P, Q, U, V, n1, n2, s1, s2, c = _hinge_geometry(x, hinges)
    E = J * np.sum(1.0 - c)
    g1 = -J * (n2 - c[:, None] * n1) / s1[:, None]     # dE/dm1
    g2 = -J * (n1 - c[:, None] * n2) / s2[:, None]     # dE/dm2
    # ∂m/∂a = [c−b]_×, ∂m/∂b = [a−c]_×, ∂m/∂c = [b−a]_× for m = (b−a)×(c−a)
    parts = (
        (0, np.cross(g1, U - Q) + np.cross(g2, Q - V)),
        (1, np.cross(g1, P - U) + np.cross(g2, V - P)),
        (2, np.cross(g1, Q - P)),
        (3, np.cross(g2, P - Q)),
    )
    g = np.zeros_like(x)
    n = len(x)
    for col, f in parts:
        idx = hinges[:, col]
        for d in range(3):
            g[:, d] += np.bincount(idx, f[:, d], n)
    return E, g


def bend_hessian(x, hinges, J):
    """Local Hessians (H, 12, 12) over the hinge nodes (p, q, u, v)."""
    P, Q, U, V, n1, n2, s1, s2, c = _hinge_geometry(x, hinges)
    nh = len(hinges)
    I3 = np.eye(3)
    outer = lambda a, b: a[:, :, None] * b[:, None, :]  # noqa: E731
    g1 = -J * (n2 - c[:, None] * n1) / s1[:, None]
    g2 = -J * (n1 - c[:, None] * n2) / s2[:, None]
    sym = outer(n1, n2) + outer(n2, n1)
    E11 = (J / s1 ** 2)[:, None, None] * (sym + c[:, None, None] * (I3 - 3.0 * outer(n1, n1)))
    E22 = (J / s2 ** 2)[:, None, None] * (sym + c[:, None, None] * (I3 - 3.0 * outer(n2, n2)))
    P1 = I3 - outer(n1, n1)
    P2 = I3 - outer(n2, n2)
    E12 = (-J / (s1 * s2))[:, None, None] * (P1 @ P2)
    J1 = np.zeros((nh, 3, 12))
    J2 = np.zeros((nh, 3, 12))
    J1[:, :, 0:3], J1[:, :, 3:6], J1[:, :, 6:9] = _skew(U - Q), _skew(P - U), _skew(Q - P)
    J2[:, :, 3:6], J2[:, :, 0:3], J2[:, :, 9:12] = _skew(V - P), _skew(Q - V), _skew(P - Q)
    J1t, J2t = J1.transpose(0, 2, 1), J2.transpose(0, 2, 1)
    cross = J1t @ E12 @ J2
    H = J1t @ E11 @ J1 + J2t @ E22 @ J2 + cross + cross.transpose(0, 2, 1)
    # second derivatives of m = a×b + b×c + c×a contracted with g: blocks −[g]_× at
    # (a,b), (b,c), (c,a) and +[g]_× at the transposed places
    for g, (ia, ib, ic) in ((g1, (0, 1, 2)), (g2, (1, 0, 3))):
        S = _skew(g)
        for r_, c_ in ((ia, ib), (ib, ic), (ic, ia)):
            H[:, 3 * r_:3 * r_ + 3, 3 * c_:3 * c_ + 3] -= S
            H[:, 3 * c_:3 * c_ + 3, 3 * r_:3 * r_ + 3] += S
    return H


# ------------------------------------------------------------------ per triangle
def triangle_fields(sheet: Sheet, x: np.ndarray, k: float, J: float, rim: tuple | None = None) -> dict:
    """Per-triangle fields of a configuration, named as in :data:`lattice.files.CELL_FIELDS`:
    stretching and bending energy density (energy per reference area; a bond or hinge
    shares its energy equally between its triangles), with ``rim = (R, Cp, ξ)`` the rim
    potential's energy density (a node's share split equally between its triangles),
    the lattice's own total curvature C_t = Σ_e θ_e |e| / (2 A_t) and its Gaussian
    curvature from the angle deficit (2π − Σ angles at a node over a third of its
    triangles' area, averaged over the triangle's corners), NaN on boundary triangles,
    which miss hinges or have a corner without a full ring of triangles; and the membrane
    stress of the springs ``stress_xx``, ``stress_yy``, ``stress_xy``, the second
    Piola–Kirchhoff resultant in the reference frame (:func:`lattice.stress.reference_stress`,
    the frame and units of the FEM's N), on every triangle."""
    T = len(sheet.triangles)
    area0 = math.sqrt(3.0) / 4.0 * sheet.a ** 2
    eb = stretch_energy(x, sheet.bonds, k, sheet.a)
    bt = sheet.bond_tris
    share = np.where(bt[:, 1] >= 0, 0.5, 1.0)
    es = np.bincount(bt[:, 0], eb * share, T)
    two = bt[:, 1] >= 0
    es += np.bincount(bt[two, 1], eb[two] * 0.5, T)
    eh = bend_energy(x, sheet.hinges, J)
    ht = sheet.hinge_tris
    ebend = np.bincount(ht[:, 0], 0.5 * eh, T) + np.bincount(ht[:, 1], 0.5 * eh, T)
    theta = hinge_angles(x, sheet.hinges)
    elen = np.linalg.norm(x[sheet.hinges[:, 1]] - x[sheet.hinges[:, 0]], axis=1)
    w = 0.5 * theta * elen
    t = sheet.triangles
    area = 0.5 * np.linalg.norm(np.cross(x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]), axis=1)
    curv = (np.bincount(ht[:, 0], w, T) + np.bincount(ht[:, 1], w, T)) / area
    # boundary triangles miss hinges: their curvature estimate is biased, mark it
    nh_per_tri = np.bincount(ht.ravel(), minlength=T)
    curv = np.where(nh_per_tri == 3, curv, np.nan)
    # angle deficit at the nodes: the three corner angles of every triangle
    N = len(x)
    P = x[t]
    ang = np.empty((T, 3))
    for c in range(3):
        u, v = P[:, (c + 1) % 3] - P[:, c], P[:, (c + 2) % 3] - P[:, c]
        ang[:, c] = np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), (u * v).sum(1))
    angle_sum = np.bincount(t.ravel(), ang.ravel(), N)
    node_area = np.bincount(t.ravel(), np.repeat(area / 3.0, 3), N)
    full_ring = np.bincount(t.ravel(), minlength=N) == 6      # an interior node of the hexagonal lattice
    K_node = np.where(full_ring, (2 * math.pi - angle_sum) / np.where(node_area > 0, node_area, np.nan), np.nan)
    S = reference_stress(x, sheet.ref, t, k, sheet.a)
    out = {"stretch_density": es / area0, "bend_density": ebend / area0,
           "stress_xx": S[:, 0, 0], "stress_yy": S[:, 1, 1], "stress_xy": S[:, 0, 1],
           "curvature_model": curv, "gauss_model": K_node[t].mean(axis=1)}
    if rim is not None:
        e_node = rim_energy(x, *rim)
        per_tri = e_node / np.maximum(np.bincount(t.ravel(), minlength=N), 1)
        out["rim_density"] = per_tri[t].sum(axis=1) / area0
    return out


# ----------------------------------------------------------------- total energy
class HessianPattern(ElementPattern):
    """Sparsity pattern of the reduced Hessian and where each local entry lands: the
    shared :class:`lattice.sparse.ElementPattern` of the bonds (6 coordinates), hinges
    (12) and nodes (3), with the per-block slot maps the compiled assembly scatters
    through (``slots_bonds``, ``slots_hinges``, ``slots_nodes``; −1: fixed)."""

    def __init__(self, sheet: Sheet, free: np.ndarray):
        ar3 = np.arange(3)
        blocks = [(3 * nodes[:, :, None] + ar3).reshape(len(nodes), -1)
                  for nodes in (sheet.bonds, sheet.hinges, np.arange(sheet.n_nodes)[:, None])]
        super().__init__(blocks, free)
        self.slots_bonds, self.slots_hinges, self.slots_nodes = self.slots
        self.mirror = None
        # the hinges in three parts: all four nodes above the mirror line y = 0, all
        # below it, and the rest.  The first two add into rows of disjoint node sets, so
        # into disjoint slots: they are assembled at the same time on two threads, then
        # the third (5 % of the hinges on the canonical sheet); the same sums in the same
        # order whatever the thread count
        y = sheet.ref[sheet.hinges, 1]
        self.hinge_parts = _three_parts(y, 0.0)
        # the mirror half sheet needs the hinges above the line and across it only (those
        # below are the mirror images of those above, _MirrorMap): the ones above in the
        # same three parts about the median x, the ones across the line last
        above, _, across = self.hinge_parts
        x = sheet.ref[sheet.hinges[above], 0]
        left, right, middle = (above[p] for p in _three_parts(x, float(np.median(x.mean(axis=1)))))
        self.half_hinge_parts = (left, right, np.concatenate([middle, across]))

    #: the last pattern built or reused on each thread, with its sheet: a chain of solves
    #: on one sheet (a sweep's worker, one scene after another) builds its pattern, its
    #: mirror map and CHOLMOD's symbolic analysis (keyed by the pattern's arrays) once
    #: instead of once a solve.  Per thread, so that two threads never share a factor.
    #: On the quick report's 2,791-node sheet that is 22 ms of pattern and 36 ms of
    #: analysis a scene; on the canonical sheet 0.26 s, 0.19 s and 0.34 s.
    _last = threading.local()

    @classmethod
    def reuse(cls, pattern, free: np.ndarray, sheet: Sheet) -> "HessianPattern":
        """``pattern``, or without one the last pattern of this thread where it was built
        for the same sheet (the same bonds, hinges and reference positions), when it has
        the same free coordinates; else a new one."""
        if pattern is None:
            last = getattr(cls._last, "entry", None)
            if last is not None and _same_sheet(last[0], sheet):
                pattern = last[1]
        pattern = super().reuse(pattern, free, sheet)
        cls._last.entry = (sheet, pattern)
        return pattern


def _three_parts(c: np.ndarray, cut: float) -> tuple:
    """The rows of ``c`` (one coordinate of each element's nodes) with every entry above
    ``cut``, with every entry below it, and the rest: the first two have disjoint nodes,
    so they add into disjoint slots of the Hessian (each part in the order given)."""
    side = np.where(c.min(axis=1) > cut, 0, np.where(c.max(axis=1) < cut, 1, 2))
    order = np.argsort(side, kind="stable").astype(np.int64)
    b = np.searchsorted(side[order], [1, 2])
    return order[:b[0]], order[b[0]:b[1]], order[b[1]:]


def _same_sheet(a: Sheet, b: Sheet) -> bool:
    """Whether two sheets have the same topology and reference positions (a pattern and
    its mirror map depend on nothing else)."""
    return a is b or (a.n_nodes == b.n_nodes and np.array_equal(a.bonds, b.bonds)
                      and np.array_equal(a.hinges, b.hinges) and np.array_equal(a.ref, b.ref))


def mirror_partners(sheet: Sheet) -> np.ndarray:
    """Index of each node's image under y → −y (itself on the line y = 0)."""
    from scipy.spatial import cKDTree
    ref = sheet.ref[:, :2]
    dist, idx = cKDTree(ref).query(ref * (1.0, -1.0))
    if np.max(dist) > 1e-9 * sheet.a:
        raise ValueError("the sheet is not mirror-symmetric about y = 0")
    return idx.astype(np.int64)


class _MirrorMap:
    """The ±1 map P from the mirror-symmetric coordinates q to the whole sheet's free
    coordinates, and where each Hessian entry of the whole sheet lands in PᵀHP.

    At a symmetric state the whole sheet's Hessian is symmetric too: its block between
    two nodes below the line is the mirror image of the block between their partners
    above it (S H_uu S, S the sign flip of y).  So PᵀHP is summed without the
    below-below entries, the above-above ones counted twice: the same matrix to
    round-off, and the hinges with every node below the line need not be assembled at
    all (:attr:`HessianPattern.half_hinge_parts`).  ``hkeep``: the whole sheet's entries
    summed, ``hslot``: where each lands, ``hweight``: its weight."""

    def __init__(self, sheet: Sheet, free_all: np.ndarray, pattern: HessianPattern):
        self.partner = mirror_partners(sheet)
        y = sheet.ref[:, 1]
        tol = 1e-9 * sheet.a
        lower, online = y < -tol, np.abs(y) <= tol
        free = free_all.copy()
        free[3 * np.flatnonzero(online) + 1] = False          # y = 0 on the line
        free[(3 * np.flatnonzero(lower)[:, None] + np.arange(3)).ravel()] = False
        self.free, self.lower, self.n = free, np.flatnonzero(lower), int(free.sum())
        red = -np.ones(3 * sheet.n_nodes, dtype=np.int64)
        red[free] = np.arange(self.n)
        coord = np.flatnonzero(free_all)
        node, comp = coord // 3, coord % 3
        src = np.where(lower[node], self.partner[node], node)
        self.col = red[3 * src + comp]                       # −1: y on the line
        self.sign = np.where(lower[node] & (comp == 1), -1.0, 1.0)
        self.gkeep = np.flatnonzero(self.col >= 0)
        # the whole sheet's CSR row r is a segment of row col[r] of PᵀHP, its columns
        # col[indices]; hkeep: the whole sheet's entries kept, hslot: where they land
        from .sparse import segment_pattern
        ip, live = pattern.indptr.astype(np.int64), np.flatnonzero(self.col >= 0)
        hindptr, hindices, _, self.hkeep, self.hslot = segment_pattern(
            self.col[pattern.indices], self.col[live], ip[live], np.diff(ip)[live], ip[live],
            self.n, pattern.nnz, compiled=pattern.compiled)
        # scale q by sqrt(multiplicity) (2 off the line, 1 on it) so that PᵀP = I: then
        # |q| measures the whole sheet's displacement and a shift μI of the reduced
        # Hessian is the whole sheet's μI, so shifted Newton takes the whole sheet's steps
        mult = np.bincount(self.col[self.gkeep], minlength=self.n).astype(float)
        self.sqrtw = np.sqrt(mult)
        self.gscale = self.sign / np.where(self.col >= 0, self.sqrtw[self.col], 1.0)
        rows = np.repeat(np.arange(pattern.n), np.diff(ip))[self.hkeep]
        cols = pattern.indices[self.hkeep]
        upper = y[node] > tol
        use = ~(lower[node[rows]] & lower[node[cols]])       # below-below: the image of above-above
        rows, cols, self.hkeep, self.hslot = rows[use], cols[use], self.hkeep[use], self.hslot[use]
        twice = np.where(upper[rows] & upper[cols], 2.0, 1.0)
        self.hweight = twice * (self.sign[rows] * self.sign[cols]) / (
            self.sqrtw[self.col[rows]] * self.sqrtw[self.col[cols]])
        self.hindices = hindices.astype(np.int32)
        self.hindptr = hindptr.astype(np.int32)


class LatticeEnergy:
    """Total energy of the sheet as a function of its free coordinates.

    Fixed degrees of freedom: the tip's x and y (the pusher sits on the axis), the
    tip's z under displacement control (held at ``tip_z``), and the y coordinate of
    the sheet vertex on +x.  The last removes the rotation about z, an exact symmetry
    of the scene, so pinning it selects one of equivalent states and biases nothing.

    Parameters
    ----------
    sheet, scene
        Topology and the scene (material, rim, load).
    tip_z : float, optional
        Held tip height (displacement control); default −ε R from the scene.
    force : float, optional
        Downward tip force (force control); then the tip's z is free.
    pattern : HessianPattern, optional
        Reused between load steps with the same fixed set.
    mirror : bool
        Restrict to states symmetric under y → −y (the buckle on the +x axis, a mirror
        line of the hexagon and of the lattice).  The free coordinates are then those of
        the nodes with y > 0 and the x, z of the nodes on the line (their y is 0); the
        nodes with y < 0 follow as mirror images.  Energy, gradient and Hessian are those
        of the whole sheet restricted to this subspace, exactly: g_q = Pᵀg, H_q = PᵀHP
        with P the map from q to the coordinates (±1/√2 off the line, so PᵀP = I).  The linear algebra is half the
        size and the rotation about z is gone with the asymmetric modes, so no pin.
    """

    def __init__(self, sheet: Sheet, scene: Scene, tip_z: float | None = None,
                 force: float | None = None, pattern: HessianPattern | None = None,
                 mirror: bool = False):
        self.sheet, self.scene = sheet, scene
        if tip_z is None and force is None:
            if scene.control == "displacement":
                tip_z = -scene.d
            else:
                force = scene.F
        if (tip_z is None) == (force is None):
            raise ValueError("give exactly one of tip_z (displacement) or force (force control)")
        self.tip_z, self.force = tip_z, force
        self.tip = sheet.centre
        self.pin = sheet.node_at(int(round(scene.Rp / scene.a)), 0)
        free = np.ones(3 * sheet.n_nodes, dtype=bool)
        free[3 * self.tip + 0] = free[3 * self.tip + 1] = False
        if tip_z is not None:
            free[3 * self.tip + 2] = False
        free[3 * self.pin + 1] = False
        self.mirror = bool(mirror)
        if self.mirror:
            self._setup_mirror(free, pattern)
        else:
            self.free = free
            self.pattern = HessianPattern.reuse(pattern, free, sheet)
        self.n = int(self.free.sum())
        self.n_fev = self.n_hev = 0

    def under_load(self, tip_z: float | None = None, force: float | None = None) -> "LatticeEnergy":
        """The same energy under another load of the same kind (the held tip height
        ``tip_z`` under displacement control, the tip ``force`` under force control): a
        shallow copy that shares the sheet, the free coordinates, the Hessian pattern and
        the mirror map, so building it costs nothing (the tangent predictor differentiates
        the gradient in the load with it)."""
        if (tip_z is None) == (force is None) or (tip_z is None) != (self.tip_z is None):
            raise ValueError("give the load this energy is under: tip_z (displacement) or force (force control)")
        out = copy.copy(self)
        out.tip_z, out.force = tip_z, force
        return out

    def _setup_mirror(self, free_all: np.ndarray, pattern):
        sheet, scene = self.sheet, self.scene
        if scene.buckle_azimuth != 0.0:
            raise OptionError("the mirror-symmetric half sheet needs the buckle on the mirror "
                             f"line y = 0 (buckle_azimuth = 0), not {scene.buckle_azimuth:g}")
        # the whole sheet's pattern serves both: the coordinates it holds that the
        # mirror fixes (y on the line) map to no reduced coordinate and drop out
        self.free_all = free_all
        self.pattern = pattern = HessianPattern.reuse(pattern, free_all, sheet)
        if pattern.mirror is None:
            pattern.mirror = _MirrorMap(sheet, free_all, pattern)
        m = pattern.mirror
        self.partner, self.lower, self.free = m.partner, m.lower, m.free

    def _reduce_hessian(self, H: sp.csr_matrix) -> sp.csr_matrix:
        m = self.pattern.mirror
        if _kernels is None:
            data = np.bincount(m.hslot, H.data[m.hkeep] * m.hweight, len(m.hindices))
        else:       # the same sums in the same order, without the (n,) temporaries
            data = np.zeros(len(m.hindices))
            _kernels.weighted_scatter(H.data, m.hkeep, m.hslot, m.hweight, data)
        return sp.csr_matrix((data, m.hindices, m.hindptr), shape=(m.n, m.n))

    # -- coordinates -----------------------------------------------------------------
    def full(self, q: np.ndarray, template: np.ndarray) -> np.ndarray:
        """(N, 3) positions from free coordinates and a template for the fixed ones."""
        X = template.reshape(-1).copy()
        X[self.free] = q / self.pattern.mirror.sqrtw if self.mirror else q
        X = X.reshape(-1, 3)
        if self.mirror:
            X[self.lower] = X[self.partner[self.lower]] * (1.0, -1.0, 1.0)
            X[self.partner == np.arange(len(X)), 1] = 0.0
        X[self.tip, :2] = 0.0
        if self.tip_z is not None:
            X[self.tip, 2] = self.tip_z
        return X

    def _z_index(self) -> np.ndarray:
        """For every node, the free coordinate that carries its z (−1: fixed)."""
        if getattr(self, "_zq", None) is None:
            n = self.sheet.n_nodes
            red = -np.ones(3 * n, dtype=np.int64)
            red[self.free] = np.arange(int(self.free.sum()))
            src = np.arange(n)
            if self.mirror:
                src = np.where(np.isin(src, self.lower), self.partner, src)
            self._zq = red[3 * src + 2]
        return self._zq

    def walls(self, q: np.ndarray, template: np.ndarray, d: np.ndarray,
              band: float = 1e-6) -> np.ndarray:
        """Free coordinates at the rim law's step (see :mod:`lattice.minimize`): the z of
        nodes within ``band``·a below the rim plane that a move along d would lift
        through it, where the step Cp/((ρ−R)⁸ + ξ⁸) is not lost in round-off
        (above 1e-12 of the barrier's height).  Returns a bool mask over q."""
        s = self.scene
        X = self.full(q, template)
        dz = self.full(q + d, template)[:, 2] - X[:, 2]
        z = X[:, 2]
        at = ((z <= 0.0) & (z > -band * s.a) & (z + dz > 0.0)
              & (rim_step(X, s.R, s.Cp, s.xi) > 1e-12 * s.Cp / s.xi ** 8))
        out = np.zeros(self.n, dtype=bool)
        idx = self._z_index()[at]
        out[idx[idx >= 0]] = True
        return out

    def held_nodes(self, held: np.ndarray | None) -> np.ndarray:
        """Nodes whose z is one of the held free coordinates (a mask over q, see
        :meth:`walls`); a mirror pair shares its coordinate, so both are returned."""
        if held is None or not held.any():
            return np.zeros(0, dtype=np.int64)
        zq = self._z_index()
        return np.flatnonzero((zq >= 0) & held[np.maximum(zq, 0)])

    def reduce(self, X: np.ndarray) -> np.ndarray:
        q = X.reshape(-1)[self.free].copy()
        return q * self.pattern.mirror.sqrtw if self.mirror else q

    # -- energy ---------------------------------------------------------------------
    def terms(self, X: np.ndarray) -> dict:
        s, sh = self.scene, self.sheet
        e = {
            "stretch": float(np.sum(stretch_energy(X, sh.bonds, s.k, sh.a))),
            "bend": float(np.sum(bend_energy(X, sh.hinges, s.J))),
            "rim": float(np.sum(rim_energy(X, s.R, s.Cp, s.xi))),
            "load": float(self.force * X[self.tip, 2]) if self.force is not None else 0.0,
        }
        e["total"] = e["stretch"] + e["bend"] + e["rim"] + e["load"]
        return e

    def gradient_full(self, X: np.ndarray):
        """Energy and gradient (N, 3) over all coordinates, fixed ones included."""
        s, sh = self.scene, self.sheet
        ur, g = rim_gradient(X, s.R, s.Cp, s.xi)
        if _kernels is None:
            Es, gs = stretch_gradient(X, sh.bonds, s.k, sh.a)
            Eb, gb = bend_gradient(X, sh.hinges, s.J)
            g = gs + gb + g
        else:       # the same formulas compiled, added into the rim's gradient
            g = np.ascontiguousarray(g, dtype=float)
            X = np.ascontiguousarray(X, dtype=float)
            Es = _kernels.bond_gradient(X, sh.bonds, float(s.k), float(sh.a), g)
            Eb = _kernels.hinge_gradient(X, sh.hinges, float(s.J), g)
        E = Es + Eb + float(ur.sum())
        if self.force is not None:
            E += self.force * X[self.tip, 2]
            g[self.tip, 2] += self.force
        return E, g

    def fun_grad(self, q: np.ndarray, template: np.ndarray):
        self.n_fev += 1
        E, g = self.gradient_full(self.full(q, template))
        if self.mirror:
            m = self.pattern.mirror
            return E, np.bincount(m.col[m.gkeep], g.reshape(-1)[self.free_all][m.gkeep]
                                  * m.gscale[m.gkeep], m.n)
        return E, g.reshape(-1)[self.free]

    def hessian(self, q: np.ndarray, template: np.ndarray) -> sp.csr_matrix:
        """Exact Hessian over the free coordinates (compiled assembly when numba is
        available, else the vectorised reference)."""
        self.n_hev += 1
        X = self.full(q, template)
        s, sh, pt = self.scene, self.sheet, self.pattern
        if _kernels is None:
            H = pt.assemble([
                stretch_hessian(X, sh.bonds, s.k, sh.a),
                bend_hessian(X, sh.hinges, s.J),
                rim_hessian(X, s.R, s.Cp, s.xi),
            ])
            return self._reduce_hessian(H) if self.mirror else H
        data = np.zeros(pt.nnz)
        _kernels.bond_hessian_scatter(X, sh.bonds, float(s.k), float(sh.a), pt.slots_bonds, data)
        # the half sheet needs no hinge below the mirror line (_MirrorMap)
        J, first, second, rest = float(s.J), *(pt.half_hinge_parts if self.mirror else pt.hinge_parts)
        run_pair(lambda: _kernels.hinge_hessian_scatter(X, sh.hinges, J, pt.slots_hinges, data, first),
                 lambda: _kernels.hinge_hessian_scatter(X, sh.hinges, J, pt.slots_hinges, data, second))
        _kernels.hinge_hessian_scatter(X, sh.hinges, J, pt.slots_hinges, data, rest)
        act = np.flatnonzero(X[:, 2] > 0)
        _kernels.scatter_blocks(rim_hessian(X[act], s.R, s.Cp, s.xi), pt.slots_nodes[act], data)
        H = pt.matrix(data)
        return self._reduce_hessian(H) if self.mirror else H

    # -- reactions ------------------------------------------------------------------
    def rim_forces(self, X: np.ndarray, held_nodes=()) -> np.ndarray:
        """Force of the rim on each node, −∂U_rim/∂x, shape (N, 3).  Nodes held at the
        law's step H(z) (:meth:`walls`) feel its reaction too: the z force that holds
        them below the rim plane, equal and opposite to the rest of the force on them."""
        s = self.scene
        f = -rim_gradient(X, s.R, s.Cp, s.xi)[1]
        held_nodes = np.asarray(held_nodes, dtype=np.int64)
        if held_nodes.size:
            g = self.gradient_full(X)[1]
            f[held_nodes, 2] += g[held_nodes, 2]
        return f

    def tip_force(self, X: np.ndarray) -> float:
        """Downward force on the tip: the reaction −∂E_int/∂z₀ (displacement control)
        or the applied force (force control)."""
        if self.force is not None:
            return float(self.force)
        s, sh = self.scene, self.sheet
        g = stretch_gradient(X, sh.bonds, s.k, sh.a)[1] + bend_gradient(X, sh.hinges, s.J)[1] \
            + rim_gradient(X, s.R, s.Cp, s.xi)[1]
        return float(-g[self.tip, 2])
