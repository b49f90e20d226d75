"""Mirror symmetry y → −y: the half-sheet problem and the full sheet it stands for.

The hexagon (one vertex on +x) and the rim are symmetric under the reflection
M: (x, y) → (x, −y); so is the one-lobe start when the lobe is seeded on the mirror line
(``buckle_azimuth`` = 0 or π).  A mirror-symmetric state has

    u₁(x, −y) = u₁(x, y),   u₂(x, −y) = −u₂(x, y),   w(x, −y) = w(x, y),

so on the mirror line y = 0: u₂ = 0 and ∂w/∂n = ∂w/∂y = 0 (the Morley edge-normal dofs
of the mirror edges).  These are the essential conditions of the half problem; ∂u₁/∂y = 0
is natural.  u₂ = 0 on the line also removes the in-plane rotation and the y
translation, so the only in-plane pin left is u₁(0) = 0.

The full sheet's energy is twice the half's, and so is every force summed over the
sheet: the tip lies on the mirror line, so the half-problem reaction at the tip is half
the tip force (each half carries half of it), and a force control F loads the half by
F/2.  :class:`Mirror` maps the half mesh and its vertex/triangle arrays to the full
sheet, so that the measurements of ``comparisons`` read a full surface.
"""

from __future__ import annotations

import math

import numpy as np

from lattice.scene import OptionError

__all__ = ["Mirror", "mirror_fixed_dofs", "check_buckle_azimuth", "on_mirror_line", "ODD_FIELDS"]

#: per-triangle fields that change sign under the reflection (shear components)
ODD_FIELDS = frozenset({"stress_xy"})


def on_mirror_line(scene) -> bool:
    """Whether the scene's lobe is seeded on the mirror line y = 0 (azimuth 0 or π)."""
    return abs(math.remainder(scene.buckle_azimuth, math.pi)) <= 1e-12


def check_buckle_azimuth(scene) -> None:
    """The half sheet is y >= 0 with the mirror line y = 0: the lobe must be seeded on it."""
    if not on_mirror_line(scene):
        raise OptionError(f"half=True needs the buckle on the mirror line y = 0 (buckle_azimuth "
                         f"0 or pi); got buckle_azimuth = {scene.buckle_azimuth!r}")


def _on_line(y, scale):
    return np.abs(y) <= 1e-12 * scale


def mirror_fixed_dofs(space) -> dict:
    """{dof: 0} of the symmetry conditions on the mirror line y = 0 of a half mesh:
    u₂ at every P2 node on the line, ∂w/∂n at the midpoint of every mirror edge."""
    scale = float(np.abs(space.mesh.p).max())
    fixed = {}
    yl = space.bu.doflocs[1]
    for i in np.flatnonzero(_on_line(yl, scale)):
        fixed[int(space.off_u2 + i)] = 0.0
    m = space.skmesh
    bf = m.boundary_facets()
    ends = m.p[1, m.facets[:, bf]]
    mir = bf[_on_line(ends[0], scale) & _on_line(ends[1], scale)]
    if len(mir) == 0:
        raise ValueError("the half mesh has no edges on the mirror line y = 0")
    for f in mir:
        fixed[int(space.fw[f])] = 0.0
    return fixed


class Mirror:
    """The full sheet made of a half mesh (y >= 0) and its mirror image.

    Vertices on the mirror line are kept once; every other vertex i gets its image
    ``image[i]`` (index N + k).  The image triangles are reversed so that all triangles
    stay counter-clockwise."""

    def __init__(self, p: np.ndarray, t: np.ndarray):
        p = np.asarray(p, float)
        scale = float(np.abs(p).max())
        self.on = _on_line(p[:, 1], scale)
        if np.any(p[~self.on, 1] < 0):
            raise ValueError("a half mesh must lie in y >= 0")
        n = len(p)
        off = np.flatnonzero(~self.on)
        self.image = np.arange(n)
        self.image[off] = n + np.arange(len(off))
        self.n_half, self.n_full = n, n + len(off)
        self._off = off
        self.triangles = np.vstack([t, self.image[t][:, [0, 2, 1]]])
        self.n_tri_half = len(t)

    def points(self, X: np.ndarray) -> np.ndarray:
        """Full-sheet copy of vertex positions (N, 2 or 3): images get y → −y."""
        img = X[self._off].copy()
        img[:, 1] *= -1.0
        return np.vstack([X, img])

    def vertex_forces(self, f: np.ndarray) -> np.ndarray:
        """Full-sheet nodal forces from the half's lumped forces (N, 3): an image node gets
        the reflected force; a node on the mirror line the sum of its two halves'
        contributions, f + M f = (2f_x, 0, 2f_z)."""
        out = self.points(f)
        on = np.flatnonzero(self.on)
        out[on, 0] *= 2.0
        out[on, 1] = 0.0
        out[on, 2] *= 2.0
        return out

    def full_mesh(self, mesh):
        """The full sheet as a :class:`dcone_fem.mesh.SheetMesh`: the half mesh ``mesh``
        (the one this Mirror was made of) and its image, vertex numbering as
        :meth:`points`.  A full-sheet problem on it takes the half's state exactly
        (:func:`dcone_fem.space.prolong` with ``mirror=True``)."""
        from .mesh import SheetMesh
        if len(mesh.p) != self.n_half:
            raise ValueError("mesh is not the half mesh of this Mirror")
        return SheetMesh(p=self.points(mesh.p), t=self.triangles, tip=mesh.tip,
                         groups=tuple(g for g in mesh.groups if g != "mirror"),
                         path=f"{mesh.path} (mirrored)")

    def triangle_fields(self, fields: dict) -> dict:
        """Per-triangle fields on the full sheet; the shear of :data:`ODD_FIELDS` flips."""
        return {k: np.concatenate([v, -v if k in ODD_FIELDS else v]) for k, v in fields.items()}
