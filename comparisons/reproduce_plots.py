"""Figures of :mod:`comparisons.reproduce`: they read the store and the measurements,
they never solve."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .angles import rim_force_profile
from .plots import _plt
from .theory import exact_dcone

__all__ = ["plot_all"]


def _state(store, chain, i=0):
    from .sweep import chain_keys
    k = chain_keys(chain)[i]
    return store.load(k) if store.has(k) else None


def plot_rim_force(out: Path, store, one: dict, paper: dict) -> str | None:
    """Vertical rim force per unit angle: certified lattice, FEM, the paper protocol's
    states, with the paper's peak positions and the exact take-off azimuths."""
    can = _state(store, one["eps"][0], 1)
    if can is None:
        return None
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.4))
    curves = [("lattice, certified", can, "k-", 1.4)]
    if "fem" in one:
        curves.append(("FEM (FvK), certified", _state(store, one["fem"][0]), "b-", 1.0))
    styles = {"loose": "r--", "moderate": "m--", "tight": "g--"}
    for ch in one.get("protocol", []):
        n = ch.name.rsplit("-", 1)[-1]
        st = _state(store, ch)
        if st is not None:
            curves.append((f"lattice, paper protocol ({n}; ε = {st.eps:.3f})", st, styles.get(n, "c--"), 0.9))
    for lab, st, sty, lw in curves:
        if st is None:
            continue
        s = st.surface()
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
    ax.legend(fontsize=7, loc="upper center")
    fig.tight_layout()
    path = out / "rim_force_vs_paper.png"
    fig.savefig(path, dpi=140)
    plt.close(fig)
    return str(path)


def plot_protocol(out: Path, meas: dict, extra: dict, paper: dict) -> str | None:
    """Along the CG effort: opening angle, peak/uniform ratio, tip force over the
    certified one and elastic energy above the certified minimum at the same ε."""
    levels = [(n, meas.get(f"reproduce-protocol-{n}"), meas.get(f"reproduce-protocol-{n}-certified"))
              for n in ("loose", "moderate", "tight")]
    levels = [(n, m, c) for n, m, c in levels if m is not None]
    can = meas.get("reproduce-eps@0.15")
    if not levels or can is None:
        return None
    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(14, 3.6))
    x = np.arange(len(levels))
    names = [n for n, _, _ in levels]

    from .reproduce import _elastic as el
    series = [("opening angle, rim-force peaks (deg)", [m["opening_angle_deg"] for _, m, _ in levels],
               can["opening_angle_deg"], 127.0),
              ("one peak / uniform rim force", [m["delta_ratio"] for _, m, _ in levels], can["delta_ratio"], 0.70),
              ("tip force / certified at that ε", [m["tip_force"] / c["tip_force"] if c else math.nan
                                                  for _, m, c in levels], 1.0, None),
              ("elastic energy above the certified minimum (k a²)",
               [el(m) - el(c) if c else math.nan for _, m, c in levels], 0.0, None)]
    for ax, (lab, ys, ref, pap) in zip(axes, series):
        ax.plot(x, ys, "ro-", label="paper protocol")
        ax.axhline(ref, color="k", lw=1, label="certified lattice")
        if pap is not None:
            ax.axhline(pap, color="orange", ls=":", lw=1.2, label="paper")
        ax.set_xticks(x, names)
        ax.set_xlabel("CG effort")
        ax.set_title(lab, fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle("The paper's protocol (force control, CG from the last state) on the canonical scene, lattice",
                 fontsize=10)
    fig.tight_layout()
    path = out / "paper_protocol.png"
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
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.errorbar(eps, [hs[e]["S2"] for e in eps], [hs[e]["S2_err"] for e in eps], fmt="ko-",
                label="lattice, certified (ε from the rim plane)")
    ax.errorbar(eps, [hs[e]["S2_fixed_eps_eff"] for e in eps], [hs[e]["S2_fixed_eps_eff_err"] for e in eps],
                fmt="bs--", label="lattice, ε held at the contact slope (d + h_c)/R")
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


def plot_all(out, store, one, two, meas, extra, paper) -> list:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figs = [plot_rim_force(out, store, one, paper), plot_protocol(out, meas, extra, paper),
            plot_h_slope(out, extra, paper)]
    return [f for f in figs if f]
