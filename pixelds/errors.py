"""User-facing errors: the CLI prints them as one line and exits non-zero."""


class PixeldsError(Exception):
    """Something the user can fix (bad input, a folder that holds something else, a held lock)."""
