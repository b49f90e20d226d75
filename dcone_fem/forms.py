r"""The Föppl–von Kármán plate energy and its exact derivatives (PHYSICS.md §3).

With in-plane displacement u and deflection w of the flat reference X,

.. math::

    e = \operatorname{sym}\nabla u + \tfrac12 \nabla w \otimes \nabla w,

    E_s = \int \frac{Yh}{2(1-\nu^2)}\big[(1-\nu)\, e:e + \nu (\operatorname{tr} e)^2\big]\,dA,

    E_b = \int \tfrac{\kappa}{2} (\Delta w)^2 + \kappa_G \det \nabla\nabla w \; dA,

    E_r = \int U_\mathrm{rim}(X + u, w)\, / A_0 \; dA, \qquad A_0 = \tfrac{\sqrt3}{2} a^2,

where U_rim is the lattice's per-node rim law (:mod:`lattice.rim`) and A₀ the lattice's
area per node, so that both models feel the same ring.  Optional terms: a tip point force
F (potential +F·w(0), F downward) and a uniform pressure q (potential −q∫w dA, for the
plate checks).

Each term is a density of the twelve quadrature-point quantities of
:mod:`dcone_fem.space`; a density returns its value, gradient (…, 12) and Hessian
(…, 12, 12) in Q, and the assembly applies the chain rule through the linear tables
Bu, Bw.  The discrete energy is therefore differentiated exactly; the tests compare
gradient and Hessian with centred finite differences.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from lattice.resources import run_pair
from lattice.rim import rim_energy, rim_gradient, rim_hessian, rim_hessian_psd, rim_step

from . import _kernels
from ._kernels import plate_element_hessians, rim_band_hessians
from .material import Material
from .space import NQ, QU1, QU2, QW, HessianPattern, PlateSpace

__all__ = ["membrane_density", "bending_density", "rim_density", "RimLaw", "HeldDofsEnergy", "PlateEnergy"]

# indices into Q
U1, U1X, U1Y, U2, U2X, U2Y, W, WX, WY, WXX, WXY, WYY = range(12)


def psd_part_2x2(a, b, c):
    """The positive semidefinite part of the symmetric 2×2 [[a, b], [b, c]] (eigenvalues
    clipped at 0): returns its (11, 12, 22) entries."""
    m, r = 0.5 * (a + c), np.hypot(0.5 * (a - c), b)
    l1, l2 = m + r, m - r
    with np.errstate(invalid="ignore", divide="ignore"):
        P11 = np.where(r > 0, (a - l2) / (2 * r), 1.0)
        P12 = np.where(r > 0, b / (2 * r), 0.0)
        P22 = np.where(r > 0, (c - l2) / (2 * r), 0.0)
    l1p, l2p = np.maximum(l1, 0), np.maximum(l2, 0)
    return l1p * P11 + l2p * (1 - P11), (l1p - l2p) * P12, l1p * P22 + l2p * (1 - P22)


def membrane_density(Q: np.ndarray, mat: Material, order: int = 2):
    """FvK stretching energy per area and its derivatives in Q (shape (..., 12)).

    Returns (W, g, H, N) with N the membrane stress resultant (N₁₁, N₂₂, N₁₂)."""
    C = mat.Yh / (2.0 * (1.0 - mat.nu ** 2))
    nu = mat.nu
    wx, wy = Q[..., WX], Q[..., WY]
    e11 = Q[..., U1X] + 0.5 * wx * wx
    e22 = Q[..., U2Y] + 0.5 * wy * wy
    e12 = 0.5 * (Q[..., U1Y] + Q[..., U2X]) + 0.5 * wx * wy
    # W = ½ eᵀ D e in Voigt form (e11, e22, e12)
    D = 2.0 * C * np.array([[1.0, nu, 0.0], [nu, 1.0, 0.0], [0.0, 0.0, 2.0 * (1.0 - nu)]])
    e = np.stack([e11, e22, e12], -1)
    S = e @ D
    W = 0.5 * np.sum(e * S, -1)
    N = np.stack([S[..., 0], S[..., 1], 0.5 * S[..., 2]], -1)
    if order == 0:
        return W, None, None, N
    Jm = np.zeros(Q.shape[:-1] + (3, NQ))
    Jm[..., 0, U1X] = 1.0
    Jm[..., 0, WX] = wx
    Jm[..., 1, U2Y] = 1.0
    Jm[..., 1, WY] = wy
    Jm[..., 2, U1Y] = 0.5
    Jm[..., 2, U2X] = 0.5
    Jm[..., 2, WX] = 0.5 * wy
    Jm[..., 2, WY] = 0.5 * wx
    g = np.einsum("...a,...ak->...k", S, Jm)
    if order == 1:
        return W, g, None, N
    H = np.swapaxes(Jm, -1, -2) @ (D @ Jm)
    H[..., WX, WX] += S[..., 0]
    H[..., WY, WY] += S[..., 1]
    H[..., WX, WY] += 0.5 * S[..., 2]
    H[..., WY, WX] += 0.5 * S[..., 2]
    return W, g, H, N


def bending_density(Q: np.ndarray, mat: Material, order: int = 2):
    """Bending energy per area (κ/2)(Δw)² + κ_G det∇∇w and its derivatives in Q."""
    k, kg = mat.kappa, mat.kappa_G
    a, b, c = Q[..., WXX], Q[..., WXY], Q[..., WYY]
    W = 0.5 * k * (a + c) ** 2 + kg * (a * c - b * b)
    if order == 0:
        return W, None, None
    g = np.zeros(Q.shape)
    g[..., WXX] = k * (a + c) + kg * c
    g[..., WYY] = k * (a + c) + kg * a
    g[..., WXY] = -2.0 * kg * b
    if order == 1:
        return W, g, None
    H = np.zeros(Q.shape + (NQ,))
    H[..., WXX, WXX] = H[..., WYY, WYY] = k
    H[..., WXX, WYY] = H[..., WYY, WXX] = k + kg
    H[..., WXY, WXY] = -2.0 * kg
    return W, g, H


@dataclass(frozen=True)
class RimLaw:
    """The scene's rim (R, Cp, ξ) and the reference area per lattice node A₀."""

    R: float
    Cp: float
    xi: float
    area_per_node: float

    @classmethod
    def from_scene(cls, scene) -> "RimLaw":
        return cls(scene.R, scene.Cp, scene.xi, math.sqrt(3.0) / 2.0 * scene.a ** 2)

    @property
    def spacing(self) -> float:
        """The lattice spacing a whose area per node is A₀ = (√3/2) a²."""
        return math.sqrt(2.0 * self.area_per_node / math.sqrt(3.0))


def _deformed(Q, Xq):
    return np.stack([Xq[..., 0] + Q[..., U1], Xq[..., 1] + Q[..., U2], Q[..., W]], -1)


def rim_density(Q: np.ndarray, Xq: np.ndarray, rim: RimLaw, order: int = 2):
    """Rim energy per reference area U_rim(X + u, w)/A₀ and its derivatives in Q."""
    shp = Q.shape[:-1]
    x = _deformed(Q, Xq).reshape(-1, 3)
    s = 1.0 / rim.area_per_node
    if order == 0:
        return s * rim_energy(x, rim.R, rim.Cp, rim.xi).reshape(shp), None, None
    U, dU = rim_gradient(x, rim.R, rim.Cp, rim.xi)
    idx = [U1, U2, W]
    g = np.zeros(shp + (NQ,))
    g[..., idx] = s * dU.reshape(shp + (3,))
    if order == 1:
        return s * U.reshape(shp), g, None
    H = np.zeros(shp + (NQ, NQ))
    Hr = s * rim_hessian(x, rim.R, rim.Cp, rim.xi).reshape(shp + (3, 3))
    for i, a in enumerate(idx):
        for j, b in enumerate(idx):
            H[..., a, b] = Hr[..., i, j]
    return s * U.reshape(shp), g, H


class HeldDofsEnergy:
    """What every FEM energy of the d-cone shares about its unknowns and its load: the
    held (Dirichlet) dofs and the free rest, the point force on the tip's w dof and the
    reaction at a held dof.  A model's energy calls :meth:`_hold` with its number of dofs,
    the held ``{dof: value}`` and the tip force, and has ``fun_grad_full(U)`` and
    ``tip_w``."""

    def _hold(self, n: int, fixed: dict | None, tip_force: float) -> np.ndarray:
        """Set ``fixed_idx``, ``fixed_val``, ``free``, ``n_free``, ``tip_force_load`` and
        the evaluation counters; returns the free mask."""
        fixed = dict(fixed or {})
        self.fixed_idx = np.array(sorted(fixed), dtype=np.int64)
        self.fixed_val = np.array([fixed[i] for i in self.fixed_idx], dtype=float)
        free = np.ones(n, dtype=bool)
        free[self.fixed_idx] = False
        self.free, self.n_free = free, int(free.sum())
        self.tip_force_load = float(tip_force)
        self.n_fev = self.n_hev = 0
        return free

    def reaction(self, U: np.ndarray, dof: int) -> float:
        """∂E/∂U_dof of the internal energy (no point load): at a held dof, minus the
        force the constraint exerts along it."""
        _, g = self.fun_grad_full(U)
        return float(g[dof] - (self.tip_force_load if dof == self.tip_w else 0.0))

    def walls(self, q: np.ndarray, d: np.ndarray, band: float = 1e-6) -> np.ndarray:
        """Free dofs at the rim law's step (see :mod:`lattice.minimize`), by the
        lattice's rule (:meth:`lattice.energy.LatticeEnergy.walls`) on the rim's
        quadrature points: a point within ``band``·a below the rim plane that a move
        along d would lift through it, where the step Cp/((ρ−R)⁸ + ξ⁸) is not lost in
        round-off (above 1e-12 of the barrier's height), is held by the dofs that lift
        it, those whose part of its rise along d is upward.  Its height is linear in
        the dofs, z = Σ_j T_j U_j over its element's dofs j (``_rim_heights``).
        Returns a bool mask over q."""
        rim = self.rim
        if rim is None:
            return np.zeros(len(q), dtype=bool)
        U = self.full(q)
        D = self.full(d) - self.full(np.zeros_like(d))     # the change of every dof; held: 0
        out = np.zeros(len(U), dtype=bool)
        for x, dofs, T in self._rim_heights(U):
            z = x[:, 2]
            near = np.flatnonzero((z <= 0.0) & (z > -band * rim.spacing))
            if not len(near):
                continue
            rise = T[near] * D[dofs[near]]                  # each dof's part of dz
            at = ((z[near] + rise.sum(1) > 0.0)
                  & (rim_step(x[near], rim.R, rim.Cp, rim.xi) > 1e-12 * rim.Cp / rim.xi ** 8))
            out[dofs[near][at][rise[at] > 0.0]] = True
        return out[self.free]

    def _rim_heights(self, U: np.ndarray):
        """Per set of rim quadrature points: their deformed positions (M, 3), the dofs
        their height depends on (M, k) and its coefficients T (M, k), z = Σ_j T_j U_j."""
        raise NotImplementedError

    def wall_reactions(self, U: np.ndarray, held: np.ndarray | None) -> np.ndarray:
        """The z force on each vertex (N,) of the rim law's step on the dofs it holds
        (``held``, a mask over the free dofs as :meth:`walls` gives): as a wall, it
        balances the rest of the force along them, its reaction ∂E/∂U_j.  A held height
        of a vertex (the value of w there) carries that to the vertex; the slopes and
        higher derivatives, which a rigid vertical shift leaves alone, carry no net z
        force.  Added to the rim's force it restores the sheet's vertical balance."""
        heights = self._vertex_heights()
        f = np.zeros(len(heights))
        if held is None or not np.any(held):
            return f
        dofs = np.flatnonzero(self.free)[held]
        vertex = -np.ones(len(U), dtype=np.int64)
        vertex[heights] = np.arange(len(heights))
        dofs = dofs[vertex[dofs] >= 0]
        np.add.at(f, vertex[dofs], self.fun_grad_full(U)[1][dofs])
        return f

    def _vertex_heights(self) -> np.ndarray:
        """The dof of each vertex's height (N,)."""
        raise NotImplementedError


def _band_split(space, ne: int, times: dict | None = None) -> int:
    """The element where the second assembly thread of :meth:`PlateEnergy.element_hessians`
    starts, or, given the last call's ``times``, record the next one.

    The calling thread computes the rim band first, so it takes fewer of the plate's
    elements: with the plate's cost per element r (both threads' times over ne) and the
    band's b, the threads end together at m = (ne − b/r)/2.  Kept on the space (the
    energy is made anew for every load step); the split moves only the time, never a
    number of K."""
    if times is None:
        return getattr(space, "_hessian_split", ne // 2)
    rate = (times["first"] + times["second"]) / ne
    if rate > 0.0:
        space._hessian_split = int(min(ne // 2, max(0, round(0.5 * (ne - times["band"] / rate)))))
    return getattr(space, "_hessian_split", ne // 2)


class PlateEnergy(HeldDofsEnergy):
    """Total energy of the plate on a :class:`PlateSpace` as a function of the free dofs.

    Parameters
    ----------
    space : PlateSpace
    material : Material
    rim : RimLaw, optional
        The rim contact; None switches it off.
    fixed : dict {dof index: value}
        Dirichlet dofs (held tip, pins, clamped edges).
    tip_force : float
        Downward point force on the tip vertex (potential +F·w(0)).
    pressure : float
        Uniform pressure in +z (potential −q ∫ w dA).
    """

    def __init__(self, space: PlateSpace, material: Material, rim: RimLaw | None = None,
                 fixed: dict | None = None, tip_force: float = 0.0, pressure: float = 0.0,
                 pattern: HessianPattern | None = None):
        self.space, self.material, self.rim = space, material, rim
        self.pressure = float(pressure)
        free = self._hold(space.n, fixed, tip_force)
        self.pattern = HessianPattern.reuse(pattern, free, space)
        self.tip_w = int(space.vw[space.tip])

    # -- dof vectors ------------------------------------------------------------------
    def full(self, q: np.ndarray) -> np.ndarray:
        U = np.empty(self.space.n)
        U[self.free] = q
        U[self.fixed_idx] = self.fixed_val
        return U

    def reduce(self, U: np.ndarray) -> np.ndarray:
        return U[self.free].copy()

    # -- densities --------------------------------------------------------------------
    def _densities(self, Q, order):
        sp_ = self.space
        out = {}
        Wm, gm, Hm, N = membrane_density(Q, self.material, order)
        Wb, gb, Hb = bending_density(Q, self.material, order)
        out["stretch"], out["bend"] = (Wm, gm, Hm), (Wb, gb, Hb)
        if self.rim is not None:
            m = sp_.rim_std[:, None]
            Wr, gr, Hr_ = rim_density(Q, sp_.Xq, self.rim, min(order, 1))
            out["rim"] = (Wr * m, None if gr is None else gr * m[..., None], None)
        if self.pressure:
            g = np.zeros(Q.shape) if order else None
            if order:
                g[..., W] = -self.pressure
            H = np.zeros(Q.shape + (NQ,)) if order > 1 else None
            out["pressure"] = (-self.pressure * Q[..., W], g, H)
        return out, N

    def terms_full(self, U: np.ndarray) -> dict:
        """Energy by mechanism for a full dof vector (keys stretch, bend, rim, load, total)."""
        Q = self.space.quantities(U)
        dens, _ = self._densities(Q, 0)
        dx = self.space.dx
        e = {k: float(np.sum(v[0] * dx)) for k, v in dens.items()}
        e.setdefault("rim", 0.0)
        if self.rim is not None and len(self.space.rim_elems):
            e["rim"] += self._rim_band(U, 0)
        load = self.tip_force_load * U[self.tip_w] + e.pop("pressure", 0.0)
        e["load"] = load
        e["total"] = e["stretch"] + e["bend"] + e["rim"] + load
        return e

    def fun_grad_full(self, U: np.ndarray):
        """Total energy and its gradient with respect to every dof (fixed ones included)."""
        sp_ = self.space
        Q = sp_.quantities(U)
        dens, _ = self._densities(Q, 1)
        dx = sp_.dx
        E = 0.0
        G = np.zeros(Q.shape)
        for Wd, gd, _ in dens.values():
            E += float(np.sum(Wd * dx))
            G += gd
        G *= dx[..., None]
        g = sp_.gather(G)
        if self.rim is not None and len(sp_.rim_elems):
            Er, gr = self._rim_band(U, 1)
            E += Er
            g += gr
        E += self.tip_force_load * U[self.tip_w]
        g[self.tip_w] += self.tip_force_load
        self.n_fev += 1
        return E, g

    def element_hessians(self, U: np.ndarray, convex: bool = False) -> np.ndarray:
        """Element matrices (E, 18, 18) of the Hessian.

        ``convex=True`` gives the modified Hessian used for Newton steps far from a
        minimum: at every quadrature point the two non-convex pieces are replaced by
        their positive semidefinite parts — the membrane's geometric stiffness N (a
        compressive N is what makes the sheet buckle; cf. tension-field theory) and the
        3×3 Hessian of the rim law (concave near the top of the ring).  The elastic
        stiffness is untouched, so with the rigid modes pinned the result is positive
        definite.

        Each density's Hessian touches only a few of the twelve quantities (membrane:
        the six first derivatives; bending: the three second derivatives, constant; rim:
        the three values); the compiled kernel (:mod:`dcone_fem._kernels`) contracts
        the pieces with the element tables."""
        sp_ = self.space
        Hm, Hb, Hr = self._hessian_pieces(sp_.quantities(U), convex)
        use_rim = sp_.rim_std if Hr is not None else np.zeros(len(sp_.dx), dtype=bool)
        ne = len(sp_.dx)
        K = np.zeros((ne, 18, 18))
        args = (sp_.Bu, sp_.Bw, sp_.dx, Hm, Hb, Hr if Hr is not None else np.zeros((1, 1, 3, 3)), use_rim,
                _kernels._MEM, _kernels._BEND, _kernels._RIM, K)
        band = self.rim is not None and len(sp_.rim_elems) > 0
        # two threads (lattice.resources.run_pair): this one computes the rim band's
        # matrices and then the elements [0, m), the other the elements [m, ne), m set
        # from the last call's times so that both end together.  Each element matrix is
        # filled by the same code whichever thread takes it, and the band is added after
        # both, so K is the same on one thread or two and for every m.
        m = _band_split(sp_, ne) if band else ne // 2
        out, t = {}, {}

        def first():
            t0 = time.perf_counter()
            if band:
                out["band"] = self._rim_band(U, 2, convex)
            t1 = time.perf_counter()
            plate_element_hessians(*args, 0, m)
            t["band"], t["first"] = t1 - t0, time.perf_counter() - t1

        def second():
            t0 = time.perf_counter()
            plate_element_hessians(*args, m, ne)
            t["second"] = time.perf_counter() - t0

        run_pair(first, second)
        if band:
            K[sp_.rim_elems] += out["band"]
            _band_split(sp_, ne, t)
        return K

    def _hessian_pieces(self, Q, convex):
        """Per-point Hessians of the densities on the quantities they touch: membrane
        (E, Q, 6, 6) on (u₁ₓ, u₁ᵧ, u₂ₓ, u₂ᵧ, wₓ, wᵧ), bending (3, 3) on (wₓₓ, wₓᵧ, wᵧᵧ)
        (constant), rim (E, Q, 3, 3) on (u₁, u₂, w) or None; ``convex`` as in
        :meth:`element_hessians`."""
        sp_ = self.space
        gi = _kernels._MEM
        _, _, Hm, N = membrane_density(Q, self.material, 2)
        if convex:
            # remove the geometric term N and put back its PSD part (2×2 eigen-clip)
            a, b, c = N[..., 0], N[..., 2], N[..., 1]
            N11, N12, N22 = psd_part_2x2(a, b, c)
            Hm[..., WX, WX] += N11 - a
            Hm[..., WY, WY] += N22 - c
            Hm[..., WX, WY] += N12 - b
            Hm[..., WY, WX] += N12 - b
        Hm6 = np.ascontiguousarray(Hm[..., gi[:, None], gi[None, :]])
        _, _, Hb = bending_density(Q[:1, :1], self.material, 2)
        hi = _kernels._BEND
        Hb3 = np.ascontiguousarray(Hb[0, 0][hi[:, None], hi[None, :]])
        if self.rim is None:
            return Hm6, Hb3, None
        x = _deformed(Q, sp_.Xq).reshape(-1, 3)
        act = np.flatnonzero(x[:, 2] > 0)       # the rim law is zero below its plane
        Hr = np.zeros((len(x), 3, 3))
        # convex: each point's rim Hessian by its positive semidefinite part
        law = rim_hessian_psd if convex else rim_hessian
        Hr[act] = law(x[act], self.rim.R, self.rim.Cp, self.rim.xi) / self.rim.area_per_node
        return Hm6, Hb3, Hr.reshape(Q.shape[:2] + (3, 3))

    def _element_hessians_reference(self, U: np.ndarray, convex: bool = False) -> np.ndarray:
        """:meth:`element_hessians` by numpy contractions of the full (E, Q, 12, 12)
        per-point Hessian: the tested reference of the compiled kernel."""
        sp_ = self.space
        Hm, Hb, Hr = self._hessian_pieces(sp_.quantities(U), convex)
        ne, nq = sp_.dx.shape
        H = np.zeros((ne, nq, NQ, NQ))
        gi, hi, vi = _kernels._MEM, _kernels._BEND, _kernels._RIM
        H[..., gi[:, None], gi[None, :]] = Hm
        H[..., hi[:, None], hi[None, :]] += Hb
        if Hr is not None:
            H[..., vi[:, None], vi[None, :]] += Hr * sp_.rim_std[:, None, None, None]
        H *= sp_.dx[..., None, None]
        B = (sp_.Bu, sp_.Bu, sp_.Bw)
        sl = (QU1, QU2, QW)
        K = np.zeros((ne, 18, 18))
        for a in range(3):
            Ba = np.swapaxes(B[a].reshape(ne, -1, 6), 1, 2)          # (E, 6, Q·k)
            for b in range(a, 3):
                T = np.matmul(H[..., sl[a], sl[b]], B[b])              # (E, Q, k, 6)
                Kab = np.matmul(Ba, T.reshape(ne, -1, 6))
                K[:, 6 * a:6 * a + 6, 6 * b:6 * b + 6] = Kab
                if b != a:
                    K[:, 6 * b:6 * b + 6, 6 * a:6 * a + 6] = Kab.transpose(0, 2, 1)
        if self.rim is not None and len(sp_.rim_elems):
            K[sp_.rim_elems] += self._rim_band(U, 2, convex, reference=True)
        return K

    def _rim_band(self, U, order, convex=False, reference=False):
        """Rim term on the rim-band elements with their high-degree rule: the energy
        (order 0), (energy, its gradient on every dof) (order 1) or local Hessians
        (Er, 18, 18) (order 2)."""
        sp_, rim = self.space, self.rim
        x = sp_.rim_positions(U)
        shp = x.shape[:2]
        flat = x.reshape(-1, 3)
        s = 1.0 / rim.area_per_node
        dx = sp_.rim_dx
        if order == 0:
            return s * float(np.sum(rim_energy(flat, rim.R, rim.Cp, rim.xi).reshape(shp) * dx))
        if order == 1:
            Uq, dU = rim_gradient(flat, rim.R, rim.Cp, rim.xi)
            G = s * dU.reshape(shp + (3,)) * dx[..., None]
            return s * float(np.sum(Uq.reshape(shp) * dx)), sp_.rim_gather(G)
        act = np.flatnonzero(flat[:, 2] > 0)
        Hr = np.zeros((len(flat), 3, 3))
        Hr[act] = (rim_hessian_psd if convex else rim_hessian)(flat[act], rim.R, rim.Cp, rim.xi)
        Hr = s * Hr.reshape(shp + (3, 3)) * dx[..., None, None]
        if not reference:
            return rim_band_hessians(sp_.Ru, sp_.Rw, Hr)
        B = (sp_.Ru, sp_.Ru, sp_.Rw)
        K = np.zeros((shp[0], 18, 18))
        for a in range(3):
            for b in range(3):
                K[:, 6 * a:6 * a + 6, 6 * b:6 * b + 6] = np.einsum("eqi,eq,eqj->eij", B[a], Hr[..., a, b], B[b])
        return K

    def _vertex_heights(self) -> np.ndarray:
        return self.space.vw

    def _rim_heights(self, U: np.ndarray):
        """The rim's two sets of points (:meth:`HeldDofsEnergy._rim_heights`): the basic
        rule's off the rim band and the band's high-degree rule; the height is the
        Morley w there, on the element's six w dofs."""
        sp_ = self.space
        std = np.flatnonzero(sp_.rim_std)
        if len(std):
            Q = sp_.quantities(U)[std]
            T = sp_.Bw[std, :, 0, :]
            dofs = np.broadcast_to(sp_.edofs[std, None, 12:18], T.shape)
            yield _deformed(Q, sp_.Xq[std]).reshape(-1, 3), dofs.reshape(-1, 6), T.reshape(-1, 6)
        if len(sp_.rim_elems):
            T = sp_.Rw
            dofs = np.broadcast_to(sp_.edofs[sp_.rim_elems, None, 12:18], T.shape)
            yield sp_.rim_positions(U).reshape(-1, 3), dofs.reshape(-1, 6), T.reshape(-1, 6)

    # -- objective on free dofs -------------------------------------------------------
    def fun_grad(self, q: np.ndarray):
        E, g = self.fun_grad_full(self.full(q))
        return E, g[self.free]

    def hessian(self, q: np.ndarray, convex: bool = False):
        U = self.full(q)
        H = self.pattern.assemble(self.element_hessians(U, convex))
        self.n_hev += 1
        return H

    # -- rim forces and fields ---------------------------------------------------------
    def rim_forces(self, U: np.ndarray) -> np.ndarray:
        """Force of the rim on the sheet lumped to vertices (N, 3): −∂U_rim/∂x per area,
        integrated against the P1 hat functions."""
        sp_ = self.space
        if self.rim is None:
            return np.zeros((len(sp_.mesh.p), 3))
        Q = sp_.quantities(U)
        x = _deformed(Q, sp_.Xq).reshape(-1, 3)
        _, dU = rim_gradient(x, self.rim.R, self.rim.Cp, self.rim.xi)
        f = -dU.reshape(Q.shape[:-1] + (3,)) / self.rim.area_per_node * sp_.rim_std[:, None, None]
        out = sp_.lump_to_vertices(f)
        if len(sp_.rim_elems):
            xb = sp_.rim_positions(U)
            _, dUb = rim_gradient(xb.reshape(-1, 3), self.rim.R, self.rim.Cp, self.rim.xi)
            fb = -dUb.reshape(xb.shape) / self.rim.area_per_node
            loc = np.einsum("eqc,eqa,eq->eac", fb, sp_.rim_P1, sp_.rim_dx)
            t = sp_.tri_local[sp_.rim_elems]
            for a in range(3):
                np.add.at(out, t[:, a], loc[:, a])
        return out

    def fields(self, U: np.ndarray) -> dict:
        """Per-triangle fields with the lattice's names where they exist.

        ``stretch_density``, ``bend_density``, ``rim_density`` (energy per reference
        area), ``stress_xx``, ``stress_yy``, ``stress_xy`` (membrane stress resultant
        N = ∂W/∂e), ``curvature_model`` = −Δw (sign of PHYSICS.md §4: a downward cone counts
        negative), ``gauss_model`` = det∇∇w (:data:`lattice.files.CELL_FIELDS`)."""
        sp_ = self.space
        Q = sp_.quantities(U)
        Wm, _, _, N = membrane_density(Q, self.material, 0)
        Wb, _, _ = bending_density(Q, self.material, 0)
        out = {"stretch_density": sp_.per_triangle(Wm), "bend_density": sp_.per_triangle(Wb)}
        if self.rim is not None:
            rd = sp_.per_triangle(rim_density(Q, sp_.Xq, self.rim, 0)[0]) * sp_.rim_std
            if len(sp_.rim_elems):
                xb = sp_.rim_positions(U)
                ub = rim_energy(xb.reshape(-1, 3), self.rim.R, self.rim.Cp, self.rim.xi).reshape(xb.shape[:2])
                rd[sp_.rim_elems] = (ub * sp_.rim_dx).sum(1) / sp_.area_t[sp_.rim_elems] / self.rim.area_per_node
            out["rim_density"] = rd
        for i, k in enumerate(("stress_xx", "stress_yy", "stress_xy")):
            out[k] = sp_.per_triangle(N[..., i])
        out["curvature_model"] = -sp_.per_triangle(Q[..., WXX] + Q[..., WYY])
        out["gauss_model"] = sp_.per_triangle(Q[..., WXX] * Q[..., WYY] - Q[..., WXY] ** 2)
        return out
