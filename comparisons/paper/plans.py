"""The plans of the sweep report: what is swept (base scene, the values of h, R and Rp,
the ε's), for the lattice (continuation chains) and the FEM (one scene per chain), and
the chains they make (:mod:`comparisons.sweep`).

Full: the canonical sheet (Rp = 60, R = 38, h = 0.102); h from 0.07 to 0.15 in steps of
≈ 6 % at R = 38, R from 26 to 46 in steps of 2 at h = 0.102, Rp = 56, 60, 66, 72 (at
Rp = 50 the rim, 5.3a from the edge, held three-lobe states at every ε) at (h, R) =
(0.102, 38).  Quick: a sheet of half the size (Rp = 30, R = 19, h = 0.155), h from 0.10
to 0.18 (≈ 7 % steps; at h = 0.22, R/h = 86, the down step from the turning point took
300 Newton iterations: the d-cone there is close to its buckling threshold), R from 11
to 21 in steps of 1, Rp = 30, 34, 38, 44 (at Rp = 26 the rim 3.5a from the edge gave
three-lobe states).  Chains along h and R run at every ε, up and back down at ε = 0.10
and 0.15 (hysteresis); the Rp chains load each sheet through the four ε.  Parameter
steps are small because a step in h or R at full load is one Newton solve from the
neighbouring equilibrium (:func:`comparisons.sweep._solve_continued` splits a failed step).
Past the literature (``--beyond``): R/h up to 2000 on larger lattice sheets and on
core-graded FEM meshes, with their mesh checks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lattice.scene import Scene

from ..sweep import Chain, chain_keys, continuation_chain

__all__ = ["Plan", "FULL", "QUICK", "FEM_FULL", "FEM_QUICK", "FEM_FINE", "SHELL", "SHELL_CHECKS", "FEM_FINE_CHECKS", "BEYOND",
           "BEYOND_LARGE", "BEYOND_FEM", "BEYOND_FEM_CHECK", "BEYOND_FEM_CHECKS", "BEYOND_FEM_FINE",
           "BEYOND_FEM_FINE_CHECKS", "EPS_FORCE", "EPS_HYSTERESIS", "WHOLE_SHEET_PATH", "fem_settings", "plan_chains",
           "beyond_chains", "chain_list", "all_chains", "unique_keys"]

EPS_FORCE = (0.10, 0.15, 0.20, 0.25)
EPS_HYSTERESIS = (0.10, 0.15)


def _geom(lo, hi, ratio):
    n = max(2, int(math.ceil(math.log(hi / lo) / math.log(ratio))) + 1)
    return tuple(float(v) for v in np.round(np.geomspace(lo, hi, n), 5))


@dataclass(frozen=True)
class Plan:
    """What to sweep: the base scene, the values of h, R and Rp, and the ε's."""

    name: str
    base: Scene
    h_values: tuple
    R_values: tuple
    Rp_values: tuple
    eps_force: tuple = EPS_FORCE
    eps_hysteresis: tuple = EPS_HYSTERESIS
    settings: dict = field(default_factory=dict)
    #: "lattice": continuation chains along each parameter; a mesh model ("fem", the FvK
    #: plate; "shell", the Koiter shell): every scene solved afresh (one chain per scene:
    #: the FEM does not continue from a stored state)
    model: str = "lattice"
    #: FEM only: the tip element size is min(s/4, tip_per_h · h) (None: s/4 always).
    #: Measured at R/h = 2000 (h = 0.019, R = 38): F = 1.646, 1.478, 1.509 e-4 at tip
    #: sizes 0.35, 0.1, 0.05; on the canonical h = 0.102, 0.35 and 0.1 agree to 0.05 %
    tip_per_h: float | None = None


#: the lattice's loading path for the sweeps: the quasi-static path of the whole sheet
#: (``symmetric_path=False``), the lattice's physical protocol, for every scene of the
#: plan's chains (a chain's settings go to each of its solves, so a scene continued from
#: a mirror-symmetric state stays on the whole sheet too, where the default would take
#: the half sheet: :func:`lattice.solve.solve`).  The default symmetric path (load
#: steps on the mirror half sheet, the final state on the whole) is 3x cheaper and reaches
#: the same state on the canonical sheet at ε = 0.15, but on this plan's thin sheets it
#: stays on the symmetric branch where the whole sheet leaves it and ends higher: at
#: h = 0.07 by 0.37 % in energy at ε = 0.15 and 0.60 % at 0.25 (NOTES.md, "Where the
#: symmetric path lands elsewhere", also for what a rerun on this path gives).  Its first
#: load step stays at ε = 0.05 (``eps_start``), the start the committed full report was
#: solved from: the lattice's default first step at 0.10 (:data:`lattice.solve.EPS_START`)
#: was measured to reach the same states on the symmetric path, not on this one
WHOLE_SHEET_PATH = {"symmetric_path": False, "eps_start": 0.05}


FULL = Plan("full", Scene(Rp=60.0, R=38.0, J=0.0013, eps=0.15),
            h_values=_geom(0.07, 0.15, 1.065), R_values=tuple(float(r) for r in range(26, 47, 2)),
            Rp_values=(56.0, 60.0, 66.0, 72.0), settings=dict(WHOLE_SHEET_PATH))


QUICK = Plan("quick", Scene(Rp=30.0, R=19.0, J=0.003, eps=0.15),
             h_values=_geom(0.10, 0.18, 1.07), R_values=tuple(float(r) for r in range(11, 22)),
             Rp_values=(30.0, 34.0, 38.0, 44.0))


def fem_settings(plan: Plan, sc: Scene) -> dict:
    """The FEM solve settings of one scene of ``plan`` (its tip size, see :class:`Plan`)."""
    st = dict(plan.settings)
    if plan.tip_per_h is not None:
        from dcone_fem.solve import DEFAULT_MESH_SIZE
        s = float(st.get("mesh_size", DEFAULT_MESH_SIZE))
        st["tip_size"] = round(min(0.25 * s, plan.tip_per_h * sc.h), 5)
    return st


def _fem_group(plan: Plan, scenes, name: str) -> tuple:
    return tuple(Chain(f"{name}-{i}", (sc,), model=plan.model, settings=fem_settings(plan, sc))
                 for i, sc in enumerate(scenes))


#: the FEM on the canonical sheet, at the ε where FvK's small slopes still hold (its tip
#: force is 3 % above the lattice's at ε = 0.10 and 8.5 % at 0.15, and the slopes pass 0.3
#: in the core; at 0.20 and beyond they reach 1, see the stability map)
FEM_FULL = Plan("fem", FULL.base, h_values=FULL.h_values, R_values=FULL.R_values,
                Rp_values=FULL.Rp_values, eps_force=(0.10, 0.15), model="fem")


FEM_QUICK = Plan("fem-quick", FULL.base, h_values=FULL.h_values[::3], R_values=FULL.R_values[::2],
                 Rp_values=FULL.Rp_values, eps_force=(0.10, 0.15), model="fem")


#: the FEM canonical plan on the refined mesh of the FEM beyond (bulk s = 0.7, rim
#: elements 0.25, the tip s/4): on the default mesh R_c is 2.56 and 1.99 on the plan's
#: thickest and thinnest sheets, on this one 2.31 and 1.69, so the default mesh's h
#: exponents are biased low.  About 260 s of solver CPU a scene (the default: 10 s)
FEM_FINE = Plan("fem-fine", FULL.base, h_values=FULL.h_values, R_values=FULL.R_values,
                Rp_values=FULL.Rp_values, eps_force=(0.10, 0.15), model="fem",
                settings={"mesh_size": 0.7, "rim_size": 0.25})


#: the geometrically exact Koiter shell on the canonical sheet, at every ε of the lattice's
#: plan (FvK's range ends at ε = 0.09, comparisons.models.FVK_MAX_EPS, so at all of them
#: the plate is outside it): every third h and every other R of the full plan, its mesh
#: 2.0 (tip s/4 = 0.5; on the canonical scene mesh 2.8 moves F by 5e-5 and the angle by
#: 0.1°).  About 30 s a scene
SHELL = Plan("shell", FULL.base, h_values=FULL.h_values[::3], R_values=FULL.R_values[::2],
             Rp_values=FULL.Rp_values, eps_force=EPS_FORCE, model="shell", settings={"mesh_size": 2.0})


#: the shell's mesh checks: the plan's thickest and thinnest sheets at the hysteresis ε
#: (0.10, 0.15) on mesh 1.0 (tip 0.25), half the plan's element sizes everywhere; the
#: change of R_c between the two ends measures the mesh's bias of the h exponent
SHELL_CHECKS = tuple((Chain(f"shell-mesh1-check-h{h:g}-eps{e:.2f}", (SHELL.base.replace(h=h, eps=e),), model="shell",
                            settings={"mesh_size": 1.0}), "mesh 1.0, tip 0.25")
                     for e in (0.10, 0.15) for h in (SHELL.h_values[0], SHELL.h_values[-1]))


#: its mesh check: the plan's thinnest sheet at ε = 0.15 (R/h = 543, the finest core)
#: with the bulk refined once more
FEM_FINE_CHECKS = ((Chain("fem-fine05-check-h0.07", (FULL.base.replace(h=0.07),), model="fem",
                          settings={"mesh_size": 0.5, "rim_size": 0.25}), "s = 0.5, rim elements 0.25"),)


def plan_chains(plan: Plan) -> dict:
    """The chains of a plan: {"h": {eps: chains}, "R": {eps: chains}, "Rp": {Rp: chains}}.

    For the lattice each entry is one continuation :class:`Chain`; for the FEM it is a
    tuple of one-scene chains over the same values (no continuation, no hysteresis)."""
    out = {"h": {}, "R": {}, "Rp": {}}
    if plan.model != "lattice":
        for eps in plan.eps_force:
            base = plan.base.replace(eps=eps)
            for group, vals in (("h", plan.h_values), ("R", plan.R_values)):
                out[group][eps] = _fem_group(plan, [base.replace(**{group: v}) for v in vals],
                                             f"{plan.name}-{group}-eps{eps:.2f}")
        for Rp in plan.Rp_values:
            out["Rp"][Rp] = _fem_group(plan, [plan.base.replace(Rp=Rp, eps=e) for e in plan.eps_force],
                                       f"{plan.name}-Rp{Rp:g}")
        return out
    for eps in plan.eps_force:
        hyst = eps in plan.eps_hysteresis
        base = plan.base.replace(eps=eps)
        out["h"][eps] = continuation_chain(base, "h", plan.h_values, name=f"{plan.name}-h-eps{eps:.2f}",
                                           hysteresis=hyst, settings=plan.settings)
        out["R"][eps] = continuation_chain(base, "R", plan.R_values, name=f"{plan.name}-R-eps{eps:.2f}",
                                           hysteresis=hyst, settings=plan.settings)
    for Rp in plan.Rp_values:
        sc = plan.base.replace(Rp=Rp)
        out["Rp"][Rp] = continuation_chain(sc, "eps", plan.eps_force, name=f"{plan.name}-Rp{Rp:g}",
                                           hysteresis=False, settings=plan.settings)
    return out


def chain_list(entry) -> list[Chain]:
    return list(entry) if isinstance(entry, (list, tuple)) else [entry]


def all_chains(chains: dict) -> list[Chain]:
    return [c for group in chains.values() for e in group.values() for c in chain_list(e)]


def unique_keys(chains) -> set:
    return {k for c in chains for k in chain_keys(c)}


#: R/h from 1000 to 2000 on a sheet large enough that R_c stays ~2a: R = 70, and Rp = 90
#: so that the rim stays 8a inside the hexagon's inradius (with Rp = 84, 2.7a, the chain
#: fell into three-lobe states from h = 0.052)
BEYOND = Plan("beyond", Scene(Rp=90.0, R=70.0, J=0.07 ** 2 / 8, eps=0.15),
              h_values=_geom(0.035, 0.07, 1.06)[::-1], R_values=(), Rp_values=(),
              eps_force=(0.15,), eps_hysteresis=())


#: the same on a sheet 1.5× larger (R = 105, Rp = 130, the rim again 7.6a inside the
#: inradius), so that at R/h = 2000 (h = 0.0525) the core is 1.5^{2/3} ≈ 1.3× larger in
#: lattice units at equal R/h, and the same h reached at R = 70 sits at R/h = 1333
BEYOND_LARGE = Plan("beyond-large", Scene(Rp=130.0, R=105.0, J=0.105 ** 2 / 8, eps=0.15),
                    h_values=_geom(0.0525, 0.105, 1.09)[::-1], R_values=(), Rp_values=(),
                    eps_force=(0.15,), eps_hysteresis=())


#: the FEM past the literature: the canonical sheet (R = 38) at R/h = 500 … 3000, the tip
#: element 2.5 h (so 0.05 at R/h = 2000), started from the developable one-lobe cone at
#: the full ε = 0.15: through the default ε = 0.05 start, h = 0.042 (R/h = 900) landed on
#: three lobes (F = 5.21e-4, 261 Newton iterations) and the full-depth start on the
#: single-lobe d-cone (F = 5.29e-4, 73 iterations)
BEYOND_FEM = Plan("beyond-fem", FULL.base, h_values=_geom(0.0127, 0.076, 1.25)[::-1], R_values=(),
                  Rp_values=(), eps_force=(0.15,), eps_hysteresis=(), model="fem", tip_per_h=2.5,
                  settings={"eps_start": 0.15})


def _beyond_fem_refined(kind: str, h: float, plan: Plan = BEYOND_FEM, **mesh) -> Chain:
    """One scene of ``plan``'s sheet at thickness h, its settings overridden by ``mesh``."""
    sc = FULL.base.replace(h=h)
    return Chain(f"beyond-fem-{kind}-h{h:g}", (sc,), model="fem",
                 settings={**fem_settings(plan, sc), **mesh})


#: the tip-mesh check of the FEM beyond: R/h = 2000 at half the tip element
BEYOND_FEM_CHECK = _beyond_fem_refined("check", 0.019, tip_size=round(0.5 * BEYOND_FEM.tip_per_h * 0.019, 5))


#: mesh checks of the FEM beyond, each a one-scene chain and its label in the report:
#: the tip at half size; the bulk at half size (s = 0.7, the tip unchanged), where R_c
#: fell below 0.5 (R/h ≥ 2450) and at R/h = 2000 where it did not; the rim band at
#: 0.25, a quarter of the rim boundary layer's width √(hR) = 0.85 … 1.14, where the
#: default rim elements of 1.4 do not resolve it (R/h ≥ 1100)
BEYOND_FEM_CHECKS = (
    (BEYOND_FEM_CHECK, "half the tip element"),
    *((_beyond_fem_refined("bulk", h, mesh_size=0.7), "bulk s = 0.7")
      for h in (0.0189, 0.01549, 0.0127)),
    *((_beyond_fem_refined("rim", h, rim_size=0.25), "rim elements 0.25")
      for h in (0.03431, 0.0189)),
)


#: the FEM beyond on refined meshes: bulk s = 0.7 and rim elements 0.25 together (each
#: refinement alone moved F by 5 … 23 % at R/h ≥ 1100), at R/h = 744 … 2450
BEYOND_FEM_FINE = Plan("beyond-fem-fine", FULL.base, h_values=(0.05107, 0.03431, 0.02306, 0.0189, 0.01549),
                       R_values=(), Rp_values=(), eps_force=(0.15,), eps_hysteresis=(), model="fem",
                       tip_per_h=2.5, settings={"eps_start": 0.15, "mesh_size": 0.7, "rim_size": 0.25})


#: its own mesh checks: R/h = 1108, 1648 and 2011 with the bulk refined once more (s = 0.5),
#: and all three twice more (s = 0.35; 460, 980 and 1,630 s of solver CPU).  At
#: R/h = 1108 R_c = 1.016, 0.881, 0.849 at s = 0.7, 0.5, 0.35 (differences shrinking 4×)
#: and F moves by 0.2 %; at 1648 R_c = 0.54, 0.50, 0.40 and at 2011 0.51, 0.45, 0.52,
#: each step within 1.5 combined errors (0.04 … 0.10): no s → 0 limit there.
#: And the same refined mesh on the canonical plan's thinnest and thickest sheets
#: (R/h = 543 and 253, tip s/4 as that plan's)
BEYOND_FEM_FINE_CHECKS = (
    *((_beyond_fem_refined(kind, h, BEYOND_FEM_FINE, mesh_size=s), f"s = {s:g}, rim elements 0.25")
      for kind, s in (("fine05", 0.5), ("fine035", 0.35)) for h in (0.03431, 0.02306, 0.0189)),
    *((Chain(f"fem-fine-check-h{h:g}", (FULL.base.replace(h=h),), model="fem",
             settings={"mesh_size": 0.7, "rim_size": 0.25}),
       "the canonical plan's sheet, s = 0.7, rim elements 0.25") for h in (0.07, 0.15)),
)


def beyond_chains(plan: Plan = BEYOND) -> dict:
    """One chain down in h (thick to thin: the flat start is easiest on the thickest)."""
    c = continuation_chain(plan.base.replace(h=plan.h_values[0]), "h", plan.h_values,
                           name=f"{plan.name}-h-eps0.15", hysteresis=False, settings=plan.settings)
    return {"h": {0.15: c}}
