"""The FEM solver's result: the equilibrium on the vertex-level P1 surface, its
certificate and its files (same attribute and field names as ``lattice.result``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from lattice.files import SheetResult, json_number, read_result_files, write_result_files
from lattice.scene import Scene

__all__ = ["FemResult", "load_result"]


@dataclass(frozen=True, eq=False)
class FemResult(SheetResult):
    """An equilibrium of the FvK plate d-cone.

    ``positions``/``reference``/``triangles`` are the mesh vertices and triangles (the
    Morley edge dofs and the P2 edge nodes are not part of the surface).  With ``half``
    the solve ran on the mirror half y >= 0 and these arrays, the rim forces, fields,
    energies and tip force are those of the full sheet (half plus mirror image); ``dofs``
    and ``n_dofs`` stay those of the half.  ``converged``
    is True only when Newton's certificate passed at the final load, the tip force
    balances the vertical rim force to ``balance_rtol`` and the sheet has not been
    pushed through the rim.
    """

    MODEL = "fem"     # the name the files and the comparisons know it by

    scene: Scene
    converged: bool
    message: str
    positions: np.ndarray          # (N, 3) deformed vertices (X + u, w)
    reference: np.ndarray          # (N, 3) flat vertices
    triangles: np.ndarray          # (T, 3)
    tip_force: float               # downward force on the tip (positive)
    rim_force: np.ndarray          # (N, 3) rim force lumped to vertices
    energy: dict                   # stretch, bend, rim, load, total
    lobes: int
    buckle_azimuth: float
    lifted_width: float
    pierced: bool
    iterations: int
    time_s: float
    element: str = "morley"
    mesh_size: float = math.nan
    n_dofs: int = 0
    criterion: str = ""
    max_force: float = math.nan
    energy_gap: float = math.nan
    min_eig: float = math.nan
    hessian_pd: bool = False
    balance: float = math.nan
    max_slope: float = math.nan
    eps: float | None = None
    material: dict = field(default_factory=dict)
    mesh: dict = field(default_factory=dict)
    steps: list = field(default_factory=list)
    fields: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)
    dofs: np.ndarray | None = None  # the FEM dof vector of the solved domain (for restarts)
    half: bool = False              # solved on the mirror half; the arrays are the full sheet
    tip_size: float | None = None   # element size at the tip (None: the family's s/4)
    rim_size: float | None = None   # element size on the rim band (None: the family's s)

    def summary(self) -> dict:
        """The JSON object printed by ``python -m dcone_fem --json``."""
        num = json_number
        return {
            "converged": bool(self.converged),
            "message": self.message,
            "method": "newton",
            "element": self.element,
            "half": bool(self.half),
            "criterion": self.criterion,
            "iterations": int(self.iterations),
            "time_s": float(self.time_s),
            "energy": {k: float(v) for k, v in self.energy.items()},
            "tip_force": float(self.tip_force),
            "rim_force": self.rim_force_total,
            "force_balance_rel": num(float(self.balance)),
            "max_force": num(float(self.max_force)),
            "energy_gap": num(float(self.energy_gap)),
            "hessian_pd": bool(self.hessian_pd),
            "min_eig": num(float(self.min_eig)),
            "n_nodes": int(self.n_nodes),
            "n_dofs": int(self.n_dofs),
            "mesh_size": num(float(self.mesh_size)),
            "tip_size": None if self.tip_size is None else float(self.tip_size),
            "rim_size": None if self.rim_size is None else float(self.rim_size),
            "mesh": self.mesh,
            "lobes": int(self.lobes),
            "buckle_azimuth": num(float(self.buckle_azimuth)),
            "lifted_width": num(float(self.lifted_width)),
            "lifted_width_deg": num(math.degrees(self.lifted_width)) if math.isfinite(self.lifted_width) else None,
            "pierced": bool(self.pierced),
            "max_slope": num(float(self.max_slope)),
            "eps": num(self.eps),
            "continuation_steps": len(self.steps),
            "material": self.material,
            "warnings": list(self.warnings),
            "scene": self.scene.to_dict(),
        }

    def save(self, out_dir, stem: str = "fem") -> dict:
        """Write ``stem.npz``, ``stem.json`` and ``stem.vtu`` into ``out_dir`` atomically
        (:mod:`lattice.files`, the same writer as the lattice's)."""
        arrays = {"positions": self.positions, "reference": self.reference,
                  "triangles": self.triangles, "rim_force": self.rim_force}
        if self.dofs is not None:
            arrays["dofs"] = self.dofs
        arrays.update({f"cell_{k}": v for k, v in self.fields.items()})
        meta = self.summary()
        meta["steps"] = self.steps
        return write_result_files(out_dir, stem, arrays, meta, self.to_vtk())


def load_result(out_dir, stem: str = "fem") -> dict:
    """Read back what :meth:`FemResult.save` wrote: ``{"meta", "arrays", "scene"}``."""
    return read_result_files(out_dir, stem)
