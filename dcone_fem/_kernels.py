"""Compiled element-Hessian contraction of the plate energy (numba).

:meth:`dcone_fem.forms.PlateEnergy.element_hessians` needs, per element,
K = Σ_q Bᵀ H_q B dx_q with B the (12 × 18) map from the element's dofs to the twelve
quadrature-point quantities of :mod:`dcone_fem.space`.  B is block diagonal (u₁ rows
0–2 on dofs 0–5, u₂ rows 3–5 on dofs 6–11, w rows 6–11 on dofs 12–17) and each
density's Hessian H touches only some quantities (membrane: the six first derivatives;
bending: the three second derivatives; rim: the three values), so the kernels take the
pieces separately and never build the (E, Q, 12, 12) array of the numpy reference
(:meth:`PlateEnergy._element_hessians_reference`, which the tests compare against).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# quantity indices (dcone_fem.forms): u1, u1x, u1y, u2, u2x, u2y, w, wx, wy, wxx, wxy, wyy
_MEM = np.array([1, 2, 4, 5, 7, 8], dtype=np.int64)     # membrane: first derivatives
_BEND = np.array([9, 10, 11], dtype=np.int64)          # bending: second derivatives of w
_RIM = np.array([0, 3, 6], dtype=np.int64)             # rim: the values u1, u2, w


@njit(cache=True)
def _local_B(Bu, Bw, e, q, B):
    """Fill the (12, 18) block-diagonal map of element e at point q."""
    for r in range(12):
        for c in range(18):
            B[r, c] = 0.0
    for k in range(3):
        for i in range(6):
            B[k, i] = Bu[e, q, k, i]
            B[3 + k, 6 + i] = Bu[e, q, k, i]
    for k in range(6):
        for i in range(6):
            B[6 + k, 12 + i] = Bw[e, q, k, i]


@njit(cache=True, nogil=True)
def plate_element_hessians(Bu, Bw, dx, Hm, Hb, Hr, use_rim, mem, bend, rim, K, e0, e1):
    """K[e] (18, 18) = Σ_q Bᵀ H B dx for the elements e0 ≤ e < e1, added into K (E, 18, 18),
    without the GIL: two threads can each fill their own range of elements.

    Hm (E, Q, 6, 6): membrane Hessian on the quantities ``mem``; Hb (3, 3): the constant
    bending Hessian on ``bend``; Hr (E, Q, 3, 3): the rim Hessian on ``rim``, added on
    elements with ``use_rim[e]``."""
    nq = dx.shape[1]
    B = np.empty((12, 18))
    H = np.zeros((12, 12))
    T = np.empty((12, 18))
    # the dof block (0, 6, 12) and its row range of B
    lo = np.array([0, 3, 6])
    hi = np.array([3, 6, 12])
    for e in range(e0, e1):
        for q in range(nq):
            _local_B(Bu, Bw, e, q, B)
            w = dx[e, q]
            for r in range(12):
                for c in range(12):
                    H[r, c] = 0.0
            for a in range(6):
                for b in range(6):
                    H[mem[a], mem[b]] = Hm[e, q, a, b] * w
            for a in range(3):
                for b in range(3):
                    H[bend[a], bend[b]] = Hb[a, b] * w
            if use_rim[e]:
                for a in range(3):
                    for b in range(3):
                        H[rim[a], rim[b]] += Hr[e, q, a, b] * w
            # T = H B, using B's block structure
            for r in range(12):
                for blk in range(3):
                    for j in range(6 * blk, 6 * blk + 6):
                        s = 0.0
                        for b in range(lo[blk], hi[blk]):
                            s += H[r, b] * B[b, j]
                        T[r, j] = s
            # K += Bᵀ T (upper triangle)
            for bi in range(3):
                for i in range(6 * bi, 6 * bi + 6):
                    for j in range(i, 18):
                        s = 0.0
                        for a in range(lo[bi], hi[bi]):
                            s += B[a, i] * T[a, j]
                        K[e, i, j] += s
        for i in range(18):
            for j in range(i):
                K[e, i, j] = K[e, j, i]


@njit(cache=True)
def rim_band_hessians(Ru, Rw, Hr):
    """K (Er, 18, 18) = Σ_q bᵀ Hr b with b the (3, 18) map of the values (u₁, u₂, w)
    (rows Ru on dofs 0–5, Ru on 6–11, Rw on 12–17); Hr (Er, Qr, 3, 3) already carries
    the quadrature weights."""
    ne, nq = Ru.shape[0], Ru.shape[1]
    K = np.zeros((ne, 18, 18))
    b = np.empty((3, 6))
    for e in range(ne):
        for q in range(nq):
            for i in range(6):
                b[0, i] = Ru[e, q, i]
                b[1, i] = Ru[e, q, i]
                b[2, i] = Rw[e, q, i]
            for a in range(3):
                for c in range(3):
                    h = Hr[e, q, a, c]
                    if h == 0.0:
                        continue
                    for i in range(6):
                        hb = h * b[a, i]
                        for j in range(6):
                            K[e, 6 * a + i, 6 * c + j] += hb * b[c, j]
    return K
