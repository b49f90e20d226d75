"""The result of measuring one surface: :class:`Measurement`, returned by
:func:`comparisons.opening_angle.measure` (also ``comparisons.measure``).

Typed attributes for code (``m.opening_angle_deg``) and a read-only mapping for JSON
and tables (``m["opening_angle_deg"]``, ``m.to_dict()``).  Every number is a plain float
or None where it could not be measured (JSON has no NaN).  Angles: degrees for opening
angles, radians for azimuths; lengths in a; forces in k a (PHYSICS.md §4).
"""

from __future__ import annotations

from dataclasses import dataclass

from .fits import Record

__all__ = ["Measurement"]

Num = float | None


@dataclass(frozen=True)
class Measurement(Record):
    """Every measurement the opening-angle job reports for one surface."""

    converged: bool
    time_s: Num
    tip_force: Num
    theta0_rad: float                     # centre of the lifted region
    opening_angle_deg: Num                # from the rim-force take-off peaks (the main value)
    opening_angle_sigma_deg: Num
    takeoff_rad: list                     # [left, right] rim-force peaks about θ0
    opening_angle_deg_curvature: Num      # from the collapsed C·r/ε profile
    opening_angle_sigma_deg_curvature: Num
    takeoff_rad_curvature: list
    opening_angle_deg_gap: Num            # from the rim contact gap
    opening_angle_sigma_deg_gap: Num
    takeoff_rad_gap: list
    delta_ratio: Num                      # one take-off peak over the uniform rim force
    delta_ratio_sides: list
    lifted_arcs: int
    rim_force_total_z: Num
    contact_height: Num                   # height above the rim plane where the sheet rides (a)
    eps: Num
    eps_eff: Num                          # (d + contact height)/R
    contact_Cr_eps: Num
    collapse_range: list                  # r-range of the curvature collapse (a)
    stress_fit_range: list                # r-range of the stress power laws (a)
    sigma_rr_exponent: Num
    sigma_rr_exponent_err: Num
    sigma_tt_exponent: Num
    sigma_tt_exponent_err: Num
    sigma_tt_sign: float
    sigma_tt_sector_rad: float
    sigma_tt_exponent_rms_all: Num
    sigma_tt_exponent_rms_all_err: Num
    force_balance_r: list
    force_balance_ratio: list
    cut_force_springs_ratio: list | None  # lattice only: the springs' and hinges' share of the cut force
    cut_force_hinges_ratio: list | None
    max_curvature_a: Num
    own_curvature_rel_diff: dict          # the model's own curvature against the common one
