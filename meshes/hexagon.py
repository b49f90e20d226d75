"""gmsh source of the d-cone sheet: a regular hexagon of side ``Rp`` (one vertex on +x),
the tip as an embedded node at the origin and the rim circle ρ = R as an embedded curve.

Element size is graded by two distance fields (gmsh ``Distance`` + ``Threshold``):

* from the tip: ``h_tip`` within ``tip_radius``, growing linearly to ``h_far``;
* from the rim circle: ``h_rim`` within ``rim_band`` of ρ = R (the rim potential has
  width ξ, so the band must hold the sheet wherever it can touch the ring), growing
  linearly to ``h_far``.

The background size is the minimum of the two.  Physical groups: ``sheet`` (2-D),
``rim`` (the embedded circle), ``border`` (the hexagon's edges), ``tip`` (the node at
the origin).  The mesh is written as a gmsh 4.1 ``.msh`` file by :func:`build` (the
hexagon), :func:`build_half` (its mirror half y >= 0, with the extra group ``mirror``)
or :func:`build_disk` (the plate checks); they need nothing but the ``gmsh`` Python API.

Run as a script to build one mesh: ``python -m meshes.hexagon 60 38 --h-rim 0.5 out.msh``
(``--half``: the mirror half; ``--json``: print what was written).  Exit status 0 when
the mesh is written, 2 on bad input (a rim outside the sheet, a size that is not positive).
"""

from __future__ import annotations

import math

#: bump when the geometry or the size fields change, so cached meshes are rebuilt
SOURCE_VERSION = 2


def build(path, Rp: float, R: float, h_tip: float, h_rim: float, h_far: float,
          rim_band: float, tip_radius: float, grading: float = 0.25, seed: int = 0) -> None:
    """Mesh the hexagon and write it to ``path`` (gmsh 4.1 format).

    Parameters
    ----------
    Rp, R : float
        Hexagon side and rim radius (lattice units).
    h_tip, h_rim, h_far : float
        Target element sizes at the tip, on the rim band and far from both.
    rim_band : float
        Half-width of the band |ρ − R| < rim_band meshed at ``h_rim``.
    tip_radius : float
        Radius of the disc around the tip meshed at ``h_tip``.
    grading : float
        Growth of the element size per unit distance outside those regions.
    """
    import gmsh

    # interruptible=False: gmsh otherwise installs a SIGINT handler, which fails off the
    # main thread
    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("Mesh.RandomSeed", seed)
        gmsh.model.add("hexagon")
        geo = gmsh.model.geo
        corners = [geo.addPoint(Rp * math.cos(k * math.pi / 3), Rp * math.sin(k * math.pi / 3), 0.0)
                   for k in range(6)]
        edges = [geo.addLine(corners[k], corners[(k + 1) % 6]) for k in range(6)]
        loop = geo.addCurveLoop(edges)
        surf = geo.addPlaneSurface([loop])
        tip = geo.addPoint(0.0, 0.0, 0.0)
        ring = [geo.addPoint(R * math.cos(k * math.pi / 2), R * math.sin(k * math.pi / 2), 0.0)
                for k in range(4)]
        arcs = [geo.addCircleArc(ring[k], tip, ring[(k + 1) % 4]) for k in range(4)]
        geo.synchronize()
        gmsh.model.mesh.embed(0, [tip], 2, surf)
        gmsh.model.mesh.embed(1, arcs, 2, surf)

        _size_fields(gmsh, [tip], arcs, R, h_tip, h_rim, h_far, rim_band, tip_radius, grading)
        _generate(gmsh, path, surf, arcs, edges, tip)
    finally:
        gmsh.finalize()


def build_half(path, Rp: float, R: float, h_tip: float, h_rim: float, h_far: float,
               rim_band: float, tip_radius: float, grading: float = 0.25, seed: int = 0) -> None:
    """Mesh the half hexagon y >= 0 (the mirror line y = 0 through the tip and the two
    opposite vertices (±Rp, 0)) and write it to ``path``.

    Same size fields as :func:`build`; the tip is a vertex of the mirror line, the rim is
    the embedded half circle, which meets the mirror line at (±R, 0).  Physical groups:
    ``sheet``, ``rim``, ``border`` (the four hexagon edges of the upper half), ``mirror``
    (the segment y = 0) and ``tip``."""
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("Mesh.RandomSeed", seed)
        gmsh.model.add("half_hexagon")
        geo = gmsh.model.geo
        corners = [geo.addPoint(Rp * math.cos(k * math.pi / 3), Rp * math.sin(k * math.pi / 3), 0.0)
                   for k in range(4)]                      # (Rp, 0) ... (-Rp, 0)
        tip = geo.addPoint(0.0, 0.0, 0.0)
        rim_r, rim_top, rim_l = (geo.addPoint(R, 0.0, 0.0), geo.addPoint(0.0, R, 0.0),
                                 geo.addPoint(-R, 0.0, 0.0))
        edges = [geo.addLine(corners[k], corners[k + 1]) for k in range(3)]
        mirror = [geo.addLine(corners[3], rim_l), geo.addLine(rim_l, tip), geo.addLine(tip, rim_r),
                  geo.addLine(rim_r, corners[0])]
        loop = geo.addCurveLoop(edges + mirror)
        surf = geo.addPlaneSurface([loop])
        arcs = [geo.addCircleArc(rim_r, tip, rim_top), geo.addCircleArc(rim_top, tip, rim_l)]
        geo.synchronize()
        gmsh.model.mesh.embed(1, arcs, 2, surf)
        _size_fields(gmsh, [tip], arcs, R, h_tip, h_rim, h_far, rim_band, tip_radius, grading)
        _generate(gmsh, path, surf, arcs, edges, tip, mirror=mirror)
    finally:
        gmsh.finalize()


def _generate(gmsh, path, surf, arcs, edges, tip, mirror=None) -> None:
    """Name the physical groups (``sheet``, ``rim``, ``border``, ``tip``, and ``mirror``
    for the half sheet), mesh, smooth and write."""
    gmsh.model.addPhysicalGroup(2, [surf], name="sheet")
    gmsh.model.addPhysicalGroup(1, arcs, name="rim")
    gmsh.model.addPhysicalGroup(1, edges, name="border")
    if mirror is not None:
        gmsh.model.addPhysicalGroup(1, mirror, name="mirror")
    gmsh.model.addPhysicalGroup(0, [tip], name="tip")
    gmsh.model.mesh.generate(2)
    gmsh.model.mesh.optimize("Laplace2D")
    gmsh.write(str(path))


def _size_fields(gmsh, tip_points, rim_curves, R, h_tip, h_rim, h_far, rim_band, tip_radius,
                 grading) -> None:
    """The background size: min of the tip and rim Threshold fields (module docstring)."""
    f_tip_d = gmsh.model.mesh.field.add("Distance")
    gmsh.model.mesh.field.setNumbers(f_tip_d, "PointsList", tip_points)
    f_tip = gmsh.model.mesh.field.add("Threshold")
    gmsh.model.mesh.field.setNumber(f_tip, "InField", f_tip_d)
    gmsh.model.mesh.field.setNumber(f_tip, "SizeMin", h_tip)
    gmsh.model.mesh.field.setNumber(f_tip, "SizeMax", h_far)
    gmsh.model.mesh.field.setNumber(f_tip, "DistMin", tip_radius)
    gmsh.model.mesh.field.setNumber(f_tip, "DistMax", tip_radius + (h_far - h_tip) / grading)

    f_rim_d = gmsh.model.mesh.field.add("Distance")
    gmsh.model.mesh.field.setNumbers(f_rim_d, "CurvesList", rim_curves)
    gmsh.model.mesh.field.setNumber(f_rim_d, "Sampling", max(200, int(2 * math.pi * R / h_rim / 2)))
    f_rim = gmsh.model.mesh.field.add("Threshold")
    gmsh.model.mesh.field.setNumber(f_rim, "InField", f_rim_d)
    gmsh.model.mesh.field.setNumber(f_rim, "SizeMin", h_rim)
    gmsh.model.mesh.field.setNumber(f_rim, "SizeMax", h_far)
    gmsh.model.mesh.field.setNumber(f_rim, "DistMin", rim_band)
    gmsh.model.mesh.field.setNumber(f_rim, "DistMax", rim_band + (h_far - h_rim) / grading)

    f_min = gmsh.model.mesh.field.add("Min")
    gmsh.model.mesh.field.setNumbers(f_min, "FieldsList", [f_tip, f_rim])
    gmsh.model.mesh.field.setAsBackgroundMesh(f_min)
    for opt in ("Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints",
                "Mesh.MeshSizeFromCurvature"):
        gmsh.option.setNumber(opt, 0)
    gmsh.option.setNumber("Mesh.Algorithm", 6)        # Frontal-Delaunay: good angles
    gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)


def build_disk(path, a: float, h: float, seed: int = 0) -> None:
    """A disc of radius ``a`` with a node at its centre, uniform size ``h`` (for the
    plate checks).  Physical groups ``sheet``, ``border``, ``tip``."""
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("Mesh.RandomSeed", seed)
        gmsh.model.add("disk")
        geo = gmsh.model.geo
        c = geo.addPoint(0, 0, 0)
        ring = [geo.addPoint(a * math.cos(k * math.pi / 2), a * math.sin(k * math.pi / 2), 0.0)
                for k in range(4)]
        arcs = [geo.addCircleArc(ring[k], c, ring[(k + 1) % 4]) for k in range(4)]
        surf = geo.addPlaneSurface([geo.addCurveLoop(arcs)])
        geo.synchronize()
        gmsh.model.mesh.embed(0, [c], 2, surf)
        gmsh.option.setNumber("Mesh.MeshSizeMin", h)
        gmsh.option.setNumber("Mesh.MeshSizeMax", h)
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        gmsh.model.addPhysicalGroup(2, [surf], name="sheet")
        gmsh.model.addPhysicalGroup(1, arcs, name="border")
        gmsh.model.addPhysicalGroup(0, [c], name="tip")
        gmsh.model.mesh.generate(2)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()


def build_parser():
    import argparse

    from lattice.cli import add_output_arguments

    p = argparse.ArgumentParser(prog="python -m meshes.hexagon", description=__doc__.splitlines()[0])
    p.add_argument("Rp", type=float, help="hexagon side")
    p.add_argument("R", type=float, help="rim radius")
    p.add_argument("out", help="the .msh file to write")
    p.add_argument("--h-rim", type=float, default=0.5)
    p.add_argument("--h-tip", type=float, default=0.5)
    p.add_argument("--h-far", type=float, default=4.0)
    p.add_argument("--rim-band", type=float, default=1.5)
    p.add_argument("--tip-radius", type=float, default=2.0)
    p.add_argument("--half", action="store_true", help="the mirror half y >= 0 (build_half)")
    add_output_arguments(p, json_help="print the file and its parameters as one JSON object",
                         exit_status="exit status: 0 the mesh is written, 2 bad input")
    return p


def _main(a) -> int:
    from lattice.scene import OptionError
    sizes = {"Rp": a.Rp, "R": a.R, "--h-rim": a.h_rim, "--h-tip": a.h_tip, "--h-far": a.h_far,
             "--rim-band": a.rim_band, "--tip-radius": a.tip_radius}
    for name, v in sizes.items():
        if not (math.isfinite(v) and v > 0):
            raise OptionError(f"{name} must be a positive number, got {v!r}")
    if a.R >= a.Rp * math.sqrt(3.0) / 2.0:
        raise OptionError(f"rim radius R={a.R!r} must be inside the hexagon of side Rp={a.Rp!r} "
                         f"(inradius {a.Rp * math.sqrt(3.0) / 2.0:.4g})")
    (build_half if a.half else build)(a.out, a.Rp, a.R, a.h_tip, a.h_rim, a.h_far, a.rim_band,
                                      a.tip_radius)
    if a.json:
        import json
        print(json.dumps({"path": str(a.out), "half": a.half, "Rp": a.Rp, "R": a.R, "h_tip": a.h_tip,
                          "h_rim": a.h_rim, "h_far": a.h_far, "rim_band": a.rim_band,
                          "tip_radius": a.tip_radius}, indent=1))
    elif not a.quiet:
        print(f"wrote {a.out}")
    return 0


def main(argv=None) -> int:
    from lattice.cli import run_main, setup_logging

    a = build_parser().parse_args(argv)
    setup_logging(a)
    return run_main(_main, a)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
