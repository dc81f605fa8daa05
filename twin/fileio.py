"""Atomic file writes: a temporary file in the target's folder, renamed over the target.

An interrupted write never leaves a half-written file under the final name.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from twin.errors import TwinError

if TYPE_CHECKING:
    import numpy as np
    from matplotlib.figure import Figure


def atomic_write(path: str | os.PathLike[str], write: Callable[[str], None]) -> Path:
    """Call ``write(tmp_path)`` and rename the result to ``path``.

    Parameters
    ----------
    path : path-like
        Final file name; its folder is created when missing.
    write : callable
        Writes the whole file to the temporary path it is given.

    Returns
    -------
    Path
        ``path``.
    """
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def output_folder(path: str | os.PathLike[str]) -> Path:
    """``--out`` as a folder path; a path naming a file is refused in one line."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise TwinError(f"--out: {p} is a file, not a folder")
    return p


def atomic_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically.

    Parameters
    ----------
    path : path-like
        Final file name (folder created when missing).
    data : bytes
        The whole content.

    Returns
    -------
    Path
    """
    return atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))


def atomic_text(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically.

    Parameters
    ----------
    path : path-like
        Final file name (folder created when missing).
    text : str
        The whole content.

    Returns
    -------
    Path
    """
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def sha256_file(path: str | os.PathLike[str], chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file, read in chunks.

    Parameters
    ----------
    path : path-like
        The file.
    chunk : int
        Bytes read at a time.

    Returns
    -------
    str
    """
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def write_csv_rows(
    path: str | os.PathLike[str], rows: list[dict], fieldnames: list[str] | None = None
) -> Path:
    """Write dict rows as CSV atomically.

    Parameters
    ----------
    path : path-like
        The CSV file.
    rows : list of dict
        One mapping per row.
    fieldnames : list of str, optional
        Columns (default: the first row's keys; give them for a table that may be empty).

    Returns
    -------
    Path
    """
    import csv

    cols = list(fieldnames) if fieldnames is not None else list(rows[0])

    def write(tmp: str) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=cols)
            w.writeheader()
            w.writerows(rows)

    return atomic_write(path, write)


def encode_frame(frame: np.ndarray, suffix: str, name: object) -> bytes:
    """A frame as image-file bytes.

    Parameters
    ----------
    frame : ndarray
        8- or 16-bit grey image.
    suffix : {".png", ".tiff"}
        The format.
    name : object
        Named in the error when OpenCV cannot encode the frame.

    Returns
    -------
    bytes
    """
    import cv2

    ok, buf = cv2.imencode(suffix, frame)
    if not ok:
        raise TwinError(f"{name}: could not encode the frame")
    return buf.tobytes()


def write_png(path: str | os.PathLike[str], frame: np.ndarray) -> Path:
    """Write an image atomically as PNG (temporary file, then rename).

    Parameters
    ----------
    path : path-like
        The PNG file.
    frame : ndarray
        8- or 16-bit grey image.

    Returns
    -------
    Path
    """
    return atomic_bytes(path, encode_frame(frame, ".png", path))


def save_figure(fig: Figure, path: str | os.PathLike[str], *, dpi: int = 110) -> Path:
    """Save a matplotlib figure atomically, in the format of ``path``'s suffix.

    Works on a :class:`matplotlib.figure.Figure` made without pyplot, so no library function
    changes the caller's backend.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : path-like
        File name; its suffix picks the format (PNG by default).
    dpi : int
        Resolution.

    Returns
    -------
    Path
    """
    fmt = Path(path).suffix.lstrip(".") or "png"
    return atomic_write(
        path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=dpi, bbox_inches="tight")
    )
