"""Load and save scene TOML files, turning every problem into a one-line SceneError."""

from __future__ import annotations

import difflib
import json
import os
from pathlib import Path

import tomli_w
from pydantic import BaseModel, ValidationError

from twin.errors import SceneError
from twin.fileio import atomic_text
from twin.scene.models import Scene, models_in

#: Folder of the scene files shipped with twin (the thesis set-ups).
SCENES_DIR = Path(__file__).resolve().parents[2] / "scenes"


def _loc_to_path(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


def _known_keys(model: type[BaseModel], loc: tuple) -> list[str]:
    """The field names of the model that ``loc`` (the unknown key's path) sits in."""
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        info = model.model_fields.get(str(part))
        if info is None:
            return []
        nested = models_in(info.annotation)
        if not nested:
            return []
        model = nested[0]
    return list(model.model_fields)


def _one(err: dict) -> tuple[int, str, str]:
    """(order, field path, reason) of one pydantic error; unknown keys sort first."""
    msg = str(err["msg"]).removeprefix("Value error, ")
    loc = tuple(p for p in err["loc"] if not str(p).startswith("function-"))
    path = _loc_to_path(loc)
    # errors from our model validators carry "field: reason" in the message
    if ": " in msg and err["type"] == "value_error":
        sub, msg = msg.split(": ", 1)
        path = f"{path}.{sub}" if path else sub
    if err["type"] == "extra_forbidden":
        close = difflib.get_close_matches(str(loc[-1]), _known_keys(Scene, loc), n=1)
        return 0, path, "unknown key" + (f" (did you mean {close[0]!r}?)" if close else "")
    if err["type"] == "missing":
        return 1, path, "required field is missing"
    given = err.get("input")
    if err["type"] != "value_error" and not isinstance(given, dict | list):
        msg = f"{msg} (got {given!r})"
    return 1, path, msg


def format_validation_error(source: str, exc: ValidationError) -> SceneError:
    """Every error of a pydantic ``ValidationError`` in one :class:`SceneError` line.

    Parameters
    ----------
    source : str
        The file (named first in the message).
    exc : pydantic.ValidationError
        The errors.

    Returns
    -------
    SceneError
        Unknown keys first (with the closest known key), then the rest, joined by "; ".
    """
    rows = sorted((_one(e) for e in exc.errors(include_url=False)), key=lambda r: r[0])
    seen: list[tuple[str, str]] = []
    for _, path, msg in rows:
        if (path, msg) not in seen:
            seen.append((path, msg))
    first, *rest = seen
    reason = first[1] + "".join(f"; {p}: {m}" for p, m in rest)
    return SceneError(source, first[0], reason)


def scene_from_dict(data: dict, *, source: str = "<scene>") -> Scene:
    """Validate a plain mapping (a parsed TOML file) as a :class:`Scene`.

    Validation is strict, as a JSON document: a string is not a number, a boolean is not a
    number, NaN and inf are refused, arrays must have the right length.

    Parameters
    ----------
    data : dict
        The parsed file.
    source : str
        Named in errors.

    Returns
    -------
    Scene

    Raises
    ------
    SceneError
        Listing every problem.
    """
    try:
        text = json.dumps(data, allow_nan=True)
    except (TypeError, ValueError) as exc:  # TOML dates and times have no meaning here
        raise SceneError(
            source, "", f"holds a value that is not a number or text ({exc})"
        ) from None
    try:
        return Scene.model_validate_json(text, strict=True)
    except ValidationError as exc:
        raise format_validation_error(source, exc) from None


def resolve_scene_path(name: str | os.PathLike[str]) -> Path:
    """A scene file path; a bare name like ``dual_side_truss`` means ``scenes/<name>.toml``."""
    p = Path(name)
    if p.is_file():
        return p
    if p.is_dir():
        raise SceneError(str(p), "", "is a folder, not a scene file")
    shipped = SCENES_DIR / (p.name if p.suffix == ".toml" else f"{p.name}.toml")
    if not p.parent.parts and shipped.is_file():
        return shipped
    raise SceneError(str(p), "", "no such scene file")


def load_scene(path: str | os.PathLike[str]) -> Scene:
    """Read and validate a scene TOML file.

    Raises
    ------
    SceneError
        Naming the file, the field path and the reason.
    """
    from twin.fileio import read_toml

    p = resolve_scene_path(path)
    data = read_toml(p, "scene file")
    st = data.get("structure")
    if isinstance(st, dict) and isinstance(st.get("modal_file"), str):
        # relative to the scene file, as a user writes it beside the scene
        st["modal_file"] = str((p.parent / st["modal_file"]).resolve())
    return scene_from_dict(data, source=str(p))


def scene_to_toml(scene: Scene) -> str:
    """TOML text of a scene (defaults included, ``None`` fields left out)."""
    return tomli_w.dumps(scene.model_dump(mode="json", exclude_none=True))


def save_scene(scene: Scene, path: str | os.PathLike[str]) -> Path:
    """Write a scene atomically (a temporary file renamed over the target).

    Parameters
    ----------
    scene : Scene
        The scene (defaults filled in, ``None`` fields left out).
    path : path-like
        The TOML file.

    Returns
    -------
    Path
    """
    p = Path(path)
    atomic_text(p, scene_to_toml(scene))
    return p
