"""Plate and shell checks with known answers for the FEM path (PHYSICS.md §6).

``python -m dcone_fem.verify --json`` prints a JSON list, one object per check, with
``name``, ``computed``, ``reference``, ``rel_error``, ``mesh_size`` (and keys of the
check's own); without ``--json``, one line per check.  ``--only plate`` or ``--only
shell`` runs one half; the meshes are options (``--help``; a bad value is a usage
error, exit 2).  Convergence rates are least-squares slopes of log(error) against
log(h) by the project's one fit, :func:`lattice.fits.power_law`
(:func:`convergence_rate`).  The FvK plate checks (this module):

* clamped circular plate (radius a) under a central point load F:
  w(0) = F a² / (16 π D), on three uniform gmsh disc meshes, and the observed
  convergence rate of the error in h (Morley: 2 expected for w; the point load's
  r² ln r singularity costs a little, ~1.7–1.9 is measured);
* simply supported circular plate, central point load: w(0) = (3+ν) F a²/(16π(1+ν)D)
  (Morley's free edge normal derivatives capture the boundary moment on the polygonal
  disc: no Babuška paradox is seen, the rate is that of the clamped plate);
* large deflection (von Kármán) of a clamped, in-plane-held circular plate under uniform
  pressure q against Roark's fit q a⁴/(E t⁴) = K₁ (w₀/t) + K₂ (w₀/t)³ with
  K₁ = 5.33/(1−ν²), K₂ = 2.6/(1−ν²) (Roark's Formulas, Table 11.11 case 10a; derived
  from Way 1934).  Roark's fit is an approximation good to a few per cent, so the check
  is stated against a 5 % tolerance; the small-load end must match the linear plate.
  The same case is also compared with the exact axisymmetric von Kármán solution (the
  problem Way solved by power series), computed here by collocation of the radial ODEs
  (:func:`axisymmetric_vonkarman`, scipy ``solve_bvp``, tolerance 1e-8): it differs from
  Roark's fit by 1–5 % at w₀/t ≈ 1–2, and the FEM converges to it.

The plate checks use the same :class:`~dcone_fem.forms.PlateEnergy` as the d-cone (rim
off).  The geometrically exact Koiter shell's checks (:mod:`dcone_fem.verify_shell`,
on :class:`~dcone_fem.shell.ShellEnergy`, the shell model's energy; its docstring has
the details):

* isometric wraps of the flat sheet onto a cylinder and a cone: the interpolant costs
  the exact bending energy and no membrane energy, the bending error falling as h⁶
  (P5 interpolation) on 4 meshes each;
* a strip under an end couple M = 2πD/L rolls into a ring: the end turns by 2π (to the
  Koiter membrane correction 6.6·10⁻⁴ of this thickness; the ring closes), and by the
  exact Koiter angle to 7·10⁻¹⁰ on the finest of 3 meshes (rate ≈ 8);
* the small-slope limit is the FvK plate: the shell's stretching and bending energies of
  small-slope fields differ from the FvK densities' by O(δ²); on the clamped square
  plate under pressure the shell's linear limit is the Kirchhoff plate (w₀ = α q a⁴/D,
  α from a converged Ritz series, :func:`~dcone_fem.verify_shell.clamped_square_alpha`)
  and its finite deflection (w₀ ≈ 0.94 t) tends to the FvK plate's on the same Argyris
  mesh as (t/a)².
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys

import numpy as np

from lattice.fits import power_law
from lattice.minimize import Criterion, Objective, minimize

from .forms import PlateEnergy
from .material import plate_material
from .mesh import disk_mesh
from .space import PlateSpace

log = logging.getLogger(__name__)

__all__ = ["point_load_plate", "large_deflection_plate", "convergence_rate", "run_checks",
           "ROARK_K1", "ROARK_K2", "main"]

ROARK_K1, ROARK_K2 = 5.33, 2.6     # times 1/(1−ν²)


def _disk_space(a, h):
    m = disk_mesh(a, h)
    return PlateSpace(m)


def _edge_constraints(sp_, clamped: bool, hold_u: str = "all") -> dict:
    sk = sp_.skmesh
    fixed = {}
    if hold_u == "all":
        fixed.update({i: 0.0 for i in range(2 * sp_.nu_)})
    else:   # in-plane held at the edge only
        bd = sp_.bu.get_dofs().all()
        fixed.update({int(i): 0.0 for i in bd})
        fixed.update({int(i) + sp_.nu_: 0.0 for i in bd})
    fixed.update({int(sp_.vw[i]): 0.0 for i in sk.boundary_nodes()})
    if clamped:
        fixed.update({int(sp_.bw.facet_dofs[0][f] + sp_.off_w): 0.0 for f in sk.boundary_facets()})
    return fixed


def point_load_plate(h: float, support: str = "clamped", a: float = 1.0, nu: float = 0.3,
                     E: float = 1.0, t: float = 0.1, F: float = 1.0) -> dict:
    """Linear Kirchhoff disc under a central point load: the FEM w(0) and the closed form.

    The plate is linear at U = 0 (the FvK strain's ½∇w⊗∇w has zero derivative there), so
    one Newton step from zero, H ΔU = −g, is the linear solution."""
    import scipy.sparse.linalg as spla
    mat = plate_material(E, t, nu)
    sp_ = _disk_space(a, h)
    en = PlateEnergy(sp_, mat, fixed=_edge_constraints(sp_, support == "clamped"), tip_force=F)
    q = np.zeros(en.n_free)
    _, g = en.fun_grad(q)
    dq = spla.spsolve(en.hessian(q).tocsc(), -g)
    w0 = -en.full(dq)[sp_.vw[sp_.tip]]
    D = mat.kappa
    ref = F * a * a / (16 * math.pi * D)
    if support != "clamped":
        ref *= (3 + nu) / (1 + nu)
    return {"name": f"{support}_point_load_w0", "computed": float(w0), "reference": float(ref),
            "rel_error": float(abs(w0 - ref) / ref), "mesh_size": h, "n_dofs": int(en.n_free)}


def roark_deflection(load: float, nu: float) -> float:
    """w₀/t from Roark's fit for the load parameter q a⁴/(E t⁴) (real root of the cubic)."""
    k1, k2 = ROARK_K1 / (1 - nu * nu), ROARK_K2 / (1 - nu * nu)
    r = np.roots([k2, 0.0, k1, -load])
    return float(np.real(r[np.argmin(np.abs(np.imag(r)))]))


def axisymmetric_vonkarman(load: float, nu: float = 0.3) -> float:
    """w₀/t of the clamped, in-plane-held FvK disc under the pressure parameter
    q a⁴/(E t⁴), from the radial equations (a = t = E = 1, φ = w', u radial):

    D(φ'' + φ'/r − φ/r²) = N_r φ + q r/2,
    u'' = (1−ν)(u/r − u' − φ²/2)/r − φφ' − ν u'/r + ν u/r²,   (r N_r)' = N_θ,

    φ = u = 0 at r = 0 (started at r = 1e-6) and at r = 1."""
    from scipy.integrate import quad, solve_bvp
    q, D, C = load, 1.0 / (12 * (1 - nu ** 2)), 1.0 / (1 - nu ** 2)
    r0 = 1e-6

    def f(r, y):
        phi, dphi, u, du = y
        Nr = C * (du + 0.5 * phi ** 2 + nu * u / r)
        d2phi = (Nr * phi + q * r / 2) / D - dphi / r + phi / r ** 2
        d2u = (1 - nu) * (u / r - du - 0.5 * phi ** 2) / r - phi * dphi - nu * du / r + nu * u / r ** 2
        return np.vstack([dphi, d2phi, du, d2u])

    r = np.linspace(r0, 1.0, 400)
    phi = 0.3 * q * r * (1 - r * r) / (16 * D)
    sol = solve_bvp(f, lambda ya, yb: np.array([ya[0], ya[2], yb[0], yb[2]]), r,
                    np.vstack([phi, np.gradient(phi, r), 0 * r, 0 * r]), tol=1e-8, max_nodes=200000)
    if sol.status != 0:
        raise RuntimeError(f"axisymmetric von Karman BVP failed: {sol.message}")
    # pressure q pushes +z here, so w₀ = −∫φ dr > 0 with w(1) = 0
    return -quad(lambda x: sol.sol(x)[0], r0, 1.0, limit=200)[0]


def large_deflection_plate(h: float, loads=(2.0, 10.0, 30.0), a: float = 10.0, t: float = 1.0,
                           E: float = 1.0, nu: float = 0.3) -> list:
    """Clamped, in-plane-held FvK disc under uniform pressure; w₀/t per load parameter
    q a⁴/(E t⁴) against Roark's fit.  ``h`` is relative to the radius a."""
    mat = plate_material(E, t, nu)
    sp_ = _disk_space(a, h * a)
    out = []
    U = np.zeros(sp_.n)
    pattern = None
    for L in loads:
        q = L * E * t ** 4 / a ** 4
        en = PlateEnergy(sp_, mat, fixed=_edge_constraints(sp_, True, hold_u="edge"), pressure=q,
                         pattern=pattern)
        pattern = en.pattern
        obj = Objective(en.fun_grad, en.hessian, max_step=0.5 * t)
        r = minimize(obj, en.reduce(U), "newton", Criterion(tol=1e-12, gap_rtol=1e-14,
                                                            require_minimum=False))
        if not r.converged:
            raise RuntimeError(f"large-deflection plate did not converge at load {L}: {r.message}")
        U = en.full(r.q)
        w0 = U[sp_.vw[sp_.tip]] / t
        ref = roark_deflection(L, nu)
        exact = axisymmetric_vonkarman(L, nu)
        out.append({"name": f"clamped_pressure_vonKarman_w0_over_t[qa4/Et4={L:g}]",
                    "computed": float(w0), "reference": ref, "rel_error": float(abs(w0 - ref) / ref),
                    "mesh_size": h, "linear_w0_over_t": L * (1 - nu * nu) / ROARK_K1,
                    "reference_source": "Roark's fit K1=5.33/(1-nu^2), K2=2.6/(1-nu^2)"})
        out.append({"name": f"clamped_pressure_vonKarman_w0_over_t_exact[qa4/Et4={L:g}]",
                    "computed": float(w0), "reference": exact,
                    "rel_error": float(abs(w0 - exact) / exact), "mesh_size": h,
                    "reference_source": "axisymmetric FvK ODEs by collocation (solve_bvp)"})
    return out


def convergence_rate(hs, errors) -> float:
    """Least-squares slope of log(error) against log(h), by the project's one fit
    (:func:`lattice.fits.power_law`; two meshes are enough for a slope)."""
    return float(power_law(hs, errors, min_points=2).exponent)


def run_checks(hs=(0.1, 0.05, 0.025), large_h: float = 0.025) -> list:
    """The plate checks of PHYSICS.md §6 (see module docstring) as a list of dicts; the
    shell's are :func:`dcone_fem.verify_shell.run_shell_checks`."""
    out = []
    for support in ("clamped", "simply_supported"):
        rows = [point_load_plate(h, support) for h in hs]
        out.extend(rows)
        rate = convergence_rate(hs, [r["rel_error"] for r in rows])
        out.append({"name": f"{support}_point_load_rate", "computed": rate, "reference": 2.0,
                    "rel_error": abs(rate - 2.0) / 2.0, "mesh_size": list(hs)})
    out.extend(large_deflection_plate(large_h))
    return out


def _number(kind, what: str, high: float = math.inf, even: bool = False, least: float = 0.0):
    """An argparse ``type``: a finite ``kind`` above 0, at least ``least``, below ``high``
    (and even), else an ArgumentTypeError, which argparse reports with the option's name
    (exit 2)."""
    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{what} expected, got {text!r}") from None
        if not (math.isfinite(v) and 0 < v < high and v >= least) or (even and v % 2):
            raise argparse.ArgumentTypeError(f"{what} expected, got {text!r}")
        return v
    return parse


_POSITIVE = _number(float, "a positive number")
_CELLS = _number(int, "a positive whole number of cells")
_RING_CELLS = _number(int, "a whole number of cells, at least 2 (one does not converge)", least=2)
_EVEN_CELLS = _number(int, "an even positive number of cells (the centre a vertex)", even=True)
_RATIO = _number(float, "a thickness ratio t/a in (0, 1)", high=1.0)


def _parser() -> argparse.ArgumentParser:
    from lattice.cli import add_output_arguments
    from .verify_shell import SHELL_DEFAULTS as S
    p = argparse.ArgumentParser(prog="python -m dcone_fem.verify", description=__doc__.splitlines()[0])
    add_output_arguments(p, json_help="print the JSON list",
                         exit_status="exit status: 0 the checks ran (their errors are in the rows), "
                                     "2 a bad option value")
    p.add_argument("--only", choices=("plate", "shell"), help="run only the plate or only the shell checks")
    g = p.add_argument_group("plate checks")
    g.add_argument("--mesh-sizes", type=_POSITIVE, nargs=3, default=(0.1, 0.05, 0.025),
                   help="three disc mesh sizes (radius 1) for the point-load checks")
    g.add_argument("--large-mesh-size", type=_POSITIVE, default=0.025,
                   help="mesh size / radius of the von Karman check")
    g = p.add_argument_group("shell checks (cells per mesh, one mesh per value, coarse to fine)")
    g.add_argument("--cylinder-cells", type=_CELLS, nargs="+", default=S["cylinder_ns"], metavar="N",
                   help="cylinder wrap on 3N x N cells (default %(default)s)")
    g.add_argument("--cone-cells", type=_CELLS, nargs="+", default=S["cone_ns"], metavar="N",
                   help="cone wrap on N x N cells (default %(default)s)")
    g.add_argument("--ring-cells", type=_RING_CELLS, nargs="+", default=S["ring_nxs"], metavar="N",
                   help="end-moment strip on N x 1 cells (default %(default)s)")
    g.add_argument("--square-cells", type=_EVEN_CELLS, nargs="+", default=S["square_ns"], metavar="N",
                   help="clamped square plate on N x N cells; the FvK comparison on the finest "
                        "(default %(default)s)")
    g.add_argument("--thickness-ratios", type=_RATIO, nargs="+", default=S["thickness_ratios"],
                   metavar="T", help="t/a of the shell-FvK comparison (default %(default)s)")
    return p


def main(argv=None) -> int:
    p = _parser()
    args = p.parse_args(argv)
    for opt in ("mesh_sizes", "cylinder_cells", "cone_cells", "ring_cells", "square_cells",
                "thickness_ratios"):
        v = getattr(args, opt)
        if len(set(v)) < 2:
            p.error(f"argument --{opt.replace('_', '-')}: a rate needs at least two different values, "
                    f"got {' '.join(map(str, v))}")
    from lattice.cli import run_main, setup_logging
    setup_logging(args)
    return run_main(_run, args)


def _run(args) -> int:
    rows = []
    if args.only in (None, "plate"):
        rows += run_checks(tuple(args.mesh_sizes), args.large_mesh_size)
    if args.only in (None, "shell"):
        from .verify_shell import run_shell_checks
        rows += run_shell_checks(cylinder_ns=tuple(args.cylinder_cells), cone_ns=tuple(args.cone_cells),
                                 ring_nxs=tuple(args.ring_cells), square_ns=tuple(args.square_cells),
                                 thickness_ratios=tuple(args.thickness_ratios))
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        for r in rows:
            h = r["mesh_size"]
            h = ", ".join(f"{x:.4g}" for x in h) if isinstance(h, (list, tuple)) else f"{h:.4g}"
            print(f"{r['name']:<75s} computed {r['computed']:.6g}  reference {r['reference']:.6g}  "
                  f"rel.err {r['rel_error']:.3g}  h={h}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
