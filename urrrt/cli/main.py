"""The ``urrrt`` command line.  Thin: it parses arguments and calls public functions.

Each subcommand lives in its own ``urrrt/cli/<name>.py`` module exposing
``register(subparsers)``, which adds its parser and sets ``func(args) -> int``; a
command line that names a subcommand imports that module alone.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import logging
import sys

from urrrt.errors import UrrrtError, printable

#: Net new objects between young collections when run as the program (Python's default
#: 700); see :func:`main`.
YOUNG_GC_THRESHOLD = 1_000_000

#: Subcommand modules under urrrt.cli, in help order.
COMMANDS = ("demo", "plan", "show", "convert", "bench", "generate", "batch", "verify_dh")


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The ``urrrt`` parser with every subcommand, or, when ``argv`` names one of
    :data:`COMMANDS` (its first word that is not an option), with that one alone: its
    parse, help and errors are the same, and the other subcommands' modules (bench
    families, DH tables, ...) are not imported for nothing."""
    parser = argparse.ArgumentParser(
        prog="urrrt", description="Collision-free motion planning for UR arms."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log debug output")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _commands_of(argv):
        try:
            module = importlib.import_module(f"urrrt.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"urrrt.cli.{name}":
                raise
            continue
        module.register(sub)
    return parser


def _commands_of(argv: list[str] | None) -> tuple[str, ...]:
    """The subcommands the parser of ``argv`` needs: the one argv names, else all (the
    top-level options take no value, so the first word that is not one is the command;
    the top-level help before it lists them all)."""
    for arg in argv or ():
        if arg in ("-h", "--help"):
            break
        if not arg.startswith("-"):  # a module's command is its name with dashes
            named = [m for m in COMMANDS if m.replace("_", "-") == arg]
            return tuple(named) or COMMANDS
    return COMMANDS


class _PrintableFormatter(logging.Formatter):
    """Log lines with user text (names, paths) shown escaped, as in error messages."""

    def format(self, record: logging.LogRecord) -> str:
        return printable(super().format(record), newlines=True)


def main(argv: list[str] | None = None) -> int:
    """Run one ``urrrt`` command; its exit code.  ``argv``: the arguments, or None for
    ``sys.argv[1:]`` (the command run as the program).

    Run as the program, the process ends with the command, and nearly every object made
    on the way lives until it does: the modules the command imports (numpy, numba, coal,
    pinocchio, scipy, matplotlib, toppra, meshcat, urrrt: ~1,500 modules) and the
    command's scene, kernels and results.  The cyclic collector's young generation is
    collected every :data:`YOUNG_GC_THRESHOLD` net new objects instead of 700; tracked
    objects freed by reference count do not count, so a collection comes only after that
    many objects have survived or been left in cycles since the last one.  In ``urrrt
    plan`` of the legacy demo none comes: the collector's 0.2-0.3 s of CPU there went to
    traversing the imported modules' objects, again and again, for nothing (peak RSS +9 MB;
    docs/bench-results.md, "urrrt plan CPU VI").  Importing this module imports no
    dependency (``urrrt/__init__`` imports its names on first use), so the setting covers
    those imports too.  Objects freed by reference count are freed as before, and cycles
    are still collected, later.  What is alive at the start and at the end is taken out of
    the collector's view (``gc.freeze``), so that a collection, and the interpreter's exit,
    does not traverse it.  Called with ``argv`` (from Python: tests, other programs), the
    collector is left as it is.
    """
    if argv is not None:
        return _main(argv)
    gc.freeze()
    gc.set_threshold(YOUNG_GC_THRESHOLD, *gc.get_threshold()[1:])
    try:
        return _main(argv)
    finally:
        gc.freeze()


def _main(argv: list[str] | None) -> int:
    parser = build_parser(sys.argv[1:] if argv is None else argv)
    args = parser.parse_args(argv)
    handler = logging.StreamHandler()
    handler.setFormatter(_PrintableFormatter("%(levelname)s %(name)s: %(message)s"))
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.WARNING,
                        handlers=[handler])
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args))
    except UrrrtError as exc:
        print(f"urrrt {args.command}: error: {printable(str(exc))}", file=sys.stderr)
        return 1
    except OSError as exc:  # a file the user named cannot be read or written
        where = f" {exc.filename}" if exc.filename else ""
        print(f"urrrt {args.command}: error:{printable(where)}: "
              f"{printable(str(exc.strerror or exc))}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
