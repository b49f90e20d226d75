"""The lattice solver's result: the equilibrium, its certificates, and its files."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .files import SheetResult, check_restart, json_number, read_result_files, write_result_files
from .scene import Scene

__all__ = ["LatticeResult", "SavedState", "load_result", "load_state"]


@dataclass(frozen=True, eq=False)
class LatticeResult(SheetResult):
    """An equilibrium of the lattice d-cone and how far it can be trusted.

    ``converged`` is True only when the minimiser's certificate passed (see
    :mod:`lattice.minimize`), the tip force balances the total vertical rim force to
    ``balance_rtol`` and the sheet has not been pushed through the rim.
    """

    MODEL = "lattice"     # the name the files and the comparisons know it by

    scene: Scene
    method: str
    criterion: str
    converged: bool
    message: str
    positions: np.ndarray          # (N, 3) deformed
    reference: np.ndarray          # (N, 3) flat
    triangles: np.ndarray          # (T, 3)
    energy: dict
    tip_force: float
    rim_force: np.ndarray          # (N, 3) force of the rim on each node
    max_force: float
    energy_gap: float
    hessian_pd: bool
    min_eig: float                 # smallest Hessian eigenvalue at the end (NaN if not computed)
    balance: float                 # |F_tip − Σ F_rim,z| / F_tip
    lobes: int
    buckle_azimuth: float
    lifted_width: float
    pierced: bool
    max_curvature_a: float
    curvature_warn_radius: float   # out to here from the tip |C|·a exceeds the warning level
    iterations: int
    n_fev: int
    n_hev: int
    n_factor: int
    time_s: float
    steps: list = field(default_factory=list)
    history: list = field(default_factory=list)
    fields: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    eps: float | None = None       # deflection reached (tip depth / R)
    half: bool = False             # solved on the mirror-symmetric half sheet

    def summary(self) -> dict:
        """The JSON object printed by ``python -m lattice --json``."""
        num = json_number
        return {
            "converged": bool(self.converged),
            "message": self.message,
            "method": self.method,
            "criterion": self.criterion,
            "iterations": int(self.iterations),
            "n_fev": int(self.n_fev),
            "n_hev": int(self.n_hev),
            "n_factor": int(self.n_factor),
            "time_s": float(self.time_s),
            "energy": {k: float(v) for k, v in self.energy.items()},
            "tip_force": float(self.tip_force),
            "rim_force": self.rim_force_total,
            "force_balance_rel": num(float(self.balance)),
            "max_force": float(self.max_force),
            "energy_gap": num(float(self.energy_gap)),
            "hessian_pd": bool(self.hessian_pd),
            "min_eig": num(float(self.min_eig)),
            "n_nodes": int(self.n_nodes),
            "half": bool(self.half),
            "lobes": int(self.lobes),
            "buckle_azimuth": num(float(self.buckle_azimuth)),
            "lifted_width": num(float(self.lifted_width)),
            "pierced": bool(self.pierced),
            "max_curvature_a": num(float(self.max_curvature_a)),
            "curvature_warn_radius": num(float(self.curvature_warn_radius)),
            "eps": num(self.eps),
            "continuation_steps": len(self.steps),
            "warnings": list(self.warnings),
            "scene": self.scene.to_dict(),
        }

    # -- files ------------------------------------------------------------------------
    def save(self, out_dir, stem: str = "lattice") -> dict:
        """Write ``stem.npz`` (arrays), ``stem.json`` (scene, metadata, steps) and
        ``stem.vtu`` (ParaView) into ``out_dir`` (:mod:`lattice.files`)."""
        arrays = {"positions": self.positions, "reference": self.reference,
                  "triangles": self.triangles, "rim_force": self.rim_force}
        arrays.update({f"cell_{k}": v for k, v in self.fields.items()})
        meta = self.summary()
        meta["steps"] = self.steps
        meta["history"] = self.history[-200:]
        return write_result_files(out_dir, stem, arrays, meta, self.to_vtk())


@dataclass(frozen=True)
class SavedState:
    """An equilibrium read back from files: enough to continue a load path from it."""

    scene: Scene
    positions: np.ndarray
    eps: float | None
    tip_force: float
    lobes: int


def load_state(out_dir, stem: str = "lattice", force: bool = False) -> SavedState:
    """The state written by :meth:`LatticeResult.save`, to pass as ``solve(start=...)``;
    a damaged save, or (unless ``force``) one not converged or pierced, is a
    :class:`lattice.files.SaveError`."""
    d = load_result(out_dir, stem)
    check_restart(d, out_dir, force)
    m = d["meta"]
    return SavedState(d["scene"], d["arrays"]["positions"], m.get("eps"), m["tip_force"], m["lobes"])


def load_result(out_dir, stem: str = "lattice") -> dict:
    """Read back what :meth:`LatticeResult.save` wrote: ``{"meta", "arrays", "scene"}``."""
    return read_result_files(out_dir, stem)
