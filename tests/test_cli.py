"""The command-line convention of every entry point (lattice.cli): the same scene and
output options, the same exit codes, logging tagged with the run, and figures that
never solve."""

import argparse
import importlib
import json
import logging

import pytest

from lattice import cli
from lattice.logs import RunTagFilter, current_run, run_tag
from lattice.scene import PRESETS, Scene

#: entry points that take a scene
SCENE_CLIS = ["lattice.__main__", "dcone_fem.__main__", "comparisons.opening_angle",
              "comparisons.crossmodel", "comparisons.speed_accuracy", "comparisons.stability"]
#: entry points that run a fixed plan
PLAN_CLIS = ["comparisons.sweep", "comparisons.paper.cli", "comparisons.reproduce", "meshes.hexagon"]


@pytest.fixture(autouse=True)
def _restore_logging():
    """setup_logging configures the root logger: give the next test the one it had."""
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    noisy = {n: logging.getLogger(n).level for n in cli.NOISY_LOGGERS}
    yield
    root.handlers[:] = handlers
    root.setLevel(level)
    for n, lv in noisy.items():
        logging.getLogger(n).setLevel(lv)


def _options(parser: argparse.ArgumentParser, group_prefix: str) -> set:
    return {s for g in parser._action_groups if g.title and g.title.startswith(group_prefix)
            for a in g._group_actions for s in a.option_strings}


def _parser(module: str) -> argparse.ArgumentParser:
    return importlib.import_module(module).build_parser()


# ------------------------------------------------------------------ options
def test_every_scene_cli_lists_the_same_scene_options():
    ref = argparse.ArgumentParser()
    cli.add_scene_arguments(ref)
    want = _options(ref, "scene")
    assert {"--scene", "--preset", "--F", "--a", "--h", "--R", "--buckle-azimuth"} <= want
    for module in SCENE_CLIS:
        p = _parser(module)
        assert _options(p, "scene") == want, module
        text = p.format_help()
        for opt in ("--preset", "--F", "--a", "--scene"):
            assert opt in text, (module, opt)


@pytest.mark.parametrize("module", SCENE_CLIS + PLAN_CLIS)
def test_every_cli_has_the_output_options_and_states_its_exit_status(module):
    p = _parser(module)
    assert {"--json", "-q", "--quiet", "-v", "--verbose"} <= _options(p, "output")
    assert "exit status: 0" in (p.epilog or "") and "2 bad input" in p.epilog
    positional = {"comparisons.sweep": ["plan.json", "--store", "s"], "meshes.hexagon": ["20", "13", "x.msh"]}
    ns = p.parse_args(positional.get(module, []) + ["-vv"])
    assert ns.verbose == 2 and not ns.quiet and not ns.json


def test_no_compatibility_module_is_left():
    assert importlib.util.find_spec("lattice.cli_args") is None


# ------------------------------------------------------------------ exit codes
def test_exit_code_constants():
    assert (cli.EXIT_CERTIFIED, cli.EXIT_NOT_CERTIFIED, cli.EXIT_BAD_INPUT) == (0, 1, 2)


@pytest.mark.parametrize("module", SCENE_CLIS)
def test_a_bad_scene_value_is_exit_2_with_one_error_line(module, capsys):
    assert importlib.import_module(module).main(["--R", "-1"]) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "R must be positive" in lines[0] and "-1" in lines[0], err
    assert "Traceback" not in err


@pytest.mark.parametrize("module", ["lattice.__main__", "dcone_fem.__main__", "comparisons.opening_angle"])
def test_a_missing_scene_file_is_exit_2(module, tmp_path, capsys):
    missing = tmp_path / "nowhere.toml"
    assert importlib.import_module(module).main(["--scene", str(missing)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and str(missing) in err and "Traceback" not in err


def test_option_validation_is_exit_2(capsys, tmp_path):
    from comparisons import opening_angle, stability, sweep
    assert opening_angle.main(["--models", "abaqus"]) == 2
    assert "abaqus" in capsys.readouterr().err
    assert opening_angle.main(["--plot-eps-series"]) == 2
    assert "--plot DIR" in capsys.readouterr().err
    assert stability.main(["--regimes", "nonsense"]) == 2
    assert "nonsense" in capsys.readouterr().err
    assert sweep.main([str(tmp_path / "none.json"), "--store", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: no such file") and "Traceback" not in err


def test_argparse_usage_errors_are_exit_2_too():
    from lattice.__main__ import main
    with pytest.raises(SystemExit) as e:
        main(["--R", "not-a-number"])
    assert e.value.code == cli.EXIT_BAD_INPUT


def test_lattice_exit_0_when_certified_and_1_when_not(capsys):
    from lattice.__main__ import main
    assert main(["--preset", "small", "--max-time", "0.01", "--json", "-q"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["converged"] is False
    assert main(["--preset", "small", "--json"]) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["converged"] is True
    assert "load" in cap.err            # the continuation's progress bar, on stderr


def test_fem_exit_1_when_not_converged(capsys):
    from dcone_fem.__main__ import main
    rc = main(["--Rp", "12", "--R", "8", "--J", "0.003", "--eps", "0.03", "--mesh-size", "1.0",
               "--start", "flat", "--max-time", "0.01", "--json", "-q"])
    cap = capsys.readouterr()
    assert rc == 1 and json.loads(cap.out)["converged"] is False
    assert cap.err == ""                # -q: no bar, no warnings


# ------------------------------------------------------------------ logging
def test_setup_logging_levels():
    ns = argparse.Namespace
    assert cli.setup_logging(ns(quiet=False, verbose=0)) == logging.WARNING
    assert logging.getLogger().level == logging.WARNING
    assert logging.getLogger("skfem").level == logging.WARNING
    assert cli.setup_logging(ns(quiet=True, verbose=0)) == logging.ERROR
    assert cli.setup_logging(ns(quiet=False, verbose=1)) == logging.INFO
    assert logging.getLogger("distributed").level == logging.WARNING   # kept at WARNING
    assert cli.setup_logging(ns(quiet=False, verbose=2)) == logging.DEBUG
    assert logging.getLogger("skfem").level == logging.DEBUG
    # one handler however often it is called
    ours = [h for h in logging.getLogger().handlers if getattr(h, "_dcone_cli", False)]
    assert len(ours) == 1


def test_run_tag_names_model_and_scene(capsys):
    records = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append(record)

    lg = logging.getLogger("tests.cli.tag")
    h = Keep()
    h.addFilter(RunTagFilter())
    lg.addHandler(h)
    lg.setLevel(logging.INFO)
    try:
        lg.info("outside")
        with run_tag("lattice", Scene()):
            assert current_run() == "lattice Rp=60 R=38 J=0.0013 eps=0.15"
            lg.info("inside")
        with run_tag("fem", PRESETS["small"].replace(F=0.01)):
            lg.info("force control")
    finally:
        lg.removeHandler(h)
    assert [r.run for r in records] == ["", "lattice Rp=60 R=38 J=0.0013 eps=0.15",
                                        "fem Rp=20 R=13 J=0.003 F=0.01"]
    assert current_run() == ""
    # and the command-line format shows level, tag and logger name
    cli.setup_logging(argparse.Namespace(quiet=False, verbose=0))
    with run_tag("lattice", Scene()):
        logging.getLogger("tests.cli.fmt").warning("hello")
    assert "WARNING [lattice Rp=60 R=38 J=0.0013 eps=0.15] tests.cli.fmt: hello" in capsys.readouterr().err


def _module(name):
    # ``lattice.solve`` and ``dcone_fem.solve`` are also the packages' solve functions
    return importlib.import_module(name)


def test_both_solvers_run_inside_their_tag():
    lat, fem = _module("lattice.solve"), _module("dcone_fem.solve")
    assert lat.solve.__wrapped__ and fem.solve.__wrapped__
    seen = []
    scene = Scene(Rp=12, R=8, J=0.004, eps=0.12)
    lat.solve(scene, max_time=0.01, progress=lambda rec: seen.append(current_run()))
    assert seen and seen[0] == "lattice Rp=12 R=8 J=0.004 eps=0.12"
    assert current_run() == ""


# ------------------------------------------------------------------ --plot
@pytest.fixture(scope="module")
def small_lattice():
    from comparisons.opening_angle import solve_model
    return solve_model(PRESETS["small"], "lattice")


def _no_solving(monkeypatch):
    import dcone_fem
    import lattice
    from comparisons import opening_angle

    def refuse(*a, **k):
        raise AssertionError("a figure function tried to solve")
    monkeypatch.setattr(opening_angle, "solve_model", refuse)
    for mod in (_module("lattice.solve"), _module("dcone_fem.solve"), lattice, dcone_fem):
        monkeypatch.setattr(mod, "solve", refuse)


def test_make_all_draws_without_solving(small_lattice, monkeypatch, tmp_path):
    from comparisons.plots.dcone import make_all
    _, surf = small_lattice
    _no_solving(monkeypatch)
    names = {p.rsplit("/", 1)[-1] for p in make_all(surf, tmp_path, "lattice", eps_surfaces={0.15: surf})}
    assert {"profile_lattice.png", "rim_force_lattice.png", "stress_lattice.png",
            "eps_extrapolation_lattice.png"} <= names


def test_plot_solves_only_what_is_asked_and_says_so(small_lattice, monkeypatch, tmp_path, capsys):
    from comparisons import opening_angle as job
    res, surf = small_lattice
    calls = []

    def fake(scene, model="lattice", **kw):
        calls.append((model, scene.eps))
        return res, surf
    monkeypatch.setattr(job, "solve_model", fake)
    argv = ["--preset", "small", "--models", "lattice", "--json", "--plot", str(tmp_path)]
    assert job.main(argv) == 0
    assert calls == [("lattice", 0.15)]
    assert "WARNING" not in capsys.readouterr().err
    assert (tmp_path / "profile_lattice.png").exists()
    assert not (tmp_path / "eps_extrapolation_lattice.png").exists()     # not asked: not drawn
    calls.clear()
    assert job.main(argv + ["--plot-eps-series"]) == 0
    assert calls[0] == ("lattice", 0.15) and sorted(calls[1:]) == [("lattice", 0.1), ("lattice", 0.2)]
    err = capsys.readouterr().err
    assert "WARNING" in err and "2 more scene(s): lattice at ε = 0.1, 0.2" in err
    assert (tmp_path / "eps_extrapolation_lattice.png").exists()


def test_every_project_error_class_named_for_the_clis_exists():
    """run_main reports these as bad input; a name that no longer resolves (a module
    moved) would let that error reach the user as a traceback."""
    import importlib

    from lattice.cli import PROJECT_ERRORS
    for module, name in PROJECT_ERRORS:
        cls = getattr(importlib.import_module(module), name)
        assert issubclass(cls, Exception), (module, name)


def test_a_command_run_as_a_script_exits_without_teardown_but_loses_nothing(tmp_path):
    """lattice.cli.exit_now ends ``python -m lattice`` with os._exit after the exit
    handlers and a flush: the exit status is the command's (0 certified, 2 bad input),
    the JSON on a pipe is whole, the files of --out are complete, and a handler the
    command registered with atexit still ran."""
    import subprocess
    import sys
    import numpy as np
    out = tmp_path / "out"
    marker = tmp_path / "atexit.txt"
    code = ("import atexit, sys\n"
            f"atexit.register(lambda: open({str(marker)!r}, 'w').write('ran'))\n"
            "sys.argv = ['lattice'] + sys.argv[1:]\n"
            "import runpy; runpy.run_module('lattice', run_name='__main__')\n")
    p = subprocess.run([sys.executable, "-c", code, "--preset", "small", "-q", "--json", "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["converged"] is True
    assert marker.read_text() == "ran"
    assert json.loads((out / "lattice.json").read_text())["converged"] is True
    assert np.load(out / "lattice.npz")["positions"].shape[1] == 3
    p = subprocess.run([sys.executable, "-m", "lattice", "--preset", "small", "-q", "--eps", "-1"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and p.stderr.startswith("error:") and "eps" in p.stderr


def test_the_report_command_run_as_a_script_leaves_its_whole_report(tmp_path):
    """``python -m comparisons.paper`` ends through exit_now too: its report, timing and
    JSON summary are whole, and a bad option is exit 2."""
    import subprocess
    import sys
    p = subprocess.run([sys.executable, "-m", "comparisons.paper", "--quick", "--analyse-only", "--json",
                        "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    summary = json.loads(p.stdout)
    assert summary["timing"]["stored_of_planned"].startswith("0/")
    assert (tmp_path / "report.md").read_text().startswith("# d-cone core size")
    assert json.loads((tmp_path / "timing.json").read_text()) == summary["timing"]
    p = subprocess.run([sys.executable, "-m", "comparisons.paper", "--quick", "--workers", "0", "--out",
                        str(tmp_path / "bad")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and "--workers" in p.stderr and "Traceback" not in p.stderr


def test_a_command_under_a_profiler_still_leaves_its_profile(tmp_path):
    """Under ``python -m cProfile`` (which writes after the module returns) exit_now is
    plain sys.exit: the profile is written and the status is the command's."""
    import pstats
    import subprocess
    import sys
    prof = tmp_path / "run.prof"
    p = subprocess.run([sys.executable, "-m", "cProfile", "-o", str(prof), "-m", "lattice", "--preset", "small",
                        "-q"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert pstats.Stats(str(prof)).total_calls > 1000
