"""Bounded reading of the text files a user hands the twin (TOML, JSON).

Every reader here refuses, in one line naming the file, what would otherwise hang,
overflow the interpreter's stack or slip through as a number: files larger than
:data:`MAX_TEXT_BYTES`, nesting deeper than :data:`MAX_DEPTH`, bytes that are not UTF-8,
and (JSON) the non-standard ``NaN``/``Infinity`` literals and numbers beyond a float.
"""

from __future__ import annotations

import json
import math
import os
import tomllib
from pathlib import Path
from typing import Any

from twin.errors import TwinError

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
    p = Path(path)
    text = read_text(p, what)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise TwinError(f"{p}: not valid TOML ({exc})") from None
    except RecursionError:
        raise TwinError(f"{p}: nested deeper than {MAX_DEPTH} levels: not a {what}") from None
    return _shallow(p, doc, what)


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"{text} is beyond a float")
    return value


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
    p = Path(path)
    text = read_text(p, what)
    try:
        doc = json.loads(text, parse_constant=_no_constant, parse_float=_finite_float)
    except RecursionError:
        raise TwinError(f"{p}: nested deeper than {MAX_DEPTH} levels: not a {what}") from None
    except ValueError as exc:  # JSONDecodeError is one
        raise TwinError(f"{p}: not valid JSON ({exc})") from None
    return _shallow(p, doc, what)
