"""`epigraph-vo`: one command line with subcommands.

Each subcommand is a module in :mod:`epigraph_vo.commands` that defines ``NAME``, ``HELP``,
``add_arguments(parser)`` and ``run(args) -> int``; they are discovered here, so adding a command
never touches this file. Heavy imports (torch, cv2, rosbags) stay inside each ``run``.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys

from epigraph_vo import __version__, commands
from epigraph_vo.errors import EpigraphError

EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130


def _command_modules():
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if not info.name.startswith("_"):
            yield importlib.import_module(f"{commands.__name__}.{info.name}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="epigraph-vo", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in _command_modules():
        cmd = sub.add_parser(module.NAME, help=module.HELP, description=module.HELP)
        module.add_arguments(cmd)
        cmd.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    command = "?"
    try:
        args = build_parser().parse_args(argv)
        command = args.command
        logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                            format="%(levelname)s %(name)s: %(message)s")
        return int(args._run(args) or 0)
    except EpigraphError as exc:
        print(f"epigraph-vo {command}: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:  # also while heavy modules are still importing
        print(f"epigraph-vo {command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
