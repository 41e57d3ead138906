"""Checks every writing command makes on its output before it does any work.

A survey can be an hour of robot time: no command may replace it by accident.
So an existing output needs ``--force``, and an output that is one of the
command's own inputs is refused even with ``--force``. Both are checked before
the work starts, so a mistake costs nothing and a refusal leaves every file
as it was. A checked output is also claimed (:func:`datasets._lock.claim`):
a second command writing it at the same time is refused, naming the first's
pid, and a folder that cannot be written is found before any work.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from pathlib import Path

from ..errors import UserError
from ._lock import claim


def same_file(a: str | os.PathLike, b: str | os.PathLike) -> bool:
    """True when ``a`` and ``b`` name the same file (links and relative paths included)."""
    a, b = Path(a), Path(b)
    try:
        return os.path.samefile(a, b)
    except OSError:   # one of them does not exist (yet)
        return a.resolve() == b.resolve()


def _inside_bag(path: Path, folder: Path) -> bool:
    """Whether ``path`` lies in the rosbag2 folder ``folder``: a new file there becomes part of the bag."""
    from ._mcap_io import ROSBAG2_METADATA

    return (folder / ROSBAG2_METADATA).is_file() and path.resolve().is_relative_to(folder.resolve())


def check_output(out: str | os.PathLike, *, force: bool, inputs: Iterable[str | os.PathLike] = (),
                 option: str = "--out", example: str = "survey.mcap", label: str | None = None) -> Path:
    """Refuse an output file that a command must not write.

    Parameters
    ----------
    out : path-like
        The file the command will write.
    force : bool
        The command's ``--force``: an existing ``out`` may be replaced.
    inputs : iterable of path-like
        Files or folders the command reads; ``out`` may be none of them (nor
        a file inside an input rosbag2 folder), whatever ``force``.
    option : str
        The option that named ``out``, for the message.
    example : str
        A file name to suggest when ``out`` is a folder.
    label : str, optional
        What to call ``out`` in the message when it is not ``option`` itself
        (``"preview"`` for the picture written beside a map).

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    UserError
        ``out`` is a folder, is one of the inputs, or exists without ``force``.
    """
    out = Path(out)
    name = f"{label or option} {out}"
    for source in inputs:
        source = Path(source)
        if same_file(out, source) or _inside_bag(out, source):
            raise UserError(f"{name}: is the input {source}; choose another {option} "
                            "(even --force never replaces an input)")
    if out.is_dir():
        raise UserError(f"{name}: is a folder; give a file name such as {out / example}")
    if out.exists() and not force:
        raise UserError(f"{name}: exists; pass --force to overwrite it or choose another {option}")
    claim(out, name=name, option=option)
    return out


def check_outputs(outputs: Iterable[tuple[str, str | os.PathLike | None]], *, force: bool,
                  inputs: Iterable[str | os.PathLike] = (), example: str = "survey.mcap") -> list[Path]:
    """Refuse a set of outputs of one command: each as :func:`check_output`, and no two the same file.

    A command that writes two files (a track MCAP and its TUM text, a map and
    its preview) would otherwise write the second over the first; that is
    refused whatever ``force`` says.

    Parameters
    ----------
    outputs : iterable of (str, path-like or None)
        ``(option, path)`` of every file the command writes; a None path (an
        output not asked for) is skipped.
    force, inputs, example
        As for :func:`check_output`.

    Returns
    -------
    list of Path
        The paths given, in order.

    Raises
    ------
    UserError
        Two outputs name one file, or one of them fails :func:`check_output`.
    """
    named = [(option, Path(path)) for option, path in outputs if path is not None]
    inputs = list(inputs)
    for k, (option, path) in enumerate(named):
        for other_option, other in named[:k]:
            if same_file(path, other):
                raise UserError(f"{option} {path}: is also {other_option}; give each output its own file "
                                "(even --force never writes one output over another)")
    return [check_output(path, force=force, inputs=inputs, option=option, example=example)
            for option, path in named]


def check_output_folder(folder: str | os.PathLike, names: Iterable[str], *, force: bool,
                        option: str = "--out") -> Path:
    """Refuse an output folder that is a file, or whose files ``names`` exist without ``force``.

    The folder is claimed as a whole (:func:`datasets._lock.claim`): one
    command at a time writes into it.

    Returns
    -------
    Path
        ``folder``.
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{option} {folder}: is a file, not a folder; give a folder name such as "
                        f"{folder.with_suffix('')}-data")
    existing = [name for name in names if (folder / name).exists()]
    if existing and not force:
        raise UserError(f"{option} {folder}: already holds {', '.join(existing)}; pass --force to "
                        f"overwrite them or choose another {option}")
    claim(folder, name=f"{option} {folder}", option=option)
    return folder
