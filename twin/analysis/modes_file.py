"""Reading identified modes from a file (``twin run``'s ``summary.json``, the list ``twin
analyze --json`` prints, or a hand-written list of a thesis table), strictly: every
value a number where a number belongs, every problem one line naming the file, the mode
and the field."""

from __future__ import annotations

import math
import os
from pathlib import Path

from twin.analysis.updating import MeasuredMode
from twin.errors import TwinError

DIRECTIONS = ("lateral", "vertical", "torsional")


def _number(value: object, where: str, *, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise TwinError(f"{where}: {value!r:.40} is not a finite number")
    if (value <= 0) if positive else (value < 0):
        raise TwinError(f"{where}: {value:g} must be {'>' if positive else '≥'} 0")
    return float(value)


def _shape(value: object, where: str) -> dict[str, dict[str, float]] | None:
    """``{marker id: {axis: component}}`` with whole-number ids and finite components."""
    if value is None:
        return None
    if not isinstance(value, dict):
        raise TwinError(f"{where}: expected {{marker id: {{axis: component}}}}, got {value!r:.40}")
    out = {}
    for key, comps in value.items():
        if not (isinstance(key, str) and key.isdigit()):
            raise TwinError(f"{where}: key {key!r:.30} is not a marker id (a whole number)")
        if not isinstance(comps, dict) or not comps:
            raise TwinError(f"{where}[{key}]: expected {{axis: component}}, got {comps!r:.40}")
        for axis, c in comps.items():
            if not axis:
                raise TwinError(f"{where}[{key}]: an empty axis name")
            if isinstance(c, bool) or not isinstance(c, int | float) or not math.isfinite(c):
                raise TwinError(f"{where}[{key}].{axis}: {c!r:.40} is not a finite number")
        out[key] = {a: float(c) for a, c in comps.items()}
    return out


def parse_mode(row: object, where: str) -> MeasuredMode | None:
    """One mode of a modes file; None when it is marked not credible.

    Parameters
    ----------
    row : object
        The parsed JSON entry.
    where : str
        ``FILE: modes[i]`` for the errors.

    Returns
    -------
    MeasuredMode or None
    """
    if not isinstance(row, dict):
        raise TwinError(f"{where}: a mode is an object with frequency_hz, got {row!r:.40}")
    if "frequency_hz" not in row:
        raise TwinError(f"{where}.frequency_hz: missing")
    f = _number(row["frequency_hz"], f"{where}.frequency_hz", positive=True)
    std = row.get("frequency_std_hz")
    if std is not None:
        std = _number(std, f"{where}.frequency_std_hz", positive=False)
    shape = _shape(row.get("shape"), f"{where}.shape")
    direction = row.get("direction")
    if direction is not None and direction not in DIRECTIONS:
        raise TwinError(f"{where}.direction: {direction!r:.30} is not one of {DIRECTIONS}")
    credible = row.get("credible", True)
    if not isinstance(credible, bool):
        raise TwinError(f"{where}.credible: {credible!r:.30} is not true or false")
    # a direction pairs a mode that has no shape (a thesis table); with a shape, MAC does
    return MeasuredMode(f, std, shape, direction if shape is None else None) if credible else None


def read_modes(path: str | os.PathLike[str]) -> list[MeasuredMode]:
    """The credible modes of a modes file.

    Parameters
    ----------
    path : path-like
        ``summary.json`` (its ``modes``), or a JSON list of modes.

    Returns
    -------
    list of MeasuredMode

    Raises
    ------
    TwinError
        One line naming the file, the mode and the field.
    """
    from twin.fileio import read_json

    p = Path(path)
    doc = read_json(p, "modes file")
    rows = doc.get("modes") if isinstance(doc, dict) else doc
    if not isinstance(rows, list):
        raise TwinError(f"{p}: no list of modes (a summary.json or twin analyze --json)")
    modes = [parse_mode(r, f"{p}: modes[{i}]") for i, r in enumerate(rows)]
    return [m for m in modes if m is not None]
