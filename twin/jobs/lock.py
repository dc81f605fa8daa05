"""One command per output folder: an advisory lock on the folder itself.

A command that writes a folder (``twin run``, ``render``, ``simulate``, ``sweep``,
``dataset generate``) takes an exclusive ``flock`` on the folder's directory descriptor
before it looks at or cleans anything in it, and keeps it until it finishes or its
process ends (the kernel releases it then, so a killed command leaves no stale lock and
no lock file). A second command into a folder that is busy is refused in one line; the
first one's output is untouched. The lock is re-entrant inside one process (a run that
renders, then tracks, then scores into its own folder holds it once).
"""

from __future__ import annotations

import os
from pathlib import Path

from twin.errors import TwinError

_HELD: dict[str, int] = {}


def lock_folder(folder: Path, busy_hint: str = "") -> None:
    """Take the folder's lock for this process (it must exist).

    Parameters
    ----------
    folder : Path
        An existing folder.
    busy_hint : str
        What holds it, when known (named in the refusal).

    Raises
    ------
    TwinError
        When another process holds it.
    """
    import fcntl

    key = str(folder.resolve())
    if key in _HELD:
        return
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        who = f" ({busy_hint})" if busy_hint else ""
        raise TwinError(
            f"--out: {folder} is being written by another twin command{who}: wait for it "
            "to finish, or use another folder"
        ) from None
    _HELD[key] = fd


def release_folder(folder: Path) -> None:
    """Give the lock back (no effect when this process does not hold it)."""
    import fcntl

    fd = _HELD.pop(str(Path(folder).resolve()), None)
    if fd is not None:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def claim_new_or_existing(folder: Path, busy_hint: str = "") -> bool:
    """Create ``folder`` when missing and lock it; returns whether it was created (so a
    refusal right after can remove the empty folder it made)."""
    created = not folder.exists()
    folder.mkdir(parents=True, exist_ok=True)
    try:
        lock_folder(folder, busy_hint)
    except TwinError:
        if created:
            folder.rmdir()
        raise
    return created
