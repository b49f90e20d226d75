"""The exact small-slope d-cone: its conditions hold to machine precision and its
numbers agree to 6 significant digits with an independent high-precision solution."""

import math

import mpmath as mp
import numpy as np
import pytest

from comparisons.theory.dcone import exact_dcone, extrapolate_eps0, length_constraint, takeoff_condition


@pytest.fixture(scope="module")
def dc():
    return exact_dcone()


def test_conditions_to_machine_precision(dc):
    res = dc.residuals()
    for name, v in res.items():
        assert abs(v) < 1e-13, (name, v)


def test_matches_independent_high_precision_solution(dc):
    # independent: 30-digit Newton on (ψ'(θ_c)=0 ∧ ψ''(θ_c)=0, length by quadrature)
    mp.mp.dps = 30

    def eqs(n, tc):
        A = n * n / ((n * n - 1) * mp.cos(tc))
        B = -1 / ((n * n - 1) * mp.cos(n * tc))
        psi = lambda t: A * mp.cos(t) + B * mp.cos(n * t)  # noqa: E731
        dpsi = lambda t: -A * mp.sin(t) - n * B * mp.sin(n * t)  # noqa: E731
        L = 2 * mp.quad(lambda t: dpsi(t) ** 2 - psi(t) ** 2, [0, tc]) - 2 * (mp.pi - tc)
        return [n * mp.cos(n * tc) * mp.sin(tc) - mp.sin(n * tc) * mp.cos(tc), L]

    n, tc = mp.findroot(eqs, (mp.mpf("3.8"), mp.mpf("1.2")), verify=False)
    assert max(abs(v) for v in eqs(n, tc)) < 1e-10
    assert dc.n == pytest.approx(float(n), rel=1e-9)
    assert dc.theta_c == pytest.approx(float(tc), rel=1e-9)
    ratio = mp.tan(tc) / (2 * (mp.pi - tc))
    assert dc.delta_ratio == pytest.approx(float(ratio), rel=1e-9)


def test_numbers_six_significant_digits(dc):
    assert f"{dc.theta_c:.6g}" == "1.21287"
    assert f"{dc.n:.6g}" == "3.80451"
    assert f"{dc.delta_ratio:.6g}" == "0.693093"
    assert f"{dc.opening_angle_deg:.6g}" == "138.985"
    # literature: θ_c ≈ 1.21 rad, opening 138–139°, ratio ≈ 0.69
    assert 138 < dc.opening_angle_deg < 139


def test_profile_is_C2_and_lifted(dc):
    tc, h = dc.theta_c, 1e-7
    for f in (dc.psi, dc.dpsi, dc.d2psi):
        assert abs(float(f(tc - h)) - float(f(tc + h))) < 1e-5
    th = np.linspace(-math.pi, math.pi, 20001)
    assert dc.psi(th).min() >= 1.0 - 1e-12          # never below the rim
    assert float(dc.psi(0.0)) > 1.0
    # measurement sign: contact −1, large and positive at the lifted centre
    assert float(dc.curvature_profile(2.0)) == -1.0
    assert float(dc.curvature_profile(0.0)) > 5.0
    # φ = ψ'' + ψ checked by finite differences inside the free arc
    t = 0.5
    d2 = (dc.psi(t + 1e-4) - 2 * dc.psi(t) + dc.psi(t - 1e-4)) / 1e-8
    assert float(d2 + dc.psi(t)) == pytest.approx(float(dc.phi(t)), rel=1e-5)


def test_length_constraint_closed_form_against_quadrature(dc):
    from scipy.integrate import quad
    for n, tc in ((3.5, 1.1), (dc.n, dc.theta_c), (4.2, 1.0)):
        A = n * n / ((n * n - 1) * math.cos(tc))
        B = -1 / ((n * n - 1) * math.cos(n * tc))
        f = lambda t: (A * math.sin(t) + n * B * math.sin(n * t)) ** 2 - (A * math.cos(t) + B * math.cos(n * t)) ** 2  # noqa: E731
        q = 2 * quad(f, 0, tc, epsabs=1e-13, epsrel=1e-13)[0] - 2 * (math.pi - tc)
        assert length_constraint(n, tc) == pytest.approx(q, abs=1e-11)
    assert abs(takeoff_condition(dc.n, dc.theta_c)) < 1e-14


def test_rim_pressure_parts(dc):
    # weight of one δ-peak = jump of φ' at take-off = n² tan θ_c
    h = 1e-6
    slope_free = (float(dc.phi(dc.theta_c - h)) - float(dc.phi(dc.theta_c - 2 * h))) / h
    slope_contact = (float(dc.phi(dc.theta_c + 2 * h)) - float(dc.phi(dc.theta_c + h))) / h
    jump = slope_contact - slope_free
    assert jump == pytest.approx(dc.peak_weight, rel=1e-4)
    assert dc.peak_weight / (dc.uniform_pressure * 2 * (math.pi - dc.theta_c)) == pytest.approx(dc.delta_ratio)


def test_eps0_extrapolation_recovers_the_limit():
    eps = np.array([0.10, 0.15, 0.20])
    th = np.linspace(-3, 3, 7)
    a0, a1, a2 = np.cos(th), 2 + th, -5 * th ** 2
    Y = a0 + np.outer(eps ** 2, a1) + np.outer(eps ** 4, a2)
    np.testing.assert_allclose(extrapolate_eps0(eps, Y), a0, atol=1e-10)
    with pytest.raises(ValueError):
        extrapolate_eps0(eps[:2], Y[:2])
