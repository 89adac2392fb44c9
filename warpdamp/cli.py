"""Command line: ``warpdamp run | resume | merge | modes | frf | compare | rig``.

Each subcommand lives beside the code it drives and registers itself through a ``register(subparsers)``
function; this module only dispatches and turns :class:`~warpdamp.errors.WarpdampError` into one line.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ._version import __version__
from .errors import WarpdampError

#: modules that provide ``register(subparsers)``; each adds its subcommands with ``set_defaults(func=...)``
_COMMAND_MODULES = ("warpdamp.run_cli", "warpdamp.beam.cli", "warpdamp.post.cli")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="warpdamp", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"warpdamp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:  # a subcommand module not yet present
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except WarpdampError as exc:
        print(f"warpdamp {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:
        print(f"warpdamp {args.command}: error: {exc.strerror}: {exc.filename}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"warpdamp {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
