"""The speed–accuracy chart: what each model, minimiser and resolution costs for the
accuracy it reaches on one scene.

``python -m comparisons.speed_accuracy [--quick] [--out DIR]`` solves the scene
(canonical by default; ``--quick``: the ``small`` preset and a short ladder) over

* the lattice with each minimiser (newton, lbfgs, cg) over a ladder of tolerances, every
  run under a wall-time cap (CG and L-BFGS may not certify within it: recorded);
* the FEM with each Kirchhoff element over a ladder of mesh sizes;
* the lattice continuum limit: the same physical scene at a finer lattice spacing
  (:func:`scaled_scene`: Rp, R, h and the rim width ξ scaled by s, J by s², Cp by s⁸,
  so every energy scales as s², forces as s and the rim's per-node barrier is kept).

Each run is a child process (``--worker``), so its wall time, CPU time and peak
memory (``os.wait4`` rusage of the child) are its own.  Errors, against a stated
reference:

``err_*``
    against the model's finest run — the lattice's at the largest scale (Newton, the
    strict criterion), the FEM's at the finest mesh of its element: the error a user
    of that model sees, discretisation included.
``solver_err_*``
    lattice runs at scale 1 only, against Newton at tolerance 1e-10 on the same
    lattice: the error of the minimiser alone.
``common_err_*``
    every run of both models against one reference (:func:`common_reference`): the
    lattice's a → 0 limit for the angle and the tip force when three scales give one,
    else (and for the profile) the finest certified lattice run.  Only these errors
    share a scale across models, so only they have one Pareto front.

for the opening angle (rim-force peaks, degrees), the tip force (relative; lattice
forces compared as F/s) and the C·r/ε profiles at r = 20…50 (× R/38: RMS over θ
relative to the peak, averaged over the radii; :func:`comparisons.measures.profiles.profile_rms`).
It writes ``speed_accuracy.csv`` and ``speed_accuracy.png`` (time and error on log
axes, one marker per method, hollow = not certified; rows: the common reference with the
Pareto front of the certified runs, each model's own reference, the minimiser alone;
:func:`plot`, which also redraws a chart from its CSV, :func:`read_csv`) and prints the cheapest certified run for each accuracy level.  Cost is the
CPU time of the solve (:func:`cost`; BLAS single-threaded, so on an idle machine it is
the solve's wall time), which a shared machine's load does not inflate; wall times,
the child's total CPU time and its peak RSS are in the CSV.
"""

from __future__ import annotations

import argparse
import csv
import json
import logging
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from lattice.cli import (EXIT_CERTIFIED, EXIT_NOT_CERTIFIED, add_output_arguments, add_scene_arguments,
                         progress_bar, run_main, scene_from_args, setup_logging)
from lattice.files import json_default
from lattice.fits import richardson
from lattice.scene import PRESETS, OptionError, Scene

from . import models as registry
from .measures.measurement import measure_model
from .measures.profiles import profile_rms

log = logging.getLogger(__name__)

__all__ = ["RunSpec", "scaled_scene", "ladder", "run_child", "worker", "add_errors",
           "pareto_front", "cheapest", "cost", "write_csv", "plot", "run", "main",
           "continuum_limit", "common_reference", "add_common_errors", "read_csv",
           "ACCURACY_LEVELS", "CSV_FIELDS"]

ACCURACY_LEVELS = {"angle": (3.0, 1.0, 0.3, 0.1), "tip_force": (0.1, 0.03, 0.01, 0.003),
                   "profile": (0.1, 0.03, 0.01, 0.003)}
METRIC_LABEL = {"angle": "opening angle error [°]", "tip_force": "tip force error (relative)",
                "profile": "C·r/ε profile error (RMS / peak)"}
CSV_FIELDS = ["label", "model", "method", "element", "tol", "mesh_size", "scale", "half", "half_used",
              "converged", "message", "lobes", "balance", "time_s", "solve_cpu_s", "wall_s", "cpu_s", "peak_rss_mb",
              "dofs", "opening_angle_deg", "opening_angle_deg_curvature", "opening_angle_deg_gap",
              "tip_force", "tip_force_per_scale", "reference", "err_angle", "err_tip_force",
              "err_profile", "solver_reference", "solver_err_angle", "solver_err_tip_force",
              "solver_err_profile", "common_reference", "common_err_angle", "common_err_tip_force",
              "common_err_profile", "error"]


@dataclass(frozen=True)
class RunSpec:
    """One point of the ladder."""

    model: str                  # "lattice", or a mesh model: "fem" (FvK plate), "shell" (Koiter shell)
    method: str = "newton"      # lattice minimiser
    tol: float = 1e-10          # lattice force tolerance (k a)
    mesh_size: float = math.nan
    element: str = "morley"     # the mesh model's element (the shell has one: "argyris")
    scale: float = 1.0          # lattice continuum limit: the scene scaled by s
    max_time: float = 600.0
    half: bool | None = None    # mirror half-domain; None: the solver's default

    @property
    def label(self) -> str:
        tail = {None: "", True: " half", False: " full"}[self.half]
        if self.model != "lattice":
            return f"{self.model}-{self.element} h={self.mesh_size:g}{tail}"
        s = f"lattice-{self.method} tol={self.tol:g}"
        return s + (f" s={self.scale:g}" if self.scale != 1.0 else "") + tail

    @property
    def family(self) -> str:
        """The marker of the chart: one per minimiser / element, the continuum limit apart."""
        if self.model != "lattice":
            return f"{MESH_MODEL_NAMES.get(self.model, self.model)} {self.element}" + (" half" if self.half else "")
        return (f"lattice {self.method}" + (" (continuum limit)" if self.scale != 1.0 else "")
                + (" half" if self.half else ""))


def scaled_scene(scene: Scene, s: float) -> Scene:
    """The same physical scene on a lattice s times finer (a fixed, lengths × s).

    Rp, R, ξ → s·(Rp, R, ξ); h → s·h, i.e. J → s²J (k, a fixed, so Yh is kept and
    κ ∝ J grows as s²); Cp → s⁸Cp keeps the rim barrier Cp/ξ⁸ per node.  Then every
    energy scales as s² and the tip force as s: compare F/s across scales.
    """
    if not s > 0:
        raise OptionError(f"scale must be positive, got {s!r}")
    return scene.replace(Rp=scene.Rp * s, R=scene.R * s, J=scene.J * s * s, xi=scene.xi * s,
                         Cp=scene.Cp * s ** 8)


#: the chart's name of each mesh model's family (its markers: one per element)
MESH_MODEL_NAMES = {"fem": "FEM", "shell": "Koiter shell"}
#: the shell's meshes (its cost per element is several times the plate's)
SHELL_MESHES = {True: (3.0, 2.0), False: (3.0, 2.0, 1.4)}


def ladder(quick: bool = False, elements=None, fem_meshes=None, scales=None, cap=None,
           shell_meshes=None) -> list[RunSpec]:
    """The runs of the chart (``quick``: a short ladder for the small preset): the
    lattice's minimisers and tolerances, the FvK plate's elements and meshes, the Koiter
    shell's meshes, the lattice's half sheet and continuum-limit scales."""
    if elements is None:
        try:
            from dcone_fem.space import ELEMENTS
            elements = tuple(ELEMENTS)
        except Exception:  # noqa: BLE001 - FEM not installed: lattice only
            elements = ()
    if quick:
        cap = 30.0 if cap is None else cap
        tols = {"newton": (1e-4, 1e-7, 1e-10), "lbfgs": (1e-4, 1e-7), "cg": (1e-4, 1e-7)}
        fem_meshes = (2.0, 1.5, 1.0) if fem_meshes is None else fem_meshes
        scales = (1.5,) if scales is None else scales
    else:
        cap = 60.0 if cap is None else cap
        tols = {"newton": (1e-4, 1e-6, 1e-8, 1e-10), "lbfgs": (1e-4, 1e-6, 1e-8),
                "cg": (1e-4, 1e-6, 1e-8)}
        fem_meshes = (3.0, 2.0, 1.5, 1.0) if fem_meshes is None else fem_meshes
        # three finer spacings for the lattice's a → 0 limit (its angle scatters by 0.8°
        # over these: a fourth spacing tells scatter from convergence)
        scales = (1.25, 1.5, 1.75) if scales is None else scales
    runs = []
    for method, ts in tols.items():
        for t in ts:
            runs.append(RunSpec("lattice", method, t, max_time=cap if method != "newton" else 4 * cap))
    for el in elements:
        for h in fem_meshes:
            runs.append(RunSpec("fem", mesh_size=h, element=el, max_time=15 * cap))
    for h in SHELL_MESHES[bool(quick)] if shell_meshes is None else shell_meshes:
        runs.append(RunSpec("shell", mesh_size=h, element="argyris", max_time=15 * cap))
    runs.append(RunSpec("lattice", "newton", 1e-10, max_time=4 * cap, half=True))
    for s in scales:
        runs.append(RunSpec("lattice", "newton", 1e-10, scale=s, max_time=15 * cap))
    return runs


# ------------------------------------------------------------------ one run (child)
def _criteria(tol: float):
    """Final and intermediate criteria and the force-balance tolerance of the lattice at
    force tolerance ``tol``: the Newton energy gap scales with it (1e-10 |E| at the
    default 1e-10); intermediate continuation steps are never stricter than the final
    one; the tip-versus-rim balance residual is a sum of the free nodes' residual
    forces (up to ~N·tol), so its tolerance grows as 1e4·tol from the default 1e-6."""
    from lattice.minimize import Criterion
    from lattice.solve import STEP_CRITERION
    crit = Criterion(tol=tol, gap_rtol=tol)
    step = Criterion(tol=max(tol, STEP_CRITERION.tol), gap_rtol=max(tol, STEP_CRITERION.gap_rtol),
                     require_minimum=False)
    return crit, step, max(1e-6, 1e4 * tol)


def worker(spec: RunSpec, scene: Scene) -> dict:
    """Solve one run in this process and measure it (what the child writes)."""
    from .crossmodel import solve_surface
    sc = scaled_scene(scene, spec.scale) if spec.scale != 1.0 else scene
    if spec.model == "lattice":
        crit, step, bal = _criteria(spec.tol)
        kw = dict(method=spec.method, crit=crit, step_crit=step, balance_rtol=bal,
                  max_time=spec.max_time)
    else:
        kw = dict(mesh_size=spec.mesh_size, max_time=spec.max_time)
        if not registry.get(spec.model).unknown_options({"element": spec.element}):
            kw["element"] = spec.element
    c0 = time.process_time()
    res, surf = solve_surface(sc, spec.model, half=spec.half, **kw)
    solve_cpu = time.process_time() - c0
    m = measure_model(surf, res)
    d = m["diagnostics"]
    return {"converged": bool(res.converged), "message": str(res.message), "lobes": d["lobes"],
            "time_s": float(res.time_s), "solve_cpu_s": solve_cpu, "dofs": d["n_dofs"],
            "balance": d["balance"], "half_used": d["half"],
            "opening_angle_deg": m["opening_angle_deg"],
            "opening_angle_deg_curvature": m["opening_angle_deg_curvature"],
            "opening_angle_deg_gap": m["opening_angle_deg_gap"],
            "tip_force": m["tip_force"], "profiles": m["profiles"], "scene": sc.to_dict()}


def run_child(spec: RunSpec, scene: Scene, timeout: float | None = None) -> dict:
    """Run :func:`worker` in a child process; add its wall time, CPU time and peak RSS."""
    timeout = spec.max_time * 1.5 + 120.0 if timeout is None else timeout
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run.json"
        cmd = [sys.executable, "-m", "comparisons.speed_accuracy", "--worker",
               json.dumps({"spec": asdict(spec), "scene": scene.to_dict()}), "--result", str(out)]
        env = dict(os.environ)
        env.setdefault("OMP_NUM_THREADS", "1")
        env.setdefault("OPENBLAS_NUM_THREADS", "1")
        errf = (Path(tmp) / "stderr.txt").open("w+")
        t0 = time.perf_counter()
        p = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=errf, text=True, env=env)
        killed = False
        deadline = t0 + timeout
        while True:
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.perf_counter() > deadline:
                p.kill()
                killed = True
                pid, status, usage = os.wait4(p.pid, 0)
                break
            time.sleep(0.2)
        wall = time.perf_counter() - t0
        # reaped here by wait4 (for the child's rusage): tell Popen not to wait again
        p.returncode = code = os.waitstatus_to_exitcode(status)
        errf.seek(0)
        err = errf.read()
        errf.close()
        rec = {"wall_s": wall, "cpu_s": usage.ru_utime + usage.ru_stime,
               "peak_rss_mb": usage.ru_maxrss / 1024.0}
        if out.exists():
            rec.update(json.loads(out.read_text()))
        else:
            tail = err.strip().splitlines()[-1] if err.strip() else ""
            rec.update({"converged": False, "error": ("killed after the time limit" if killed else
                                                      f"child failed (exit {code}): {tail}")})
    return rec


# ------------------------------------------------------------------ errors and fronts
def _profile_err(p, q) -> float:
    """Mean over the common radii of :func:`comparisons.measures.profiles.profile_rms` (p the reference)."""
    if not p or not q:
        return math.nan
    vals = []
    for rp, rq in zip(sorted(p.values(), key=lambda v: v["r"]), sorted(q.values(), key=lambda v: v["r"])):
        a = np.array([np.nan if v is None else v for v in rp["Cr_eps"]])
        b = np.array([np.nan if v is None else v for v in rq["Cr_eps"]])
        vals.append(profile_rms(a, b))
    vals = [v for v in vals if math.isfinite(v)]
    return float(np.mean(vals)) if vals else math.nan


def _errors(row: dict, ref: dict) -> dict:
    def num(v):
        return math.nan if v is None else float(v)
    fa, fr = num(row.get("tip_force_per_scale")), num(ref.get("tip_force_per_scale"))
    return {"angle": abs(num(row.get("opening_angle_deg")) - num(ref.get("opening_angle_deg"))),
            "tip_force": abs(fa - fr) / abs(fr) if fr else math.nan,
            "profile": _profile_err(ref.get("profiles"), row.get("profiles"))}


def cost(row) -> float:
    """The cost a run is charted and ranked by: the CPU time of its solve (single-threaded
    BLAS, so on an idle machine it is the solve's wall time; on a shared one wall times
    follow the load), else its wall time."""
    v = row.get("solve_cpu_s")
    if v is None or not math.isfinite(v):
        v = row.get("time_s")
    return math.nan if v is None else float(v)


def _is_ok(row) -> bool:
    return bool(row.get("converged")) and not row.get("error")


def add_errors(rows: list[dict]) -> list[dict]:
    """Fill ``err_*`` (against the model's finest certified run), ``solver_err_*``
    (lattice at scale 1 against the strictest certified Newton run at scale 1) and
    ``common_err_*`` (:func:`add_common_errors`: one reference for both models) in place."""
    for r in rows:
        tf = r.get("tip_force")
        r["tip_force_per_scale"] = None if tf is None else tf / r.get("scale", 1.0)
    ok = [r for r in rows if _is_ok(r)]
    refs = {}
    lat = [r for r in ok if r["model"] == "lattice" and r["method"] == "newton"]
    if lat:
        refs["lattice"] = max(lat, key=lambda r: (r["scale"], -r["tol"], not r.get("half")))
    for key in {(r["model"], r["element"]) for r in ok if r["model"] != "lattice"}:
        fam = [r for r in ok if (r["model"], r["element"]) == key]
        refs[key] = min(fam, key=lambda r: r["mesh_size"])
    s1 = [r for r in lat if r["scale"] == 1.0]
    solver_ref = min(s1, key=lambda r: (r["tol"], bool(r.get("half")))) if s1 else None
    for r in rows:
        ref = refs.get("lattice") if r["model"] == "lattice" else refs.get((r["model"], r["element"]))
        r["reference"] = ref["label"] if ref else None
        e = _errors(r, ref) if ref else {}
        for k in ("angle", "tip_force", "profile"):
            r[f"err_{k}"] = e.get(k, math.nan)
        r["solver_reference"] = None
        for k in ("angle", "tip_force", "profile"):
            r[f"solver_err_{k}"] = math.nan
        if r["model"] == "lattice" and r["scale"] == 1.0 and solver_ref is not None:
            r["solver_reference"] = solver_ref["label"]
            for k, v in _errors(r, solver_ref).items():
                r[f"solver_err_{k}"] = v
    add_common_errors(rows)
    return rows


COMMON_METRICS = ("angle", "tip_force", "profile")


def _lattice_reference_run(ok_rows):
    lat = [r for r in ok_rows if r["model"] == "lattice" and r["method"] == "newton"]
    return max(lat, key=lambda r: (r["scale"], -r["tol"], not r.get("half"))) if lat else None


def common_reference(rows: list[dict]) -> dict:
    """The one reference that every run, of either model, is measured against in the
    chart's shared panels (so that one Pareto front over both models means something).

    The reference model is the lattice: it makes no small-slope approximation (the FEM
    is an FvK plate, whose error grows with ε², see the ``fvk`` stability regime).
    Per metric:

    * angle, tip force: the lattice's a → 0 limit (:func:`continuum_limit`, Richardson
      through its three finest certified scales) when there are three and the limit is
      finite; its uncertainty ``spread`` is half the range of the limits at the fitted
      order and at orders 1 and 2;
    * otherwise, and always for the profile (the module extrapolates no profile): the
      finest certified lattice run (the largest scale, strictest tolerance, whole sheet:
      the lattice's own reference of :func:`add_errors`);
    * without a certified lattice run: the finest certified FEM run (smallest mesh).

    Returns ``{metric: {"label", "run", "value", "spread"}}`` (``run`` the reference
    run's label, None for the limit; ``value`` the angle in degrees, F/s, or the
    profiles dict)."""
    ok = [r for r in rows if _is_ok(r)]
    run = _lattice_reference_run(ok)
    if run is None:
        fem = [r for r in ok if r["model"] != "lattice"]
        run = min(fem, key=lambda r: (r["mesh_size"], r["element"])) if fem else None
    out = {}
    for metric, key in (("angle", "opening_angle_deg"), ("tip_force", "tip_force_per_scale"), ("profile", "profiles")):
        if run is None:
            out[metric] = {"label": "no certified run", "run": None, "value": None, "spread": math.nan}
        else:
            out[metric] = {"label": f"the finest certified {run['model']} run, {run['label']}", "run": run["label"],
                           "value": run.get(key), "spread": math.nan}
    try:
        cl = continuum_limit(rows) if run is not None and run["model"] == "lattice" else None
    except ValueError:
        cl = None
    if cl is not None:
        for metric in ("angle", "tip_force"):
            e = cl[metric]
            if math.isfinite(e["y_inf"]):
                lims = [v for v in (e["y_inf"], e["y_inf_p1"], e["y_inf_p2"]) if math.isfinite(v)]
                out[metric] = {"label": (f"the lattice's a → 0 limit (Richardson, order {e['p']:.2f}, through "
                                         + ", ".join(cl["runs"]) + ")"),
                               "run": None, "value": e["y_inf"], "spread": 0.5 * (max(lims) - min(lims))}
    return out


def add_common_errors(rows: list[dict], ref: dict | None = None) -> dict:
    """Fill ``common_err_*`` of every run in place, against :func:`common_reference`
    (``common_reference`` names it); returns the reference.  A run without stored
    profiles (e.g. read back from a CSV) keeps its own ``err_profile`` when its own
    reference is the common one, else NaN."""
    for r in rows:
        if r.get("tip_force_per_scale") is None and r.get("tip_force") is not None:
            r["tip_force_per_scale"] = r["tip_force"] / r.get("scale", 1.0)
    ref = common_reference(rows) if ref is None else ref

    def num(v):
        return math.nan if v is None else float(v)
    labels = dict.fromkeys(ref[m]["label"] for m in COMMON_METRICS)
    text = "; ".join(f"{', '.join(m for m in COMMON_METRICS if ref[m]['label'] == lab)}: {lab}" for lab in labels)
    for r in rows:
        r["common_reference"] = text
        a = ref["angle"]["value"]
        r["common_err_angle"] = abs(num(r.get("opening_angle_deg")) - num(a))
        f = num(ref["tip_force"]["value"])
        r["common_err_tip_force"] = abs(num(r.get("tip_force_per_scale")) - f) / abs(f) if f else math.nan
        p = ref["profile"]
        if r.get("profiles") and p["value"]:
            r["common_err_profile"] = _profile_err(p["value"], r.get("profiles"))
        elif p["run"] is not None and r.get("label") == p["run"]:
            r["common_err_profile"] = 0.0
        elif p["run"] is not None and r.get("reference") == p["run"]:
            r["common_err_profile"] = num(r.get("err_profile"))
        else:
            r["common_err_profile"] = math.nan
    return ref


def read_csv(path) -> list[dict]:
    """The rows of a written ``speed_accuracy.csv``, typed as :func:`run` returns them
    (without the per-run profiles, which the CSV does not hold), with their chart
    family, so that :func:`plot` can redraw a chart without its runs."""
    numeric = {"tol", "mesh_size", "scale", "lobes", "balance", "time_s", "solve_cpu_s", "wall_s", "cpu_s",
               "peak_rss_mb", "dofs", "opening_angle_deg", "opening_angle_deg_curvature", "opening_angle_deg_gap",
               "tip_force", "tip_force_per_scale", "err_angle", "err_tip_force", "err_profile", "solver_err_angle",
               "solver_err_tip_force", "solver_err_profile", "common_err_angle", "common_err_tip_force",
               "common_err_profile"}
    rows = []
    with open(path, newline="") as f:
        for rec in csv.DictReader(f):
            r = {}
            for k, v in rec.items():
                if k in numeric:
                    r[k] = float(v) if v != "" else math.nan
                elif k in ("converged", "half_used"):
                    r[k] = v == "True"
                elif k == "half":
                    r[k] = {"": None, "True": True, "False": False}[v]
                else:
                    r[k] = v if v != "" else None
            spec = RunSpec(r["model"], r["method"], r["tol"], r["mesh_size"], r["element"], r["scale"],
                           half=r["half"])
            r["family"] = spec.family
            rows.append(r)
    return rows


def continuum_limit(rows: list[dict]) -> dict | None:
    """The lattice's a → 0 limit of the opening angle and tip force from the three finest
    continuum-limit runs (certified Newton, scale = 1/a), beside the finest FEM run of
    each element; None without three such scales."""
    lat = {}
    for r in rows:
        if _is_ok(r) and r["model"] == "lattice" and r["method"] == "newton" and not r.get("half"):
            cur = lat.get(r["scale"])
            if cur is None or r["tol"] < cur["tol"]:
                lat[r["scale"]] = r
    if len(lat) < 3:
        return None
    use = [lat[k] for k in sorted(lat)[-3:]]
    a = [1.0 / r["scale"] for r in use]
    out = {"runs": [r["label"] for r in use],
           "angle": richardson(a, [r["opening_angle_deg"] for r in use]),
           "tip_force": richardson(a, [r["tip_force_per_scale"] for r in use]), "fem": {}}
    for el in sorted({r["element"] for r in rows if _is_ok(r) and r["model"] != "lattice"}):
        f = min((r for r in rows if _is_ok(r) and r["model"] != "lattice" and r["element"] == el),
                key=lambda r: r["mesh_size"])
        out["fem"][el] = {"run": f["label"], "angle": f["opening_angle_deg"],
                          "tip_force": f["tip_force"]}
    return out


def format_continuum(cl: dict | None) -> str:
    if cl is None:
        return "lattice continuum limit: fewer than three certified scales"
    L = ["lattice continuum limit (a -> 0, Richardson through " + ", ".join(cl["runs"]) + "):"]
    for k, unit in (("angle", "deg"), ("tip_force", "")):
        e = cl[k]
        L.append(f"  {k:10} a = 1: {e['y'][0]:.6g} {unit}  limit {e['y_inf']:.6g} (order p = {e['p']:.2f}); "
                 f"p = 1: {e['y_inf_p1']:.6g}, p = 2: {e['y_inf_p2']:.6g} {e['note']}")
    for el, f in cl["fem"].items():
        da = f["angle"] - cl["angle"]["y_inf"]
        dF = f["tip_force"] / cl["tip_force"]["y_inf"] - 1.0
        L.append(f"  against the finest FEM ({f['run']}): angle {da:+.2f} deg, tip force {100 * dF:+.1f} %")
    return "\n".join(L)


def pareto_front(times, errors) -> list[int]:
    """Indices of the runs that no other run beats on both time and error, in order of
    increasing time (and so decreasing error).  NaN entries never belong to it; of
    equal times the smaller error wins."""
    t = np.asarray(times, float)
    e = np.asarray(errors, float)
    idx = [i for i in np.lexsort((e, t)) if math.isfinite(t[i]) and math.isfinite(e[i])]
    front, best = [], math.inf
    for i in idx:
        if e[i] < best:
            front.append(int(i))
            best = e[i]
    return front


def cheapest(rows: list[dict], metric: str, levels, key: str = "err") -> list[dict]:
    """For each accuracy level, the fastest certified run whose error on ``metric`` is at
    most the level (the model's reference runs count, with error 0: their accuracy is
    the ladder's limit, not verified)."""
    out = []
    for lev in levels:
        cand = [r for r in rows if _is_ok(r) and math.isfinite(r.get(f"{key}_{metric}", math.nan))
                and r[f"{key}_{metric}"] <= lev]
        best = min(cand, key=cost) if cand else None
        out.append({"level": lev, "run": None if best is None else best["label"],
                    "time_s": None if best is None else cost(best),
                    "error": None if best is None else best[f"{key}_{metric}"],
                    "is_reference": bool(best is not None and best[f"{key}_{metric}"] == 0.0)})
    return out


# ------------------------------------------------------------------ output
def write_csv(rows: list[dict], path) -> Path:
    path = Path(path)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=CSV_FIELDS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in CSV_FIELDS})
    return path


def _panel_what(key: str, metric: str, rows: list[dict], ref: dict, pts: list, own: str) -> str:
    """The title of one panel: the reference its errors are against."""
    if key == "err":
        return own
    if key != "common_err":
        return "minimiser only: lattice at scale 1 against Newton at tolerance 1e-10 on the same lattice"
    what = f"against one reference for both models: {ref[metric]['label']}"
    if ref[metric]["run"]:
        what += " (itself not drawn: error 0)"
    missing = sorted({r["model"] for r in rows if _is_ok(r) and r.get("label") != ref[metric]["run"]}
                     - {r["model"] for _, _, r in pts})
    if missing:
        what += (f"; no {', '.join(m.upper() if m == 'fem' else m for m in missing)} points: their "
                 "error against it needs the runs' profiles, not in the CSV")
    return what


def _panel_band(key: str, metric: str, ref: dict, pts: list) -> float | None:
    """The common reference's own uncertainty (relative for the tip force), shaded below
    it in the common panels; None where there is none to draw."""
    if key != "common_err":
        return None
    sp = ref[metric]["spread"]
    if metric == "tip_force" and math.isfinite(sp) and ref[metric]["value"]:
        sp = sp / abs(ref[metric]["value"])
    return sp if pts and math.isfinite(sp) and sp > 0 else None


def _panel(rows: list[dict], ref: dict, key: str, metric: str, own: str) -> dict:
    """What one panel of the chart draws: the runs' (cost, error, family, certified), the
    Pareto front of the certified ones (not for the per-model errors, whose references
    differ), the reference's uncertainty band, its title and y label."""
    pts = [(cost(r), r[f"{key}_{metric}"], r) for r in rows
           if cost(r) > 0 and math.isfinite(r.get(f"{key}_{metric}", math.nan))
           and r[f"{key}_{metric}"] > 0]
    okp = [(t, e) for t, e, r in pts if _is_ok(r)]
    front = None
    if okp and key != "err":
        t, e = zip(*okp)
        fr = pareto_front(t, e)
        front = ([t[i] for i in fr], [e[i] for i in fr])
    return {"points": [(t, e, r["family"], _is_ok(r)) for t, e, r in pts], "front": front,
            "band": _panel_band(key, metric, ref, pts), "title": _panel_what(key, metric, rows, ref, pts, own),
            "ylabel": METRIC_LABEL[metric]}


def plot(rows: list[dict], path, title: str = "") -> Path:
    """Three rows of three panels (opening angle, tip force, profile), error against the
    solver's CPU time (:func:`cost`), log–log:

    1. every run of both models against one common reference (:func:`common_reference`,
       named in each panel), with the Pareto front of the certified runs;
    2. each run against its own model's finest run (the per-model view: the two models'
       references differ, so no shared front is drawn);
    3. the minimiser's error alone (lattice at scale 1, against Newton at 1e-10).

    A hollow marker is a run that did not certify; the reference runs themselves (error 0)
    cannot appear on log axes.  The numbers are this module's, the drawing
    :func:`comparisons.plots.speed_accuracy.draw_chart`'s."""
    from .plots.speed_accuracy import draw_chart

    rows = [dict(r) for r in rows]
    ref = add_common_errors(rows)
    lat_ref = next((r["reference"] for r in rows if r["model"] == "lattice" and r.get("reference")), None)
    own = ("against each model's own finest run (lattice: " + (lat_ref or "none")
           + "; FEM: the finest mesh of each element); the references differ, so no shared Pareto front")
    panels = [[_panel(rows, ref, key, metric, own) for metric in COMMON_METRICS]
              for key in ("common_err", "err", "solver_err")]
    return draw_chart(panels, sorted({r["family"] for r in rows}), path, title)


def format_cheapest(rows: list[dict]) -> str:
    lines = ["cheapest certified run for each accuracy (error against the model's finest run):"]
    for metric, levels in ACCURACY_LEVELS.items():
        for c in cheapest(rows, metric, levels):
            if c["run"] is None:
                txt = "none of the ladder"
            else:
                txt = f"{c['run']}  ({c['time_s']:.1f} s CPU, error {c['error']:.3g})"
                if c["is_reference"]:
                    txt += "  [the reference itself: not verified at this level]"
            lines.append(f"  {METRIC_LABEL[metric]:34} <= {c['level']:<6g} {txt}")
    return "\n".join(lines)


def format_rows(rows: list[dict]) -> str:
    head = (f"{'run':34} {'cert':5} {'wall_s':>7} {'cpu_s':>7} {'MB':>6} {'dofs':>7} {'angle':>7} "
            f"{'F/s':>9} {'err_ang':>8} {'err_F':>8} {'err_prof':>8} {'slv_ang':>8} {'slv_F':>8}")
    out = [head, "-" * len(head)]

    def g(v, f):
        return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, f)
    for r in rows:
        out.append(f"{r['label']:34} {str(_is_ok(r)):5} {g(r.get('time_s'), '7.1f')} "
                   f"{g(cost(r), '7.1f')} {g(r.get('peak_rss_mb'), '6.0f')} {g(r.get('dofs'), '7d')} "
                   f"{g(r.get('opening_angle_deg'), '7.2f')} {g(r.get('tip_force_per_scale'), '9.5g')} "
                   f"{g(r.get('err_angle'), '8.2g')} {g(r.get('err_tip_force'), '8.2g')} "
                   f"{g(r.get('err_profile'), '8.2g')} {g(r.get('solver_err_angle'), '8.2g')} "
                   f"{g(r.get('solver_err_tip_force'), '8.2g')}")
        if not _is_ok(r):
            out.append(f"    not certified: {r.get('error') or r.get('message')}")
    return "\n".join(out)


def _cache_key(spec: RunSpec, scene: Scene) -> str:
    import hashlib
    d = {k: v for k, v in asdict(spec).items() if k != "max_time"}
    d["scene"] = scene.to_dict()
    return hashlib.sha1(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


def _cached(path: Path, spec: RunSpec):
    """A stored run that this spec need not repeat: certified (the cap does not change a
    certified state), or stopped by a cap at least as long as this spec's."""
    if not path.exists():
        return None
    rec = json.loads(path.read_text())
    if _is_ok(rec) or rec.get("max_time", 0.0) >= spec.max_time:
        rec["cached"] = True
        return rec
    return None


def run(scene: Scene, runs: list[RunSpec], out_dir=None, progress=print, resume: bool = True,
        jobs: int = 1) -> list[dict]:
    """Every run of ``runs`` in its own child process; errors added; CSV/PNG written.

    With ``out_dir``, each finished run is stored in ``out_dir/runs/`` and, with
    ``resume``, reused by a later call on the same scene and settings (an interrupted
    chart continues; a run that hit its cap is repeated only with a longer cap).
    ``jobs`` children run at once (each single-threaded; the most expensive start first,
    so the wall time is about the total CPU over ``jobs``).  Two on two cores leave the
    CPU times that the chart ranks by within the run-to-run spread, while the wall
    times of the capped runs (L-BFGS, CG) then include memory-bandwidth contention.
    """
    from concurrent.futures import ThreadPoolExecutor

    store = None if out_dir is None else Path(out_dir) / "runs"
    if store is not None:
        store.mkdir(parents=True, exist_ok=True)

    def one(spec):
        path = None if store is None else store / f"{_cache_key(spec, scene)}.json"
        rec = _cached(path, spec) if (path is not None and resume) else None
        if rec is None:
            rec = run_child(spec, scene)
            rec.update({"label": spec.label, "family": spec.family, **asdict(spec)})
            if path is not None:
                path.write_text(json.dumps(rec, default=lambda o: o.item() if hasattr(o, "item") else str(o)))
        if progress:
            progress(f"  {spec.label:34} certified={_is_ok(rec)!s:5} time={rec.get('time_s', float('nan')):7.1f} s "
                     f"wall={rec['wall_s']:6.1f} s rss={rec['peak_rss_mb']:5.0f} MB "
                     f"angle={rec.get('opening_angle_deg')} F={rec.get('tip_force')}"
                     + (" (stored run)" if rec.get("cached") else ""))
        return rec

    if jobs <= 1:
        rows = [one(spec) for spec in runs]
    else:
        # the continuum-limit runs (scale > 1) and the capped minimisers are the long ones
        order = sorted(range(len(runs)), key=lambda i: -(runs[i].scale ** 4 * 30.0
                                                         + (runs[i].max_time if runs[i].method in ("cg", "lbfgs") else 0.0)))
        with ThreadPoolExecutor(max_workers=jobs) as ex:
            futs = {i: ex.submit(one, runs[i]) for i in order}
            rows = [futs[i].result() for i in range(len(runs))]
    add_errors(rows)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        write_csv(rows, out / "speed_accuracy.csv")
        sc = scene.to_dict()
        plot(rows, out / "speed_accuracy.png",
             f"d-cone Rp={sc['Rp']:g} R={sc['R']:g} J={sc['J']:g} eps={sc.get('eps')}: cost against accuracy")
        (out / "speed_accuracy.json").write_text(json.dumps(
            [{k: v for k, v in r.items() if k != "profiles"} for r in rows], indent=1, default=str))
    return rows


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m comparisons.speed_accuracy",
                                description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    add_scene_arguments(p)
    p.add_argument("--quick", action="store_true", help="small preset, short ladder (minutes)")
    p.add_argument("--out", default="speed_accuracy", metavar="DIR", help="CSV/PNG directory")
    p.add_argument("--jobs", type=int, default=1,
                   help="runs at once, each in its own single-threaded child (default 1: "
                        "wall times free of contention; 2 on a 2-core machine halves the chart's time)")
    p.add_argument("--cap", type=float, default=None, help="wall-time cap (s) of one CG/L-BFGS run")
    p.add_argument("--fem-meshes", default=None, help="comma-separated FEM mesh sizes")
    p.add_argument("--scales", default=None, help="comma-separated lattice continuum-limit scales")
    p.add_argument("--models", default="lattice,fem,shell",
                   help="comma-separated, of lattice, fem (the FvK plate), shell (the Koiter shell); "
                        "default all three")
    p.add_argument("--half", action="store_true", help="mirror half-domain for every run")
    p.add_argument("--full", action="store_true", help="whole sheet for every run")
    p.add_argument("--fresh", action="store_true", help="recompute runs stored in DIR/runs")
    p.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    p.add_argument("--result", default=None, help=argparse.SUPPRESS)
    add_output_arguments(p, json_help="print the runs and the continuum limit as one JSON object",
                         exit_status="exit status: 0 every run finished and each model's reference "
                                     "run is certified (a capped CG/L-BFGS run that does not certify "
                                     "is a data point), 1 otherwise, 2 bad input")
    return p


def _floats(s, option: str = "the list"):
    """A comma-separated list of positive numbers (None: not given); an
    :class:`OptionError` naming ``option`` and the value otherwise."""
    if s is None:
        return None
    try:
        vals = tuple(float(v) for v in s.split(",") if v.strip())
    except ValueError:
        raise OptionError(f"{option} must be comma-separated numbers, got {s!r}") from None
    if not vals or not all(math.isfinite(v) and v > 0 for v in vals):
        raise OptionError(f"{option} must be comma-separated positive numbers, got {s!r}")
    return vals


def _worker_main(ns) -> int:
    job = json.loads(ns.worker)
    try:
        rec = worker(RunSpec(**job["spec"]), Scene.from_dict(job["scene"]))
    except Exception as e:  # noqa: BLE001 - reported to the parent as the run's error
        rec = {"converged": False, "error": f"{type(e).__name__}: {e}"}
    Path(ns.result).write_text(json.dumps(rec, default=lambda o: o.item() if hasattr(o, "item") else str(o)))
    return 0


def main(argv=None) -> int:
    ns = build_parser().parse_args(argv)
    setup_logging(ns)
    if ns.worker:
        return _worker_main(ns)
    return run_main(_main, ns)


def _main(ns) -> int:
    scene = scene_from_args(ns)
    if ns.quick and not (ns.scene or ns.preset):
        scene = PRESETS["small"]
    runs = ladder(ns.quick, fem_meshes=_floats(ns.fem_meshes, "--fem-meshes"),
                  scales=_floats(ns.scales, "--scales"), cap=ns.cap)
    models = {m.strip() for m in ns.models.split(",")}
    bad = sorted(models - {"lattice", *MESH_MODEL_NAMES})
    if bad:
        raise OptionError(f"unknown model(s) {bad} in --models; choose from lattice, {', '.join(MESH_MODEL_NAMES)}")
    runs = [r for r in runs if r.model in models]
    if ns.half or ns.full:
        runs = [RunSpec(**{**asdict(r), "half": bool(ns.half)}) for r in runs]
        runs = list({r.label: r for r in runs}.values())
    t0 = time.perf_counter()
    text = not (ns.json or ns.quiet)
    if text:
        print(f"{len(runs)} runs on Rp={scene.Rp:g} R={scene.R:g} J={scene.J:g} eps={scene.eps}", flush=True)
    with progress_bar(ns, total=len(runs), desc="speed-accuracy runs", unit="run") as bar:
        def progress(line):
            if text:
                bar.write(line, file=sys.stdout)
            else:
                log.info(line.strip())
            bar.set_postfix_str(line.split()[0], refresh=False)
            bar.update(1)
        rows = run(scene, runs, ns.out, progress=progress, resume=not ns.fresh, jobs=ns.jobs)
    cl = continuum_limit(rows)
    failed = [r["label"] for r in rows if r.get("error") or r.get("reference") is None]
    if failed:
        log.warning("%d run(s) failed or have no certified reference: %s", len(failed), ", ".join(failed))
    if ns.out:
        Path(ns.out).mkdir(parents=True, exist_ok=True)
        (Path(ns.out) / "continuum_limit.json").write_text(json.dumps(cl, indent=1, default=json_default))
    if ns.json:
        from .crossmodel import to_json
        print(to_json({"scene": scene.to_dict(), "continuum_limit": cl,
                       "rows": [{k: v for k, v in r.items() if k != "profiles"} for r in rows]}))
        return EXIT_NOT_CERTIFIED if failed else EXIT_CERTIFIED
    print()
    print(format_rows(rows))
    print()
    print(format_cheapest(rows))
    print()
    print(format_continuum(cl))
    print(f"\nwrote {Path(ns.out) / 'speed_accuracy.csv'} and {Path(ns.out) / 'speed_accuracy.png'} "
          f"in {time.perf_counter() - t0:.0f} s")
    return EXIT_NOT_CERTIFIED if failed else EXIT_CERTIFIED


if __name__ == "__main__":
    sys.exit(main())
