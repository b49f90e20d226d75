"""The models a scene can be solved with: one registry, one way to solve.

Every job (the main job, the cross-model check, the speed–accuracy chart, the stability
map, the sweeps and the reports) asks this registry for a model by name, so a new
model is one :func:`register` call in its own module.  A model is a solve function
``solve(scene, **options) -> result`` whose result carries what
:meth:`comparisons.measures.surface.Surface.from_result` reads (``positions``, ``reference``,
``triangles``, ``rim_force``, ``tip_force``, ``converged``, ``scene``, ``fields``), and
what the model can do: continue from a stored equilibrium (``start=``) and solve the
mirror half sheet (``half=``).  The solve function is imported when first used, so
listing the models costs nothing (the FEM's gmsh is not loaded to print a table).
"""

from __future__ import annotations

import importlib
import logging
import math
from dataclasses import dataclass
from typing import Callable

from lattice.scene import OptionError, Scene

from .measures.surface import Surface

log = logging.getLogger(__name__)

__all__ = ["Model", "register", "get", "names", "choices", "resolve", "resolve_all", "choose_fem", "solve_model",
           "AUTO", "DEFAULT_MODELS", "FVK_MAX_EPS"]

#: the choice that names no model but a rule: :func:`choose_fem`
AUTO = "auto"
#: what the main job solves when no ``--models`` is given
DEFAULT_MODELS = ("lattice", AUTO)
#: ``auto`` solves with the FvK plate up to this ε and with the Koiter shell beyond.  The
#: stability map (``python -m comparisons.stability --regimes fvk``: small preset, both on
#: mesh 1.5, same rim and tip, so only the theory differs) measured F_FvK/F_shell − 1 =
#: −0.4 %, +2.2 %, +6.0 %, +11 % at ε = 0.05, 0.10, 0.15, 0.20, crossing 2 % at ε ≈ 0.095;
#: the canonical scene's +5.8 % at ε = 0.15 agrees (the d-cone's slopes are set by ε).
#: Rounded down: FvK where its tip force is within 2 % of the exact shell's.
FVK_MAX_EPS = 0.09


@dataclass(frozen=True)
class Model:
    """One registered model.

    ``solve``: the function, or ``"module:function"`` imported on first use;
    ``label``: how tables and figures name it; ``continue_from``: the keyword of its
    solve function that takes a stored equilibrium of the same sheet to continue from
    (None: it always starts afresh); ``half``: accepts ``half=`` (the mirror half sheet).
    How its stress fields act on the deformed sheet is said by its results
    (:attr:`lattice.result.SolveResult.kinematics`), not here."""

    name: str
    solve: Callable | str
    label: str
    continue_from: str | None = None
    half: bool = False
    #: ``"module:function"`` computing, from ``(positions, reference, triangles, scene)``,
    #: the fields a file written by an older version of the model lacks (None: nothing)
    restore_fields: str | None = None

    def complete_fields(self, fields: dict, positions, reference, triangles, scene) -> dict:
        """``fields`` with what :attr:`restore_fields` computes added where missing (a
        store file from before the model wrote them is migrated on read, not recomputed)."""
        if self.restore_fields is None:
            return fields
        mod, fn = self.restore_fields.split(":")
        extra = getattr(importlib.import_module(mod), fn)(positions, reference, triangles, scene)
        missing = {k: v for k, v in extra.items() if k not in fields}
        if missing:
            log.info("%s: fields %s computed from the stored state (a file from before they were written)",
                     self.name, ", ".join(missing))
        return {**fields, **missing}

    #: settings a job may add beside the solve function's own keywords
    EXTRA_OPTIONS = {"lattice": ("paper_protocol",)}

    def unknown_options(self, options: dict) -> list[str]:
        """The keys of ``options`` the model's solve function does not take (its
        signature, read without solving)."""
        import inspect
        params = inspect.signature(self.solver()).parameters
        if any(p.kind is p.VAR_KEYWORD for p in params.values()):
            return []
        extra = self.EXTRA_OPTIONS.get(self.name, ())
        return sorted(k for k in options if k not in params and k not in extra)

    def solver(self) -> Callable:
        if callable(self.solve):
            return self.solve
        mod, fn = self.solve.split(":")
        return getattr(importlib.import_module(mod), fn)


_REGISTRY: dict[str, Model] = {}


def register(model: Model, replace: bool = False) -> Model:
    """Add ``model`` under ``model.name`` (``replace`` to redefine one)."""
    if not model.name or not model.name.replace("-", "").replace("_", "").isalnum():
        raise ValueError(f"a model name is letters, digits, '-' and '_', got {model.name!r}")
    if model.name in _REGISTRY and not replace:
        raise ValueError(f"model {model.name!r} is already registered")
    _REGISTRY[model.name] = model
    return model


def unregister(name: str) -> None:
    _REGISTRY.pop(name, None)


def names() -> list[str]:
    """The registered models, in registration order."""
    return list(_REGISTRY)


def get(name: str) -> Model:
    """The model called ``name``; an :class:`~lattice.scene.OptionError` (a ValueError)
    naming the choices otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise OptionError(f"unknown model {name!r}; choose from {', '.join(_REGISTRY)}") from None


def choices() -> list[str]:
    """What ``--models`` accepts: every registered model and :data:`AUTO`."""
    return [*names(), AUTO]


def choose_fem(scene: Scene) -> tuple[str, str]:
    """The continuum model ``scene`` needs, and why: ``("fem", reason)`` (the FvK plate)
    where its slopes stay small enough for FvK — ε ≤ :data:`FVK_MAX_EPS`, decided before
    solving: the d-cone's shape, and so its slopes, is set by ε alone —, else
    ``("shell", reason)`` (the geometrically exact Koiter shell, right at every slope,
    several times the plate's cost).  Under force control ε is not known before solving,
    and the rule has nothing else to go by: an OptionError asks for the model by name.
    Either model can be named there: both start force control from the developable
    one-lobe cone (:meth:`dcone_fem.solve.PlatePath.follow`) and land on the one-lobe
    d-cone that displacement control finds at the ε they reach (small preset, F = the tip
    force at ε = 0.15: the shell on mesh 2.0 in 25 Newton iterations, the plate on mesh
    1.4 in 27, both at that ε within 4·10⁻⁹; from the flat sheet they had ended on two
    and three lobes); which of them is right at the slope reached is known only after solving."""
    if scene.eps is None:
        raise OptionError("auto chooses the FEM by ε = d/R, which force control (F) does not fix before "
                          "solving: name it (fem for the FvK plate, within 2 % of the shell for ε ≤ "
                          f"{FVK_MAX_EPS:g}; shell for the Koiter shell, right at every ε; both start "
                          "force control from the developable one-lobe cone)")
    if scene.eps <= FVK_MAX_EPS:
        return "fem", (f"ε = {scene.eps:g} ≤ {FVK_MAX_EPS:g}: the FvK plate's tip force is within 2 % of "
                       "the geometrically exact shell's there, at a fraction of its cost")
    return "shell", (f"ε = {scene.eps:g} > {FVK_MAX_EPS:g}: the FvK plate's slopes are too large (its tip "
                     "force departs from the geometrically exact shell's by more than 2 %)")


def resolve(name: str, scene: Scene) -> tuple[str, str | None]:
    """The registered model a ``--models`` entry means for ``scene``, with the reason
    when a rule chose it: :data:`AUTO` by :func:`choose_fem`, a model's name as it is
    (its reason None); an unknown name is an OptionError naming the choices."""
    if name == AUTO:
        return choose_fem(scene)
    get(name)
    return name, None


def resolve_all(names, scene: Scene) -> list[tuple[str, str | None]]:
    """``--models`` entries as the registered models they mean for ``scene``, each with
    the reason a rule chose it (:func:`resolve`), each model once; an unknown name is an
    OptionError naming every choice."""
    bad = [m for m in names if m not in choices()]
    if bad:
        raise OptionError(f"unknown model(s) {bad} in --models; choose from {', '.join(choices())}")
    out = {}
    for n in names:
        model, why = resolve(n, scene)
        if model not in out or why is not None:
            out[model] = why if why is None else f"{n}: {why}"
    return list(out.items())


def solve_model(scene: Scene, name: str, from_state=None, half: bool | None = None, **options):
    """Solve ``scene`` with the model ``name``; returns (result, Surface).

    ``from_state`` (a stored equilibrium to continue from) and ``half`` are passed only
    to a model that supports them; asking a model for what it cannot do is an
    OptionError (a ValueError), not a silent whole-sheet or from-scratch solve.  Other keywords go to
    the model's solve function as they are."""
    m = get(name)
    if from_state is not None:
        if m.continue_from is None:
            raise OptionError(f"model {name!r} cannot continue from a stored equilibrium; solve it afresh")
        options[m.continue_from] = from_state
    if half is not None:
        if m.half:
            options["half"] = bool(half)
        elif half:
            raise OptionError(f"model {name!r} has no mirror half sheet (half=True); solve the whole sheet")
        if half and abs(math.remainder(scene.buckle_azimuth, math.pi)) > 1e-12:
            # every model's half sheet is y >= 0, its lobe seeded on the mirror line y = 0
            raise OptionError(f"half=True solves the mirror half y >= 0: the buckle must be on the mirror "
                              f"line (buckle azimuth 0 or pi), got {scene.buckle_azimuth:g}")
    res = m.solver()(scene, **options)
    return res, Surface.from_result(res, model=name)


register(Model("lattice", "lattice.solve:solve", "spring lattice", continue_from="start", half=True,
               restore_fields="lattice.stress:stress_fields"))
register(Model("fem", "dcone_fem.solve:solve", "FEM (FvK plate)", half=True))
# the main job's FEM is the rule's choice between the two (AUTO, choose_fem)
register(Model("shell", "dcone_fem.shell_solve:solve", "FEM (Koiter shell)", half=True))
