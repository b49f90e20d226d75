"""The d-cone scene: geometry, material, load and contact, shared by both solvers.

A scene is an immutable, validated value (PHYSICS.md §1).  Lengths are in lattice units
(spacing ``a``), energies in units of the spring constant times ``a**2``.

Frame: z points up, the rim is the circle x² + y² = R² in the plane z = 0, the
tip (sheet centre) is pushed down to z = −d with d = ε R.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Scene", "SceneError", "PRESETS", "canonical"]


class SceneError(ValueError):
    """A scene whose parameters make no physical sense."""


class OptionError(ValueError):
    """A solver or command-line option outside its range, or an input file (a sweep
    plan) that cannot be used: its name and value in the message.  A ValueError, so
    library callers that catch those are unaffected; the command lines report it as
    bad input (:func:`lattice.cli.run_main`), unlike a plain ValueError."""


def check_option(name: str, value, low: float = 0.0, inclusive: bool = False, allow_inf: bool = False) -> float:
    """``value`` as a float if it is a number above ``low`` (or equal, with
    ``inclusive``), finite unless ``allow_inf``; else :class:`OptionError` naming it."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise OptionError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
        raise OptionError(f"{name} must be a finite number, got {value!r}")
    if v < low or (v == low and not inclusive):
        raise OptionError(f"{name} must be {'>=' if inclusive else '>'} {low:g}, got {value!r}")
    return v


@dataclass(frozen=True)
class Scene:
    """One d-cone scene.

    Parameters
    ----------
    Rp : float
        Side of the hexagonal sheet (one vertex on +x), in units of ``a``.
    R : float
        Container (rim) radius.  Must leave sheet outside the rim: R < Rp·√3/2 − a.
    k : float
        Spring constant of the lattice bonds.
    J : float
        Dihedral bending coefficient; thickness h = a·sqrt(8J/k).
    eps : float or None
        Deflection ε = d/R (displacement control).  Exactly one of ``eps`` and ``F``.
    F : float or None
        Downward tip force (force control).
    Cp, xi : float
        Strength and width of the rim potential Cp·H(z)/(((ρ−R)² + z²)⁴ + ξ⁸).
    buckle_azimuth : float
        Azimuth (rad) where the lifted region is seeded.  Default +x.
    a : float
        Lattice spacing (rest length of a bond).
    """

    Rp: float = 60.0
    R: float = 38.0
    k: float = 1.0
    J: float = 0.0013
    eps: float | None = 0.15
    F: float | None = None
    Cp: float = 1.0e-5
    xi: float = 0.5
    buckle_azimuth: float = 0.0
    a: float = 1.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise SceneError(f"{f.name} must be a number, got {v!r}")
            if not math.isfinite(v):
                raise SceneError(f"{f.name} must be finite, got {v!r}")
        for name in ("Rp", "R", "k", "J", "Cp", "xi", "a"):
            if getattr(self, name) <= 0:
                raise SceneError(f"{name} must be positive, got {getattr(self, name)!r}")
        if (self.eps is None) == (self.F is None):
            raise SceneError(
                f"give exactly one load: eps (displacement control) or F (force control); "
                f"got eps={self.eps!r}, F={self.F!r}")
        if self.eps is not None and not 0.0 < self.eps < 0.5:
            raise SceneError(f"eps must lie in (0, 0.5): a d-cone needs the tip pushed down, got {self.eps!r}")
        if self.F is not None and self.F <= 0:
            raise SceneError(f"F is a downward force and must be > 0, got {self.F!r}")
        n = self.Rp / self.a
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            lo, hi = math.floor(n) * self.a, math.ceil(n) * self.a
            raise SceneError(f"Rp must be a whole number of lattice spacings (the lattice's hexagon has "
                             f"side n·a, and the FEM meshes the same hexagon); got Rp={self.Rp!r} with "
                             f"a={self.a!r}: use Rp={lo:g} or Rp={hi:g}")
        inradius = self.Rp * math.sqrt(3.0) / 2.0
        if self.R >= inradius - self.a:
            raise SceneError(
                f"rim radius R={self.R!r} must be smaller than the sheet: the hexagon of side "
                f"Rp={self.Rp!r} has inradius {inradius:.4g}, so R must be < {inradius - self.a:.4g}")
        if self.Rp / self.a < 3:
            raise SceneError(f"sheet too small: Rp/a = {self.Rp / self.a:.3g} < 3")

    # -- derived quantities -------------------------------------------------------
    @property
    def h(self) -> float:
        """Thickness h = a·sqrt(8J/k) (Seung–Nelson mapping)."""
        return self.a * math.sqrt(8.0 * self.J / self.k)

    @property
    def d(self) -> float | None:
        """Tip depth below the rim plane, d = ε R (displacement control only)."""
        return None if self.eps is None else self.eps * self.R

    @property
    def control(self) -> str:
        return "displacement" if self.eps is not None else "force"

    @property
    def kappa_lit(self) -> float:
        """Literature bending modulus κ = √3 J / 2."""
        return math.sqrt(3.0) * self.J / 2.0

    @classmethod
    def from_h(cls, h: float, **kw) -> "Scene":
        """A scene given the thickness h instead of J (J = k h² / (8 a²))."""
        if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0):
            raise SceneError(f"thickness h must be a positive finite number, got {h!r}")
        k = kw.get("k", 1.0)
        a = kw.get("a", 1.0)
        return cls(J=k * h * h / (8.0 * a * a), **kw)

    def replace(self, **changes) -> "Scene":
        """A copy with some fields changed; ``h=`` is accepted and sets J."""
        if "h" in changes:
            h = changes.pop("h")
            k = changes.get("k", self.k)
            a = changes.get("a", self.a)
            if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0):
                raise SceneError(f"thickness h must be a positive finite number, got {h!r}")
            changes["J"] = k * h * h / (8.0 * a * a)
        if "eps" in changes and changes["eps"] is not None:
            changes.setdefault("F", None)
        if "F" in changes and changes["F"] is not None:
            changes.setdefault("eps", None)
        return dataclasses.replace(self, **changes)

    # -- I/O ------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if getattr(self, f.name) is not None}

    @classmethod
    def from_dict(cls, d: dict) -> "Scene":
        d = dict(d)
        known = {f.name for f in dataclasses.fields(cls)} | {"h"}
        unknown = set(d) - known
        if unknown:
            raise SceneError(f"unknown scene fields {sorted(unknown)}; known: {sorted(known)}")
        if "h" in d:
            if "J" in d:
                raise SceneError("give either J or h, not both")
            h = d.pop("h")
            return cls.from_h(h, **d)
        if "F" in d and "eps" not in d:
            d["eps"] = None
        return cls(**d)

    def to_toml(self) -> str:
        lines = ["# d-cone scene (lattice units)"]
        for key, v in self.to_dict().items():
            lines.append(f"{key} = {float(v)!r}")
        return "\n".join(lines) + "\n"

    def save(self, path) -> None:
        Path(path).write_text(self.to_toml())

    @classmethod
    def load(cls, path) -> "Scene":
        path = Path(path)
        try:
            data = tomllib.loads(path.read_text())
        except FileNotFoundError:
            raise SceneError(f"scene file {path} does not exist") from None
        except IsADirectoryError:
            raise SceneError(f"scene file {path} is a directory, not a TOML file") from None
        except UnicodeDecodeError:
            raise SceneError(f"scene file {path} is not text (binary?), not a TOML file") from None
        except tomllib.TOMLDecodeError as e:
            raise SceneError(f"scene file {path} is not valid TOML: {e}") from None
        except OSError as e:
            raise SceneError(f"scene file {path} cannot be read: {e.strerror or e}") from None
        if "scene" in data:
            if not isinstance(data["scene"], dict):
                raise SceneError(f"scene file {path}: 'scene' must be a [scene] table")
            rest = sorted(k for k in data if k != "scene")
            if rest:
                raise SceneError(f"scene file {path} has both a [scene] table and top-level keys {rest}: "
                                 "put every scene field in one place")
            data = data["scene"]
        return cls.from_dict(data)


def canonical() -> Scene:
    """The canonical scene (PHYSICS.md §1): Rp = 60, R = 38, J = 0.0013, ε = 0.15, k = 1."""
    return Scene()


PRESETS: dict[str, Scene] = {
    "canonical": Scene(),
    # a small sheet for tests and quick looks: same R/Rp ratio, thicker sheet
    "small": Scene(Rp=20.0, R=13.0, J=0.003, eps=0.15),
}
