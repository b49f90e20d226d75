"""Force control of the FEM models from the developable start (dcone_fem.solve.PlatePath.follow):
the displacement-controlled path to ε₀ = eps_start, then the tip force from its reaction F₀
to F.  Under force F = the tip force a displacement-controlled solve reaches at ε, the force-
controlled solve of the same scene on the same mesh must find the same d-cone: certified,
one lobe, the same ε and energy, the rim carrying F.  (From the flat sheet, the path these
replace, the plate and the shell both ended on two lobes on this scene, and on three on the
small preset.)"""

import importlib

import numpy as np
import pytest

from lattice.protocol import toward_full
from lattice.scene import Scene

plate = importlib.import_module("dcone_fem.solve")
shell = importlib.import_module("dcone_fem.shell_solve")

# the smallest scene with a single-lobe d-cone (tests/test_shell_solve.py); mesh 1.0 = R/6
TINY = Scene(Rp=10.0, R=6.0, J=0.003, eps=0.1)
MESH = 1.0
EPS_START = plate.EPS_START          # the plate's default eps_start (0.05): the start's ε₀
#: the same state: ε and elastic energy within this (relative) of the displacement solve's
#: (measured: plate 1.4e-6 and 1.3e-6, shell 2e-14; both below the certificate's force
#: tolerance 1e-8 over the tip stiffness, ~1e-6 of ε)
RTOL = 1e-4


def elastic(r) -> float:
    """Stretching, bending and rim energy (under force control the total also holds the
    load's potential F·w(0))."""
    return r.energy["stretch"] + r.energy["bend"] + r.energy["rim"]


def pair(mod, scene, **kw):
    """A displacement-controlled solve of ``scene`` and the force-controlled one at its tip force."""
    disp = mod.solve(scene, mesh_size=MESH, max_time=120, **kw)
    assert disp.converged and disp.lobes == 1, disp.message
    force = mod.solve(scene.replace(F=disp.tip_force), mesh_size=MESH, max_time=120, **kw)
    return disp, force


@pytest.fixture(scope="module")
def plate_pair():
    return pair(plate, TINY)


def check_same_state(disp, force):
    assert force.scene.control == "force" and force.scene.F == disp.tip_force
    assert force.converged, force.message
    assert force.message == "certified equilibrium" and force.hessian_pd
    assert force.lobes == 1 and not force.pierced
    assert not [w for w in force.warnings if "lobe" in w]
    # the same d-cone: its deflection (free under force control) and energy
    assert force.eps == pytest.approx(disp.eps, rel=RTOL)
    assert elastic(force) == pytest.approx(elastic(disp), rel=RTOL)
    assert force.positions.shape == disp.positions.shape
    assert np.abs(force.positions - disp.positions).max() <= RTOL * TINY.d
    # the load's potential is the tip force times the tip's height
    assert force.energy["load"] == pytest.approx(-force.tip_force * force.eps * TINY.R, rel=1e-12)
    # force balance: the rim carries the applied force
    assert force.tip_force == disp.tip_force
    assert force.rim_force[:, 2].sum() == pytest.approx(force.tip_force, rel=1e-5)
    assert force.balance <= 1e-5


def check_path(force, rising: bool):
    """The path: the displacement-controlled start at ε₀ (its record has ε, and its tip
    force over F as load fraction), then force control to the full load."""
    first, rest = force.steps[0], force.steps[1:]
    assert first["eps"] == pytest.approx(EPS_START, rel=1e-12) and first["lobes"] == 1
    assert first["load_fraction"] == pytest.approx(first["tip_force"] / force.scene.F, rel=1e-12)
    assert rest and all(s["eps"] is None and s["converged"] for s in rest)
    lam = [s["load_fraction"] for s in force.steps]
    assert lam[-1] == 1.0
    assert np.all(np.diff(lam) > 0) if rising else np.all(np.diff(lam) < 0)
    for s in rest:
        assert s["tip_force"] == pytest.approx(s["load_fraction"] * force.scene.F, rel=1e-12)


def test_plate_force_control_reaches_the_displacement_state(plate_pair):
    disp, force = plate_pair
    check_same_state(disp, force)
    check_path(force, rising=True)


def test_plate_force_below_the_start_continues_downward():
    # ε = 0.035 < ε₀: the start's tip force exceeds F, the force falls to it
    disp, force = pair(plate, TINY.replace(eps=0.035))
    check_same_state(disp, force)
    check_path(force, rising=False)
    assert force.steps[0]["load_fraction"] > 1.0


def test_plate_flat_start_under_force_control_is_kept(plate_pair):
    # start="flat": the flat sheet, a cone-shaped push and the seed, no displacement stage
    disp, _ = plate_pair
    r = plate.solve(TINY.replace(F=disp.tip_force), mesh_size=MESH, start="flat", max_time=1.0)
    assert r.steps[0]["eps"] is None and r.steps[0]["load_fraction"] == pytest.approx(0.05)


@pytest.mark.parametrize("problem", [plate.DconeProblem, shell.ShellProblem])
def test_energy_of_another_load(problem):
    # the start's energy: the force-controlled problem's sheet with the tip held at −λε₀R
    F = 0.02
    pb = problem(TINY.replace(F=F), MESH, half=True)
    held = pb.energy(0.5, TINY.replace(eps=EPS_START))
    assert dict(zip(held.fixed_idx, held.fixed_val))[pb.tip_w] == pytest.approx(-0.5 * EPS_START * TINY.R)
    assert held.tip_force_load == 0.0
    loaded = pb.energy(0.5)
    assert pb.tip_w not in loaded.fixed_idx and loaded.tip_force_load == pytest.approx(0.5 * F / 2)
    assert loaded.n_free == held.n_free + 1
    with pytest.raises(ValueError, match="problem's sheet"):
        plate.PlatePath(pb, 0.2, True, scene=TINY.replace(R=5.0))


def test_start_stopped_early_is_not_converged(plate_pair):
    # a start that does not reach ε₀ (here: out of time) ends the path there
    disp, _ = plate_pair
    r = plate.solve(TINY.replace(F=disp.tip_force), mesh_size=MESH, max_time=0.2)
    assert not r.converged and "continuation stopped at load fraction" in r.message
    assert r.steps and r.steps[0]["eps"] == pytest.approx(EPS_START)


def test_toward_full():
    assert toward_full(0.0, 0.05) == 0.05
    assert toward_full(0.5, 0.2) == pytest.approx(0.7)
    assert toward_full(0.9, 0.2) == 1.0
    assert toward_full(1.3, 0.2) == pytest.approx(1.1)
    assert toward_full(1.1, 0.2) == 1.0


@pytest.mark.slow
def test_shell_force_control_reaches_the_displacement_state():
    # measured (2 cores, other jobs running): 7-23 s displacement, 8-28 s force
    # from the plate's ε₀ (the shell's own default, 0.10, is this scene's ε: no force path left)
    disp, force = pair(shell, TINY, eps_start=EPS_START)
    check_same_state(disp, force)
    check_path(force, rising=True)
