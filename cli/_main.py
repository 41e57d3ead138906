"""The ``groundmap`` command: one parser, the sub-commands added by each command module of this package."""

from __future__ import annotations

import argparse
import contextlib
import errno
import importlib
import os
import re
import sys

import cv2

from .._parallel import allow_worker_processes
from ..datasets._lock import release_claims
from ..errors import UserError, plain_warnings

# Each module has ``register(subparsers)`` adding its sub-commands with
# ``set_defaults(func=...)``; ``func(args)`` returns the exit status.
CLI_MODULES = ["groundmap.cli._record", "groundmap.cli._import", "groundmap.cli._export", "groundmap.cli._map",
               "groundmap.cli._bench", "groundmap.cli._track", "groundmap.cli._speed",
               "groundmap.cli._tracking_table", "groundmap.cli._report"]

EXAMPLE = "example:"
# One example per command, shown at the end of its --help (a command may set its own epilog instead).
EXAMPLES = {
    "record camera": "groundmap record camera 0 --mm-per-px 1.25 --out survey.mcap",
    "record images": "groundmap record images shots/ --poses poses.csv --mm-per-px 1.25 --out survey.mcap",
    "record video": "groundmap record video drive.mp4 --mm-per-px 1.25 --trigger interval --every 1 --out survey.mcap",
    "record synthetic": "groundmap record synthetic --out data/tiny --columns 2 --stops 3 --offmap 5",
    "import hdground": "groundmap import hdground office_carpet/database.txt --mm-per-px 0.2 --out office.mcap",
    "import microgps": "groundmap import microgps fc_hallway_long_packed --out hallway.mcap",
    "import tum": "groundmap import tum Fine_asphalt_seq1 --mm-per-px 0.1 --out asphalt.mcap",
    "info": "groundmap info data/default/survey.mcap --json",
    "export": "groundmap export data/default/survey.mcap --out survey-frames",
    "doctor": "groundmap doctor data/default/survey.mcap",
    "recover": "groundmap recover damaged.mcap --out fixed.mcap",
    "methods": "groundmap methods --json",
    "map build": "groundmap map build --survey data/default/survey.mcap --out floor.gmap",
    "map convert": "groundmap map convert old.gmap floor.gmap",
    "locate": "groundmap locate --map floor.gmap query.png --near 1.02 -0.80 --radius-m 0.05",
    "compare": "groundmap compare results/default results/quick",
    "track": "groundmap track --map floor.gmap drive/tracking.mcap --out track.mcap --tum track.tum --live-view",
    "tracking-table": "groundmap tracking-table --floors parquet,laminate,ring_concrete --out results/tracking",
    "report": "groundmap report results/default results/suite results/tracking --out results/site",
    "speed": "groundmap speed --methods i20_ratio --crops 120x160 --repeat 20 --no-track",
}


NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE)


class _HelpFormatter(argparse.HelpFormatter):
    """Wraps descriptions as usual but prints the example epilog line for line."""

    def _fill_text(self, text, width, indent):
        if text.startswith(EXAMPLE):
            return "\n".join(indent + line for line in text.splitlines())
        return super()._fill_text(text, width, indent)


class OneLineParser(argparse.ArgumentParser):
    """An argument mistake is one line naming the argument, and where to look: ``--help``."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _HelpFormatter)
        super().__init__(*args, **kwargs)
        # ``-inf``, ``-nan`` and ``-1e3`` are values (refused by the option's type, naming them), not options
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str):
        message = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {message}; see {self.prog} --help\n")


def _leaf_parsers(parser: argparse.ArgumentParser, path: str = ""):
    """``(command path, parser)`` of every sub-command that takes no further sub-command."""
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not actions:
        yield path, parser
        return
    for name, child in actions[0].choices.items():
        yield from _leaf_parsers(child, f"{path} {name}".strip())


def leaf_commands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """Every runnable command of ``parser`` by its path (``"map build"``), for the tests."""
    return dict(_leaf_parsers(parser))


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    parser = OneLineParser(
        prog="groundmap",
        description="Robot self-positioning from floor texture: record surveys, build ground maps, "
                    "locate images, benchmark methods.",
        epilog=f"{EXAMPLE}\n  groundmap record synthetic --out data/default && groundmap bench")
    parser.add_argument("--version", action="version", version=f"groundmap {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in CLI_MODULES:
        importlib.import_module(name).register(sub)
    for path, command in leaf_commands(parser).items():
        if command.epilog is None and path in EXAMPLES:
            command.epilog = f"{EXAMPLE}\n  {EXAMPLES[path]}"
        options = {s for action in command._actions for s in action.option_strings}
        if "--quiet" in options and "--progress" not in options:
            command.add_argument("--progress", action="store_true",
                                 help="show progress bars also when stderr is not a terminal (a log file)")
    return parser


def progress_only_on_a_terminal(args: argparse.Namespace, stream=None) -> None:
    """Turn progress bars off (``args.quiet``) when stderr is not a terminal, unless ``--progress``.

    A bar redrawn with carriage returns is noise in a log file or a CI job's
    output; every command that draws one has ``--quiet`` and reads it.
    """
    stream = stream or sys.stderr
    if hasattr(args, "quiet") and not getattr(args, "progress", False):
        isatty = getattr(stream, "isatty", None)
        if not (isatty and isatty()):
            args.quiet = True


class BarStream:
    """``sys.stderr`` as progress bars see it: a terminal exactly when the command's bars are wanted.

    The bars inside a map build (``tqdm(disable=None)``) draw only on a
    terminal; under this stream they follow ``--quiet`` and ``--progress``
    as the command's own bars do. Everything else passes through.
    """

    def __init__(self, stream, bars: bool):
        self._stream, self._bars = stream, bars

    def isatty(self) -> bool:
        return self._bars

    def __getattr__(self, name):
        return getattr(self._stream, name)


def quiet_opencv() -> None:
    """Keep OpenCV's own ``[ WARN ]`` lines (a camera that does not open) off the terminal.

    The failure is reported by groundmap in one line; the environment variable
    covers child processes, the call this one (``cv2`` is already imported).
    """
    os.environ.setdefault("OPENCV_LOG_LEVEL", "ERROR")
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)


def main(argv: list[str] | None = None) -> int:
    quiet_opencv()
    allow_worker_processes()   # a map build spreads its calibration over the cores
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:   # --help, --version, or an argument mistake already printed
        return stop.code if isinstance(stop.code, int) else 2
    progress_only_on_a_terminal(args)
    bars = contextlib.redirect_stderr(BarStream(sys.stderr, not args.quiet)) if hasattr(args, "quiet") \
        else contextlib.nullcontext()
    try:
        with plain_warnings(each_once=True), bars:
            return int(args.func(args) or 0)
    except UserError as exc:
        print(f"groundmap: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("groundmap: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:   # a folder or disk the user gave that cannot take the output
        print(f"groundmap: error: {os_error_line(exc)}", file=sys.stderr)
        return 2
    finally:
        release_claims()


def os_error_line(exc: OSError) -> str:
    """One line for an OS error no writer turned into a UserError: the path, then the reason."""
    where = exc.filename if exc.filename is not None else "a file"
    reason = {errno.ENOSPC: "the disk is full", errno.EROFS: "the file system is read-only"}.get(
        exc.errno, exc.strerror or str(exc))
    return f"{where}: {reason}; free space or choose another folder you can write to"


if __name__ == "__main__":
    sys.exit(main())
