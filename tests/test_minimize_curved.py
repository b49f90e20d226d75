"""The one Newton's curved step (lattice.minimize, "Curved steps"): its second-order
term is −½H⁻¹∂³E[p,p] exactly where that is known, and it follows a curved valley in
fewer iterations than the straight step, to the same certified minimum."""

import numpy as np
import pytest
import scipy.sparse as sp

from lattice.minimize import Criterion, Objective, acceleration, newton


def ring_valley(stiff=100.0):
    """E = stiff·(|x| − 1)² + x₁: a stiff ring of near-free states (a thin sheet's
    isometries in miniature), tilted so that the minimum sits on it at (−1 − 1/(2·stiff), 0).
    From (0, 1) the straight step 17 iterations, the curved one 13."""
    def fun_grad(x):
        r = np.hypot(*x)
        E = stiff * (r - 1.0) ** 2 + x[0]
        g = 2 * stiff * (r - 1.0) * x / r + np.array([1.0, 0.0])
        return E, g

    def hessian(x):
        r = np.hypot(*x)
        n = x / r
        H = 2 * stiff * (np.outer(n, n) + (r - 1.0) / r * (np.eye(2) - np.outer(n, n)))
        return sp.csr_matrix(H)

    return Objective(fun_grad, hessian)


def test_the_second_order_term_is_the_third_derivative_solved_with_the_factor():
    """On E = Σ c_i q_i³/6 + ½|q|² (H = I + diag(c q), ∂³E[p,p] = c p²) the term is
    −½H⁻¹(c p²), to the central difference's accuracy."""
    c = np.array([0.3, -0.2, 0.5])
    obj = Objective(lambda q: (float(np.sum(c * q ** 3) / 6 + 0.5 * q @ q), c * q ** 2 / 2 + q),
                    lambda q: sp.diags(1.0 + c * q).tocsr())
    q = np.array([0.2, -0.1, 0.4])
    H = np.diag(1.0 + c * q)
    p = np.array([0.05, 0.02, -0.03])
    count = [0]
    s = acceleration(obj, q, obj.fun_grad(q)[1], p, lambda b: np.linalg.solve(H, b), None, count)
    assert count == [2]
    assert s == pytest.approx(-0.5 * np.linalg.solve(H, c * p ** 2), rel=1e-6)
    held = np.array([False, True, False])
    s_held = acceleration(obj, q, obj.fun_grad(q)[1], p * ~held,
                          lambda b: b / (1.0 + c[~held] * q[~held]), held, count)
    assert s_held[1] == 0.0


def test_the_curved_step_follows_a_curved_valley_in_fewer_iterations():
    obj = ring_valley()
    crit = Criterion(tol=1e-10, gap_rtol=1e-12)
    x0 = np.array([0.0, 1.0])                       # on the ring, a quarter turn away
    straight = newton(obj, x0, crit, accelerate=False)
    curved = newton(obj, x0, crit)
    assert straight.converged and curved.converged
    assert curved.q == pytest.approx(straight.q, abs=1e-8)
    assert any(h["curved"] for h in curved.history) and not any(h["curved"] for h in straight.history)
    assert curved.iterations < straight.iterations

