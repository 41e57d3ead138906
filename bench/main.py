"""The ``groundmap`` command: one parser, sub-commands contributed by each package."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from groundmap.datasets.errors import UserError
from groundmap.methods.core.threads import allow_worker_processes

# Each module has ``register(subparsers)`` adding its sub-commands with
# ``set_defaults(func=...)``; ``func(args)`` returns the exit status.
CLI_MODULES = ["groundmap.datasets.cli", "groundmap.datasets.importers.cli", "groundmap.bench.map_cli", "groundmap.bench.cli", "groundmap.bench.realtime_cli"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="groundmap",
        description="Robot self-positioning from floor texture: record surveys, build ground maps, "
                    "locate images, benchmark methods.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in CLI_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
    allow_worker_processes()   # a map build spreads its calibration over the cores
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"groundmap: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("groundmap: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
