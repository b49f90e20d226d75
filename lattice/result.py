"""The one result type of every model: the equilibrium, its certificates, and its files.

Every model's solve returns a :class:`SolveResult`: the whole sheet's surface
(``positions``, ``reference``, ``triangles``, ``rim_force``, per-triangle ``fields``), the
tip force and energies, the certificate (``converged`` and the ``criterion`` it was
decided by, largest force, Newton energy gap, smallest Hessian eigenvalue, force
balance), the contact pattern, and the path (``steps``).  What only one model has goes
into ``diagnostics`` (a JSON-able mapping: the lattice's evaluation counts and largest
|C|·a, the FEM's mesh, element and largest slope), and ``state`` holds the model's own
unknowns where they are more than the surface (the FEM's dof vector), for restarts.

One file layout for every model (:meth:`SolveResult.save`, :func:`lattice.files.write_result_files`):
``<stem>.npz`` with ``positions``, ``reference``, ``triangles``, ``rim_force``,
``state`` (if any) and ``field_<name>`` per field; ``<stem>.json`` with
:meth:`SolveResult.summary` (scene, certificate, diagnostics at the top level), the
steps and the last Newton history; ``<stem>.vtu`` for ParaView.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .files import check_restart, json_number, read_result_files, surface_grid, write_result_files
from .rim import contact_pattern
from .scene import Scene

__all__ = ["SolveResult", "load_result", "load_state", "FIELD_PREFIX", "KINEMATICS"]

#: the values of :attr:`SolveResult.kinematics`
KINEMATICS = ("exact", "fvk")
#: the kinematics of a file written before results said theirs: the FvK plate's "fvk"
_KINEMATICS_OF_OLD_FILES = {"fem": "fvk"}

#: the npz key prefix of a per-triangle field (files before this layout used ``cell_``)
FIELD_PREFIX = "field_"
_OLD_FIELD_PREFIXES = ("cell_",)


def _json(v):
    """A diagnostics value as JSON has it (numbers cleaned of NaN, arrays as lists)."""
    if isinstance(v, float):
        return json_number(v)
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return _json(v.item())
    if isinstance(v, dict):
        return {k: _json(x) for k, x in v.items()}
    return v


@dataclass(frozen=True, eq=False)
class SolveResult:
    """An equilibrium of one model on one scene, and how far it can be trusted.

    ``converged`` is True only when the final minimisation passed its criterion
    (:mod:`lattice.minimize`), the tip force balances the total vertical rim force to
    the stated tolerance, the rim held and the full load was reached
    (:meth:`lattice.protocol.PathEnd.verdict`); ``criterion`` says which.
    """

    model: str                     # the registered name (comparisons.models)
    scene: Scene
    converged: bool
    message: str
    criterion: str
    positions: np.ndarray          # (N, 3) deformed, the whole sheet
    reference: np.ndarray          # (N, 3) flat
    triangles: np.ndarray          # (T, 3)
    energy: dict                   # stretch, bend, rim, load, total (whole sheet)
    tip_force: float               # downward force on the tip (positive)
    rim_force: np.ndarray          # (N, 3) force of the rim on each point
    max_force: float
    energy_gap: float
    hessian_pd: bool
    min_eig: float                 # smallest Hessian eigenvalue at the end (NaN if not computed)
    balance: float                 # |F_tip − Σ F_rim,z| / F_tip
    lobes: int
    buckle_azimuth: float
    lifted_width: float
    pierced: bool
    iterations: int
    time_s: float
    method: str = "newton"
    eps: float | None = None       # deflection reached (tip depth / R)
    half: bool = False             # solved on the mirror half sheet (the arrays are the whole sheet)
    #: how the reference-frame membrane stress fields (stress_xx, stress_yy, stress_xy) act
    #: on the deformed sheet: "exact" (a second Piola–Kirchhoff resultant, the lattice's and
    #: the shell's) or "fvk" (a Föppl–von Kármán plate's N; the plate says so)
    kinematics: str = "exact"
    steps: list = field(default_factory=list)
    history: list = field(default_factory=list)
    fields: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    diagnostics: dict = field(default_factory=dict)
    state: np.ndarray | None = None

    def __post_init__(self):
        if self.kinematics not in KINEMATICS:
            raise ValueError(f"{self.model} result: kinematics must be one of {KINEMATICS}, got {self.kinematics!r}")

    @property
    def n_nodes(self) -> int:
        return len(self.positions)

    @property
    def rim_force_total(self) -> float:
        """Total vertical force of the rim on the sheet."""
        return float(self.rim_force[:, 2].sum())

    def to_vtk(self):
        """The deformed surface in the shared ``.vtu`` layout (:func:`lattice.files.surface_grid`)."""
        return surface_grid(self.positions, self.reference, self.triangles, self.rim_force, self.fields,
                            self.scene, self.model, info={"tip_force": float(self.tip_force),
                                                          "converged": float(bool(self.converged))})

    def summary(self) -> dict:
        """The JSON object printed by ``python -m lattice --json`` / ``python -m dcone_fem --json``."""
        num = json_number
        out = {
            "model": self.model, "converged": bool(self.converged), "message": self.message,
            "method": self.method, "criterion": self.criterion, "half": bool(self.half),
            "kinematics": self.kinematics,
            "iterations": int(self.iterations), "time_s": float(self.time_s),
            "energy": {k: float(v) for k, v in self.energy.items()},
            "tip_force": float(self.tip_force), "rim_force": self.rim_force_total,
            "force_balance_rel": num(float(self.balance)), "max_force": num(float(self.max_force)),
            "energy_gap": num(float(self.energy_gap)), "hessian_pd": bool(self.hessian_pd),
            "min_eig": num(float(self.min_eig)), "n_nodes": int(self.n_nodes), "lobes": int(self.lobes),
            "buckle_azimuth": num(float(self.buckle_azimuth)),
            "lifted_width": num(float(self.lifted_width)),
            "lifted_width_deg": num(math.degrees(self.lifted_width)) if math.isfinite(self.lifted_width) else None,
            "pierced": bool(self.pierced), "eps": num(self.eps), "continuation_steps": len(self.steps),
        }
        out.update({k: _json(v) for k, v in self.diagnostics.items()})
        out["warnings"] = list(self.warnings)
        out["scene"] = self.scene.to_dict()
        return out

    # -- files ------------------------------------------------------------------------
    def save(self, out_dir, stem: str | None = None) -> dict:
        """Write ``stem.npz``, ``stem.json`` and ``stem.vtu`` (stem: the model's name)
        into ``out_dir`` atomically (module docstring); their paths."""
        arrays = {"positions": self.positions, "reference": self.reference,
                  "triangles": self.triangles, "rim_force": self.rim_force}
        if self.state is not None:
            arrays["state"] = self.state
        arrays.update({f"{FIELD_PREFIX}{k}": v for k, v in self.fields.items()})
        meta = self.summary()
        meta["diagnostic_keys"] = sorted(self.diagnostics)
        meta["steps"] = self.steps
        meta["history"] = self.history[-200:]
        return write_result_files(out_dir, stem or self.model, arrays, meta, self.to_vtk())

    @classmethod
    def load(cls, out_dir, stem: str) -> "SolveResult":
        """The result :meth:`save` wrote (a damaged or incomplete save is a
        :class:`lattice.files.SaveError` naming the file)."""
        return _from_saved(load_result(out_dir, stem))

    @classmethod
    def from_record(cls, meta: dict, arrays: dict, scene: Scene, stem: str = "") -> "SolveResult":
        """The result of a stored record: ``meta`` a :meth:`summary` (with ``steps``),
        ``arrays`` the npz arrays of :meth:`save` (another store's files use the same
        layout: :class:`comparisons.sweep.Store`)."""
        return _from_saved({"meta": meta, "arrays": arrays, "scene": scene, "stem": stem})


def _from_saved(d: dict) -> SolveResult:
    m, arr = d["meta"], d["arrays"]
    fields = {}
    for prefix in (FIELD_PREFIX, *_OLD_FIELD_PREFIXES):
        fields.update({k[len(prefix):]: v for k, v in arr.items() if k.startswith(prefix)
                       and k[len(prefix):] not in fields})
    nan = math.nan
    common = set(SolveResult.__dataclass_fields__) | {"force_balance_rel", "rim_force", "n_nodes",
                                                      "lifted_width_deg", "continuation_steps", "diagnostic_keys",
                                                      "arrays_sha256"}
    keys = m.get("diagnostic_keys") or [k for k in m if k not in common]
    state = arr.get("state", arr.get("dofs"))
    # the contact pattern is a measurement of the state, read again with the one detector
    # as it is now (a file written before a fix to it reads as after)
    cp = contact_pattern(arr["positions"], d["scene"].R, d["scene"].a)
    return SolveResult(
        model=m.get("model", d.get("stem", "")), scene=d["scene"], converged=bool(m.get("converged", False)),
        message=m.get("message", ""), criterion=m.get("criterion", ""), positions=arr["positions"],
        reference=arr["reference"], triangles=arr["triangles"], energy=m.get("energy", {}),
        tip_force=m.get("tip_force", nan), rim_force=arr.get("rim_force", np.zeros_like(arr["positions"])),
        max_force=_num(m.get("max_force")), energy_gap=_num(m.get("energy_gap")),
        hessian_pd=bool(m.get("hessian_pd", False)), min_eig=_num(m.get("min_eig")),
        balance=_num(m.get("force_balance_rel")), lobes=cp.lobes,
        buckle_azimuth=cp.buckle_azimuth, lifted_width=cp.lifted_width,
        pierced=bool(m.get("pierced", False)), iterations=int(m.get("iterations", 0)),
        time_s=_num(m.get("time_s")), method=m.get("method", "newton"), eps=m.get("eps"),
        half=bool(m.get("half", False)),
        kinematics=m.get("kinematics") or _KINEMATICS_OF_OLD_FILES.get(m.get("model", d.get("stem", "")), "exact"),
        steps=m.get("steps", []), history=m.get("history", []),
        fields=fields, warnings=m.get("warnings", []), diagnostics={k: m[k] for k in keys if k in m},
        state=state)


def _num(v) -> float:
    return math.nan if v is None else float(v)


def load_result(out_dir, stem: str) -> dict:
    """Read back what :meth:`SolveResult.save` wrote: ``{"meta", "arrays", "scene", "stem"}``."""
    d = read_result_files(out_dir, stem)
    d["stem"] = stem
    return d


def load_state(out_dir, stem: str = "lattice", force: bool = False) -> SolveResult:
    """The result :meth:`SolveResult.save` wrote, to continue a load path from
    (``solve(start=...)``); a damaged save, or (unless ``force``) one not converged or
    pierced, is a :class:`lattice.files.SaveError`."""
    d = load_result(out_dir, stem)
    check_restart(d, out_dir, force)
    return _from_saved(d)
