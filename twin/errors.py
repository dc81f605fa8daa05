"""Exceptions that the command line turns into one-line messages."""

from __future__ import annotations


class TwinError(Exception):
    """A user-facing error: the CLI prints ``str(error)`` on one line and exits with 2."""

    exit_code = 2


class SceneError(TwinError):
    """A scene file that cannot be used.

    Parameters
    ----------
    source : str
        The file (or ``"<scene>"`` for an in-memory model).
    field : str
        Dotted path of the offending field, e.g. ``"markers[3].attach_m"``.
    reason : str
        Why the value is refused.
    """

    def __init__(self, source: str, field: str, reason: str) -> None:
        self.source = source
        self.field = field
        self.reason = reason
        where = f"{source}: {field}" if field else source
        super().__init__(f"{where}: {reason}")


class BackendError(TwinError):
    """Dr.Jit/Mitsuba cannot be set up on this machine."""
