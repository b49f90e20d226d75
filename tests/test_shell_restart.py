"""The Koiter shell's mesh-refinement restart (dcone_fem.shell_transfer,
dcone_fem.shell_solve.solve(initial=...), python -m dcone_fem --theory shell --from DIR):
the transfer reproduces what both Argyris spaces hold (quintics; the mirror extension of
even/odd fields and of a half equilibrium), a coarse equilibrium restarted on a finer
mesh certifies in a few Newton steps with the finer mesh's own tip force, and a save
that cannot start the shell is refused with a message."""

import dataclasses
import json
import time

import numpy as np
import pytest

from dcone_fem.mesh import hexagon_mesh, spec_for_scene
from dcone_fem.shell import ShellSpace
from dcone_fem.shell_solve import ShellProblem, mirror_state, solve
from dcone_fem.shell_transfer import evaluate, transfer
from lattice.scene import OptionError, Scene

# the scene and coarsest mesh of tests/test_shell_solve.py (a one-lobe d-cone in two
# steps); the restart goes from mesh 1.0 to 0.7
TINY = Scene(Rp=10.0, R=6.0, J=0.003, eps=0.1)
COARSE, FINE = 1.0, 0.7
ARGV = ["--theory", "shell", "--Rp", "10", "--R", "6", "--J", "0.003", "--eps", "0.1", "-q"]


def _space(h, half):
    return ShellSpace(hexagon_mesh(spec_for_scene(TINY, h), half=half), intorder=1)


def _poly(coef):
    """f(x, y) = Σ c_ij x^i y^j as the (f, f_x, f_y, f_xx, f_xy, f_yy) that
    ShellSpace.interpolate takes."""
    def f(x, y):
        def m(i, j):
            return x ** i * y ** j if i >= 0 and j >= 0 else 0.0 * x
        out = [0.0 * x for _ in range(6)]
        for (i, j), c in coef.items():
            for k, (a, b, fac) in enumerate([(0, 0, 1), (1, 0, i), (0, 1, j), (2, 0, i * (i - 1)),
                                             (1, 1, i * j), (0, 2, j * (j - 1))]):
                out[k] = out[k] + c * fac * m(i - a, j - b)
        return out
    return f


def _random_poly(rng, degree=5, parity=None):
    """A random polynomial of total degree <= ``degree`` on the sheet's scale (terms of
    size ~1 at |x| ~ Rp); ``parity`` +1/−1: only the terms even/odd in y."""
    L = TINY.Rp
    return _poly({(i, j): rng.normal() / L ** (i + j) for i in range(degree + 1) for j in range(degree + 1 - i)
                  if parity is None or (j % 2 == 0) == (parity > 0)})


def _rel(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


# ------------------------------------------------------------------ the transfer
def test_quintics_transfer_exactly_between_two_meshes():
    # Argyris reproduces P5: the destination's dofs of a quintic field taken from the
    # source's are its own interpolant (values, gradients, Hessians at the vertices,
    # normal derivatives at the edge midpoints with the destination's normals), both ways
    a, b = _space(COARSE, False), _space(FINE, False)
    assert a.nv != b.nv
    rng = np.random.default_rng(1)
    fs = [_random_poly(rng) for _ in range(3)]
    Ua, Ub = a.interpolate_map(*fs), b.interpolate_map(*fs)
    assert _rel(transfer(Ua, a, b), Ub) < 1e-10
    assert _rel(transfer(Ub, b, a), Ua) < 1e-10
    # ... and each component stays in its block: a field in w alone moves nothing else
    Uw = np.zeros(a.n)
    Uw[a.off_w:] = Ua[a.off_w:]
    out = transfer(Uw, a, b)
    assert np.all(out[:b.off_w] == 0.0) and _rel(out[b.off_w:], Ub[b.off_w:]) < 1e-10
    # a sextic is not in the spaces: its transfer is not exact (the check can fail)
    f6 = _poly({(6, 0): TINY.Rp ** -6, (3, 3): TINY.Rp ** -6})
    U6 = np.concatenate([a.interpolate(f6)] * 3)
    assert _rel(transfer(U6, a, b), np.concatenate([b.interpolate(f6)] * 3)) > 1e-6


def test_evaluate_locates_border_points_and_reproduces_the_field():
    a = _space(COARSE, True)
    f = _random_poly(np.random.default_rng(2))
    U = np.concatenate([a.interpolate(f)] * 3)
    # points on the outer border, on the mirror line and inside
    th = np.linspace(0.0, np.pi, 7)
    r = TINY.Rp * np.cos(np.pi / 6) / np.cos((th % (np.pi / 3)) - np.pi / 6)      # the hexagon's border
    x = np.hstack([np.vstack([r * np.cos(th), r * np.sin(th)]), [[1.5, -4.0, 0.3], [0.0, 0.0, 2.2]]])
    D = evaluate(U, a, x, locate=x * (1.0 - 1e-9))
    want = np.array(f(x[0], x[1]))
    for c in range(3):
        assert _rel(D[:, c], want) < 1e-10


def test_mirror_transfer_of_even_and_odd_fields_is_exact():
    # half sheet → whole sheet: u₁, w even in y and u₂ odd are their own mirror
    # extensions, so the whole mesh gets their interpolants; a field of the wrong parity
    # is not (the signs of the y-derivatives are checked, not just the values)
    half, whole = _space(COARSE, True), _space(FINE, False)
    rng = np.random.default_rng(3)
    fs = [_random_poly(rng, parity=+1), _random_poly(rng, parity=-1), _random_poly(rng, parity=+1)]
    out = transfer(half.interpolate_map(*fs), half, whole, mirror=True)
    assert _rel(out, whole.interpolate_map(*fs)) < 1e-10
    wrong = [fs[1], fs[0], fs[2]]                         # u₁ odd, u₂ even
    assert _rel(transfer(half.interpolate_map(*wrong), half, whole, mirror=True),
                whole.interpolate_map(*wrong)) > 0.1
    with pytest.raises(ValueError, match="half-sheet source"):
        transfer(whole.interpolate_map(*fs), whole, half, mirror=True)


# ------------------------------------------------------------------ restarts
@pytest.fixture(scope="module")
def coarse():
    r = solve(TINY, mesh_size=COARSE, half=True)
    assert r.converged, r.message
    return r


@pytest.fixture(scope="module")
def fine_direct():
    r = solve(TINY, mesh_size=FINE, half=True)
    assert r.converged, r.message
    return r


def test_a_half_equilibrium_mirrors_onto_the_whole_sheet(coarse):
    # on the half mesh plus its image the transfer is mirror_state, and the half's
    # certified equilibrium is the whole sheet's, with the same energy
    pb = ShellProblem(TINY, COARSE, half=True)
    full = ShellProblem(TINY, COARSE, mesh=pb.mirror.full_mesh(pb.mesh))
    U = transfer(coarse.state, pb.space, full.space, mirror=True)
    assert _rel(U, mirror_state(coarse.state, pb.space, full.space)) < 1e-12
    e = full.energy(1.0)
    E, g = e.fun_grad(e.reduce(U))
    assert np.abs(g).max() < 1e-8 and E == pytest.approx(coarse.energy["total"], rel=1e-10)


def test_a_coarse_equilibrium_restarts_on_a_finer_mesh(coarse, fine_direct):
    r = solve(TINY, mesh_size=FINE, half=True, initial=coarse)
    d = fine_direct
    assert r.converged and r.message == "certified equilibrium", r.message
    assert r.lobes == 1 and r.half and r.diagnostics["mesh_size"] == FINE
    assert len(r.steps) == 1 and r.steps[0]["eps"] == pytest.approx(TINY.eps)     # no continuation
    # measured 3 Newton iterations against 7 for the direct solve from the developable
    # cone at this scene's ε (16 when that start was at ε = 0.05 and continued)
    assert r.iterations <= d.iterations / 2
    # the finer mesh's own equilibrium (not the coarse one's numbers): the same tip force
    # as its direct solve within the certificate's force balance, measured 1e-13
    assert abs(r.tip_force - d.tip_force) <= 1e-5 * d.tip_force
    assert abs(r.tip_force - d.tip_force) <= 1e-3 * abs(coarse.tip_force - d.tip_force)
    assert r.energy["total"] == pytest.approx(d.energy["total"], rel=1e-8)


def test_the_shell_restarts_from_the_command_line(coarse, fine_direct, tmp_path, capsys):
    from dcone_fem.__main__ import main
    coarse.save(tmp_path / "coarse")
    out = tmp_path / "fine"
    assert main([*ARGV, "--from", str(tmp_path / "coarse"), "--mesh-size", str(FINE), "--json",
                 "--out", str(out)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["converged"] and s["half"] and s["mesh_size"] == FINE and s["iterations"] <= 5
    assert s["tip_force"] == pytest.approx(fine_direct.tip_force, rel=1e-5)
    # the restart's own save holds what the next restart needs
    saved = json.loads((out / "shell.json").read_text())
    assert {"mesh_size", "tip_size", "rim_size", "half"} <= set(saved)


def test_an_uncertified_save_restarts_only_with_force(coarse, tmp_path, capsys):
    from dcone_fem.__main__ import main
    d = tmp_path / "s"
    dataclasses.replace(coarse, converged=False, message="step limit").save(d)
    assert main([*ARGV, "--from", str(d), "--mesh-size", str(COARSE)]) == 2
    err = capsys.readouterr().err
    assert "is not converged" in err and "--force" in err and "Traceback" not in err
    assert main([*ARGV, "--from", str(d), "--mesh-size", str(COARSE), "--force", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["converged"] and s["tip_force"] == pytest.approx(coarse.tip_force, rel=1e-10)


# ------------------------------------------------------------------ bad input
def _edit_json(d, **change):
    p = d / "shell.json"
    m = json.loads(p.read_text())
    for k, v in change.items():
        if v is None:
            m.pop(k)
        else:
            m[k] = v
    p.write_text(json.dumps(m))


@pytest.mark.parametrize("case, argv, words", [
    ("scene", ["--eps", "0.08"], "is of another scene (eps 0.1 there, 0.08 here)"),
    ("fvk", [], "is an FvK plate's (fem.json, --theory fvk), not a Koiter shell's"),
    ("missing", [], "no such directory"),
    ("no dofs", [], "shell.npz holds no dofs to restart from"),
    ("no tip_size", [], "shell.json lacks 'tip_size'"),
    ("other mesh", [], "are not those of the half sheet's mesh at mesh_size 0.9"),
])
def test_a_shell_restart_from_an_unusable_save_is_refused(coarse, tmp_path, capsys, case, argv, words):
    from dcone_fem.__main__ import main
    d = tmp_path / "s"
    if case == "fvk":
        dataclasses.replace(coarse, model="fem", kinematics="fvk").save(d)
    elif case == "no dofs":
        dataclasses.replace(coarse, state=None).save(d)
    elif case != "missing":
        coarse.save(d)
    if case == "no tip_size":
        _edit_json(d, tip_size=None)
    if case == "other mesh":
        _edit_json(d, mesh_size=0.9)                       # the dofs are of mesh 1.0
    t0 = time.perf_counter()
    assert main([*ARGV, "--from", str(d), "--mesh-size", str(FINE), *argv]) == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err, err
    assert time.perf_counter() - t0 < 15                   # refused before solving


def test_the_solver_refuses_an_initial_it_cannot_start_from(coarse):
    with pytest.raises(OptionError, match="initial is an FvK plate result .* restarts only from a shell"):
        solve(TINY, mesh_size=FINE, initial=dataclasses.replace(coarse, model="fem", kinematics="fvk"))
    with pytest.raises(OptionError, match=r"initial is of another scene \(J 0.003 there, 0.004 here\)"):
        solve(TINY.replace(J=0.004), mesh_size=FINE, initial=coarse)
    with pytest.raises(OptionError, match="holds no dofs"):
        solve(TINY, mesh_size=FINE, initial=dataclasses.replace(coarse, state=None))
