"""The ``magran`` command line.

Each sub-command lives in its own module under :mod:`pipelines.commands` and exposes

* ``NAME`` (str) and ``HELP`` (one line),
* ``add_arguments(parser)`` to declare its options,
* ``run(args) -> int`` returning the exit status.

Modules are discovered automatically, so adding a command never touches this file.

Error policy (shared by every command): bad input (``ValueError``, ``KeyError`` from scene
validation, missing files) and numerical failure (``ArithmeticError`` subclasses raised by the
solvers: non-convergence, instability, NaN) print exactly one line on stderr and exit with
status 2 -- never a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

from . import __version__
from . import commands as _commands_pkg

EXIT_USAGE = 2


def _discover():
    mods = []
    for info in sorted(pkgutil.iter_modules(_commands_pkg.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        mod = importlib.import_module(f"{_commands_pkg.__name__}.{info.name}")
        if hasattr(mod, "NAME") and hasattr(mod, "run"):
            mods.append(mod)
    return mods


class _Parser(argparse.ArgumentParser):
    """argparse parser whose usage errors are one line and exit status 2."""

    def error(self, message):  # noqa: D401 - argparse API
        sys.stderr.write(f"magran: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="magran", description="Magneto-granular phononic structures: magnet geometry to spectra.")
    parser.add_argument("--version", action="version", version=f"magran {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for mod in _discover():
        p = sub.add_parser(mod.NAME, help=getattr(mod, "HELP", ""), description=getattr(mod, "HELP", ""))
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help(sys.stderr)
        return EXIT_USAGE
    try:
        return int(args._run(args) or 0)
    except BrokenPipeError:  # output piped into e.g. `head`: not an error of ours
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return 0
    except KeyboardInterrupt:
        sys.stderr.write("magran: interrupted\n")
        return 130
    except (ValueError, KeyError, ArithmeticError, FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        msg = str(exc.args[0]) if isinstance(exc, KeyError) and exc.args else str(exc)
        msg = " ".join(msg.split())  # one line, whatever the message held
        sys.stderr.write(f"magran {args.command}: error: {msg}\n")
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
