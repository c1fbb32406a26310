"""The single command-line entry point, ``c2r``.

Each area registers its own sub-commands from ``concept2robot.commands.<area>``: a module with
``register(subparsers)`` that adds parsers whose ``func`` attribute runs the command and returns an
exit code. Areas whose optional dependencies are missing are skipped with a note in ``--help``.
"""
from __future__ import annotations

import argparse
import importlib
import sys

COMMAND_MODULES = ["tasks", "bench", "demos", "classifier", "train", "evaluate", "demo"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="c2r", description="concept2robot: learn manipulation concepts from instructions and demonstration videos")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"concept2robot.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name and exc.name.startswith("concept2robot.commands"):
                continue  # area not built yet
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        return int(args.func(args) or 0)
    except (ValueError, KeyError, FileNotFoundError) as exc:
        print(f"c2r: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
