"""The published study's numbers beside ours: its Table I in its own definitions, the
torque identity behind the peak/uniform ratio, its loading protocol, and the data file."""

import math

import numpy as np
import pytest

from comparisons.measures.angles import rim_torque, torque_ratio
from lattice.fits import line_fit
from comparisons.measures.surface import Surface
from comparisons.reproduce import _tested, load_paper
from comparisons.theory.dcone import exact_dcone
from comparisons.theory.force_equation import paper_definitions, paper_rp_prediction, synthetic_force
from lattice.minimize import Criterion, Objective, cg
from lattice.paper_protocol import PaperProtocol, solve_paper_protocol
from lattice.scene import PRESETS, SceneError
from lattice.solve import solve

PAPER = load_paper()


def _p(pid):
    n = PAPER["numbers"][pid]
    return n["value"], n["err"]


def test_data_file_holds_every_published_number_once():
    ids = list(PAPER["numbers"])
    assert len(ids) == 32
    for pid, n in PAPER["numbers"].items():
        assert isinstance(n["value"], float) and math.isfinite(n["value"]), pid
        assert n["err"] is None or n["err"] > 0, pid
    # the published study's numbers, as printed
    assert _p("opening_force_deg")[0] == 127.0
    assert _p("peak_right_rad")[0] == 1.12 and _p("peak_left_rad")[0] == -1.09
    assert _p("Bp_eps0.10") == (0.547, 0.005)


def test_paper_definitions_give_the_papers_table_from_its_own_fits():
    S1, e1 = _p("S1")
    I1, e2 = _p("I1")
    S2, e3 = _p("S2")
    I2, e4 = _p("I2")
    t = paper_definitions(S1, I1, S2, I2, [e1, e2, e3, e4], h1=0.102, R2=37.0)
    assert t["B_over_p"] == pytest.approx(0.547, abs=0.002)
    assert t["B_over_p_err"] == pytest.approx(0.005, rel=0.2)
    assert abs(t["p_lambda0"] - 0.355) < 0.053
    assert abs(t["q_over_p"] - 1.879) < 0.428
    assert abs(t["det"] - 0.016) < 0.861
    # the closed form is the determinant of the study's four rows
    L = np.log
    h, R, Rp = 0.102, 37.0, 60.0
    M = np.array([[L(Rp) - L(h), L(Rp), 1, -I1 / h ** 2], [0, 1, 0, S1 / h ** 2],
                  [L(Rp), L(Rp) - L(R), 1, -I2 * R], [1, 0, 0, S2 * R]])
    assert t["det"] == pytest.approx(np.linalg.det(M), rel=1e-10)


def _synthetic_sweeps(p, q, f=2.0, G=0.05, h1=0.102, R2=37.0, Rp=60.0):
    R = np.arange(26.0, 47.0, 2.0)
    fr = line_fit(np.log(R), synthetic_force(h1, R, Rp, p, q, 1 - p - q, f, G) * R)
    h = np.geomspace(0.07, 0.15, 8)
    fh = line_fit(np.log(h), synthetic_force(h, R2, Rp, p, q, 1 - p - q, f, G) / h ** 2)
    return fr, fh


def test_paper_definitions_recover_known_exponents():
    # a force equation with p + q = 1 (λ = 0): the study's system must give them back
    p, q, G = 1 / 3, 2 / 3, 0.05
    fr, fh = _synthetic_sweeps(p, q, G=G)
    t = paper_definitions(fr["slope"], fr["intercept"], fh["slope"], fh["intercept"])
    assert t["q_over_p"] == pytest.approx(q / p, rel=1e-9)
    assert t["B_over_p"] == pytest.approx(1 / (G * p), rel=1e-9)    # the study's B is 1/G
    assert t["p_lambda0"] == pytest.approx(p, rel=1e-9)
    assert abs(t["det"]) < 1e-9
    # and the Rp line it predicts is the force equation's own
    pred = paper_rp_prediction(fr["slope"], fr["intercept"], fh["slope"], fh["intercept"])
    Rp = np.array([40.0, 50.0, 60.0, 72.0])
    line = line_fit(np.log(Rp), synthetic_force(0.1549, 25.0, Rp, p, q, 0.0, 2.0, G))
    assert pred["slope"] == pytest.approx(line["slope"], rel=1e-9)
    assert pred["intercept"] == pytest.approx(line["intercept"], rel=1e-9)


def test_rp_prediction_reproduces_the_papers_prediction():
    args = [_p(k)[0] for k in ("S1", "I1", "S2", "I2")]
    errs = [_p(k)[1] for k in ("S1", "I1", "S2", "I2")]
    pred = paper_rp_prediction(*args, errs)
    s, se = _p("S3_pred")
    i, ie = _p("I3_pred")
    assert abs(pred["slope"] - s) < se
    assert abs(pred["intercept"] - i) < ie


def test_torque_balance_gives_the_exact_delta_ratio():
    dc = exact_dcone()
    assert torque_ratio(dc.theta_c) == pytest.approx(dc.delta_ratio, rel=1e-12)
    # the paper's own peaks (±1.105 rad) allow 0.49, not its 0.70
    th = 0.5 * (_p("peak_right_rad")[0] - _p("peak_left_rad")[0])
    assert torque_ratio(th) == pytest.approx(0.49, abs=0.01)


@pytest.fixture(scope="module")
def small_certified():
    return solve(PRESETS["small"])


def test_certified_equilibrium_carries_no_rim_torque(small_certified):
    from comparisons.measures.angles import delta_ratio, rim_force_profile, takeoff_from_rim_force
    s = Surface.from_result(small_certified)
    assert rim_torque(s)["torque_rel"] < 1e-6
    rf = rim_force_profile(s)
    t = takeoff_from_rim_force(rf)
    # peaks + uniform contact force: one peak / uniform part = tan θ_p / (2(π − θ_p))
    # up to the spread of the peaks and the non-uniform contact force (~10 %)
    assert delta_ratio(rf, t)["ratio"] == pytest.approx(torque_ratio(0.5 * t.opening), rel=0.15)


@pytest.mark.slow
def test_paper_protocol_converged_tightly_lands_on_the_certified_state(small_certified):
    # CG to max|force| <= 1e-6 at every force step (about 27,000 iterations, 1-3 min)
    sc = PRESETS["small"]
    r = solve_paper_protocol(sc, PaperProtocol(etol=0.0, ftol=1e-6, max_iter=5000, eps_tol=0.001))
    assert r.converged, r.message
    assert abs(r.eps - sc.eps) <= 0.001
    assert not r.hessian_pd and "not certified" in r.criterion
    assert r.lobes == 1
    # at ε within 0.7 % of the target the tip force agrees to about that (measured: −0.6 %)
    assert r.tip_force == pytest.approx(small_certified.tip_force, rel=0.02)
    assert [s["control"] for s in r.steps][:2] == ["displacement", "force"]


def test_paper_protocol_out_of_budget_says_so():
    # two force steps of 30 CG iterations cannot reach ε = 0.15 from 0.05
    sc = PRESETS["small"]
    r = solve_paper_protocol(sc, PaperProtocol(etol=0.0, max_iter=30, max_steps=2))
    assert not r.converged and "not reached" in r.message
    assert any("not within" in w for w in r.warnings)
    assert len(r.steps) == 3 and all(s["message"] == "iteration limit" for s in r.steps)
    assert not r.hessian_pd


@pytest.mark.parametrize("kw, name", [({"etol": -1}, "etol"), ({"max_iter": 0}, "max_iter"),
                                      ({"eps_tol": 0}, "eps_tol"), ({"start_eps": 0.5}, "start_eps"),
                                      ({"max_force_step": 2}, "max_force_step"),
                                      ({"etol": float("nan")}, "etol")])
def test_paper_protocol_refuses_bad_settings(kw, name):
    with pytest.raises(SceneError, match=name):
        PaperProtocol(**kw)


def test_paper_protocol_needs_a_target_eps():
    with pytest.raises(SceneError, match="eps"):
        solve_paper_protocol(PRESETS["small"].replace(eps=None, F=0.01))


def test_cg_energy_change_rule_stops_before_the_force_test():
    # an ill-conditioned quadratic: the relative energy change falls below etol long
    # before the force does
    d = np.geomspace(1.0, 1e-4, 200)

    def fg(q):
        return 0.5 * float(q @ (d * q)) + 1.0, d * q
    q0 = np.ones(200)
    import scipy.sparse as sp
    obj = Objective(fg, lambda q: sp.diags(d).tocsc())
    r = cg(obj, q0, Criterion(tol=1e-300, gap_rtol=math.inf, require_minimum=False), max_iter=5000, etol=1e-6)
    assert "etol" in r.message and not r.converged
    assert r.iterations < 5000
    tight = cg(obj, q0, Criterion(tol=1e-300, gap_rtol=math.inf, require_minimum=False), max_iter=5000, etol=1e-14)
    assert tight.energy < r.energy


def test_tested_names_only_what_closes_half_the_gap():
    cause, tried = _tested(10.0, 0.0, [("a", 6.0), ("b", 3.0), ("c", None)])
    assert "a (6" in cause and "b (" not in cause
    assert [t["gap_closed"] for t in tried] == [0.6, 0.3, None]
    cause, _ = _tested(10.0, 0.0, [("b", 3.0)])
    assert cause.startswith("none")


def test_relaxation_at_fixed_force_only_lowers_the_energy():
    from lattice.paper_protocol import relax_at_force
    sc = PRESETS["small"]
    stop = solve_paper_protocol(sc, PaperProtocol(etol=0.0, max_iter=30, max_steps=2))
    snaps = relax_at_force(stop, (50, 200))
    E = [stop.energy["total"]] + [s.energy["total"] for s in snaps]
    assert E[0] >= E[1] >= E[2]
    assert [s.iterations for s in snaps] == [50, 200]
    assert all(s.tip_force == stop.tip_force and not s.converged for s in snaps)


def test_hysteresis_chain_names_the_way_back_and_its_differences():
    from comparisons.reproduce import EPS_SERIES, hysteresis_summary, phase_one, state_names
    ch = phase_one(protocol=False, fem=False)["eps"][0]
    names = state_names("eps", ch)
    assert names == ["reproduce-eps@0.1", "reproduce-eps@0.15", "reproduce-eps@0.2",
                     "reproduce-eps@0.15-down", "reproduce-eps@0.1-down"]
    assert [sc.eps for sc in ch.scenes] == [0.10, 0.15, 0.20, 0.15, 0.10] and len(EPS_SERIES) == 3

    def m(F, conv=True):
        return {"tip_force": F, "opening_angle_deg": 100.0, "opening_angle_deg_curvature": math.nan,
                "delta_ratio": 0.25, "R_c": 2.0, "lobes": 1, "stored_converged": conv}
    hy = hysteresis_summary({"reproduce-eps@0.15": m(1.0), "reproduce-eps@0.15-down": m(0.9, False),
                             "reproduce-eps@0.1": m(0.5)})
    assert hy["0.15"]["tip_force"]["up_minus_down"] == pytest.approx(0.1)
    assert hy["0.15"]["both_converged"] is False
    assert hy["0.15"]["opening_angle_deg_curvature"]["up_minus_down"] is None   # NaN is not a difference
    assert hy["0.1"] == {"stored": False}


def test_rc_exponent_windows_recover_a_power_law_and_skip_unusable_states():
    from comparisons.reproduce import H_VALUES, rc_exponent_windows
    meas = {}
    for i, h in enumerate(H_VALUES):
        meas[f"reproduce-h-eps0.10@{h:g}"] = {"R_c": 3.0 * h ** 0.4, "R_c_window_paper": 2.0 * h ** 0.25,
                                              "stored_converged": i != 0, "lobes": 1}
    w = rc_exponent_windows(meas, 0.10)
    assert w["window 4a-0.8R"]["p"] == pytest.approx(0.4, rel=1e-9)
    assert w["window 4a-0.95R"]["p"] == pytest.approx(0.25, rel=1e-9)
    assert w["window 4a-0.8R"]["h"] == list(H_VALUES[1:])     # the unconverged state left out
    assert rc_exponent_windows(meas, 0.15) == {"window 4a-0.8R": None, "window 4a-0.95R": None}
