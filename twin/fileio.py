"""File input and output at the edges of the twin.

Writes are atomic (a temporary file in the target's folder, renamed over the target): an
interrupted write never leaves a half-written file under the final name. Reads of the
text files a user hands the twin (TOML, JSON) are bounded: files larger than
:data:`MAX_TEXT_BYTES`, nesting deeper than :data:`MAX_DEPTH`, bytes that are not UTF-8
and (JSON) the non-standard ``NaN``/``Infinity`` literals and numbers beyond a float are
refused in one line naming the file, instead of hanging, overflowing the interpreter's
stack or slipping through as a number.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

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


#: The largest text input read (scenes, sweeps, ROI lists, manifests, modes): 64 MiB.
MAX_TEXT_BYTES = 64 << 20
#: The deepest nesting of tables and lists accepted (a scene needs 5).
MAX_DEPTH = 32


def nesting_depth(value: Any) -> int:
    """How deep lists and mappings nest in ``value`` (a scalar: 0), without recursion.

    Parameters
    ----------
    value : object
        A parsed document.

    Returns
    -------
    int
    """
    deepest, stack = 0, [(value, 0)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict):
            v = list(v.values())
        if isinstance(v, list | tuple):
            deepest = max(deepest, d + 1)
            if d + 1 <= MAX_DEPTH:  # deeper is refused anyway: stop walking
                stack.extend((x, d + 1) for x in v)
    return deepest


def read_text(path: str | os.PathLike[str], what: str) -> str:
    """A UTF-8 text file of at most :data:`MAX_TEXT_BYTES`.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file should be, for the error ("sweep file", "ROI list").

    Returns
    -------
    str

    Raises
    ------
    TwinError
        Missing, a folder, too large, unreadable or not UTF-8.
    """
    p = Path(path)
    if p.is_dir():
        raise TwinError(f"{p}: is a folder, not a {what}")
    try:
        size = p.stat().st_size
        if size > MAX_TEXT_BYTES:
            raise TwinError(
                f"{p}: {size / 2**20:.0f} MiB is beyond the {MAX_TEXT_BYTES >> 20} MiB "
                f"a {what} may have"
            )
        data = p.read_bytes()
    except FileNotFoundError:
        raise TwinError(f"{p}: no such {what}") from None
    except OSError as exc:
        raise TwinError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise TwinError(f"{p}: not a text {what} (byte {exc.start} is not UTF-8)") from None


def _shallow(p: Path, doc: Any, what: str) -> Any:
    if nesting_depth(doc) > MAX_DEPTH:
        raise TwinError(f"{p}: nested deeper than {MAX_DEPTH} levels: not a {what}")
    return doc


def _parse(path: str | os.PathLike[str], what: str, language: str, parse, errors) -> Any:
    """Read ``path`` within the bounds of this module and parse it; a parse error (one of
    ``errors``) or nesting too deep for the parser is one line naming the file."""
    p = Path(path)
    text = read_text(p, what)
    try:
        doc = parse(text)
    except RecursionError:
        raise TwinError(f"{p}: nested deeper than {MAX_DEPTH} levels: not a {what}") from None
    except errors as exc:
        raise TwinError(f"{p}: not valid {language} ({exc})") from None
    return _shallow(p, doc, what)


def read_toml(path: str | os.PathLike[str], what: str) -> dict:
    """Parse a TOML file within the bounds of this module.

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file should be, for the error.

    Returns
    -------
    dict

    Raises
    ------
    TwinError
        One line naming the file and the reason.
    """
    return _parse(path, what, "TOML", tomllib.loads, tomllib.TOMLDecodeError)


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} is beyond a float")
    return value


def _json(text: str) -> Any:
    return json.loads(text, parse_constant=_no_constant, parse_float=_finite_float)


def read_json(path: str | os.PathLike[str], what: str) -> Any:
    """Parse a JSON file within the bounds of this module (``NaN``, ``Infinity`` and
    numbers beyond a float refused).

    Parameters
    ----------
    path : path-like
        The file.
    what : str
        What the file should be, for the error.

    Returns
    -------
    object

    Raises
    ------
    TwinError
        One line naming the file and the reason.
    """
    return _parse(path, what, "JSON", _json, ValueError)  # JSONDecodeError is a ValueError
