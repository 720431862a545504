"""``jaxtiming`` command line: parses arguments and calls the library; nothing else.

One module per command (``fake``, ``design``, ``fit``, ``inject``, ``predict``, ``sweep``,
``residuals``, ``paper``, ``impact``), each with ``add_parser(subparsers)`` and ``run(args)``;
``common`` holds what they share.  Errors reach the user as one line on stderr and exit status 2
(no traceback); set ``JAXTIMING_DEBUG=1`` to see the traceback.
"""

from __future__ import annotations

import os
import sys
import warnings

import jax

from jaxtiming.caches import cache_dir
from jaxtiming.cli import design, fake, fit, impact, inject, paper, predict, residuals, sweep
from jaxtiming.cli.common import Parser
from jaxtiming.cli.paper import QUICK_XLA_FLAG
from jaxtiming.errors import JaxtimingError

__all__ = ["main", "build_parser", "QUICK_XLA_FLAG", "COMMANDS"]

#: the command modules, in the order ``jaxtiming --help`` lists them
COMMANDS = (fake, design, fit, inject, predict, sweep, residuals, paper, impact)


def build_parser() -> Parser:
    ap = Parser(prog="jaxtiming", description="JAX-vectorised, differentiable pulsar-timing simulator")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    return ap


def _enable_compilation_cache() -> None:
    """Keep compiled XLA programs in jaxtiming's cache directory, so that a second run of a
    command skips compilation (``JAXTIMING_NO_XLA_CACHE=1`` turns this off)."""
    if os.environ.get("JAXTIMING_NO_XLA_CACHE"):
        return
    d = cache_dir()
    if d is None:
        return
    path = str(d / "xla")
    os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", path)     # inherited by worker processes
    jax.config.update("jax_compilation_cache_dir", os.environ["JAX_COMPILATION_CACHE_DIR"])
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0.2")
    jax.config.update("jax_persistent_cache_min_compile_time_secs",
                      float(os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"]))


def _process_environment(args) -> dict:
    """Environment variables this command sets for itself and its worker processes (restored by
    :func:`main` when the command ends): for ``paper --quick`` its XLA flag
    (:func:`jaxtiming.cli.paper.process_environment`)."""
    return paper.process_environment(args) if getattr(args, "command", None) == "paper" else {}


def _show_warning(message, category, filename, lineno, file=None, line=None):
    print(f"warning: {message}", file=sys.stderr if file is None else file)


def main(argv=None) -> int:
    """Run one command.  User errors (:class:`~jaxtiming.errors.JaxtimingError`, a file that cannot
    be read or written) print one line and return 2; anything else is a bug and raises with its
    traceback.  Process-wide settings (environment variables for workers, the warning format)
    are scoped to the call and restored afterwards."""
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:                 # --help (0) or a malformed command line (2, one line)
        return int(e.code or 0)
    env = _process_environment(args)
    saved = {k: os.environ.get(k) for k in (*env, "JAX_COMPILATION_CACHE_DIR",
                                            "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS")}
    os.environ.update(env)
    try:
        _enable_compilation_cache()
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            warnings.showwarning = _show_warning
            args.func(args)
    except (JaxtimingError, OSError) as e:
        if os.environ.get("JAXTIMING_DEBUG"):
            raise
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        print(f"jaxtiming {args.command}: error: {msg}", file=sys.stderr)
        return 2
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return 0
