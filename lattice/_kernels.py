"""Compiled Hessian assembly for the stretching and bending terms (numba).

The formulas are those of :func:`lattice.energy.stretch_hessian` and
:func:`lattice.energy.bend_hessian` (the tested reference); here they are evaluated
one bond or hinge at a time and added straight into the CSR data array through a
precomputed slot map, which avoids the (H, 12, 12) temporaries of the vectorised
version (≈ 20× faster on the canonical sheet).  ``slots[e, i*m + j]`` is the position
of local entry (i, j) of element e in the CSR data, or −1 for a fixed coordinate.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _cross(a, b, out):
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def bond_hessian_scatter(X, bonds, k, a, slots, data):
    d = np.empty(3)
    K = np.empty((3, 3))
    for b in range(bonds.shape[0]):
        i, j = bonds[b, 0], bonds[b, 1]
        for c in range(3):
            d[c] = X[j, c] - X[i, c]
        r = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        f1 = k * (1.0 - a / r)
        f2 = k * a / (r * r * r)
        for s in range(3):
            for t in range(3):
                K[s, t] = f2 * d[s] * d[t]
            K[s, s] += f1
        for s in range(3):
            for t in range(3):
                v = K[s, t]
                for (bi, bj, sg) in ((0, 0, 1.0), (1, 1, 1.0), (0, 1, -1.0), (1, 0, -1.0)):
                    sl = slots[b, (3 * bi + s) * 6 + 3 * bj + t]
                    if sl >= 0:
                        data[sl] += sg * v


@njit(cache=True)
def _put_skew(v0, v1, v2, M, col):
    """M[:, col:col+3] = [v]×."""
    M[0, col] = 0.0
    M[0, col + 1] = -v2
    M[0, col + 2] = v1
    M[1, col] = v2
    M[1, col + 1] = 0.0
    M[1, col + 2] = -v0
    M[2, col] = -v1
    M[2, col + 1] = v0
    M[2, col + 2] = 0.0


@njit(cache=True, nogil=True)
def hinge_hessian_scatter(X, hinges, J, slots, data, idx):
    """The hinges ``idx`` (in that order) added into ``data``; without the GIL, so two
    threads can each add a part whose slots the other does not touch
    (:attr:`lattice.energy.HessianPattern.hinge_parts`).

    H = J₁ᵀA₁ + J₂ᵀA₂ with A₁ = E₁₁J₁ + E₁₂J₂, A₂ = E₂₂J₂ + E₁₂ᵀJ₁, where the
    Jacobians J₁, J₂ of the two triangles' normals are made of skew 3 × 3 blocks and one
    zero block each.  The products skip what is exactly zero (the zero blocks, a skew
    block's diagonal) and add the other terms in the same order as the full products:
    the same bits as the full products (measured on the quick report's sheet and on the
    canonical one), in 4.2-4.5 ms against 6.3 ms for the quick report's 8,010 hinges."""
    n1 = np.empty(3)
    n2 = np.empty(3)
    g1 = np.empty(3)
    g2 = np.empty(3)
    E11 = np.empty((3, 3))
    E22 = np.empty((3, 3))
    E12 = np.empty((3, 3))
    P1 = np.empty((3, 3))
    P2 = np.empty((3, 3))
    J1 = np.zeros((3, 12))      # its columns 9:12 (node v) stay zero
    J2 = np.zeros((3, 12))      # its columns 6:9 (node u) stay zero
    A1 = np.empty((3, 12))
    A2 = np.empty((3, 12))
    H = np.empty((12, 12))
    S = np.empty((3, 3))
    for h in idx:
        p, q, u, v = hinges[h, 0], hinges[h, 1], hinges[h, 2], hinges[h, 3]
        P0, P1_, P2_ = X[p, 0], X[p, 1], X[p, 2]
        Q0, Q1, Q2 = X[q, 0], X[q, 1], X[q, 2]
        U0, U1, U2 = X[u, 0], X[u, 1], X[u, 2]
        V0, V1, V2 = X[v, 0], X[v, 1], X[v, 2]
        a0, a1, a2 = Q0 - P0, Q1 - P1_, Q2 - P2_
        b0, b1, b2 = U0 - P0, U1 - P1_, U2 - P2_
        m10 = a1 * b2 - a2 * b1
        m11 = a2 * b0 - a0 * b2
        m12 = a0 * b1 - a1 * b0
        a0, a1, a2 = P0 - Q0, P1_ - Q1, P2_ - Q2
        b0, b1, b2 = V0 - Q0, V1 - Q1, V2 - Q2
        m20 = a1 * b2 - a2 * b1
        m21 = a2 * b0 - a0 * b2
        m22 = a0 * b1 - a1 * b0
        s1 = np.sqrt(m10 ** 2 + m11 ** 2 + m12 ** 2)
        s2 = np.sqrt(m20 ** 2 + m21 ** 2 + m22 ** 2)
        n1[0] = m10 / s1
        n1[1] = m11 / s1
        n1[2] = m12 / s1
        n2[0] = m20 / s2
        n2[1] = m21 / s2
        n2[2] = m22 / s2
        cc = n1[0] * n2[0] + n1[1] * n2[1] + n1[2] * n2[2]
        for c in range(3):
            g1[c] = -J * (n2[c] - cc * n1[c]) / s1
            g2[c] = -J * (n1[c] - cc * n2[c]) / s2
        w1 = J / (s1 * s1)
        w2 = J / (s2 * s2)
        for s in range(3):
            for t in range(3):
                sym = n1[s] * n2[t] + n2[s] * n1[t]
                dl = 1.0 if s == t else 0.0
                E11[s, t] = w1 * (sym + cc * (dl - 3.0 * n1[s] * n1[t]))
                E22[s, t] = w2 * (sym + cc * (dl - 3.0 * n2[s] * n2[t]))
                P1[s, t] = dl - n1[s] * n1[t]
                P2[s, t] = dl - n2[s] * n2[t]
        w12 = -J / (s1 * s2)
        for s in range(3):
            for t in range(3):
                acc = 0.0
                for r in range(3):
                    acc += P1[s, r] * P2[r, t]
                E12[s, t] = w12 * acc
        # Jacobians of m1 (triangle p, q, u) and m2 (triangle q, p, v), columns p q u v
        _put_skew(U0 - Q0, U1 - Q1, U2 - Q2, J1, 0)
        _put_skew(P0 - U0, P1_ - U1, P2_ - U2, J1, 3)
        _put_skew(Q0 - P0, Q1 - P1_, Q2 - P2_, J1, 6)
        _put_skew(Q0 - V0, Q1 - V1, Q2 - V2, J2, 0)
        _put_skew(V0 - P0, V1 - P1_, V2 - P2_, J2, 3)
        _put_skew(P0 - Q0, P1_ - Q1, P2_ - Q2, J2, 9)
        # A1 = E11 J1 + E12 J2, A2 = E22 J2 + E12ᵀ J1, skipping the zero blocks
        for s in range(3):
            for col in range(12):
                # the r with J[r, col] = 0 (a skew block's diagonal) adds nothing: the
                # other two in the same order
                c3 = col % 3
                ra = 1 if c3 == 0 else 0
                rb = 1 if c3 == 2 else 2
                if col < 6:
                    x1 = (E11[s, ra] * J1[ra, col] + E12[s, ra] * J2[ra, col]) + (
                        E11[s, rb] * J1[rb, col] + E12[s, rb] * J2[rb, col])
                    x2 = (E22[s, ra] * J2[ra, col] + E12[ra, s] * J1[ra, col]) + (
                        E22[s, rb] * J2[rb, col] + E12[rb, s] * J1[rb, col])
                elif col < 9:
                    x1 = E11[s, ra] * J1[ra, col] + E11[s, rb] * J1[rb, col]
                    x2 = E12[ra, s] * J1[ra, col] + E12[rb, s] * J1[rb, col]
                else:
                    x1 = E12[s, ra] * J2[ra, col] + E12[s, rb] * J2[rb, col]
                    x2 = E22[s, ra] * J2[ra, col] + E22[s, rb] * J2[rb, col]
                A1[s, col] = x1
                A2[s, col] = x2
        # H = J1ᵀ A1 + J2ᵀ A2
        for row in range(12):
            c3 = row % 3
            ra = 1 if c3 == 0 else 0
            rb = 1 if c3 == 2 else 2
            if row < 6:
                for col in range(12):
                    H[row, col] = (J1[ra, row] * A1[ra, col] + J2[ra, row] * A2[ra, col]) + (
                        J1[rb, row] * A1[rb, col] + J2[rb, row] * A2[rb, col])
            elif row < 9:
                for col in range(12):
                    H[row, col] = J1[ra, row] * A1[ra, col] + J1[rb, row] * A1[rb, col]
            else:
                for col in range(12):
                    H[row, col] = J2[ra, row] * A2[ra, col] + J2[rb, row] * A2[rb, col]
        # second derivatives of m = a×b + b×c + c×a contracted with g
        for tri in range(2):
            if tri == 0:
                ia, ib, ic = 0, 1, 2
                _put_skew(g1[0], g1[1], g1[2], S, 0)
            else:
                ia, ib, ic = 1, 0, 3
                _put_skew(g2[0], g2[1], g2[2], S, 0)
            for k in range(3):
                if k == 0:
                    r_, c_ = ia, ib
                elif k == 1:
                    r_, c_ = ib, ic
                else:
                    r_, c_ = ic, ia
                for s in range(3):
                    for t in range(3):
                        H[3 * r_ + s, 3 * c_ + t] -= S[s, t]
                        H[3 * c_ + s, 3 * r_ + t] += S[s, t]
        for row in range(12):
            for col in range(12):
                sl = slots[h, row * 12 + col]
                if sl >= 0:
                    data[sl] += H[row, col]


@njit(cache=True)
def weighted_scatter(src, keep, slot, weight, data):
    """data[slot[k]] += src[keep[k]]·weight[k] for k in order: the sums of
    ``np.bincount(slot, src[keep] * weight)``, term for term (the mirror half sheet's
    Hessian from the whole sheet's entries, :class:`lattice.energy._MirrorMap`)."""
    for k in range(keep.shape[0]):
        data[slot[k]] += src[keep[k]] * weight[k]


@njit(cache=True)
def scatter_blocks(blocks, slots, data):
    """Add dense local blocks (n, m, m) into the CSR data through their slots."""
    n, m = blocks.shape[0], blocks.shape[1]
    for e in range(n):
        for i in range(m):
            for j in range(m):
                sl = slots[e, i * m + j]
                if sl >= 0:
                    data[sl] += blocks[e, i, j]


@njit(cache=True)
def bond_gradient(X, bonds, k, a, g):
    """Stretching energy (k/2)Σ(r − a)², its gradient added into g (N, 3): the formula
    of :func:`lattice.energy.stretch_gradient`, one bond at a time."""
    E = 0.0
    for b in range(bonds.shape[0]):
        i, j = bonds[b, 0], bonds[b, 1]
        d0, d1, d2 = X[j, 0] - X[i, 0], X[j, 1] - X[i, 1], X[j, 2] - X[i, 2]
        r = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        E += 0.5 * k * (r - a) * (r - a)
        f = k * (r - a) / r
        g[j, 0] += f * d0
        g[j, 1] += f * d1
        g[j, 2] += f * d2
        g[i, 0] -= f * d0
        g[i, 1] -= f * d1
        g[i, 2] -= f * d2
    return E


@njit(cache=True)
def _add_cross(a, b, g, node):
    """g[node] += a × b."""
    g[node, 0] += a[1] * b[2] - a[2] * b[1]
    g[node, 1] += a[2] * b[0] - a[0] * b[2]
    g[node, 2] += a[0] * b[1] - a[1] * b[0]


@njit(cache=True)
def hinge_gradient(X, hinges, J, g):
    """Bending energy JΣ(1 − n₁·n₂), its gradient added into g (N, 3): the formula of
    :func:`lattice.energy.bend_gradient`, one hinge at a time."""
    E = 0.0
    qp, up, pq, vq = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    m1, m2, g1, g2 = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    uq, pu, qv, vp = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for h in range(hinges.shape[0]):
        p, q, u, v = hinges[h, 0], hinges[h, 1], hinges[h, 2], hinges[h, 3]
        for c in range(3):
            qp[c] = X[q, c] - X[p, c]
            up[c] = X[u, c] - X[p, c]
            pq[c] = -qp[c]
            vq[c] = X[v, c] - X[q, c]
            uq[c] = X[u, c] - X[q, c]
            pu[c] = -up[c]
            qv[c] = -vq[c]
            vp[c] = X[v, c] - X[p, c]
        _cross(qp, up, m1)          # triangle (p, q, u)
        _cross(pq, vq, m2)          # triangle (q, p, v)
        s1 = np.sqrt(m1[0] * m1[0] + m1[1] * m1[1] + m1[2] * m1[2])
        s2 = np.sqrt(m2[0] * m2[0] + m2[1] * m2[1] + m2[2] * m2[2])
        cth = (m1[0] * m2[0] + m1[1] * m2[1] + m1[2] * m2[2]) / (s1 * s2)
        E += J * (1.0 - cth)
        for c in range(3):
            n1, n2 = m1[c] / s1, m2[c] / s2
            g1[c] = -J * (n2 - cth * n1) / s1
            g2[c] = -J * (n1 - cth * n2) / s2
        # ∂m/∂a = [c−b]_×, ∂m/∂b = [a−c]_×, ∂m/∂c = [b−a]_× for m = (b−a)×(c−a)
        _add_cross(g1, uq, g, p)
        _add_cross(g2, qv, g, p)
        _add_cross(g1, pu, g, q)
        _add_cross(g2, vp, g, q)
        _add_cross(g1, qp, g, u)
        _add_cross(g2, pq, g, v)
    return E
