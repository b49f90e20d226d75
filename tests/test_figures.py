"""The figures a reader sees: each drawing function on synthetic (or committed) inputs,
checked for what a reader would reject — units on the axes, the model and scene named,
legends outside the data, the theory line, and the same fit as the measurement."""

import json
import math
import re
from pathlib import Path

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest

from comparisons.measures.measurement import lifted_sector
from comparisons.measures.stress import stress_fits
from comparisons.paper import analysis as paper_analysis
from comparisons.paper import figures as paper_figures
from comparisons.paper import plans as paper_plans
from comparisons.paper import replot as paper_replot
from comparisons.plots import dcone as dcone_plots
from comparisons.plots.style import log_ticks
from comparisons import speed_accuracy as sa
from comparisons.measures.surface import Surface
from comparisons.theory.dcone import exact_dcone
from lattice.scene import Scene

from exact_sheet import exact_dcone_sheet

matplotlib.use("Agg")

FIGURES = Path(__file__).resolve().parents[1] / "comparisons" / "figures"
DC = exact_dcone()
THETA0 = 0.4
SCENE = Scene(Rp=20.0, R=13.0, J=0.003, eps=0.05)


def synthetic(scene=SCENE, wiggle=0.3, model="synthetic"):
    """The exact small-slope d-cone z = −d + ε ρ ψ(θ − θ₀) on the hexagon, its rim force on
    the ring of nodes at the rim, and a reference-frame stress σ_rr = −(1 + w sin(r/2))/r,
    σ_θθ = cos(θ − θ₀)(1 + w cos(r/3))/r²: not pure power laws, so a fit over other bins
    gives another exponent."""
    sh, x, f = exact_dcone_sheet(scene, THETA0)
    X = sh.ref
    c = X[sh.triangles].mean(axis=1)
    rc = np.hypot(c[:, 0], c[:, 1])
    tc = np.arctan2(c[:, 1], c[:, 0])
    rh = c[:, :2] / rc[:, None]
    thh = np.stack([-rh[:, 1], rh[:, 0]], axis=1)
    srr = -(1 + wiggle * np.sin(rc / 2)) / rc
    stt = np.cos(tc - THETA0) * (1 + wiggle * np.cos(rc / 3)) / rc ** 2
    sig = (srr[:, None, None] * rh[:, :, None] * rh[:, None, :]
           + stt[:, None, None] * thh[:, :, None] * thh[:, None, :])
    return Surface(x, X, sh.triangles, tip_force=float(f[:, 2].sum()), rim_force=f, scene=scene,
                   model=model, fields={"stress": sig})


@pytest.fixture(scope="module")
def surf():
    return synthetic()


@pytest.fixture
def figs(monkeypatch):
    """The figures the drawing functions close, kept open for inspection."""
    kept = []
    real = plt.close

    def close(fig=None):
        if isinstance(fig, matplotlib.figure.Figure):
            kept.append(fig)
        else:
            real(fig)
    monkeypatch.setattr(plt, "close", close)
    yield kept
    for f in kept:
        real(f)


def _png_ok(path):
    img = plt.imread(path)
    assert img.shape[0] > 200 and img.shape[1] > 300
    assert float(np.std(img[..., :3])) > 0.02          # not blank


def _numbers(text):
    return [float(v) for v in re.findall(r"[-−]?\d+\.\d+", text.replace("−", "-"))]


def _legend_texts(ax):
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg else []


def _outside(fig, ax):
    """The axes' legend lies wholly outside its data area."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    lb, ab = ax.get_legend().get_window_extent(r), ax.get_window_extent(r)
    return lb.x0 >= ab.x1 - 1 or lb.y1 <= ab.y0 + 1 or lb.x1 <= ab.x0 + 1 or lb.y0 >= ab.y1 - 1


# ------------------------------------------------------------------ plots/dcone.py
def test_stress_legend_shows_the_measured_exponents(surf, tmp_path, figs):
    from comparisons.measures.measurement import measure
    from comparisons.measures.stress import polar_stress, radial_profile
    from lattice.fits import power_law
    meas = measure(surf)
    path = dcone_plots.plot_stress(surf, tmp_path, "synthetic", measurement=meas)
    _png_ok(path)
    (fig,) = figs
    ax = fig.axes[0]
    fits = [t for t in _legend_texts(ax) if t.startswith("fit:")]
    got = [_numbers(t)[0] for t in fits]
    want = [meas["sigma_rr_exponent"], meas["sigma_tt_exponent"], meas["sigma_tt_exponent_rms_all"]]
    assert got == pytest.approx([round(w, 3) for w in want], abs=1.5e-3)
    # the same without the JSON: the figure finds θ₀ and the sector as the measurement does
    sf = stress_fits(surf, *lifted_sector(surf))
    assert sf["sigma_rr"]["exponent"] == pytest.approx(meas["sigma_rr_exponent"], abs=1e-12)
    assert sf["sigma_tt"]["exponent"] == pytest.approx(meas["sigma_tt_exponent"], abs=1e-12)
    # the old figure's own bins (from 0.05R) would have shown another exponent
    R, a = surf.scene.R, surf.scene.a
    rp = radial_profile(polar_stress(surf), np.arange(0.05 * R, 1.3 * R, a))
    m = (rp["r"] >= 0.3 * R) & (rp["r"] <= 0.8 * R)
    assert abs(power_law(rp["r"][m], rp["srr"][m], method="svd").exponent - meas["sigma_rr_exponent"]) > 2e-3
    labels = " ".join(_legend_texts(ax))
    assert "1/r (" in labels and "1/r² (" in labels
    assert "[a]" in ax.get_xlabel() and "k" in ax.get_ylabel()
    assert "R = 13" in ax.get_title() and "synthetic surface" in ax.get_title()
    assert _outside(fig, ax)
    # every labelled tick is distinct and there are several on the r axis
    fig.canvas.draw()
    xt = [t.get_text() for t in ax.get_xticklabels() if t.get_text() and
          ax.get_xlim()[0] <= t.get_position()[0] <= ax.get_xlim()[1]]
    assert len(xt) >= 3 and len(set(xt)) == len(xt)


def test_rim_force_has_a_unit_and_its_legend_off_the_take_off_lines(surf, tmp_path, figs):
    path = dcone_plots.plot_rim_force(surf, tmp_path, "fem")
    _png_ok(path)
    (fig,) = figs
    ax = fig.axes[0]
    assert "per unit rim length" in ax.get_ylabel() and "[k" in ax.get_ylabel()
    assert "FEM" in ax.get_title() and "R = 13" in ax.get_title()
    assert _outside(fig, ax)
    # the plotted level is the profile's force per radian over R
    from comparisons.measures.angles import rim_force_profile
    rf = rim_force_profile(surf)
    y = ax.lines[0].get_ydata()
    assert np.nanmax(y) == pytest.approx(np.nanmax(rf.per_angle) / surf.scene.R)


def test_models_overlay_puts_both_models_on_shared_axes(tmp_path, figs):
    s1 = synthetic(model="lattice")
    s2 = synthetic(wiggle=0.1, model="fem")
    path = dcone_plots.plot_models_overlay({"lattice": s1, "fem": s2}, tmp_path)
    assert Path(path).name == "overlay_lattice_fem.png"
    _png_ok(path)
    (fig,) = figs
    assert len(fig.axes) == 3
    title = fig._suptitle.get_text()
    assert "spring lattice" in title and "FEM" in title and "R = 13" in title
    for ax in fig.axes:
        labels = " ".join(_legend_texts(ax))
        assert "spring lattice" in labels and "FEM" in labels
        assert ax.get_xlabel() and ax.get_ylabel()
        assert _outside(fig, ax)
    assert "exact" in " ".join(_legend_texts(fig.axes[0]))
    assert "1/r²" in " ".join(_legend_texts(fig.axes[2]))
    with pytest.raises(ValueError, match="different scenes"):
        dcone_plots.plot_models_overlay({"lattice": s1, "fem": synthetic(SCENE.replace(R=12.0))}, tmp_path)


@pytest.mark.parametrize("lo, hi", [(0.07, 0.15), (26.0, 46.0), (1e-11, 50.0), (2.0, 500.0)])
def test_log_ticks_label_several_distinct_ticks(lo, hi):
    fig, ax = plt.subplots()
    ax.set_xscale("log")
    ax.set_xlim(lo, hi)
    log_ticks(ax.xaxis, lo, hi)
    ticks = [t for t in ax.get_xticks() if lo <= t <= hi]
    labels = [ax.xaxis.get_major_formatter()(t, 0) for t in ticks]
    plt.close(fig)
    assert 3 <= len(ticks) <= 8 and len(set(labels)) == len(labels)


# ------------------------------------------------------------------ paper/figures.py
def _series():
    h = np.round(np.geomspace(0.07, 0.15, 14), 5)
    return {f"ε={e:.2f}": (h, 3 * h ** k, 0.02 * 3 * h ** k, paper_analysis.power_law(h, 3 * h ** k, 0.02 * 3 * h ** k))
            for e, k in ((0.10, 0.5), (0.15, 0.7))}


def test_rc_plot_has_several_h_ticks_and_names_the_model(tmp_path, figs):
    out = tmp_path / "rc_vs_h.png"
    paper_figures.rc_plot(_series(), "h", 1 / 3, out, "R_c vs h at R = 38, Rp = 60 (full plan)",
                   model=paper_figures.plan_model_text(paper_plans.FULL))
    _png_ok(out)
    (fig,) = figs
    ax = fig.axes[0]
    fig.canvas.draw()
    lo, hi = ax.get_xlim()
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text() and lo <= t.get_position()[0] <= hi]
    assert len(labels) >= 3
    assert ax.get_title().startswith("spring lattice:") and "R = 38" in ax.get_title()
    assert ax.get_xlabel() == "h [a]" and "[a]" in ax.get_ylabel()
    assert any("theory" in t for t in _legend_texts(ax))
    paper_figures.rc_plot(_series(), "h", 1 / 3, out, "t", model=paper_figures.plan_model_text(paper_plans.FEM_FINE))
    assert "FEM (FvK plate), mesh s = 0.7, rim elements 0.25" in figs[1].axes[0].get_title()


def _force_analysis(eps=0.15):
    from comparisons.theory.force_equation import ForceSweep, analyse, synthetic_force
    R = np.arange(26.0, 47.0, 2.0)
    h = np.round(np.geomspace(0.07, 0.15, 14), 5)
    Rp = np.array([56.0, 60.0, 66.0, 72.0])
    p, q, lam, f, G = 1 / 3, 2 / 3, 0.0, 2.0, 0.05
    return analyse(eps, ForceSweep("R", R, synthetic_force(0.102, R, 60.0, p, q, lam, f, G), {"h": 0.102, "Rp": 60.0}),
                   ForceSweep("h", h, synthetic_force(h, 38.0, 60.0, p, q, lam, f, G), {"R": 38.0, "Rp": 60.0}),
                   ForceSweep("Rp", Rp, synthetic_force(0.102, 38.0, Rp, p, q, lam, f, G), {"h": 0.102, "R": 38.0}))


def test_force_h_has_a_title_the_model_and_the_force_equation_line(tmp_path, figs):
    a = _force_analysis()
    out = tmp_path / "force_h.png"
    paper_figures.force_plot([a], "h", "ln h", "F/h²", out, model="spring lattice", plan_name="full")
    _png_ok(out)
    (fig,) = figs
    ax = fig.axes[0]
    title = ax.get_title()
    assert "spring lattice" in title and "R = 38" in title and "Rp = 60" in title
    assert "[k" in ax.get_ylabel() and ax.get_xlabel() == "ln(h/a)"
    legend = " ".join(_legend_texts(ax))
    assert "force equation" in legend and "F/h² = α ln h + β" in legend
    # the drawn line is the report's fit of F/h² on ln h
    fit = a["fits"]["h"]
    line = next(ln for ln in ax.lines if len(ln.get_xdata()) == 20)
    np.testing.assert_allclose(line.get_ydata(), fit["slope"] * line.get_xdata() + fit["intercept"])
    assert _outside(fig, ax)


def test_replot_from_the_points_table_redraws_without_a_store(tmp_path):
    from comparisons.theory.force_equation import synthetic_force
    plan = paper_plans.Plan("t", Scene(Rp=30.0, R=19.0, J=0.003, eps=0.15), h_values=(0.12, 0.14, 0.155, 0.17),
                      R_values=(15.0, 17.0, 19.0, 21.0), Rp_values=(30.0, 34.0, 38.0), eps_force=(0.15,),
                      eps_hysteresis=(0.15,))
    cols = ["chain", "index", "branch", "h", "R", "Rp", "eps", "F", "R_c", "R_c_err", "R_c_hyperbola", "R_c_whole",
            "C_rim_ratio", "C_rim_ratio_spread", "max_C_a", "max_C_a_r2", "max_C_a_lattice", "lobes", "converged",
            "solve_wall_s", "solve_cpu_s", "key"]
    lines = [",".join(cols)]
    for c in paper_plans.all_chains(paper_plans.plan_chains(plan)):
        seen = set()
        for i, sc in enumerate(c.scenes):
            key = (round(sc.h, 9), sc.R, sc.eps)
            row = {"chain": c.name, "index": i, "branch": "down" if key in seen else "up", "h": sc.h, "R": sc.R,
                   "Rp": sc.Rp, "eps": sc.eps,
                   "F": float(synthetic_force(sc.h, sc.R, sc.Rp, 1 / 3, 2 / 3, 0.0, 2.0, 0.05)),
                   "R_c": 0.9 * sc.h ** (1 / 3) * sc.R ** (2 / 3), "R_c_err": 0.05, "R_c_hyperbola": 1.0,
                   "R_c_whole": 1.0, "C_rim_ratio": 0.3, "C_rim_ratio_spread": 0.1, "max_C_a": 0.4,
                   "max_C_a_r2": 0.3, "max_C_a_lattice": 0.4, "lobes": 1, "converged": True, "solve_wall_s": 1.0,
                   "solve_cpu_s": 1.0, "key": f"k{i}"}
            seen.add(key)
            lines.append(",".join(str(row[k]) for k in cols))
    (tmp_path / "rc_points.csv").write_text("\n".join(lines) + "\n")
    got = paper_replot.replot(plan, tmp_path)
    assert got["exponents"]["R_c~h^k, eps=0.15"]["exponent"] == pytest.approx(1 / 3, abs=1e-9)
    assert got["exponents"]["R_c~R^k, eps=0.15"]["exponent"] == pytest.approx(2 / 3, abs=1e-9)
    for name in ("rc_vs_h", "rc_vs_R", "rc_vs_Rp", "force_R", "force_h", "force_Rp", "curvature_reach",
                 "rim_curvature"):
        _png_ok(tmp_path / f"{name}.png")


def test_replot_of_the_committed_report_gives_its_exponents(tmp_path):
    """The committed lattice report's table, refitted: the figures show the report's numbers."""
    src = FIGURES / "paper_full"
    if not (src / "rc_points.csv").exists():
        pytest.skip("no committed report")
    (tmp_path / "rc_points.csv").write_bytes((src / "rc_points.csv").read_bytes())
    got = paper_replot.replot(paper_plans.FULL, tmp_path)
    ref = json.loads((src / "exponents.json").read_text())
    for k, v in got["exponents"].items():
        assert v["exponent"] == pytest.approx(ref[k]["exponent"], abs=1e-9), k


# ------------------------------------------------------------------ plots/stability.py
def test_stability_titles_are_whole_and_every_axis_is_labelled(tmp_path, figs):
    from comparisons.plots.stability import plot_regime
    rep = json.loads((FIGURES / "stability" / "stability.json").read_text())
    for name, r in rep.items():
        n0 = len(figs)
        _png_ok(plot_regime(r, tmp_path))
        fig = figs[n0]
        title = " ".join(fig._suptitle.get_text().split())
        assert " ".join(r["threshold"]["text"].split()) in title, name
        assert "R = 13" in title
        assert max(len(line) for line in fig._suptitle.get_text().split("\n")) <= 130
        for ax in fig.axes:
            # a twin axis (a second y scale) shares its x axis, and its label, with its panel
            twins = ax.get_shared_x_axes().get_siblings(ax)
            assert any(a.get_xlabel() for a in twins) or name == "minimiser", name
            assert ax.get_ylabel(), name
        assert any(ax.get_title() for ax in fig.axes)


# ------------------------------------------------------------------ plots/speed_accuracy.py
def _sa_rows(scales=(1.0, 1.5)):
    prof = {"20": {"r": 20.0, "Cr_eps": [-1.0, 5.0, -1.0, -1.0]}}
    prof2 = {"20": {"r": 20.0, "Cr_eps": [-1.0, 4.5, -1.0, -1.0]}}
    rows = []
    for s in scales:
        spec = sa.RunSpec("lattice", "newton", 1e-10, scale=s)
        rows.append({"label": spec.label, "family": spec.family, "model": "lattice", "method": "newton",
                     "tol": 1e-10, "scale": s, "element": "morley", "converged": True, "time_s": 10 * s ** 4,
                     "opening_angle_deg": 100.0 + 2.0 * (1 - 1 / s), "tip_force": 2.0 * s * (1 + 0.1 * (1 - 1 / s)),
                     "profiles": prof if s == max(scales) else prof2})
    for m in (2.0, 1.0):
        spec = sa.RunSpec("fem", mesh_size=m)
        rows.append({"label": spec.label, "family": spec.family, "model": "fem", "method": "newton", "tol": 1e-10,
                     "scale": 1.0, "element": "morley", "mesh_size": m, "converged": True, "time_s": 4.0 / m,
                     "opening_angle_deg": 97.0 - m, "tip_force": 2.4 + 0.1 * m, "profiles": prof2})
    return rows


def test_speed_accuracy_errors_of_both_models_share_one_reference(tmp_path, figs):
    rows = sa.add_errors(_sa_rows())
    by = {r["label"]: r for r in rows}
    finest = "lattice-newton tol=1e-10 s=1.5"
    # each model's own reference differs ...
    assert by["fem-morley h=2"]["reference"] == "fem-morley h=1" and by["lattice-newton tol=1e-10"]["reference"] == finest
    # ... the common one does not: every run, lattice or FEM, against the finest lattice run
    assert len({r["common_reference"] for r in rows}) == 1 and finest in rows[0]["common_reference"]
    ref = by[finest]
    for r in rows:
        assert r["common_err_angle"] == pytest.approx(abs(r["opening_angle_deg"] - ref["opening_angle_deg"]))
        assert r["common_err_tip_force"] == pytest.approx(
            abs(r["tip_force_per_scale"] - ref["tip_force_per_scale"]) / ref["tip_force_per_scale"])
    assert by["fem-morley h=1"]["common_err_profile"] == pytest.approx(math.sqrt(0.25 / 4) / 5.0)
    assert by[finest]["common_err_angle"] == 0.0
    path = sa.plot(rows, tmp_path / "sa.png", "test scene")
    _png_ok(path)
    (fig,) = figs
    axes = np.array(fig.axes).reshape(3, 3)
    titles = [[" ".join(ax.get_title().split()) for ax in row] for row in axes]
    assert all("one reference for both models" in t and "finest certified lattice run" in t for t in titles[0])
    assert all("own finest run" in t for t in titles[1])
    assert all("minimiser only" in t for t in titles[2])


def test_speed_accuracy_common_reference_is_the_lattice_limit_when_it_has_three_scales():
    rows = sa.add_errors(_sa_rows(scales=(1.0, 1.25, 1.5)))
    cl = sa.continuum_limit(rows)
    ref = sa.common_reference(rows)
    assert ref["angle"]["run"] is None and "a → 0 limit" in ref["angle"]["label"]
    assert ref["angle"]["value"] == pytest.approx(cl["angle"]["y_inf"])
    fem = [r for r in rows if r["model"] == "fem"]
    for r in fem:
        assert r["common_err_angle"] == pytest.approx(abs(r["opening_angle_deg"] - cl["angle"]["y_inf"]))
    # the profile has no a → 0 limit: the finest lattice run
    assert ref["profile"]["run"] == "lattice-newton tol=1e-10 s=1.5"


def test_speed_accuracy_chart_redraws_from_its_csv(tmp_path):
    rows = sa.add_errors(_sa_rows())
    sa.write_csv(rows, tmp_path / "sa.csv")
    back = sa.read_csv(tmp_path / "sa.csv")
    assert [r["family"] for r in back] == [r["family"] for r in rows]
    sa.add_common_errors(back)
    for a, b in zip(rows, back):
        assert b["common_err_angle"] == pytest.approx(a["common_err_angle"])
        # the CSV holds no profiles: the lattice keeps its own (= the common) reference's error
        if a["model"] == "lattice":
            assert b["common_err_profile"] == pytest.approx(a["common_err_profile"])
        else:
            assert math.isnan(b["common_err_profile"])
    _png_ok(sa.plot(back, tmp_path / "sa.png", "from the CSV"))
    committed = FIGURES / "speed_accuracy_canonical.csv"
    if committed.exists():
        ref = sa.common_reference(sa.read_csv(committed))
        lim = json.loads((FIGURES / "continuum_limit_canonical.json").read_text())
        for metric in ("angle", "tip_force"):
            y_inf = lim[metric]["y_inf"]
            if y_inf is not None and math.isfinite(y_inf):
                assert ref[metric]["value"] == pytest.approx(y_inf, rel=1e-9)
            else:
                # no convergence order through the three finest scales: the finest run stands in
                assert ref[metric]["run"] == lim["runs"][-1]
                assert ref[metric]["value"] == pytest.approx(lim[metric]["y"][-1], rel=1e-9)


def test_replot_beyond_of_the_committed_report_gives_its_exponents(tmp_path, figs, monkeypatch):
    """The committed report's past-the-literature tables, parsed and refitted: every printed
    p and its error come back (to the last digit, or within what the tables' three-decimal
    rounding can move the fit), and the lattice figure is drawn as a reader needs it."""
    report = FIGURES / "paper_full" / "report.md"
    if not report.exists():
        pytest.skip("no committed report")
    calls, real = [], paper_figures.rc_plot

    def one_figure(series, *args, **kw):
        calls.append(series)
        if len(calls) == 1:
            real(series, *args, **kw)
    monkeypatch.setattr(paper_figures, "rc_plot", one_figure)
    got = paper_replot.replot_beyond(report, tmp_path, strict=False)
    plans = (paper_plans.BEYOND, paper_plans.BEYOND_LARGE, paper_plans.BEYOND_FEM, paper_plans.BEYOND_FEM_FINE)
    assert list(got) == [p.name for p in plans] and len(calls) == 4
    for plan, series in zip(plans, calls):
        d = got[plan.name]
        (x, _, _, fit), = series.values()
        assert sorted(x) == sorted(plan.h_values) and fit is d["fit"]
        for q in ("exponent", "exponent_err"):
            assert d["rounding_shift"][q] < 0.005
            assert abs(fit[q] - float(d["printed"][q])) <= 5e-4 + d["rounding_shift"][q], (plan.name, q)
    if not all(d["exact"] for d in got.values()):
        with pytest.raises(ValueError, match="the report says"):
            paper_replot.replot_beyond(report, tmp_path / "strict")
    # a misread R_c (here: shifted in the table) disagrees with the row's own ratio column
    bad = tmp_path / "bad.md"
    row = "| 0.0441 | 1587 | 0.0002486 | 0.876 |"
    bad.write_text(report.read_text().replace(row, row.replace("0.876", "0.976")))
    with pytest.raises(ValueError, match="ratio column"):
        paper_replot.replot_beyond(bad, tmp_path / "bad", strict=False)
    out = tmp_path / "rc_vs_h_beyond.png"
    _png_ok(out)
    assert sorted(p.name for p in tmp_path.rglob("*.png")) == [out.name]
    (fig,) = figs
    ax = fig.axes[0]
    fig.canvas.draw()
    assert ax.get_title().startswith("spring lattice: R_c vs h at R = 70, Rp = 90: R/h = 1000…2000")
    assert ax.get_xscale() == ax.get_yscale() == "log"
    for i, (axis, (lo, hi)) in enumerate(((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim()))):
        labels = [t.get_text() for t in axis.get_ticklabels() if t.get_text() and lo <= t.get_position()[i] <= hi]
        assert len(labels) >= 3, labels
    assert ax.get_xlabel() == "h [a]" and "[a]" in ax.get_ylabel()
    legend = _legend_texts(ax)
    assert any("theory: slope 0.333" in t for t in legend)
    assert any("exponent 1.607 ± 0.121" in t for t in legend)
    assert _outside(fig, ax)
