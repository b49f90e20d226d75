"""Newton at an energy step: the rim law's H(z) switches its term on as a node rises
through the rim plane, so a node inside the rim can be held just below the plane by
a jump in the energy (seen on the Rp = 60 sheet at ε = 0.25, where Newton stalled at a
force of 3e-8 with every step rejected)."""

import numpy as np
import scipy.sparse as sp

from lattice.energy import LatticeEnergy
from lattice.minimize import Criterion, Objective, newton
from lattice.rim import rim_step
from lattice.scene import Scene
from lattice.sheet import hexagon_sheet

# E = ½ qᵀAq − bᵀq + J0·[q0 > 0]: the smooth minimum has q0 > 0, across the step
A = np.array([[2.0, 0.6, 0.0], [0.6, 1.5, 0.4], [0.0, 0.4, 1.0]])
b = np.array([1.0, 0.3, -0.2])
J0 = 10.0


def _objective(with_walls: bool) -> Objective:
    def fun_grad(q):
        return 0.5 * q @ A @ q - b @ q + J0 * (q[0] > 0), A @ q - b

    def walls(q, d):
        m = np.zeros(3, dtype=bool)
        m[0] = -1e-6 < q[0] <= 0.0 < q[0] + d[0]
        return m
    return Objective(fun_grad, lambda q: sp.csr_matrix(A), walls=walls if with_walls else None)


def test_newton_holds_a_coordinate_at_an_energy_step_and_certifies_the_rest():
    crit = Criterion(tol=1e-10, gap_rtol=1e-12)
    q0 = np.array([-0.5, 0.0, 0.0])
    r = newton(_objective(True), q0, crit)
    assert r.converged and r.n_held == 1 and r.held[0]
    assert -1e-6 < r.q[0] <= 0.0
    # the others are the constrained minimum with q0 at the step
    qf = np.linalg.solve(A[1:, 1:], b[1:] - A[1:, 0] * r.q[0])
    np.testing.assert_allclose(r.q[1:], qf, atol=1e-10)
    # the held coordinate's force pushes across the step; it is left out of the test
    g = A @ r.q - b
    assert g[0] < -0.1 and r.max_force <= 1e-10
    assert "held at an energy step" in r.message


def test_without_walls_newton_stalls_at_the_step():
    r = newton(_objective(False), np.array([-0.5, 0.0, 0.0]), Criterion(tol=1e-10), max_iter=200)
    assert not r.converged and r.max_force > 1e-3


def test_lattice_walls_are_the_z_of_nodes_just_below_the_rim_plane():
    sc = Scene(Rp=8.0, R=5.0, J=0.01, eps=0.1)
    sheet = hexagon_sheet(sc.Rp, sc.a)
    X = sheet.ref.copy()
    X[:, 2] = 0.3
    rho = np.hypot(X[:, 0], X[:, 1])
    i = int(np.flatnonzero((rho > 3.5) & (rho < 4.5) & (X[:, 1] > 0.5))[0])
    X[i, 2] = -1e-9
    for mirror in (False, True):
        e = LatticeEnergy(sheet, sc, tip_z=-sc.d, mirror=mirror)
        X[e.tip] = (0.0, 0.0, -sc.d)
        q = e.reduce(X)
        up = np.zeros_like(q)
        up[e._z_index()[i]] = 1.0
        m = e.walls(q, X, up)
        assert m.sum() == 1 and m[e._z_index()[i]]
        assert not e.walls(q, X, -up).any()                 # moving down crosses nothing
        nodes = e.held_nodes(m)
        assert i in nodes and len(nodes) == (2 if mirror else 1)
        # the held node's rim force includes the step's reaction: its z force balances
        f = e.rim_forces(X, nodes)
        g = e.gradient_full(X)[1]
        np.testing.assert_allclose(f[i, 2] - e.rim_forces(X)[i, 2], g[i, 2])
    assert rim_step(X[i:i + 1], sc.R, sc.Cp, sc.xi)[0] > 1e-12 * sc.Cp / sc.xi ** 8
