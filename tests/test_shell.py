"""The geometrically exact (Koiter) shell energy on Argyris elements (dcone_fem.shell):
the element (C¹, quintic reproduction, conditioning far from the origin), exact
derivatives against centred differences, isometric wraps (cylinder, cone) with their
convergence rate, the small-slope limit against the FvK plate term by term, the mirror
half-sheet conditions, and a strip under an end couple rolling up into a ring."""

import math

import numpy as np
import pytest
from skfem import MeshTri

from dcone_fem.forms import PlateEnergy
from dcone_fem.forms import bending_density as fvk_bending
from dcone_fem.forms import membrane_density as fvk_membrane
from dcone_fem.material import Material, plate_material
from dcone_fem.mesh import SheetMesh
from dcone_fem.shell import (EdgeCouple, ShellEnergy, ShellSpace, boundary_facets_where, clamp_dofs,
                             mirror_fixed_dofs, scalar_tables)
from dcone_fem.shell_density import bending_density, curvatures, membrane_density
from dcone_fem.space import PlateSpace
from lattice.minimize import Criterion, Objective, newton


def rect(x0, x1, nx, y0, y1, ny):
    return MeshTri.init_tensor(np.linspace(x0, x1, nx + 1), np.linspace(y0, y1, ny + 1))


def zero6(x, y):
    z = 0.0 * x
    return (z, z, z, z, z, z)


def polar_derivs(x, y, F, Fr, Ft, Frr, Frt, Ftt):
    """(F, F_x, F_y, F_xx, F_xy, F_yy) from the polar derivatives of F(r, θ)."""
    r = np.hypot(x, y)
    c, s = x / r, y / r
    Fx = Fr * c - Ft * s / r
    Fy = Fr * s + Ft * c / r
    Fxx = Frr * c * c - 2 * Frt * s * c / r + Ftt * s * s / r ** 2 + Fr * s * s / r + 2 * Ft * s * c / r ** 2
    Fyy = Frr * s * s + 2 * Frt * s * c / r + Ftt * c * c / r ** 2 + Fr * c * c / r - 2 * Ft * s * c / r ** 2
    Fxy = (Frr * s * c + Frt * (c * c - s * s) / r - Ftt * s * c / r ** 2 - Fr * s * c / r
           - Ft * (c * c - s * s) / r ** 2)
    return (F, Fx, Fy, Fxx, Fxy, Fyy)


def fd_derivs(f, x, y, h=1e-4):
    """Centred differences of a scalar f(x, y): (f_x, f_y, f_xx, f_xy, f_yy)."""
    return ((f(x + h, y) - f(x - h, y)) / (2 * h), (f(x, y + h) - f(x, y - h)) / (2 * h),
            (f(x + h, y) - 2 * f(x, y) + f(x - h, y)) / h ** 2,
            (f(x + h, y + h) - f(x + h, y - h) - f(x - h, y + h) + f(x - h, y - h)) / (4 * h * h),
            (f(x, y + h) - 2 * f(x, y) + f(x, y - h)) / h ** 2)


MAT = Material(kappa=0.7, kappa_G=-0.5, Yh=20.0, nu=0.3)


# -- the element ------------------------------------------------------------------------

def quintic(x0=0.0, y0=0.0):
    def f(x, y):
        x, y = x - x0, y - y0
        return (x ** 5 - 2 * x * y ** 3 + y ** 4 + 0.3 * x * x * y - y + 2,
                5 * x ** 4 - 2 * y ** 3 + 0.6 * x * y,
                -6 * x * y * y + 4 * y ** 3 + 0.3 * x * x - 1,
                20 * x ** 3 + 0.6 * y, -6 * y * y + 0.6 * x, -12 * x * y + 12 * y * y)
    return f


@pytest.mark.parametrize("shift,size", [(0.0, 1.0), (60.0, 0.35)])
def test_argyris_reproduces_quintics_far_from_the_origin(shift, size):
    # scikit-fem's ElementTriArgyris inverts a global-monomial Vandermonde matrix (cond
    # up to 4e17 on the d-cone mesh); the local scaled one stays well conditioned
    m = rect(shift, shift + 2 * size, 4, 0.5 * shift, 0.5 * shift + size, 2)
    sp_ = ShellSpace(m)
    assert sp_.vandermonde_cond.max() < 1e5
    f = quintic(shift + size, 0.5 * shift)
    U = np.concatenate([sp_.interpolate(f)] * 3)
    Z = sp_.derivatives(U)
    ex = f(sp_.Xq[..., 0], sp_.Xq[..., 1])
    for k in range(6):
        scale = max(1.0, np.abs(ex[k]).max())
        assert np.abs(Z[..., k, :] - ex[k][..., None]).max() < 1e-10 * scale


def test_argyris_space_is_C1():
    m = rect(0.0, 1.0, 3, 0.0, 1.0, 3)
    m = MeshTri(m.p + 0.05 * np.sin(7 * m.p[::-1]) * (m.p * (1 - m.p) > 0), m.t)   # not a lattice
    sp_ = ShellSpace(m)
    U = np.random.default_rng(3).normal(size=sp_.nc)
    inner = np.flatnonzero(m.f2t[1] >= 0)
    a, b = m.p[:, m.facets[0, inner]].T, m.p[:, m.facets[1, inner]].T
    s = np.array([0.1, 0.37, 0.8])
    pts = a[:, None] + s[None, :, None] * (b - a)[:, None]
    vals = []
    for side in (0, 1):
        e = m.f2t[side, inner]
        T = scalar_tables(sp_.coef[e], sp_.centre[e], sp_.scale[e], pts)
        vals.append(np.einsum("fpri,fi->fpr", T, U[sp_.ldofs[e]]))
    jump = np.abs(vals[0] - vals[1])
    assert jump[..., :3].max() < 1e-11 * np.abs(vals[0][..., :3]).max()      # value and gradient
    assert jump[..., 3:].max() > 1e-3                                         # the Hessian jumps


# -- exact derivatives ------------------------------------------------------------------

def test_densities_match_finite_differences():
    rng = np.random.default_rng(0)
    z = 0.4 * rng.normal(size=(6, 15))
    z[:, 0] += 1.0
    z[:, 4] += 1.0
    h = 1e-6
    for dens in (membrane_density, bending_density):
        _, g, H = dens(z, MAT)[:3]
        assert np.abs(H - np.swapaxes(H, 1, 2)).max() < 1e-12 * np.abs(H).max()
        for k in range(15):
            zp, zm = z.copy(), z.copy()
            zp[:, k] += h
            zm[:, k] -= h
            (Wp, gp), (Wm, gm) = dens(zp, MAT, 1)[:2], dens(zm, MAT, 1)[:2]
            assert np.abs((Wp - Wm) / (2 * h) - g[:, k]).max() < 1e-7 * np.abs(g).max()
            assert np.abs((gp - gm) / (2 * h) - H[:, :, k]).max() < 1e-7 * np.abs(H).max()
    # the convexified Hessians are positive semidefinite (K is: κ_G < 0 < 2κ + κ_G)
    for dens in (membrane_density, bending_density):
        Hc = dens(z, MAT, 2, True)[2]
        assert np.linalg.eigvalsh(Hc).min() > -1e-12 * np.abs(Hc).max()


def test_energy_gradient_and_hessian_match_finite_differences():
    m = rect(0.0, 2.0, 2, 0.0, 1.0, 2)
    sp_ = ShellSpace(m)

    def u1(x, y):
        return (0.1 * np.sin(x) * y, 0.1 * np.cos(x) * y, 0.1 * np.sin(x), -0.1 * np.sin(x) * y,
                0.1 * np.cos(x), 0 * x)

    def u2(x, y):
        return (0.05 * x * x * y, 0.1 * x * y, 0.05 * x * x, 0.1 * y, 0.1 * x, 0 * x)

    def w(x, y):
        return (0.3 * np.sin(x + y), 0.3 * np.cos(x + y), 0.3 * np.cos(x + y), -0.3 * np.sin(x + y),
                -0.3 * np.sin(x + y), -0.3 * np.sin(x + y))

    rng = np.random.default_rng(1)
    U = sp_.interpolate_map(u1, u2, w) + 1e-2 * rng.normal(size=sp_.n)
    clamp = clamp_dofs(sp_, boundary_facets_where(sp_, lambda x, y: np.abs(x) < 1e-12))
    couple = EdgeCouple(sp_, boundary_facets_where(sp_, lambda x, y: np.abs(x - 2) < 1e-12), 0.3,
                        theta_ref=0.2)
    en = ShellEnergy(sp_, MAT, fixed=clamp, tip_force=0.2, pressure=0.4, couples=[couple])
    for c in clamp:
        U[c] = 0.0
    q = en.reduce(U)
    E0, g = en.fun_grad(q)
    v = rng.normal(size=q.size)
    h = 1e-6
    (Ep, gp), (Em, gm) = en.fun_grad(q + h * v), en.fun_grad(q - h * v)
    assert abs((Ep - Em) / (2 * h) - g @ v) <= 1e-7 * abs(g @ v)
    H = en.hessian(q)
    assert abs(H - H.T).max() < 1e-12 * abs(H).max()
    assert np.abs((gp - gm) / (2 * h) - H @ v).max() <= 1e-6 * np.abs(H @ v).max()
    t = en.terms_full(U)
    assert t["total"] == pytest.approx(E0, rel=1e-13)
    assert t["stretch"] > 0 and t["bend"] > 0 and t["load"] != 0
    # the convexified Hessian (no couple: the dead couple is not convexified) is PSD
    en2 = ShellEnergy(sp_, MAT, fixed=clamp)
    Hc = en2.hessian(q, convex=True).toarray()
    assert np.linalg.eigvalsh(Hc).min() > -1e-10 * np.abs(Hc).max()


# -- isometric wraps --------------------------------------------------------------------

def cylinder_map(rho):
    def u1(x, y):
        s, c = np.sin(x / rho), np.cos(x / rho)
        z = 0 * x
        return (rho * s - x, c - 1, z, -s / rho, z, z)

    def w(x, y):
        s, c = np.sin(x / rho), np.cos(x / rho)
        z = 0 * x
        return (rho * (1 - c), s, z, c / rho, z, z)

    return u1, zero6, w


def cone_map(sb):
    """The flat plane wrapped isometrically onto a cone of half-angle β (sin β = sb):
    (r, θ) → (sb r cos(θ/sb), sb r sin(θ/sb), −cb r), curvature 1/(r tan β)."""
    cb, k = math.sqrt(1 - sb * sb), 1.0 / sb

    def u1(x, y):
        r, t = np.hypot(x, y), np.arctan2(y, x)
        c, s = np.cos(k * t), np.sin(k * t)
        d = polar_derivs(x, y, sb * r * c, sb * c, -sb * r * k * s, 0 * x, -sb * k * s, -sb * r * k * k * c)
        return (d[0] - x, d[1] - 1, d[2], d[3], d[4], d[5])

    def u2(x, y):
        r, t = np.hypot(x, y), np.arctan2(y, x)
        c, s = np.cos(k * t), np.sin(k * t)
        d = polar_derivs(x, y, sb * r * s, sb * s, sb * r * k * c, 0 * x, sb * k * c, -sb * r * k * k * s)
        return (d[0] - y, d[1], d[2] - 1, d[3], d[4], d[5])

    def w(x, y):
        r = np.hypot(x, y)
        z = 0 * x
        return polar_derivs(x, y, -cb * r, -cb + z, z, z, z, z)

    return u1, u2, w


def test_cone_map_derivatives():
    x, y = 1.3, 0.4
    for f in cone_map(0.5):
        exact = np.array(f(np.array(x), np.array(y))[1:])
        fd = np.array(fd_derivs(lambda a, b, f=f: f(np.array(a), np.array(b))[0], x, y))
        assert np.abs(exact - fd).max() < 1e-6


def _wrap_errors(maps, domain, ns, exact):
    x0, x1, y0, y1, cx, cy = domain
    mat = plate_material(1.0, 0.1, 0.3)
    out = []
    for n in ns:
        sp_ = ShellSpace(rect(x0, x1, cx * n, y0, y1, cy * n))
        e = ShellEnergy(sp_, mat).terms_full(sp_.interpolate_map(*maps))
        ref = exact(mat)
        out.append((abs(e["bend"] - ref) / ref, e["stretch"] / ref))
    return np.array(out)


def test_cylinder_wrap_costs_the_exact_bending_energy():
    # the strip [0, 2πρ] × [0, 1] rolled into a closed cylinder of radius ρ: no stretch,
    # bending ½ D (1/ρ)² per area (det b = 0, so κ_G does not enter)
    rho, Lx, Ly = 1.0, 2 * math.pi, 1.0
    ns = (1, 2, 4)
    err = _wrap_errors(cylinder_map(rho), (0.0, Lx, 0.0, Ly, 3, 1), ns,
                       lambda mat: 0.5 * mat.kappa * Lx * Ly / rho ** 2)
    rates = np.log2(err[:-1, 0] / err[1:, 0])
    assert err[-1, 0] < 1e-2 and err[-1, 0] < 1e-6         # measured 4.1e-7 on the 12 × 4 mesh
    assert rates.min() >= 1.5 and rates.min() > 5.0         # measured 5.87, 5.97 (errors 1.5e-3, 2.5e-5)
    assert np.all(err[:, 1] >= 0) and err[-1, 1] < 1e-9     # membrane / bending energy: 6.4e-11


def test_cone_wrap_costs_the_exact_bending_energy():
    from scipy.integrate import quad
    sb = 0.5
    tb2 = sb * sb / (1 - sb * sb)
    # ∫∫ dA / r² over [1, 2] × [−½, ½]
    I = quad(lambda x: 2 * math.atan(0.5 / x) / x, 1.0, 2.0, epsabs=1e-14, epsrel=1e-14)[0]
    ns = (2, 4, 8)                                          # (1 × 1 cells is pre-asymptotic: 1.2e-4)
    err = _wrap_errors(cone_map(sb), (1.0, 2.0, -0.5, 0.5, 1, 1), ns,
                       lambda mat: 0.5 * mat.kappa * I / tb2)
    rates = np.log2(err[:-1, 0] / err[1:, 0])
    assert err[-1, 0] < 1e-2 and err[-1, 0] < 1e-7         # measured 4.1e-5, 7.8e-7, 1.3e-8
    assert rates.min() >= 1.5 and rates.min() > 5.0         # measured 5.72, 5.89
    assert np.all(err[:, 1] >= 0) and err[-1, 1] < 1e-9     # membrane / bending energy: 7.1e-11


# -- the small-slope limit: the FvK plate ---------------------------------------------------

def _small_slope_fields(d):
    e = d * d

    def w(x, y):
        return (d * (x * x * y - 0.5 * x * y * y + 0.3 * x * x + 0.2 * y),
                d * (2 * x * y - 0.5 * y * y + 0.6 * x), d * (x * x - x * y + 0.2),
                d * (2 * y + 0.6 + 0 * x), d * (2 * x - y), d * (-x + 0 * y))

    def u1(x, y):
        return (e * (0.3 * x * y * y - 0.2 * x ** 3), e * (0.3 * y * y - 0.6 * x * x), e * (0.6 * x * y),
                e * (-1.2 * x), e * (0.6 * y), e * (0.6 * x))

    def u2(x, y):
        return (e * (0.1 * x * x * y + 0.25 * y ** 3), e * (0.2 * x * y), e * (0.1 * x * x + 0.75 * y * y),
                e * (0.2 * y), e * (0.2 * x), e * (1.5 * y))

    return u1, u2, w


def test_small_slope_limit_is_the_fvk_plate():
    mat = Material(kappa=1.0, kappa_G=-0.7, Yh=50.0, nu=0.3)
    m = rect(-1.0, 1.0, 8, -1.0, 1.0, 8)
    sp_ = ShellSpace(m)
    en = ShellEnergy(sp_, mat)
    sheet = SheetMesh(m.p.T.copy(), m.t.T.copy(), int(np.argmin(np.hypot(*m.p))), (), "")
    ps = PlateSpace(sheet, intorder=4)
    pe = PlateEnergy(ps, mat)
    rel = []
    for d in (0.1, 0.05, 0.025):
        u1, u2, w = _small_slope_fields(d)
        U = sp_.interpolate_map(u1, u2, w)
        shell = en.terms_full(U)
        # the FvK densities of the same (polynomial, exactly represented) fields: the
        # FvK energy itself (the rule is exact for its degree-8 membrane integrand)
        Z = sp_.derivatives(U)
        Q = np.concatenate([Z[..., 0:3, 0], Z[..., 0:3, 1], Z[..., :, 2]], -1)
        fm = float(np.sum(fvk_membrane(Q, mat, 0)[0] * sp_.dx))
        fb = float(np.sum(fvk_bending(Q, mat, 0)[0] * sp_.dx))
        rel.append((shell["stretch"] / fm - 1, shell["bend"] / fb - 1))
        # the FvK plate's own discretisation (P2 u, Morley w) on the same mesh
        Up = np.zeros(ps.n)
        Up[:ps.nu_] = ps.interpolate_u(lambda x, y, f=u1: f(x, y)[0])
        Up[ps.nu_:2 * ps.nu_] = ps.interpolate_u(lambda x, y, f=u2: f(x, y)[0])
        Up[ps.off_w:] = ps.interpolate_w(lambda x, y, f=w: f(x, y)[0], lambda x, y, f=w: f(x, y)[1:3])
        plate = pe.terms_full(Up)
        assert plate["stretch"] == pytest.approx(fm, rel=1e-3)     # measured 1.3e-4
        assert plate["bend"] == pytest.approx(fb, rel=2e-2)        # Morley's O(h²): 1.1e-2
    rel = np.array(rel)
    # relative differences O(δ²): they fall fourfold per halving of δ
    ratio = rel[:-1] / rel[1:]
    assert np.all(np.abs(ratio - 4.0) < 0.25), ratio
    assert np.abs(rel[-1]).max() < 2e-3                           # measured 9e-5, −1.6e-3


# -- the mirror half sheet ------------------------------------------------------------------

def mirrored(half: MeshTri) -> MeshTri:
    """The half mesh (y >= 0) and its mirror image, vertices on y = 0 kept once."""
    p, t = half.p, half.t
    on = np.abs(p[1]) < 1e-12
    img = np.arange(p.shape[1])
    off = np.flatnonzero(~on)
    img[off] = p.shape[1] + np.arange(len(off))
    P = np.hstack([p, p[:, off] * np.array([[1.0], [-1.0]])])
    T = np.hstack([t, img[t][::-1]])
    return MeshTri(P, T)


def _clamped_plate_under_pressure(m):
    sp_ = ShellSpace(m)
    mat = plate_material(12.0 / 0.1 ** 3 / (1 - 0.09), 0.1, 0.3)          # D = 1, Yh ≈ 1300
    fixed = clamp_dofs(sp_, boundary_facets_where(sp_, lambda x, y: np.abs(x) < 1e-12))
    if m.p[1].min() > -1e-12:
        fixed.update(mirror_fixed_dofs(sp_))
    en = ShellEnergy(sp_, mat, fixed=fixed, pressure=1.5)
    r = newton(Objective(en.fun_grad, en.hessian), np.zeros(en.n_free),
               Criterion(tol=1e-10, gap_rtol=1e-14, require_minimum=True))
    assert r.converged, r.message
    return sp_, en, en.full(r.q)


def test_mirror_half_sheet_is_the_symmetric_whole():
    half = rect(0.0, 2.0, 3, 0.0, 1.0, 2)
    sh, eh, Uh = _clamped_plate_under_pressure(half)
    sf, ef, Uf = _clamped_plate_under_pressure(mirrored(half))
    th, tf = eh.terms_full(Uh), ef.terms_full(Uf)
    for k in ("stretch", "bend", "total"):
        assert 2 * th[k] == pytest.approx(tf[k], rel=1e-11)   # dropping one condition: 5e-9 .. 3e-4
    Xh, Xf = sh.vertex_positions(Uh), sf.vertex_positions(Uf)
    n = len(Xh)                          # the whole mesh lists the half's vertices first
    assert np.abs(Xf[:n] - Xh).max() < 1e-8
    assert np.abs(Xh[:, 2]).max() > 0.1                                   # a large deflection
    assert th["stretch"] > 1e-3 * th["bend"]                              # geometrically nonlinear


# -- large rotation: a strip under an end couple rolls up into a ring ---------------------------

def _roll_strip(nx, nsteps, L=10.0, W=1.0, t=0.1):
    """Half strip [0, L] × [0, W/2] (mirror line y = 0), clamped at x = 0 (position and
    direction of the fibre), a dead couple M per unit width at x = L raised to 2πD/L in
    ``nsteps`` steps with the Euler-tangent predictor; ν = 0."""
    import scipy.sparse.linalg as spla
    mat = plate_material(12.0 / t ** 3, t, 0.0)                           # D = 1, Yh = 12/t²
    sp_ = ShellSpace(rect(0.0, L, nx, 0.0, 0.5 * W, 1))
    fixed = clamp_dofs(sp_, boundary_facets_where(sp_, lambda x, y: np.abs(x) < 1e-12), stretch_free=True)
    fixed.update(mirror_fixed_dofs(sp_))
    couple = EdgeCouple(sp_, boundary_facets_where(sp_, lambda x, y: np.abs(x - L) < 1e-12), 0.0)
    en = ShellEnergy(sp_, mat, fixed=fixed, couples=[couple])
    M_ring = 2 * math.pi * mat.kappa / L
    q, M_prev, steps = np.zeros(en.n_free), 0.0, []
    for k in range(1, nsteps + 1):
        M = M_ring * k / nsteps
        couple.moment = 1.0
        g1 = en.fun_grad(q)[1]
        couple.moment = 0.0
        dg = g1 - en.fun_grad(q)[1]                                      # ∂g/∂M
        couple.moment = M_prev
        q0 = q - spla.spsolve(en.hessian(q).tocsc(), dg) * (M - M_prev)
        couple.moment = M
        r = newton(Objective(en.fun_grad, en.hessian, max_step=5.0), q0,
                   Criterion(tol=1e-11, gap_rtol=1e-15, require_minimum=True))
        assert r.converged and r.hessian_pd, r.message
        q, M_prev = r.q, M
        U = en.full(q)
        couple.theta_ref = float(couple.angles(U).mean())
        steps.append((M, couple.theta_ref, U))
    return sp_, en, mat, steps, L


def koiter_roll_angle(M, D, Yh, L):
    """End angle of the exact Koiter solution (ν = 0): the uniform state of fibre stretch
    λ and rotation k per reference length, D λ² k = M and λ² = 1 − 2 D k²/Yh."""
    k = M / D
    for _ in range(60):
        k = M / (D * (1.0 - 2.0 * D * k * k / Yh))
    return k * L, math.sqrt(1.0 - 2.0 * D * k * k / Yh)


def test_strip_under_end_moment_rolls_into_a_ring():
    errs = []
    for nx in (4, 8):
        sp_, _, mat, steps, L = _roll_strip(nx, 4)
        D, Yh = mat.kappa, mat.Yh
        e = []
        for M, theta, U in steps:
            exact, lam = koiter_roll_angle(M, D, Yh, L)
            e.append(abs(theta / exact - 1))
            # to leading order the curvature M/D: the exact Koiter angle differs by 2Dk²/Yh
            assert abs(theta / (M * L / D) - 1) < 1.05 * 2 * D * (M / D) ** 2 / Yh + 1e-4
        errs.append(max(e))
    assert errs[-1] < 1e-6                                   # measured 5.3e-8 (nx = 8)
    assert math.log2(errs[0] / errs[-1]) > 3.0               # measured 10.5
    # the last step (M = 2πD/L) closes the ring: uniform curvature and the end back on
    # the clamp, to the membrane correction 2Dk²/Yh = 6.6e-4 of this thickness
    M, theta, U = steps[-1]
    assert abs(theta / (2 * math.pi) - 1) < 1e-3
    _, lam = koiter_roll_angle(M, D, Yh, L)
    b = curvatures(sp_.quantities(U))[2]
    k = theta / L
    assert np.abs(b[..., 0] / (lam * k) - 1).max() < 1e-3     # pointwise, O(h⁴): measured 2.3e-4
    assert np.abs(b[..., 1:]).max() < 1e-4 * k                 # b₂₂, b₁₂: measured 5e-5 k
    X = sp_.vertex_positions(U)
    end = np.abs(sp_.p[:, 0] - L) < 1e-12
    gap = np.hypot(X[end, 0], X[end, 2])
    assert gap.max() < 1e-3 * L                              # measured 6.6e-3 = 6.6e-4 L
    assert np.abs(X[end, 1] - sp_.p[end, 1]).max() < 1e-6


# -- the rim term, the compiled Hessian, the pattern -------------------------------------------

def _rim_patch():
    """A patch of sheet across the ring ρ = R = 3 (an annular sector), lifted and
    curved so that its points sit on the rim law's shoulder and slope."""
    from dcone_fem.forms import RimLaw
    m = rect(1.0, 5.0, 8, -0.6, 0.6, 2)
    sp_ = ShellSpace(m, rim_band=(3.0, 0.6))
    rim = RimLaw(R=3.0, Cp=1e-3, xi=0.5, area_per_node=0.8)

    def w(x, y):
        return (0.3 + 0.05 * (x - 3) ** 2 + 0.02 * y * y, 0.1 * (x - 3), 0.04 * y, 0.1 + 0 * x, 0 * x, 0.04 + 0 * x)

    rng = np.random.default_rng(5)
    U = sp_.interpolate_map(zero6, zero6, w) + 1e-3 * rng.normal(size=sp_.n)
    return sp_, rim, U


def test_rim_term_derivatives_match_finite_differences():
    sp_, rim, U = _rim_patch()
    assert len(sp_.rim_elems) and sp_.rim_std.any()           # both rules in use
    en = ShellEnergy(sp_, MAT, rim=rim, fixed={sp_.tip_w: float(U[sp_.tip_w])})
    bare = ShellEnergy(sp_, MAT, fixed={sp_.tip_w: float(U[sp_.tip_w])})
    q = en.reduce(U)
    t = en.terms_full(U)
    assert t["rim"] > 1e-2 * (t["stretch"] + t["bend"])        # the rim term matters here
    assert t["rim"] == pytest.approx(en.fun_grad(q)[0] - bare.fun_grad(q)[0], rel=1e-12)
    rng = np.random.default_rng(2)
    v = rng.normal(size=q.size)
    h = 1e-6
    g = en.fun_grad(q)[1]
    (Ep, gp), (Em, gm) = en.fun_grad(q + h * v), en.fun_grad(q - h * v)
    assert abs((Ep - Em) / (2 * h) - g @ v) <= 1e-7 * abs(g @ v)
    H = en.hessian(q)
    assert np.abs((gp - gm) / (2 * h) - H @ v).max() <= 1e-6 * np.abs(H @ v).max()
    # the rim forces lumped to the vertices sum to the total rim force −∂E_r/∂(translation)
    f = en.rim_forces(U)
    for c in range(3):
        T = np.zeros(sp_.n)
        T[sp_.vertex_dof(c, "u", np.arange(sp_.nv))] = 1.0
        dE = (en.terms_full(U + h * T)["rim"] - en.terms_full(U - h * T)["rim"]) / (2 * h)
        assert f[:, c].sum() == pytest.approx(-dE, rel=1e-6, abs=1e-12)
    # the convexified Hessian is positive semidefinite, the rim's concave part clipped
    Hc = en.hessian(q, convex=True).toarray()
    assert np.linalg.eigvalsh(Hc).min() > -1e-10 * np.abs(Hc).max()


def test_compiled_element_hessians_match_numpy():
    sp_, rim, U = _rim_patch()
    U = U + 0.05 * np.random.default_rng(9).normal(size=sp_.n)      # compressed and sheared too
    en = ShellEnergy(sp_, MAT, rim=rim)
    for convex in (False, True):
        K1 = en.element_hessians(U, convex)
        try:
            ShellEnergy.compiled = False
            K2 = en.element_hessians(U, convex)
        finally:
            ShellEnergy.compiled = True
        assert np.abs(K1 - K2).max() <= 1e-12 * np.abs(K2).max(), convex


def test_fast_pattern_is_the_shared_element_pattern():
    from dcone_fem.shell import ShellPattern
    from lattice.sparse import ElementPattern
    sp_ = ShellSpace(rect(0.0, 2.0, 3, 0.0, 1.0, 2))
    free = np.ones(sp_.n, dtype=bool)
    free[list(mirror_fixed_dofs(sp_))] = False
    a, b = ShellPattern(sp_, free), ElementPattern([sp_.edofs], free)
    for k in ("indices", "indptr", "keep", "slot"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    np.testing.assert_array_equal(a.slots[0], b.slots[0])
    # the scaled compiled assembly is the assembly of the scaled element matrices
    en = ShellEnergy(sp_, MAT, fixed=mirror_fixed_dofs(sp_), dof_scale=sp_.dof_scales())
    U = 0.1 * np.random.default_rng(4).normal(size=sp_.n)
    U[en.fixed_idx] = en.fixed_val
    se = en.dof_scale[sp_.edofs]
    K = en.element_hessians(U) * se[:, :, None] * se[:, None, :]
    H1, H2 = en.hessian(en.reduce(U)), b.assemble([K])
    assert abs(H1 - H2).max() <= 1e-14 * abs(H2).max()
