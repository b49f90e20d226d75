"""The failure map's figures (:mod:`comparisons.stability`): one PNG per regime, the
regime's indicators against its control parameter with the threshold lines, drawn from
the regime's report (its rows), never solving."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from lattice.scene import Scene

from ..measures.checks import CORE_LIMIT, CORE_WARN, RIM_RESOLVED
from .style import log_ticks, pyplot, scene_label

__all__ = ["plot_regime", "REGIME_MODELS"]

#: the models each regime's panels show, for the figure titles
REGIME_MODELS = {"core": ("spring lattice", "spring lattice"),
                 "fvk": ("spring lattice, FEM (FvK plate) and FEM (Koiter shell)",
                         "FEM (FvK plate, Koiter shell) against the spring lattice"),
                 "shell": ("FEM (Koiter shell): mesh ladder", "FEM (Koiter shell) against the spring lattice"),
                 "rim": ("spring lattice", "FEM (FvK plate)"),
                 "minimiser": ("spring lattice, nonlinear CG", "spring lattice and FEM (FvK plate)"),
                 "continuation": ("spring lattice, Newton", "spring lattice, Newton")}


def _other_start_note(r: dict) -> str:
    """What the shell from another start found beside its default (shell regime,
    :func:`comparisons.stability._other_start`), for an annotation."""
    if not r.get("other_converged"):
        return ""
    n, rel = r["other_lobes"], r["other_energy_rel"]
    if n == r["lobes"] and abs(rel) < 1e-6:
        return f";\n{r['other_start']}: the same state"
    return f";\n{r['other_start']}: {n} lobe{'' if n == 1 else 's'}, E {100 * rel:+.1f} %"


def _wrap_title(text: str, width: int = 130) -> str:
    return "\n".join(textwrap.fill(part, width) for part in text.split("\n"))


def _draw_core(axes, rows, rep) -> dict:
    for eps in sorted({r["eps"] for r in rows}):
        sub = sorted([r for r in rows if r["eps"] == eps], key=lambda r: r["R_over_h"])
        axes[0].plot([r["R_over_h"] for r in sub], [r["max_curvature_a"] for r in sub], "o-", label=f"ε = {eps:g}")
        axes[1].plot([r["R_over_h"] for r in sub], [r["r_warn"] for r in sub], "o-", label=f"ε = {eps:g}")
    axes[0].axhline(CORE_LIMIT, color="r", ls="--", label=f"|C|·a = {CORE_LIMIT}")
    axes[0].axhline(CORE_WARN, color="orange", ls=":", label=f"solver warns ({CORE_WARN})")
    axes[0].set(xlabel="R/h (dimensionless)", ylabel="max |C|·a (dimensionless)")
    axes[1].set(xlabel="R/h (dimensionless)", ylabel=f"largest r where |C|·a > {CORE_WARN}  [a]")
    return {}


def _draw_fvk(axes, rows, rep) -> dict:
    def col(k):
        return [np.nan if r.get(k) is None else r[k] for r in rows]
    x = col("eps")
    axes[0].plot(x, col("lattice_angle"), "o-", label="spring lattice")
    axes[0].plot(x, col("fem_angle"), "s-", label="FEM (FvK plate)")
    bad = [r for r in rows if not r.get("same_state")]
    if bad:
        axes[0].plot([r["eps"] for r in bad], [np.nan if r["fem_angle"] is None else r["fem_angle"] for r in bad],
                     "rx", ms=10, label="FEM in another state (lobes)")
    if any("shell_F" in r for r in rows):
        axes[0].plot(x, col("shell_angle"), "D-", label="FEM (Koiter shell)")
    axes[0].set(xlabel="ε = d/R", ylabel="opening angle [°]")
    axes[1].plot(x, col("F_ratio"), "o-", label="F_FvK / F_lattice")
    if any("shell_F" in r for r in rows):
        axes[1].plot(x, col("shell_F_ratio"), "D-", label="F_shell / F_lattice")
        axes[1].plot(x, [np.nan if v is None else 1.0 + v for v in col("fvk_vs_shell_F")], "s:",
                     label="F_FvK / F_shell (same mesh)")
    axes[1].plot(x, col("fem_max_slope"), "^--", label="FEM max|∇w| (whole plate)")
    axes[1].plot(x, col("fem_slope_outside_core"), "v--", label="FEM slope outside the core")
    axes[1].axhline(1.05, color="r", ls="--", lw=0.8, label="F ratio ±5 %")
    axes[1].axhline(0.95, color="r", ls="--", lw=0.8)
    axes[1].set(xlabel="ε = d/R", ylabel="force ratio, slope |∇w| (both dimensionless)")
    return {}


def _draw_rim(axes, rows, rep) -> dict:
    x = [r["Cp"] for r in rows]
    axes[0].loglog(x, [r["barrier_max_force"] for r in rows], "o-", label="rim's largest force per node")
    axes[0].axhline(rows[0]["max_node_rim_force"], color="k", ls="--", label="needed (held sheet)")
    pierced = [r for r in rows if r["pierced"]]
    if pierced:
        axes[0].plot([r["Cp"] for r in pierced], [r["barrier_max_force"] for r in pierced], "rx", ms=12,
                     label="pierced (not held)")
    axes[0].set(xlabel="Cp, rim potential strength  [k·a¹⁰]", ylabel="force per node  [k·a]")
    mesh = [r for r in rep.get("rows_mesh", []) if "error" not in r]
    if mesh:
        axes[1].plot([r["ratio"] for r in mesh], [r.get("d_angle_vs_finest", np.nan) for r in mesh], "o-",
                     label="FEM opening angle − finest mesh's")
        for r in mesh:
            if r["lobes"] != 1:
                axes[1].annotate(f"{r['lobes']} lobes", (r["ratio"], r.get("d_angle_vs_finest", 0.0)),
                                 xytext=(-6, 6), textcoords="offset points", ha="right", fontsize=8)
        axes[1].axvline(RIM_RESOLVED, color="r", ls="--", label=f"{RIM_RESOLVED:g} ξ (resolved below)")
        axes[1].set(xlabel="rim-band element size / ξ (dimensionless)", ylabel="Δ opening angle [°]")
        axes[1].margins(x=0.08, y=0.12)
    return {}


def _draw_minimiser(axes, rows, rep) -> dict:
    from matplotlib.ticker import MaxNLocator

    x = [r["J"] for r in rows]
    axes[0].semilogx(x, [r["cg_max_force"] for r in rows], "o-", label="CG's largest force at the end")
    axes[0].set_yscale("log")
    axes[0].set(xlabel="J, bending coefficient  [k·a²]", ylabel="largest force on a free node  [k·a]")
    if x:
        axes[0].set_xlim(min(x) / 1.3, max(x) * 1.3)
        log_ticks(axes[0].xaxis, min(x) / 1.3, max(x) * 1.3)
    bad = [r for r in rows if not r["cg_converged"]]
    if bad:
        axes[0].plot([r["J"] for r in bad], [r["cg_max_force"] for r in bad], "o", mfc="none", mec="r", ms=12,
                     ls="none", label="not certified")
    tw = axes[0].twinx()
    tw.plot(x, [r["cg_load_fraction"] for r in rows], "s--", color="C1", label="load fraction reached")
    tw.set_ylim(0, 1.08)
    tw.set_ylabel("load fraction reached (dimensionless)")
    extra_handles = {0: tw.get_legend_handles_labels()}
    if x:
        log_ticks(axes[0].xaxis, min(x) / 1.3, max(x) * 1.3)
    lb = [r for r in rep.get("rows_lobes", []) if "error" not in r]
    axes[1].bar(range(len(lb)), [r["lobes"] for r in lb], color=["C0" if r["lobes"] == 1 else "C3" for r in lb])
    axes[1].set_xticks(range(len(lb)), [textwrap.fill(r["variant"], 22) for r in lb], fontsize=7)
    axes[1].yaxis.set_major_locator(MaxNLocator(integer=True))
    axes[1].set(ylabel="lobes of the state reached (1 = d-cone)")
    return extra_handles


def _draw_continuation(axes, rows, rep) -> dict:
    for name in sorted({r["protocol"] for r in rows}):
        sub = [r for r in rows if r["protocol"] == name]
        axes[0].plot([r["eps"] for r in sub], [abs(r["energy_rel_to_continuation"]) + 1e-16 for r in sub],
                     "o-", label=name)
        axes[1].plot([r["eps"] for r in sub], [r["time_s"] for r in sub], "o-", label=name)
    sub = [r for r in rows if r["protocol"].startswith("one step, dev")]
    axes[1].plot([r["eps"] for r in sub], [r["continuation_time_s"] for r in sub], "k^--", label="continuation")
    axes[0].set_yscale("log")
    axes[0].set(xlabel="ε = d/R", ylabel="|E/E_continuation − 1| (dimensionless)")
    axes[1].set(xlabel="ε = d/R", ylabel="solve time [s]")
    return {}


def _draw_shell(axes, rows, rep) -> dict:
    meshes = rep.get("meshes") or sorted({r["mesh_size"] for r in rows}, reverse=True)
    finest = meshes[-1]
    tw = axes[0].twinx()
    for i, s in enumerate(meshes):
        sub = sorted([r for r in rows if r["mesh_size"] == s], key=lambda r: r["R_over_h"])
        x = [r["R_over_h"] for r in sub]
        if s != finest:
            axes[0].plot(x, [100 * r.get("d_F_vs_finest", np.nan) for r in sub], "o-", color=f"C{i}",
                         label=f"tip force, mesh {s:g} against {finest:g} [%]")
            axes[0].plot(x, [100 * r.get("stretch_excess", np.nan) for r in sub], "s--", color=f"C{i}", mfc="none",
                         label=f"stretching/bending energy, mesh {s:g} against {finest:g} [%]")
            tw.plot(x, [np.nan if r.get("d_angle_vs_finest") is None else r["d_angle_vs_finest"] for r in sub],
                    "^:", color=f"C{i}", label=f"opening angle, mesh {s:g} − {finest:g} [°]")
            moved = [r for r in sub if not r.get("same_state_as_finest", True)]
            if moved:
                axes[0].plot([r["R_over_h"] for r in moved], [100 * r.get("d_F_vs_finest", 0.0) for r in moved],
                             "rx", ms=10, label="another state than the finest mesh's")
        axes[1].plot(x, [r["F_ratio_lattice"] for r in sub], "D-" if s == finest else "o:", color=f"C{i}",
                     label=f"F_shell / F_lattice, shell mesh {s:g}")
        for r in sub:
            if s == finest and not r["same_state_as_lattice"]:
                axes[1].annotate(f"lobes: shell {r['lobes']}, lattice {r['lattice_lobes']}" + _other_start_note(r),
                                 (r["R_over_h"], r["F_ratio_lattice"]), textcoords="offset points", fontsize=7,
                                 color="r", **(dict(xytext=(-10, -4), ha="right", va="top") if r is sub[-1]
                                                else dict(xytext=(8, -8), ha="left", va="top")))
    xs = [r["R_over_h"] for r in rows]
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xlabel("R/h (dimensionless)")
        if xs:
            ax.set_xlim(min(xs) / 1.15, max(xs) * 1.15)
            log_ticks(ax.xaxis, min(xs) / 1.15, max(xs) * 1.15)
    axes[0].axhline(2.0, color="r", ls="--", lw=0.8, label="±2 % (F), ±3° (angle)")
    axes[0].axhline(-2.0, color="r", ls="--", lw=0.8)
    axes[0].set_ylim(-3.2, 3.2)
    tw.set_ylim(-4.8, 4.8)          # ±3° at the same height as ±2 %
    axes[0].set_ylabel("F, stretching: change from the finest mesh [%]")
    tw.set_ylabel("angle: change from the finest mesh [°]")
    axes[1].axhline(1.03, color="r", ls="--", lw=0.8, label="±3 %")
    axes[1].axhline(0.97, color="r", ls="--", lw=0.8)
    axes[1].set_ylabel("tip force ratio (dimensionless)")
    axes[1].margins(y=0.12)
    return {0: tw.get_legend_handles_labels()}

#: each regime's two panels
_DRAW = {"core": _draw_core, "fvk": _draw_fvk, "shell": _draw_shell, "rim": _draw_rim, "minimiser": _draw_minimiser,
         "continuation": _draw_continuation}


def _finish_panels(axes, rep: dict, extra_handles: dict) -> None:
    """Legends below each panel (with a twin axis's handles), grids, the model titles."""
    reg = rep["regime"]
    models = REGIME_MODELS.get(reg, ("", ""))
    for i, ax in enumerate(axes):
        h, lab = ax.get_legend_handles_labels()
        if i in extra_handles:
            h, lab = h + extra_handles[i][0], lab + extra_handles[i][1]
        if h:
            ax.legend(h, lab, fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16),
                      ncol=2 if len(h) > 3 else 1)
        ax.grid(alpha=0.3)
        if models[i]:
            ax.set_title(models[i], fontsize=9)
    if reg == "minimiser":
        axes[0].set_title(f"{models[0]}, at most {rep['cap_s']:g} s", fontsize=9)


def plot_regime(rep: dict, out_dir) -> str:
    """One PNG per regime: the regime's indicators against its control parameter, with
    the threshold lines; each panel names its model, the title the scene, and the whole
    threshold text is wrapped into the title (constrained layout, nothing clipped)."""
    plt = pyplot()
    reg = rep["regime"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), layout="constrained")
    rows = [r for r in rep["rows"] if not any("error" in k for k in r)]
    draw = _DRAW.get(reg)
    extra_handles = draw(axes, rows, rep) if draw is not None else {}
    _finish_panels(axes, rep, extra_handles)
    try:
        scene = scene_label(Scene.from_dict(rep["scene"]))
    except (KeyError, TypeError, ValueError):
        scene = "scene not recorded"
    mesh = f", FEM mesh size {rep['mesh_size']:g}" if rep.get("mesh_size") is not None else ""
    fig.suptitle(_wrap_title(f"{rep['title']} (base scene {scene}{mesh})\n{rep['threshold']['text']}"), fontsize=8.5)
    path = Path(out_dir) / f"stability_{reg}.png"
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return str(path)
