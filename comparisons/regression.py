"""Record and compare the numbers a set of small and canonical solves print: a guard for
refactors that must leave every number unchanged.

``python -m comparisons.regression record FILE.json [--canonical]`` solves each case
through the model registry and writes its result's scalars, its per-step record and the
main job's measurement; ``python -m comparisons.regression compare OLD.json NEW.json``
lists every number that moved by more than ``--rtol`` (default 1e-9 relative) and exits 1
if any did.  Nothing here is a physics check: it says whether a change of the code moved
a number, not whether the number is right.
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from lattice.scene import PRESETS

#: (name, model, scene overrides on a preset, solve options)
CASES = [
    ("lattice-small", "lattice", ("small", {}), {}),
    ("lattice-small-half", "lattice", ("small", {}), {"half": True}),
    ("lattice-small-force", "lattice", ("small", {"eps": None, "F": 0.01}), {}),
    ("lattice-small-eps0.10", "lattice", ("small", {"eps": 0.10}), {}),
    ("fem-small", "fem", ("small", {}), {}),
    ("fem-small-whole", "fem", ("small", {}), {"half": False}),
    ("fem-small-flat", "fem", ("small", {}), {"start": "flat"}),
    ("fem-small-force", "fem", ("small", {"eps": None, "F": 0.01}), {}),
    ("shell-small", "shell", ("small", {}), {}),
]
CANONICAL = [
    ("lattice-canonical", "lattice", ("canonical", {}), {}),
    ("fem-canonical", "fem", ("canonical", {}), {}),
]
SCALARS = ("converged", "tip_force", "max_force", "energy_gap", "balance", "lobes", "buckle_azimuth",
           "lifted_width", "pierced", "iterations", "eps", "max_slope", "n_dofs")
STEP_KEYS = ("eps", "load_fraction", "converged", "iterations", "energy", "tip_force", "lobes")


def _clean(v):
    if isinstance(v, float) and not math.isfinite(v):
        return repr(v)
    if hasattr(v, "item"):
        return _clean(v.item())
    return v


def record_case(model: str, preset: str, overrides: dict, options: dict) -> dict:
    from comparisons.models import solve_model
    from comparisons.measures.measurement import measure
    scene = PRESETS[preset].replace(**overrides)
    res, surface = solve_model(scene, model, **options)
    out = {k: _clean(getattr(res, k)) for k in SCALARS if hasattr(res, k)}
    out.update({k: _clean(res.diagnostics[k]) for k in SCALARS if k in res.diagnostics})
    out["energy"] = {k: _clean(v) for k, v in res.energy.items()}
    out["steps"] = [{k: _clean(s.get(k)) for k in STEP_KEYS} for s in res.steps]
    try:
        m = measure(surface)
        out["measurement"] = {k: _clean(v) for k, v in m.to_dict().items()
                              if isinstance(v, (int, float, bool)) or hasattr(v, "item")}
    except Exception as e:          # a measurement that fails is itself a number to compare
        out["measurement"] = {"error": f"{type(e).__name__}: {e}"}
    return out


#: numbers that are wall times, not results
IGNORED = ("time_s",)


def _walk(a, b, path, rtol, out):
    if path.rsplit("/", 1)[-1] in IGNORED:
        return
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{path}/{k}: only in {'old' if k in a else 'new'}")
            else:
                _walk(a[k], b[k], f"{path}/{k}", rtol, out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}: {len(a)} entries -> {len(b)}")
        for i, (x, y) in enumerate(zip(a, b)):
            _walk(x, y, f"{path}[{i}]", rtol, out)
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        if abs(a - b) > rtol * max(abs(a), abs(b), 1e-300) and a != b:
            out.append(f"{path}: {a!r} -> {b!r}")
    elif a != b:
        out.append(f"{path}: {a!r} -> {b!r}")


def compare(old: dict, new: dict, rtol: float = 1e-9) -> list[str]:
    out: list[str] = []
    _walk(old, new, "", rtol, out)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m comparisons.regression", description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("record")
    r.add_argument("file")
    r.add_argument("--canonical", action="store_true", help="also the canonical scene (about 80 s)")
    r.add_argument("--only", default=None, help="comma-separated case names")
    c = sub.add_parser("compare")
    c.add_argument("old")
    c.add_argument("new")
    c.add_argument("--rtol", type=float, default=1e-9)
    ns = p.parse_args(argv)
    from lattice.cli import run_main
    return run_main(_run, ns)


def _run(ns) -> int:
    if ns.cmd == "record":
        cases = CASES + (CANONICAL if ns.canonical else [])
        if ns.only:
            want = set(ns.only.split(","))
            cases = [c for c in CASES + CANONICAL if c[0] in want]
        data = {}
        for name, model, (preset, over), opts in cases:
            print(f"{name} ...", file=sys.stderr, flush=True)
            data[name] = record_case(model, preset, over, opts)
        with open(ns.file, "w") as f:
            json.dump(data, f, indent=1, sort_keys=True)
        return 0
    diffs = compare(json.load(open(ns.old)), json.load(open(ns.new)), ns.rtol)
    print("\n".join(diffs) if diffs else "no number moved")
    return 1 if diffs else 0


if __name__ == "__main__":
    raise SystemExit(main())
