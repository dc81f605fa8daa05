"""Load and save scene TOML files, turning every problem into a one-line SceneError."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import tomli_w
from pydantic import ValidationError

from twin.errors import SceneError
from twin.fileio import atomic_text
from twin.scene.models import Scene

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


def format_validation_error(source: str, exc: ValidationError) -> SceneError:
    """The first error of a pydantic ``ValidationError`` as a :class:`SceneError`."""
    errs = exc.errors(include_url=False)
    first = errs[0]
    # Errors from our model validators carry "field: reason" in the message.
    msg = str(first["msg"]).removeprefix("Value error, ")
    path = _loc_to_path(tuple(p for p in first["loc"] if not str(p).startswith("function-")))
    if ": " in msg and first["type"] == "value_error":
        sub, msg = msg.split(": ", 1)
        path = f"{path}.{sub}" if path else sub
    if first["type"] == "extra_forbidden":
        msg = "unknown key"
    elif first["type"] == "missing":
        msg = "required field is missing"
    else:
        given = first.get("input")
        if first["type"] != "value_error" and not isinstance(given, dict | list):
            msg = f"{msg} (got {given!r})"
    more = f" (+{len(errs) - 1} more)" if len(errs) > 1 else ""
    return SceneError(source, path, msg + more)


def scene_from_dict(data: dict, *, source: str = "<scene>") -> Scene:
    """Validate a plain mapping as a :class:`Scene`."""
    try:
        return Scene.model_validate(data)
    except ValidationError as exc:
        raise format_validation_error(source, exc) from None


def resolve_scene_path(name: str | os.PathLike[str]) -> Path:
    """A scene file path; a bare name like ``dual_side_truss`` means ``scenes/<name>.toml``."""
    p = Path(name)
    if p.is_file():
        return p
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
    p = resolve_scene_path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(str(p), "", f"not valid TOML ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(str(p), "", f"cannot be read ({exc})") from None
    return scene_from_dict(data, source=str(p))


def scene_to_toml(scene: Scene) -> str:
    """TOML text of a scene (defaults included, ``None`` fields left out)."""
    return tomli_w.dumps(scene.model_dump(mode="json", exclude_none=True))


def save_scene(scene: Scene, path: str | os.PathLike[str]) -> Path:
    """Write a scene atomically (a temporary file renamed over the target)."""
    p = Path(path)
    atomic_text(p, scene_to_toml(scene))
    return p
