"""The command-line convention shared by every entry point of the toolkit.

Scene options
    :func:`add_scene_arguments` / :func:`scene_from_args`: ``--scene FILE.toml``, a
    preset, and every scene field as an option, so ``python -m lattice``,
    ``python -m dcone_fem`` and the comparisons accept the same flags.
Output options
    :func:`add_output_arguments`: ``--json`` (one JSON object on stdout), ``-q/--quiet``
    (errors only, no progress bars), ``-v/--verbose`` (counted: ``-v`` INFO, ``-vv``
    DEBUG); :func:`setup_logging` applies them.
Exit status
    :data:`EXIT_CERTIFIED` 0 (ran, and the result is converged/certified),
    :data:`EXIT_NOT_CERTIFIED` 1 (ran, but not converged/certified),
    :data:`EXIT_BAD_INPUT` 2 (bad input: argparse's own usage errors are 2 as well).
    :func:`run_main` turns the project's bad-input exceptions (its own classes, not
    every ``ValueError``) into ``error: <message>`` on stderr and exit 2, never a
    traceback; any other exception is a bug and keeps its traceback.
Progress bars
    :func:`progress_bar` and :class:`ContinuationBar` (tqdm, on stderr, off with ``-q``,
    log lines routed around them).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import dataclasses
import logging
import os
import sys
import time

from .logs import LOG_FORMAT, RunFormatter, RunTagFilter
from .scene import PRESETS, OptionError, Scene, SceneError

__all__ = ["add_scene_arguments", "scene_from_args", "add_output_arguments", "setup_logging",
           "log_level", "run_main", "command", "bad_input_errors", "PROJECT_ERRORS", "progress_bar",
           "ContinuationBar", "EXIT_CERTIFIED", "EXIT_NOT_CERTIFIED", "EXIT_BAD_INPUT", "EXIT_STATUS_HELP", "NOISY_LOGGERS"]

log = logging.getLogger(__name__)

EXIT_CERTIFIED = 0        # ran; the result is converged / certified
EXIT_NOT_CERTIFIED = 1    # ran; the result is not converged / not certified
EXIT_BAD_INPUT = 2        # bad input (argparse's usage errors exit 2 as well)

#: the ``--help`` epilog of every entry point (some add what "certified" means for them)
EXIT_STATUS_HELP = ("exit status: 0 converged and certified, 1 ran but not converged/certified, "
                    "2 bad input (an impossible scene, a bad option value, a missing file)")

#: third-party loggers kept at WARNING unless -vv
NOISY_LOGGERS = ("skfem", "distributed")

_HELP = {
    "Rp": "hexagon side (lattice units)", "R": "rim radius", "k": "spring constant",
    "J": "bending coefficient", "eps": "deflection d/R (displacement control)",
    "F": "downward tip force (force control)", "Cp": "rim potential strength",
    "xi": "rim potential width", "buckle_azimuth": "azimuth of the seeded lobe (rad)",
    "a": "lattice spacing",
}


# ------------------------------------------------------------------ scene options
def add_scene_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("scene (defaults: the canonical scene, PHYSICS.md §1)")
    g.add_argument("--scene", metavar="FILE.toml", help="read the scene from a TOML file")
    g.add_argument("--preset", choices=sorted(PRESETS), help="start from a named scene")
    for f in dataclasses.fields(Scene):
        g.add_argument("--" + f.name.replace("_", "-"), dest=f.name, type=float, default=None,
                       help=_HELP.get(f.name, f.name))
    g.add_argument("--h", dest="h", type=float, default=None,
                   help="thickness h = a sqrt(8J/k); sets J")


def scene_from_args(args) -> Scene:
    """The scene: file or preset (else canonical), then any field given as an option."""
    if args.scene:
        base = Scene.load(args.scene)
    elif args.preset:
        base = PRESETS[args.preset]
    else:
        base = Scene()
    changes = {f.name: getattr(args, f.name) for f in dataclasses.fields(Scene)
               if getattr(args, f.name, None) is not None}
    if getattr(args, "h", None) is not None:
        if "J" in changes:
            raise SceneError("give either --J or --h, not both")
        changes["h"] = args.h
    return base.replace(**changes) if changes else base


# ------------------------------------------------------------------ output options
def add_output_arguments(p: argparse.ArgumentParser, json_help: str = "print one JSON object",
                         exit_status: str = EXIT_STATUS_HELP):
    """``--json``, ``-q/--quiet``, ``-v/--verbose`` (counted), and the exit status in the
    ``--help`` epilog; returns the "output" argument group (for e.g. ``--out``)."""
    g = p.add_argument_group("output")
    g.add_argument("--json", action="store_true", help=json_help)
    g.add_argument("-q", "--quiet", action="store_true", help="errors only, no progress bars")
    g.add_argument("-v", "--verbose", action="count", default=0,
                   help="more log lines: -v INFO (every continuation step), -vv DEBUG")
    if exit_status:
        p.epilog = f"{p.epilog}\n\n{exit_status}" if p.epilog else exit_status
    return g


def log_level(args) -> int:
    """WARNING by default, ERROR with -q, INFO with -v, DEBUG with -vv."""
    if getattr(args, "quiet", False):
        return logging.ERROR
    v = int(getattr(args, "verbose", 0) or 0)
    return logging.WARNING if v <= 0 else logging.INFO if v == 1 else logging.DEBUG


class _StderrHandler(logging.StreamHandler):
    """A stream handler on whatever ``sys.stderr`` is when a record is written."""

    def __init__(self):
        super().__init__(sys.stderr)

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value):
        pass


def setup_logging(args) -> int:
    """Configure the root logger for a command line; returns the level.

    One stderr handler with the run-tag filter (:mod:`lattice.logs`) and the format
    ``LEVEL [model scene] logger: message``; the level from :func:`log_level`.  The
    ``skfem`` and ``distributed`` loggers stay at WARNING (or above, with -q) unless
    -vv.  Calling it again replaces the handler it installed before.
    """
    level = log_level(args)
    root = logging.getLogger()
    for h in list(root.handlers):
        if getattr(h, "_dcone_cli", False):
            root.removeHandler(h)
    handler = _StderrHandler()
    handler._dcone_cli = True
    handler.addFilter(RunTagFilter())
    handler.setFormatter(RunFormatter(LOG_FORMAT))
    root.addHandler(handler)
    root.setLevel(level)
    verbose = int(getattr(args, "verbose", 0) or 0)
    noisy = level if verbose >= 2 else max(level, logging.WARNING)
    for name in NOISY_LOGGERS:
        logging.getLogger(name).setLevel(noisy)
    # distributed sets its loggers from dask's config when it is imported (here and in
    # every worker process): give it the same level there
    name = logging.getLevelName(noisy).lower()
    os.environ["DASK_DISTRIBUTED__LOGGING__DISTRIBUTED"] = name
    if "dask.config" in sys.modules:
        sys.modules["dask.config"].set({"distributed.logging.distributed": name})
    return level


# ------------------------------------------------------------------ bad input
def _message(e: BaseException) -> str:
    if isinstance(e, FileNotFoundError) and e.filename:
        return f"no such file or directory: {e.filename}"
    return str(e)


#: the project's bad-input errors of modules a command may not have loaded, as
#: (module, class): a module that is not loaded raised none of them
PROJECT_ERRORS = (("dcone_fem.mesh", "MeshError"), ("comparisons.measures.core_size", "CoreSizeError"),
                  ("comparisons.measures.surface", "SurfaceError"))


def bad_input_errors(extra: tuple = ()) -> tuple:
    """The exception classes :func:`run_main` reports as bad input: the project's own
    (:class:`~lattice.scene.SceneError`, :class:`~lattice.scene.OptionError`,
    :class:`~lattice.files.SaveError`, those of :data:`PROJECT_ERRORS` whose module is
    loaded), ``FileNotFoundError``, and ``extra``."""
    from .files import SaveError
    loaded = tuple(getattr(sys.modules[m], c) for m, c in PROJECT_ERRORS if m in sys.modules
                   and isinstance(getattr(sys.modules[m], c, None), type))
    return (SceneError, OptionError, SaveError, FileNotFoundError) + loaded + tuple(extra)


def add_solve_arguments(group, restart: str) -> None:
    """The solver options every model's CLI shares: ``--allow-large``, ``--force``
    (with the restart option ``restart``) and ``--max-time``."""
    group.add_argument("--allow-large", action="store_true",
                       help="solve even when the memory estimate exceeds what the machine has")
    group.add_argument("--force", action="store_true",
                       help=f"with {restart}: accept a save that is not converged or is pierced")
    group.add_argument("--max-time", type=float, default=float("inf"), help="wall-time cap (s)")


def add_result_outputs(output_group, model: str) -> None:
    """``--out DIR`` (the result's files) and ``--steps DIR`` (every accepted step, a
    ParaView time series) for ``model``'s CLI."""
    output_group.add_argument("--out", metavar="DIR", help=f"write {model}.npz/.json/.vtu into DIR")
    output_group.add_argument("--steps", metavar="DIR", help="write each accepted continuation step as a .vtu "
                              f"and the ParaView time series DIR/{model}_steps.pvd (time = load fraction)")


def report_result(res, args, steps=None) -> dict:
    """A solve's summary as the CLIs print it: its files written into ``--out`` (if
    given), the ``.pvd`` of ``--steps`` (a :class:`lattice.files.StepWriter`) named, and
    the whole printed as JSON with ``--json``.  Returns the summary."""
    s = res.summary()
    if getattr(args, "out", None):
        s["files"] = res.save(args.out)
    if steps is not None and steps.entries:
        s.setdefault("files", {})["pvd"] = steps.pvd
    if args.json:
        print(json.dumps(s, indent=1))
    return s


def run_main(body, args, bad_input: tuple = ()) -> int:
    """``body(args)`` as an exit status; bad input becomes ``error: <message>`` on
    stderr and :data:`EXIT_BAD_INPUT`, without a traceback (``-vv`` logs it).

    Bad input is the project's own error classes only (:func:`bad_input_errors`):
    :class:`lattice.scene.SceneError`, :class:`lattice.scene.OptionError` (option and
    input-file validation), :class:`lattice.files.SaveError`, ``FileNotFoundError`` (a
    given input file), :class:`dcone_fem.mesh.MeshError` and the measurements' errors,
    and the classes in ``bad_input``.  Any other exception, a plain ``ValueError``
    included, is a bug and keeps its traceback.
    """
    try:
        from .linsolve import check_environment
        check_environment()          # DCONE_SPARSE, DCONE_BLAS_THREADS: refused before any work
        return int(body(args))
    except Exception as e:
        # the classes as of now: a module loaded by ``body`` (the FEM's mesh) counts
        if not isinstance(e, bad_input_errors(tuple(bad_input))):
            raise
        log.debug("bad input", exc_info=True)
        print(f"error: {_message(e)}", file=sys.stderr, flush=True)
        return EXIT_BAD_INPUT


def exit_now(status) -> None:
    """``sys.exit(status)`` for a command run as a script (``python -m ...``), without
    the interpreter's teardown of its modules, which measured 0.2 s with scipy loaded and
    0.45 s with numba's compiled kernels as well: a tenth of a canonical lattice solve's
    wall time, spent freeing memory the system frees anyway.  The exit handlers still run
    (logging's flush, temporary folders' removal among them) and the standard streams are
    flushed; then ``os._exit``.  Only for the ``__main__`` block: a caller of ``main()``
    in the same process (the tests) keeps its interpreter.  Under a profiler or a tracer
    (``python -m cProfile -m lattice``, a debugger), which write their output after the
    module returns, it is plain ``sys.exit``."""
    import atexit
    if sys.getprofile() is not None or sys.gettrace() is not None:
        sys.exit(status)
    code = status if isinstance(status, int) else (0 if status is None else 1)
    try:
        atexit._run_exitfuncs()
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:       # a closed pipe: nothing more can be said
                pass
        os._exit(code)


def command(build_parser, body, argv=None, bad_input: tuple = ()) -> int:
    """A command's ``main``: parse ``argv`` with ``build_parser()``, set up logging from
    its ``-q``/``-v`` options, and :func:`run_main` ``body`` on the parsed options, with
    every BLAS loaded on :data:`lattice.linsolve.BLAS_THREADS` threads (one by default,
    measured fastest on the 2-core machine; ``DCONE_BLAS_THREADS=0`` leaves the
    libraries' own counts)."""
    from threadpoolctl import threadpool_limits
    from .linsolve import BLAS_THREADS, cap_cholmod_threads
    args = build_parser().parse_args(argv)
    setup_logging(args)
    if BLAS_THREADS <= 0:
        return run_main(body, args, bad_input)
    cap_cholmod_threads()     # before the limits below, which restore what they found
    with threadpool_limits(limits=BLAS_THREADS, user_api="blas"):
        return run_main(body, args, bad_input)


# ------------------------------------------------------------------ progress bars
def _tty() -> bool:
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


@contextlib.contextmanager
def progress_bar(args=None, total=None, desc=None, unit="it", **kw):
    """A tqdm bar on stderr (disabled by ``-q``), with console log lines written above
    it (``logging_redirect_tqdm``) while it is open."""
    from tqdm import tqdm
    from tqdm.contrib.logging import logging_redirect_tqdm

    quiet = bool(getattr(args, "quiet", False))
    opts = dict(total=total, desc=desc, unit=unit, file=sys.stderr, disable=quiet,
                dynamic_ncols=True, mininterval=0.2 if _tty() else 10.0)
    opts.update(kw)
    with logging_redirect_tqdm(), tqdm(**opts) as bar:
        yield bar


class ContinuationBar:
    """A bar over the load fraction 0 → 1 of one continuation (ε, F and lobes in the
    postfix), fed by a solve's ``progress`` and ``on_iteration`` callbacks::

        with ContinuationBar(args, "lattice") as bar:
            solve(scene, progress=bar.progress, on_iteration=bar.on_iteration)
    """

    FORMAT = "{desc}: {percentage:3.0f}%|{bar}| load {n:.3f}/1 [{elapsed}{postfix}]"

    def __init__(self, args=None, desc: str = "continuation", heartbeat: float | None = None):
        # a heartbeat for long steps: every second on a terminal, every 30 s into a file
        self.args, self.desc = args, desc
        self.heartbeat = heartbeat if heartbeat is not None else (1.0 if _tty() else 30.0)
        self.bar = None
        self._stack = None
        self._last = 0.0

    def __enter__(self):
        self._stack = contextlib.ExitStack()
        self.bar = self._stack.enter_context(
            progress_bar(self.args, total=1.0, desc=self.desc, unit="load", bar_format=self.FORMAT))
        return self

    def __exit__(self, *exc):
        return self._stack.__exit__(*exc)

    def progress(self, rec: dict) -> None:
        """After each continuation step (the solvers' ``progress=``)."""
        eps = "-" if rec.get("eps") is None else f"{rec['eps']:.4f}"
        post = f"eps={eps} F={rec.get('tip_force', float('nan')):.5g} lobes={rec.get('lobes')}"
        if rec.get("converged"):
            self.bar.n = float(rec.get("load_fraction", self.bar.n))
        else:
            post += f" ({rec.get('message', 'not converged')})"
        self.bar.set_postfix_str(post, refresh=False)
        self.bar.refresh()

    def on_iteration(self, rec: dict) -> None:
        """After each minimiser iteration (``on_iteration=``): a heartbeat for long steps."""
        now = time.perf_counter()
        if now - self._last >= self.heartbeat:
            self._last = now
            self.bar.set_postfix_str(f"iteration {rec.get('it')}: max force "
                                     f"{rec.get('max_force', float('nan')):.2e}")
