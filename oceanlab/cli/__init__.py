"""The ``oceanlab`` command line. Each sub-command lives in its own module with
``register(subparsers)``, which adds a parser whose ``func(args) -> int`` does the work.

Bad input (``ValueError``, missing files) ends with exit code 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import importlib
import shlex
import sys

COMMAND_MODULES = ("data", "train", "evaluate", "report", "mission")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="oceanlab",
        description="Ocean temperature forecasts with confidence bounds, and glider missions.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"oceanlab.cli.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"oceanlab.cli.{name}":
                raise
            continue
        module.register(sub)
    return parser


def command_line(args: argparse.Namespace) -> str:
    """The command as given (``oceanlab ...``), whether typed or passed to ``main``: what a
    bundle or a stored result records as the command that made it."""
    return shlex.join(["oceanlab", *args.argv])


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    args.argv = argv  # the command as given, for manifests
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, IsADirectoryError, PermissionError) as err:
        print(f"oceanlab {args.command}: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `oceanlab data info --json | head`
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print(f"oceanlab {args.command}: interrupted", file=sys.stderr)
        return 130
