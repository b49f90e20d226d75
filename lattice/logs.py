"""Log records tagged with the run they belong to: the model and its scene.

A run tag is a :mod:`contextvars` value, set for the body of a solve by
:func:`run_tag` (or the :func:`tagged` decorator on a solve function), so every record
logged inside it, by any module, can say which scene it is about.
:class:`RunTagFilter` copies the tag into the record (``record.run``, e.g.
``"lattice Rp=60 R=38 J=0.0013 eps=0.15"``, empty outside a run; and
``record.run_prefix``, the tag in brackets and a space, or empty) for a format such as
:data:`LOG_FORMAT`.  :func:`lattice.cli.setup_logging` installs both; library code only
logs.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import logging

__all__ = ["run_tag", "tagged", "current_run", "scene_tag", "RunTagFilter", "RunFormatter",
           "LOG_FORMAT"]

#: level, run tag (when there is one), logger name, message
LOG_FORMAT = "%(levelname)s %(run_prefix)s%(name)s: %(message)s"

_RUN: contextvars.ContextVar[str] = contextvars.ContextVar("dcone_run", default="")


def scene_tag(model: str, scene) -> str:
    """``"<model> Rp=.. R=.. J=.. eps=.."`` (``F=..`` under force control)."""
    if scene is None:
        return str(model)
    parts = [str(model)]
    for name in ("Rp", "R", "J"):
        v = getattr(scene, name, None)
        if v is not None:
            parts.append(f"{name}={v:g}")
    eps, F = getattr(scene, "eps", None), getattr(scene, "F", None)
    parts.append(f"eps={eps:g}" if eps is not None else f"F={F:g}" if F is not None else "")
    return " ".join(p for p in parts if p)


def current_run() -> str:
    """The tag of the run being executed here ("" outside a run)."""
    return _RUN.get()


@contextlib.contextmanager
def run_tag(model: str, scene):
    """Tag every record logged inside the block with ``model`` and ``scene``."""
    token = _RUN.set(scene_tag(model, scene))
    try:
        yield _RUN.get()
    finally:
        _RUN.reset(token)


def tagged(model: str):
    """Decorator: run ``fn(scene, ...)`` inside :func:`run_tag` (``model``, its scene)."""
    def deco(fn):
        @functools.wraps(fn)
        def wrapper(*args, **kw):
            scene = args[0] if args else kw.get("scene")
            with run_tag(model, scene):
                return fn(*args, **kw)
        return wrapper
    return deco


class RunTagFilter(logging.Filter):
    """Sets ``record.run`` (the current run tag, "" outside a run) and
    ``record.run_prefix`` (``"[tag] "`` or "")."""

    def filter(self, record: logging.LogRecord) -> bool:
        tag = _RUN.get()
        record.run = tag
        record.run_prefix = f"[{tag}] " if tag else ""
        return True


class RunFormatter(logging.Formatter):
    """A formatter that fills the run fields itself when no :class:`RunTagFilter` ran
    (a handler that copied the formatter but not the filter)."""

    def format(self, record: logging.LogRecord) -> str:
        if not hasattr(record, "run_prefix"):
            RunTagFilter().filter(record)
        return super().format(record)
