r"""Curvature per triangle from a local quadratic fit (PHYSICS.md §4).

For each triangle take its 3 vertices and the vertex opposite each edge in the
neighbour across it (6 points, the nodes of a P2 triangle on a regular lattice, so
the fit is an exact interpolation), express them in a local frame centred on the
triangle's centroid with w along its normal, and fit

.. math::  w = b_1 + b_2 u + b_3 v + b_4 u^2 + b_5 uv + b_6 v^2 .

The curvature tensor is C_uu = 2b₄, C_vv = 2b₆, C_uv = b₅, the total curvature
C = C_uu + C_vv, principal curvatures its eigenvalues, Gaussian curvature its
determinant.  (Slope terms b₂, b₃ are O(a·C) in this frame, so the Hessian equals
the second fundamental form to O(a²C³).)  The lattice model is that of Seung & Nelson
(PRA 38, 1005 (1988)); the fit is the one PHYSICS.md §4 prescribes for both models.

Accuracy (tests/test_comparisons_curvature.py): on surfaces of constant curvature the
error is O(a²C²) (sphere of radius 40 on the unit lattice: 0.03 %).  Where C varies the
6-point interpolant's Hessian is that of a point off the centroid, so a single triangle
errs at first order, O(a|∇C|/C) (a cone: ≈ 0.6 a/r); the error has opposite signs on the
point-reflected stencils of up and down triangles, so averages over a band (the
profiles) are second-order accurate again (< 1 % at r ≥ 6a on a cone).

Sign (PHYSICS.md §4): w is measured along the **downward** normal, so a circular cone
z = −d + ε r resting on the rim has C·r/ε = −1/sqrt(1+ε²) (−1 at small slope) and
the centre of the lifted region of a d-cone is large and positive.  Boundary triangles
(an edge without a neighbour) get NaN.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .surface import Surface

__all__ = ["Curvature", "triangle_curvature", "fit_curvature"]


@dataclass(frozen=True, eq=False)
class Curvature:
    """Per-triangle curvature, all (T,) except ``tensor`` (T, 2, 2) and ``frame`` (T, 3, 3).

    ``frame[t]`` rows are û, v̂, ŵ (ŵ the downward normal) in which ``tensor`` is given;
    ``k1 ≤ k2`` are the principal curvatures, ``C = k1 + k2``, ``K = k1·k2``.
    """

    C: np.ndarray
    k1: np.ndarray
    k2: np.ndarray
    K: np.ndarray
    tensor: np.ndarray
    frame: np.ndarray

    def as_fields(self) -> dict:
        return {"curvature": self.C, "curvature_k1": self.k1, "curvature_k2": self.k2,
                "curvature_gauss": self.K}


def fit_curvature(positions: np.ndarray, triangles: np.ndarray, neighbours: np.ndarray,
                  up: np.ndarray | None = None) -> Curvature:
    """The quadratic-fit curvature of every triangle.

    Parameters
    ----------
    positions : (N, 3)
    triangles : (T, 3)
    neighbours : (T, 3) opposite vertices across edges (v_i, v_{i+1}); −1 on the boundary
    up : (T,) ±1, optional
        Orientation of each triangle relative to +z (1: counter-clockwise from above).
    """
    x = np.asarray(positions, float)
    t = np.asarray(triangles, np.int64)
    nb = np.asarray(neighbours, np.int64)
    T = len(t)
    ok = (nb >= 0).all(axis=1)
    p = x[t]                                   # (T, 3, 3)
    c = p.mean(axis=1)
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    if up is not None:
        n = n * np.asarray(up, float)[:, None]
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    w_hat = -n                                  # downward normal: the literature's sign
    u_hat = p[:, 1] - p[:, 0]
    u_hat -= (u_hat * w_hat).sum(1, keepdims=True) * w_hat
    u_hat /= np.linalg.norm(u_hat, axis=1, keepdims=True)
    v_hat = np.cross(w_hat, u_hat)
    frame = np.stack([u_hat, v_hat, w_hat], axis=1)       # (T, 3, 3)
    idx = np.concatenate([t, np.where(nb >= 0, nb, t)], axis=1)   # (T, 6)
    loc = np.einsum("tij,tkj->tki", frame, x[idx] - c[:, None, :])  # (T, 6, 3)
    u, v, w = loc[..., 0], loc[..., 1], loc[..., 2]
    M = np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=2)
    b = np.full((T, 6), np.nan)
    if ok.any():
        try:
            b[ok] = np.linalg.solve(M[ok], w[ok][..., None])[..., 0]
        except np.linalg.LinAlgError:
            # six points on one conic (e.g. co-circular nodes of an unstructured mesh)
            # fix no quadratic: that triangle's curvature is undefined (NaN), not the
            # whole surface's
            for i in np.flatnonzero(ok):
                try:
                    b[i] = np.linalg.solve(M[i], w[i])
                except np.linalg.LinAlgError:
                    pass
    tensor = np.empty((T, 2, 2))
    tensor[:, 0, 0] = 2 * b[:, 3]
    tensor[:, 1, 1] = 2 * b[:, 5]
    tensor[:, 0, 1] = tensor[:, 1, 0] = b[:, 4]
    tr = tensor[:, 0, 0] + tensor[:, 1, 1]
    det = tensor[:, 0, 0] * tensor[:, 1, 1] - tensor[:, 0, 1] ** 2
    disc = np.sqrt(np.maximum(0.25 * (tensor[:, 0, 0] - tensor[:, 1, 1]) ** 2 + tensor[:, 0, 1] ** 2, 0))
    return Curvature(C=tr, k1=0.5 * tr - disc, k2=0.5 * tr + disc, K=det, tensor=tensor, frame=frame)


def triangle_curvature(surface: Surface) -> Curvature:
    """:func:`fit_curvature` on a :class:`Surface` (normals oriented by its reference)."""
    return fit_curvature(surface.positions, surface.triangles, surface.neighbours,
                         up=surface.orientation)
