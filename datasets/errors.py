"""The one exception type for user mistakes.

Every package raises :class:`UserError` for bad input (a file that cannot be
read, a wrong argument, an unknown name). The ``groundmap`` command catches it
and prints its message on one line with exit status 2, so a user never sees a
traceback for a mistake of theirs. The message should name the file, field or
value and say how to fix it.

It is a :class:`ValueError`, so library callers that catch bad values the
standard way catch it too.
"""


class UserError(ValueError):
    """Bad input from the user: printed as one line, exit status 2."""
