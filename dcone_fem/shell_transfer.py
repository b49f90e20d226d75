r"""A Koiter-shell state moved to another mesh of the same sheet: the mesh-refinement
restart of :func:`dcone_fem.shell_solve.solve` (``initial=...``), as
:func:`dcone_fem.space.prolong` is the FvK plate's.

The Argyris space (:mod:`dcone_fem.shell`) has for each component of u = (u₁, u₂, w)
the six vertex dofs (u, u_x, u_y, u_xx, u_xy, u_yy) and the normal derivative u_n at
every edge midpoint.  :func:`transfer` evaluates the source's Argyris function of each
component — value, first and second derivatives, exactly, from the source element that
holds the point (:func:`evaluate`) — at the destination's vertices, and its gradient
along the destination's edge normals (:attr:`ShellSpace.normals`, the Morley convention)
at the destination's edge midpoints.  The destination's dofs are then those of the
Argyris interpolant of the source field, so

* a field the source space holds that the destination space holds too transfers
  exactly: every polynomial of degree <= 5 in x, y (Argyris reproduces P5; the tests
  check it between two different meshes), and any state between a mesh and itself;
* otherwise the transfer is the destination's interpolant of the source's piecewise
  quintic: its values and gradients are those of a C¹ function, the second derivatives
  at a destination vertex that falls inside a source edge are the (jumping) ones of the
  element the point finder picks there — a start for Newton, which fixes that.

Point location is the source mesh's element finder (scikit-fem's, as
:func:`dcone_fem.space.prolong`), with the destination's points pulled towards the tip
by 1·10⁻⁹ of their distance (the sheet is star-shaped about the origin), so that a
border point stays inside the other mesh despite round-off; the element found is then
evaluated at the point itself (its polynomial extends past its edges), which keeps the
transfer of a quintic exact to round-off instead of to the 10⁻⁹ of the pull.  Both meshes must cover the
same polygon (two hexagon meshes do; two polygonal discs do not).

``mirror=True``: the source is a half sheet y >= 0 and the destination covers the whole
sheet; a destination point (x, y) takes the mirror-symmetric extension of the source
state (:mod:`dcone_fem.symmetry`): u₁ and w even in y, u₂ odd, so that at y < 0 a
quantity with k derivatives in y is the source's at (x, −y) times (−1)ᵏ (u₁, w) or
−(−1)ᵏ (u₂) — the signs of :func:`dcone_fem.shell_solve.mirror_state`, which this equals
on a destination mesh that is the half plus its mirror image.

The dof vectors are the unscaled ones of :class:`ShellSpace` (those a
:class:`lattice.result.SolveResult` stores as ``state``), not the length-scaled unknowns
Newton works on (:meth:`ShellSpace.dof_scales`).

:func:`restart_state` is what the solver calls: it checks that a saved result can start
the problem (:func:`check_initial`: a shell equilibrium of the same scene, with its
dofs), rebuilds the mesh they live on from the result's diagnostics
(:func:`source_space`: the mesh family's ``mesh_size``, ``tip_size``, ``rim_size`` and
the result's ``half``, which every shell result and save holds) and transfers.
"""

from __future__ import annotations

import numpy as np

from lattice.scene import OptionError

from .shell import VERTEX_DOFS, ShellSpace, scalar_tables

__all__ = ["PARITY", "RESTART_KEYS", "check_initial", "evaluate", "restart_state", "source_space", "transfer"]

#: sign of each component (u₁, u₂, w) of a mirror-symmetric state under y → −y
PARITY = np.array([1.0, -1.0, 1.0])
#: the number of y-derivatives in each vertex dof (:data:`dcone_fem.shell.VERTEX_DOFS`)
Y_ORDER = np.array([nm.count("y") for nm in VERTEX_DOFS])
#: what a restart needs of a saved result's diagnostics besides its dofs and ``half``:
#: the mesh family's sizes (:func:`dcone_fem.mesh.spec_for_scene`; None: the family's own)
RESTART_KEYS = ("mesh_size", "tip_size", "rim_size")
#: the points located and evaluated at a time (bounds the point finder's fallback, which
#: tests a point against every element)
_CHUNK = 2048


def evaluate(U: np.ndarray, space: ShellSpace, x: np.ndarray, locate: np.ndarray | None = None) -> np.ndarray:
    """The Argyris function of the dof vector ``U`` (unscaled, length ``space.n``) at the
    points ``x`` (2, n): (6, 3, n), (u, u_x, u_y, u_xx, u_xy, u_yy) of each component
    (u₁, u₂, w), from the element that the mesh's element finder (scikit-fem's) assigns
    the point ``locate`` (2, n; default ``x``) — the element's polynomial, evaluated at
    ``x`` itself, so that a border point can be located a little inside the mesh
    without moving the point evaluated.  A located point outside the mesh is a
    ``ValueError``."""
    x = np.asarray(x, dtype=float)
    locate = x if locate is None else np.asarray(locate, dtype=float)
    n = x.shape[1]
    finder = space.skmesh.element_finder()
    loc = space.local(np.asarray(U, dtype=float))                    # (E, 3, 21)
    out = np.empty((6, 3, n))
    for s in range(0, n, _CHUNK):
        sl = slice(s, min(n, s + _CHUNK))
        cells = np.asarray(finder(locate[0, sl], locate[1, sl]), dtype=np.int64)
        T = scalar_tables(space.coef[cells], space.centre[cells], space.scale[cells],
                          x[:, sl].T[:, None, :])[:, 0]               # (k, 6, 21)
        out[:, :, sl] = np.einsum("krj,kcj->rck", T, loc[cells])
    return out


def transfer(U: np.ndarray, src: ShellSpace, dst: ShellSpace, mirror: bool = False) -> np.ndarray:
    """The dof vector on ``dst`` of the shell state ``U`` on ``src`` (another mesh of the
    same sheet; both unscaled): the source's Argyris functions evaluated at ``dst``'s
    vertices (all six vertex dofs) and differentiated along ``dst``'s edge normals at its
    edge midpoints (module docstring).  ``mirror=True``: ``src`` is a half sheet y >= 0,
    ``dst`` the whole sheet, which gets the mirror-symmetric extension (u₁, w even, u₂
    odd in y)."""
    U = np.asarray(U, dtype=float)
    if U.shape != (src.n,):
        raise ValueError(f"U has shape {U.shape}, the source space {src.n} dofs")
    if mirror and np.any(src.p[:, 1] < -1e-12 * float(np.abs(src.p).max())):
        raise ValueError("mirror=True needs a half-sheet source (y >= 0)")
    m = dst.skmesh
    mids = 0.5 * (m.p[:, m.facets[0]] + m.p[:, m.facets[1]])
    x = np.hstack([m.p, mids])                                       # vertices, then edge midpoints
    lower = np.zeros(x.shape[1], dtype=bool)
    if mirror:
        lower = x[1] < 0
        x = np.vstack([x[0], np.abs(x[1])])
    D = evaluate(U, src, x, locate=x * (1.0 - 1e-9))                 # (6, 3, n)
    if mirror:
        sign = PARITY[None, :] * (-1.0) ** Y_ORDER[:, None]          # (6, 3)
        D[:, :, lower] *= sign[:, :, None]
    nv = dst.nv
    out = np.empty(dst.n)
    for c, off in enumerate(dst.offsets):
        out[off:off + 6 * nv] = D[:, c, :nv].T.ravel()
        out[off + 6 * nv:off + dst.nc] = dst.normals[0] * D[1, c, nv:] + dst.normals[1] * D[2, c, nv:]
    return out


def source_space(initial, scene) -> ShellSpace:
    """The Argyris space of the mesh a saved shell result ``initial`` was solved on: the
    scene's mesh family at its diagnostics' ``mesh_size``, ``tip_size`` and ``rim_size``,
    the half sheet if ``initial.half`` (its quadrature is the cheapest: only the bases
    are needed).  An OptionError when the diagnostics lack a size or the mesh's dof
    count is not that of ``initial.state``."""
    from .mesh import hexagon_mesh, spec_for_scene
    d = initial.diagnostics
    missing = [k for k in RESTART_KEYS if k not in d]
    if missing:
        raise OptionError(f"initial (a {initial.model} result) lacks the diagnostics {', '.join(map(repr, missing))}: "
                          "the mesh its dofs live on is unknown")
    try:
        spec = spec_for_scene(scene, float(d["mesh_size"]), d["tip_size"], d["rim_size"])
    except (TypeError, ValueError) as e:
        raise OptionError(f"initial's mesh sizes (mesh_size {d['mesh_size']!r}, tip_size {d['tip_size']!r}, "
                          f"rim_size {d['rim_size']!r}) do not name a mesh: {e}") from None
    space = ShellSpace(hexagon_mesh(spec, half=bool(initial.half)), intorder=1)
    if len(initial.state) != space.n:
        raise OptionError(f"initial's dofs ({len(initial.state)}) are not those of the "
                          f"{'half' if initial.half else 'whole'} sheet's mesh at mesh_size {d['mesh_size']:g}, "
                          f"tip_size {d['tip_size']}, rim_size {d['rim_size']} ({space.n} dofs): "
                          "it was solved on another mesh")
    return space


def check_initial(initial, scene) -> None:
    """Refuse (an OptionError saying why) a result ``initial`` that cannot start a shell
    solve of ``scene``: one of another model (an FvK plate's dofs are not Argyris
    dofs), one without dofs, one of another scene.  Cheap: the solver calls it before
    it builds its mesh."""
    if initial.model != "shell":
        what = "an FvK plate result" if initial.model == "fem" else f"a {initial.model!r} result"
        raise OptionError(f"initial is {what} (model {initial.model!r}): the shell restarts only from a "
                          "shell equilibrium (model 'shell'), whose dofs are Argyris dofs")
    if initial.state is None:
        raise OptionError("initial (a shell result) holds no dofs (state) to restart from")
    if initial.scene != scene:
        a, b = initial.scene.to_dict(), scene.to_dict()
        diff = ", ".join(f"{k} {a.get(k)!r} there, {b.get(k)!r} here" for k in sorted(set(a) | set(b))
                         if a.get(k) != b.get(k))
        raise OptionError(f"initial is of another scene ({diff}): a restart solves the same scene on another mesh")


def restart_state(initial, pb) -> np.ndarray:
    """The dofs of ``initial`` (a :class:`lattice.result.SolveResult` of the shell, an
    equilibrium of ``pb``'s scene on another mesh) on the problem ``pb``
    (:class:`dcone_fem.shell_solve.ShellProblem`): a half state extends to a whole sheet
    by reflection (``mirror=True``); a whole state restricts to a half sheet (its
    asymmetric part is then dropped by the mirror conditions, which the solver holds).
    Anything else is an OptionError saying why (:func:`check_initial`, and a mesh that
    cannot be rebuilt, :func:`source_space`)."""
    check_initial(initial, pb.scene)
    src = source_space(initial, pb.scene)
    return transfer(initial.state, src, pb.space, mirror=bool(initial.half) and not pb.half)
