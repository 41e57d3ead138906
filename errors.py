"""How a user hears of a problem: the one exception type for user mistakes, and warnings as lines.

Every package raises :class:`UserError` for bad input (a file that cannot be
read, a wrong argument, an unknown name). The ``groundmap`` command catches it
and prints its message on one line with exit status 2, so a user never sees a
traceback for a mistake of theirs. The message should name the file, field or
value and say how to fix it.

It is a :class:`ValueError`, so library callers that catch bad values the
standard way catch it too. Warnings reach a user as ``groundmap: warning: ...``
lines (:func:`plain_warnings`), never in Python's file:line form.
"""

import contextlib
import sys
import warnings


class UserError(ValueError):
    """Bad input from the user: printed as one line, exit status 2."""


def cut_short(what: str, frames: int, expected: int) -> str:
    """The message for a session with fewer frames than its recording meant to write.

    Names the two commands that help: ``recover`` to keep the intact frames
    with a plan that fits them, ``doctor`` to see what is left.
    """
    return (f"{what} has {frames} frames where its recording meant {expected}: it was cut short; "
            "`groundmap recover SESSION --out fixed.mcap` keeps its intact frames (a grid's plan cut to the "
            "whole columns recorded), `groundmap doctor SESSION` shows what is left")


@contextlib.contextmanager
def plain_warnings(*, each_once: bool = False):
    """Print warnings as one ``groundmap: warning: ...`` line each instead of Python's file:line form.

    ``each_once``: a text given again at the same place is printed once (a whole command's run);
    otherwise every warning is printed.
    """
    def show(message, category, filename, lineno, file=None, line=None):
        print(f"groundmap: warning: {' '.join(str(message).split())}", file=file or sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("default" if each_once else "always")
        warnings.showwarning = show
        yield
