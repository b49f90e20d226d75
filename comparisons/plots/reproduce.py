"""Figures of :mod:`comparisons.reproduce`: they draw the stored states and the
measurements the job hands them, they never solve."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..measures.angles import rim_force_profile
from ..measures.surface import Surface
from ..theory.dcone import exact_dcone
from .style import pyplot

__all__ = ["plot_all"]


def _rim_curves(states: dict) -> list:
    """(label, stored state, style, line width) of each rim-force curve."""
    curves = [("lattice, certified", states["certified"], "k-", 1.4)]
    if "fem" in states:
        curves.append(("FEM (FvK), certified", states["fem"], "b-", 1.0))
    styles = {"loose": "r--"}
    for n, st in states.get("protocol", []):
        if st is not None:
            curves.append((f"lattice, paper protocol ({n}; ε = {st.eps:.3f})", st, styles.get(n, "c--"), 0.9))
    if states.get("relaxed") is not None:
        budget, st = states["relaxed"]
        curves.append((f"lattice, paper protocol + {budget} CG its at its F (ε = {st.eps:.3f})", st, "m-", 0.9))
    return curves


def plot_rim_force(out: Path, states: dict, paper: dict) -> str | None:
    """Vertical rim force per unit angle: certified lattice, FEM, the paper protocol's
    states, with the paper's peak positions and the exact take-off azimuths.

    ``states``: the stored states to draw (:func:`comparisons.reproduce.rim_force_states`):
    ``"certified"`` (the canonical scene; None: no figure), ``"fem"``, ``"protocol"``
    [(name, state)] and ``"relaxed"`` (CG budget, state) or None."""
    if states.get("certified") is None:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.4))
    curves = _rim_curves(states)
    for lab, st, sty, lw in curves:
        if st is None:
            continue
        s = Surface.from_result(st)
        rf = rim_force_profile(s, nbins=120)
        ax.plot(np.degrees(rf.theta), rf.vertical / s.tip_force, sty, lw=lw, label=lab)
    for v in (paper["numbers"]["peak_right_rad"]["value"], paper["numbers"]["peak_left_rad"]["value"]):
        ax.axvline(math.degrees(v), color="orange", lw=1.2, ls=":")
    tc = exact_dcone().theta_c
    for v in (tc, -tc):
        ax.axvline(math.degrees(v), color="grey", lw=1.0, ls="-.")
    ax.plot([], [], color="orange", ls=":", label="paper's peaks (+1.12, −1.09 rad)")
    ax.plot([], [], color="grey", ls="-.", label=f"exact d-cone take-off ±{math.degrees(tc):.1f}°")
    ax.set_xlim(-180, 180)
    ax.set_xlabel("θ from the lifted centre (deg)")
    ax.set_ylabel("vertical rim force per radian / F  (1/rad)")
    ax.set_title("Rim force, canonical scene (Rp = 60, R = 38, h = 0.102, ε = 0.15)", fontsize=10)
    ax.legend(fontsize=7, loc="center")
    fig.tight_layout()
    path = out / "rim_force_vs_paper.png"
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return str(path)


def plot_protocol(out: Path, meas: dict, extra: dict, paper: dict) -> str | None:
    """The loose protocol's stop relaxed further by CG at its own force: opening angles,
    peak/uniform ratio, energy above the certified minimum at that force, and ε, against
    the CG iterations after the stop; the certified values and the paper's as lines."""
    rx = [d for d in (extra.get("relaxation") or []) if d.get("stored")]
    snaps = [d for d in rx if d["state"] not in ("certified at this F",)]
    cert = next((d for d in rx if d["state"] == "certified at this F"), None)
    if not snaps:
        return None
    plt = pyplot()
    x = [0.5 if d["state"] == "protocol stop" else float(d["state"]) for d in snaps]
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.8))
    panels = [("opening angle (deg)", [("opening_force_deg", "ro-", "rim-force peaks"),
                                        ("opening_curvature_deg", "bs-", "curvature profile"),
                                        ("opening_gap_deg", "g^-", "contact gap")], 127.0),
              ("one peak / uniform rim force", [("delta_ratio", "ro-", "paper protocol")], 0.70),
              ("total energy above the minimum at F (k a²)", [("energy_above_minimum", "ko-", "paper protocol")], None),
              ("ε reached", [("eps", "ko-", "paper protocol")], 0.15)]
    for ax, (title, curves, pap) in zip(axes, panels):
        for key, sty, lab in curves:
            ax.plot(x, [d[key] for d in snaps], sty, label=lab, ms=4)
            if cert is not None and key != "energy_above_minimum":
                ax.axhline(cert[key], color=sty[0], lw=0.8, ls="--")
        if pap is not None:
            ax.axhline(pap, color="orange", ls=":", lw=1.4, label="paper" if title != "ε reached" else "target")
        ax.set_xscale("log")
        ax.set_xlabel("CG iterations after the protocol's stop (0.5: the stop)")
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7)
    axes[2].set_yscale("log")
    fig.suptitle("Lattice, canonical scene (Rp = 60, R = 38, h = 0.102): the paper's protocol (loose: etol 1e-6, "
                 "1000 CG its per force step) relaxed at its own force; dashed: certified minimum at that force",
                 fontsize=9)
    fig.tight_layout()
    path = out / "paper_protocol_relaxation.png"
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return str(path)


def plot_h_slope(out: Path, extra: dict, paper: dict) -> str | None:
    """S₂ = d(F/h²)/d ln h at R = 37 against ε: ours, ours with ε held at the contact
    slope, and the paper's (from its Table I B/p, S₂ = −1/(R B/p)), with S₂ ∝ ε through
    the paper's ε = 0.10 point (the force equation's prediction at constant p)."""
    hs = extra.get("h_sweep") or {}
    eps = [e for e in sorted(hs) if hs[e]]
    if not eps:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.errorbar(eps, [hs[e]["S2"] for e in eps], [hs[e]["S2_err"] for e in eps], fmt="ko-",
                label="lattice, certified (ε from the rim plane)")
    ax.errorbar(eps, [hs[e]["S2_fixed_eps_eff"] for e in eps], [hs[e]["S2_fixed_eps_eff_err"] for e in eps],
                fmt="bs--", label="lattice, ε held at the contact slope (d + h_c)/R")
    ff = extra.get("_fem_force") or {}
    fe = [e for e in sorted(ff)]
    if fe:
        ax.errorbar(fe, [ff[e]["Fh2_slope"] for e in fe], [ff[e]["Fh2_slope_err"] for e in fe], fmt="g^-",
                    label="FEM (FvK), refined meshes, R = 38 (report)")
    pe, ps = [], []
    for e in (0.10, 0.15, 0.20, 0.25):
        n = paper["numbers"].get(f"Bp_eps{e:.2f}")
        if n:
            pe.append(e)
            ps.append(-1.0 / (37.0 * n["value"]))
    ax.plot(pe, ps, "o", color="orange", label="paper (−1/(R·B/p), Table I)")
    ee = np.linspace(0.08, 0.27, 10)
    ax.plot(ee, ps[0] * ee / 0.10, ":", color="orange", lw=1, label="S₂ ∝ ε (force equation, fixed p)")
    ax.set_xlabel("ε")
    ax.set_ylabel("S₂ = d(F/h²)/d ln h  (k/a)")
    ax.set_title("F/h² against ln h at R = 37, Rp = 60", fontsize=10)
    ax.axhline(0, color="grey", lw=0.5)
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = out / "force_h_slope_vs_eps.png"
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return str(path)


def plot_all(out, states: dict, meas, extra, paper) -> list:
    """Every figure of the report into ``out``; returns the paths of those drawn."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figs = [plot_rim_force(out, states, paper), plot_protocol(out, meas, extra, paper),
            plot_h_slope(out, extra, paper)]
    return [f for f in figs if f]
