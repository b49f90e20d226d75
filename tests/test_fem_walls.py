"""The FEM at the rim law's step: H(z) switches a quadrature point's rim term on as it
rises through the rim plane, so a point just below the plane whose force pushes it up
is held there by a jump in the energy.  Newton holds the dofs that would lift it
(``walls``, the lattice's rule on the rim's quadrature points) and certifies the rest;
the step's reaction on them joins the rim's force (seen on the small preset's whole
sheet with one BLAS thread: a band point at z = −4e-15, 2.8 lattice spacings inside the
ring, stalled the last load step at a force of 4.3e-8 with every step rejected)."""

import math

import numpy as np
import pytest

from dcone_fem.forms import PlateEnergy, RimLaw
from dcone_fem.material import Material
from dcone_fem.mesh import disk_mesh
from dcone_fem.newton import ConvexDiagonalShift
from dcone_fem.shell import ShellEnergy, ShellSpace
from dcone_fem.space import PlateSpace
from dcone_fem.verify_shell import rect, zero6
from lattice.minimize import Criterion, Objective, newton

MAT = Material(kappa=0.01, kappa_G=-0.012, Yh=1.2, nu=1 / 3)


@pytest.fixture(scope="module")
def space(tmp_path_factory):
    return PlateSpace(disk_mesh(1.0, 0.35, cache_dir=tmp_path_factory.mktemp("c")),
                      rim_band=(0.6, 0.2))


def _heights(en, U):
    """Positions (M, 3), dofs (M, k) and coefficients (M, k) of every rim point."""
    parts = list(en._rim_heights(U))
    return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))


def _tilted(X, P, z0, slope=0.3, angle=0.3):
    """The plane through height z0 at P, rising along the azimuth ``angle``: (w, ∇w)."""
    n = np.array([math.cos(angle), math.sin(angle)])
    w = lambda x, y: z0 + slope * ((x - P[0]) * n[0] + (y - P[1]) * n[1])   # noqa: E731
    return w, (lambda x, y: (slope * n[0] + 0 * x, slope * n[1] + 0 * x))


def _plate_under_step(space, z0):
    """A plate energy (pressure pushing up) and a tilted state whose zero line passes
    just above one band point P inside the ring (z = z0 there): (energy, U, index of P)."""
    rim = RimLaw(R=0.6, Cp=1e-3, xi=0.2, area_per_node=math.sqrt(3) / 2)
    x0 = _heights(PlateEnergy(space, MAT, rim=rim), np.zeros(space.n))[0]
    i = int(np.argmin(np.abs(np.hypot(x0[:, 0], x0[:, 1]) - 0.5)))
    w, gw = _tilted(x0, x0[i], z0)
    U = np.zeros(space.n)
    U[space.off_w:] = space.interpolate_w(w, gw)
    tip = int(space.vw[space.tip])
    return PlateEnergy(space, MAT, rim=rim, fixed={tip: float(U[tip])}, pressure=0.3), U, i


def test_plate_walls_hold_the_dofs_that_lift_a_point_just_under_the_step(space):
    en, U, i = _plate_under_step(space, -1e-9)
    q = en.reduce(U)
    x, dofs, T = _heights(en, U)
    near = (x[:, 2] <= 0) & (x[:, 2] > -1e-6)
    assert np.flatnonzero(near).tolist() == [i]              # P alone sits just under the plane
    lift = np.zeros(space.n)
    lift[space.vw] = 1e-3                                    # a rigid rise of the sheet
    d = en.reduce(U + lift) - q
    m = en.walls(q, d)
    expect = set(dofs[i][(T[i] * lift[dofs[i]] > 0) & en.free[dofs[i]]].tolist())
    assert expect and set(np.flatnonzero(en.free)[m].tolist()) == expect
    assert not en.walls(q, -d).any()                         # lowering it crosses nothing
    # its force pushes it up (the pressure): the force names the same kind of dofs
    g = en.fun_grad(q)[1]
    up = en.walls(q, -g)
    assert up.any() and set(np.flatnonzero(en.free)[up]) <= set(dofs[i].tolist())
    assert not en.walls(q, g).any()
    # a point already across, or well below the band, is at no step
    for z0 in (1e-9, -1e-4):
        en2, U2, _ = _plate_under_step(space, z0)
        assert not en2.walls(en2.reduce(U2), d).any()


def test_shell_walls_hold_the_dofs_that_lift_a_point_just_under_the_step():
    sp_ = ShellSpace(rect(1.0, 5.0, 8, -0.6, 0.6, 2), rim_band=(3.0, 0.6))
    rim = RimLaw(R=3.0, Cp=1e-3, xi=0.5, area_per_node=0.8)
    en = ShellEnergy(sp_, MAT, rim=rim, fixed={sp_.tip_w: 0.0}, dof_scale=sp_.dof_scales())
    x0 = _heights(en, np.zeros(sp_.n))[0]
    i = int(np.argmin(np.abs(np.hypot(x0[:, 0], x0[:, 1]) - 2.7) + np.abs(x0[:, 1] - 0.1)))
    w, gw = _tilted(x0, x0[i], -1e-9)
    U = sp_.interpolate_map(zero6, zero6, lambda x, y: (w(x, y), *gw(x, y), 0 * x, 0 * x, 0 * x))
    U[sp_.tip_w] = w(*sp_.p[sp_.tip])
    en = ShellEnergy(sp_, MAT, rim=rim, fixed={sp_.tip_w: float(U[sp_.tip_w])}, dof_scale=sp_.dof_scales())
    q = en.reduce(U)
    x, dofs, T = _heights(en, U)
    assert np.flatnonzero((x[:, 2] <= 0) & (x[:, 2] > -1e-6)).tolist() == [i]
    lift = np.zeros(sp_.n)
    lift[sp_.vertex_dof(2, "u", np.arange(sp_.nv))] = 1e-3
    d = en.reduce(U + lift) - q                              # in the scaled unknowns
    m = en.walls(q, d)
    expect = set(dofs[i][(T[i] * lift[dofs[i]] > 0) & en.free[dofs[i]]].tolist())
    assert expect and set(np.flatnonzero(en.free)[m].tolist()) == expect
    assert not en.walls(q, -d).any()


def _smooth_minimum(space, fixed, crit):
    """The plate's minimum without the rim (the state the step will interrupt)."""
    en = PlateEnergy(space, MAT, fixed=fixed)
    r = newton(Objective(en.fun_grad, en.hessian, max_step=0.05), np.zeros(en.n_free), crit)
    assert r.converged
    return en.full(r.q)


def test_newton_holds_a_point_at_the_step_and_certifies_the_rest(space):
    """The rim law with ξ far beyond the sheet is a pure step H(z)·Cp/ξ⁸ (its smooth
    part's force is ~1e-13): the sheet, held at four heights, is started just below
    its smooth minimum, whose one point P lies just above the plane.  P cannot rise
    through the step, so without walls Newton never passes the force test; with them
    it holds P's lifting dofs and certifies, and the step's reaction on them closes
    the vertical balance of the held heights and the rim."""
    p = space.mesh.p
    tip = int(space.vw[space.tip])
    v1 = int(space.vw[np.argmin(np.hypot(p[:, 0] - 1.0, p[:, 1]))])
    v2 = int(space.vw[np.argmin(np.hypot(p[:, 0] + 0.5, p[:, 1] - 0.87))])
    v3 = int(space.vw[np.argmin(np.hypot(p[:, 0] + 0.5, p[:, 1] + 0.87))])
    pin = int(space.off_u2 + space.vu[np.argmin(np.hypot(p[:, 0] - 0.5, p[:, 1]))])
    heights = {tip: -0.05, v1: 0.02, v2: -0.03, v3: 0.0}     # not in one plane: the sheet bends
    inplane = {int(space.off_u1 + space.vu[space.tip]): 0.0, int(space.off_u2 + space.vu[space.tip]): 0.0,
               pin: 0.0}
    crit = Criterion(tol=1e-10, gap_rtol=1e-12)
    Us = _smooth_minimum(space, {**heights, **inplane}, crit)
    rim = RimLaw(R=0.6, Cp=1e5, xi=10.0, area_per_node=math.sqrt(3) / 2)
    probe = PlateEnergy(space, MAT, rim=rim, fixed=inplane)
    zs = _heights(probe, Us)[0][:, 2]
    # P: a point with no other within 3e-5 of its height, in the middle of the range
    srt = np.sort(zs)
    gap = np.minimum(np.diff(srt)[1:], np.diff(srt)[:-1])
    k = int(np.argmax(np.where(np.abs(srt[1:-1]) < 0.02, gap, 0.0))) + 1
    assert gap[k - 1] > 3e-5
    c = 1e-6 - srt[k]                                       # P ends 1e-6 above the plane
    en = PlateEnergy(space, MAT, rim=rim, fixed={**{j: v + c for j, v in heights.items()}, **inplane})
    U0 = Us.copy()
    U0[space.vw] += c - 4e-6                                 # start 3e-6 below it
    U0[list(heights)] = [v + c for v in heights.values()]
    q0 = en.reduce(U0)
    shift = lambda: ConvexDiagonalShift(lambda q: en.hessian(q, True))   # noqa: E731
    bare = newton(Objective(en.fun_grad, en.hessian, max_step=0.05), q0, crit, max_iter=60, shift=shift())
    assert not bare.converged and bare.max_force > 1e-8
    r = newton(Objective(en.fun_grad, en.hessian, max_step=0.05, walls=en.walls), q0, crit,
               max_iter=200, shift=shift())
    assert r.converged and r.n_held >= 1 and "held at an energy step" in r.message
    U = en.full(r.q)
    x, dofs, _ = _heights(en, U)
    at = np.flatnonzero((x[:, 2] <= 0) & (x[:, 2] > -1e-6))
    assert len(at) >= 1
    assert set(np.flatnonzero(en.free)[r.held]) <= set(dofs[at].ravel().tolist())
    g = en.fun_grad_full(U)[1]
    assert np.abs(g[en.free][r.held]).max() > 100 * crit.tol     # the step holds them
    # vertical balance: held heights + the step's reaction + the rim = 0
    wall = en.wall_reactions(U, r.held).sum()
    F_rim = en.rim_forces(U)[:, 2].sum()
    held_heights = sum(g[j] for j in heights)
    assert abs(wall) > 100 * crit.tol
    assert abs(held_heights + wall + F_rim) < 1e-4 * abs(wall)
