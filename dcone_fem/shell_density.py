r"""Pointwise energy densities of the geometrically exact (Koiter) shell with a flat
reference, and their exact first and second derivatives.

A point of the reference plate carries the deformation's first derivatives
g_α = ∂_α φ (two 3-vectors) and second derivatives h_αβ = ∂_αβ φ (three 3-vectors,
h₁₁, h₁₂, h₂₂).  With these,

.. math::

    E_{αβ} = \tfrac12 (g_α · g_β − δ_{αβ}),
    \qquad W_m = \frac{Yh}{2(1-ν^2)}\big[(1-ν) E:E + ν (\operatorname{tr} E)^2\big],

    n = \frac{g_1 × g_2}{|g_1 × g_2|}, \qquad b_{αβ} = h_{αβ} · n,
    \qquad W_b = \tfrac{κ}{2} (\operatorname{tr} b)^2 + κ_G \det b,

traces and determinants taken in the reference (material) metric, as in Koiter's
model with the flat reference b⁰ = 0.  With κ_G = −(1−ν)D the bending density is the
isotropic (D/2)[(1−ν) b:b + ν (tr b)²]; with the lattice's measured κ, κ_G it is the
FvK plate's (κ/2)(Δw)² + κ_G det∇∇w to leading order in the slope
(:func:`dcone_fem.forms.bending_density`), and W_m is the FvK membrane density with the
strain sym∇u + ½∇w⊗∇w completed by ½∇uᵀ∇u (:func:`dcone_fem.forms.membrane_density`).

Variables and their order (the "15 quantities" of a point)::

    z = [g₁ (3) | g₂ (3) | h₁₁ (3) | h₁₂ (3) | h₂₂ (3)]

Each density returns its value, gradient (…, 15) and Hessian (…, 15, 15) in z (the
membrane touches only the first six).  Voigt order of E, b and their conjugates:
(11, 22, 12), the 12 conjugate being ∂W/∂(·)₁₂ (twice the tensor component).

Derivation of the bending terms (m = g₁ × g₂, s = |m|, f_a = h_a · m / s):

* ∂f_a/∂h_a = n; ∂f_a/∂m = v_a = (h_a − b_a n)/s; ∂²f_a/∂h_a∂m = (I − n nᵀ)/s;
  ∂²f_a/∂m² = [−(h_a nᵀ + n h_aᵀ) − b_a I + 3 b_a n nᵀ]/s²;
* m is bilinear in (g₁, g₂): ∂m/∂g₁ = −[g₂]×, ∂m/∂g₂ = [g₁]×, and for a fixed
  3-vector λ, λ·m has the second derivative −[λ]× in the (g₁, g₂) block and [λ]× in (g₂, g₁)
  ([a]× b = a × b).

W_b = ½ bᵀ K b, so its Hessian is Σ_ab K_ab ∇b_a ∇b_bᵀ + Σ_a M_a ∇²b_a with M = K b;
the second sum only needs H̃ = Σ_a M_a h_a and β = Σ_a M_a b_a.  Dropping it leaves the
Gauss–Newton part, positive semidefinite when K is (its eigenvalues are 2κ + κ_G, −κ_G
and −2κ_G: κ_G ≤ 0 ≤ 2κ + κ_G, true of an isotropic plate and of the lattice's
constants), used for the convexified Newton Hessian.
"""

from __future__ import annotations

import numpy as np

__all__ = ["NZ", "G1", "G2", "H11", "H12", "H22", "membrane_density", "bending_density",
           "skew", "psd_part_2x2", "bending_matrix", "membrane_matrix"]

#: number of pointwise quantities and their slices in z
NZ = 15
G1, G2, H11, H12, H22 = (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15))
_HSL = (H11, H22, H12)          # slices of h in the Voigt order (11, 22, 12)


def skew(a: np.ndarray) -> np.ndarray:
    """[a]× (…, 3, 3): the matrix of b ↦ a × b."""
    S = np.zeros(a.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -a[..., 2], a[..., 1]
    S[..., 1, 0], S[..., 1, 2] = a[..., 2], -a[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -a[..., 1], a[..., 0]
    return S


def membrane_matrix(mat) -> np.ndarray:
    """The Voigt stiffness D of W_m = ½ eᵀ D e, e = (E₁₁, E₂₂, E₁₂) (the FvK plate's)."""
    C = mat.Yh / (2.0 * (1.0 - mat.nu ** 2))
    nu = mat.nu
    return 2.0 * C * np.array([[1.0, nu, 0.0], [nu, 1.0, 0.0], [0.0, 0.0, 2.0 * (1.0 - nu)]])


def bending_matrix(mat) -> np.ndarray:
    """K of W_b = ½ bᵀ K b, b = (b₁₁, b₂₂, b₁₂): (κ/2)(tr b)² + κ_G det b."""
    k, kg = mat.kappa, mat.kappa_G
    return np.array([[k, k + kg, 0.0], [k + kg, k, 0.0], [0.0, 0.0, -2.0 * kg]])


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


def membrane_density(z: np.ndarray, mat, order: int = 2, convex: bool = False, full: bool = True):
    """Exact (St Venant–Kirchhoff, plane stress) membrane energy per reference area.

    ``z``: (…, 15) (only g₁, g₂ are read).  Returns (W, g, H, N): value (…), gradient
    (…, 15), Hessian (…, 15, 15) (None below ``order``) and the second Piola–Kirchhoff
    stress resultant N = ∂W/∂E as (N₁₁, N₂₂, N₁₂).  ``convex``: the geometric stiffness
    N_αβ δ_ij is replaced by that of N's positive semidefinite part.  ``full=False``:
    gradient and Hessian on (g₁, g₂) only, (…, 6) and (…, 6, 6)."""
    g1, g2 = z[..., G1], z[..., G2]
    D = membrane_matrix(mat)
    e = np.stack([0.5 * (np.sum(g1 * g1, -1) - 1.0), 0.5 * (np.sum(g2 * g2, -1) - 1.0),
                  np.sum(g1 * g2, -1)], -1)           # (E11, E22, 2E12): engineering shear
    # W = ½ eᵀ D e with e = (E11, E22, E12): write it with E12 = ½·(2E12)
    e[..., 2] *= 0.5
    S = e @ D
    W = 0.5 * np.sum(e * S, -1)
    N = np.stack([S[..., 0], S[..., 1], 0.5 * S[..., 2]], -1)
    if order == 0:
        return W, None, None, N
    J = np.zeros(z.shape[:-1] + (3, 6))
    J[..., 0, G1] = g1
    J[..., 1, G2] = g2
    J[..., 2, G1] = 0.5 * g2
    J[..., 2, G2] = 0.5 * g1
    g = np.einsum("...a,...ak->...k", S, J)
    if full:
        g = np.concatenate([g, np.zeros(g.shape[:-1] + (NZ - 6,))], -1)
    if order == 1:
        return W, g, None, N
    H = np.swapaxes(J, -1, -2) @ (D @ J)
    n11, n12, n22 = N[..., 0], N[..., 2], N[..., 1]
    if convex:
        n11, n12, n22 = psd_part_2x2(n11, n12, n22)
    I3 = np.eye(3)
    H[..., G1, G1] += n11[..., None, None] * I3
    H[..., G2, G2] += n22[..., None, None] * I3
    H[..., G1, G2] += n12[..., None, None] * I3
    H[..., G2, G1] += n12[..., None, None] * I3
    if full:
        Hf = np.zeros(z.shape[:-1] + (NZ, NZ))
        Hf[..., :6, :6] = H
        H = Hf
    return W, g, H, N


def curvatures(z: np.ndarray):
    """Unit normal n (…, 3), |g₁ × g₂| and b = (b₁₁, b₂₂, b₁₂) (…, 3) of the deformed
    surface."""
    g1, g2 = z[..., G1], z[..., G2]
    m = np.cross(g1, g2)
    s = np.linalg.norm(m, axis=-1)
    n = m / s[..., None]
    b = np.stack([np.sum(z[..., sl] * n, -1) for sl in _HSL], -1)
    return n, s, b


def bending_density(z: np.ndarray, mat, order: int = 2, convex: bool = False):
    """Koiter bending energy per reference area (κ/2)(tr b)² + κ_G det b, b_αβ = ∂_αβφ·n.

    ``z``: (…, 15).  Returns (W, g, H, b, M): value, gradient (…, 15), Hessian
    (…, 15, 15) (None below ``order``), the curvatures b and the bending moments
    M = ∂W/∂b, both in Voigt order (11, 22, 12).  ``convex``: the Gauss–Newton Hessian
    Σ K_ab ∇b_a ∇b_bᵀ (the curvature of b itself dropped)."""
    g1, g2 = z[..., G1], z[..., G2]
    n, s, b = curvatures(z)
    K = bending_matrix(mat)
    M = b @ K
    W = 0.5 * np.sum(b * M, -1)
    if order == 0:
        return W, None, None, b, M
    shp = z.shape[:-1]
    inv_s = (1.0 / s)[..., None]
    Jm = np.zeros(shp + (3, 6))                     # ∂m/∂(g1, g2)
    Jm[..., :, 0:3] = -skew(g2)
    Jm[..., :, 3:6] = skew(g1)
    # ∇b_a (…, 3, 15)
    Db = np.zeros(shp + (3, NZ))
    for a, sl in enumerate(_HSL):
        v = (z[..., sl] - b[..., a, None] * n) * inv_s
        Db[..., a, 0:6] = np.einsum("...i,...ij->...j", v, Jm)
        Db[..., a, sl] = n
    g = np.einsum("...a,...ak->...k", M, Db)
    if order == 1:
        return W, g, None, b, M
    H = np.swapaxes(Db, -1, -2) @ (K @ Db)
    if convex:
        return W, g, H, b, M
    Ht = sum(M[..., a, None] * z[..., sl] for a, sl in enumerate(_HSL))   # H̃ = Σ M_a h_a
    beta = np.sum(Ht * n, -1)
    vt = (Ht - beta[..., None] * n) * inv_s                               # ṽ
    nn = n[..., :, None] * n[..., None, :]
    I3 = np.eye(3)
    F = (-(Ht[..., :, None] * n[..., None, :] + n[..., :, None] * Ht[..., None, :])
         - beta[..., None, None] * I3 + 3.0 * beta[..., None, None] * nn) * (inv_s ** 2)[..., None]
    Hg = np.swapaxes(Jm, -1, -2) @ F @ Jm
    L = skew(vt)
    Hg[..., 0:3, 3:6] -= L
    Hg[..., 3:6, 0:3] += L
    H[..., 0:6, 0:6] += Hg
    P = (I3 - nn) * inv_s[..., None]
    JP = np.swapaxes(Jm, -1, -2) @ P                                       # (…, 6, 3)
    for a, sl in enumerate(_HSL):
        blk = M[..., a, None, None] * JP
        H[..., 0:6, sl] += blk
        H[..., sl, 0:6] += np.swapaxes(blk, -1, -2)
    return W, g, H, b, M
