"""Output folders owned by the command that writes them: nothing stale, nothing lost.

A command that writes a run folder (``twin run``, ``twin render``, ``twin simulate``)
claims it first: ``DIR/.twin-folder.json`` records the command, the scene (its SHA-256),
when the work started and — once it finishes — every file it wrote. ``twin track`` and
``twin score`` add their files to a rendered run's record.

- An empty or missing folder is claimed.
- A folder the same command wrote for the same scene is cleaned of exactly the files that
  work wrote (a finished record lists them; an interrupted one is recognised by the files
  written since it started), so a rerun leaves no stale frame, summary or error file and
  gives the same files as a fresh run. Nothing else in the folder is touched.
- A folder holding another command's or another scene's output, or files twin did not
  write, is refused in one line.
- A folder another command is writing now is refused in one line (``twin.jobs.lock``).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Iterable
from pathlib import Path

from twin.errors import TwinError
from twin.fileio import atomic_text, output_folder
from twin.jobs.lock import claim_new_or_existing, release_folder
from twin.scene.io import scene_to_toml
from twin.scene.models import Scene

RECORD = ".twin-folder.json"


def scene_digest(scene: Scene) -> str:
    """SHA-256 of the scene's TOML (defaults filled in)."""
    return hashlib.sha256(scene_to_toml(scene).encode()).hexdigest()


def _read(out: Path) -> dict | None:
    try:
        return json.loads((out / RECORD).read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as exc:
        reason = f"unreadable ({exc}): delete it or use another folder"
        raise TwinError(f"{out / RECORD}: {reason}") from None


def _written_since(out: Path, started: float) -> list[Path]:
    return [
        p
        for p in out.rglob("*")
        if p.is_file() and p.name != RECORD and p.stat().st_mtime >= started
    ]


def _remove(out: Path, files: Iterable[Path]) -> None:
    for p in files:
        p.unlink(missing_ok=True)
    for d in sorted((p for p in out.rglob("*") if p.is_dir()), key=lambda p: -len(p.parts)):
        if not any(d.iterdir()):
            d.rmdir()  # folders the work made and left empty


def _holder(out: Path) -> str:
    """Who wrote the folder's record last (for a refusal of a busy folder)."""
    try:
        record = json.loads((out / RECORD).read_text())
        return f"`twin {record['command']}`, process {record['pid']}"
    except (OSError, ValueError, KeyError, TypeError):
        return ""


def _check_and_clean(out: Path, command: str, digest: str) -> None:
    """Refuse a folder of another command, scene or owner; clean the same work's files."""
    record = _read(out)
    if record is None:
        if any(out.iterdir()):
            raise TwinError(
                f"--out: {out} holds files twin did not write: use an empty or new folder"
            )
    elif record.get("command") != command:
        raise TwinError(
            f"--out: {out} holds the output of `twin {record.get('command')}`: use another folder"
        )
    elif record.get("scene_sha256") != digest:
        raise TwinError(
            f"--out: {out} holds the output of another scene ({record.get('scene')!r}): "
            "use another folder"
        )
    else:
        listed = [out / f for f in record.get("files", [])]
        late = _written_since(out, float(record.get("started", 0.0)))
        _remove(out, [*listed, *(late if not record.get("complete") else ())])


def claim_folder(out_dir: str | os.PathLike[str], command: str, scene: Scene) -> Path:
    """Claim ``out_dir`` for ``command`` on ``scene`` (see the module docstring).

    Returns
    -------
    Path
        The folder, created when missing, cleaned of the same command's earlier output.

    Raises
    ------
    TwinError
        When the folder is a file, or holds output of another command or scene, or files
        twin did not write.
    """
    out = output_folder(out_dir)
    digest = scene_digest(scene)
    created = claim_new_or_existing(out, _holder(out))
    try:
        _check_and_clean(out, command, digest)
    except TwinError:
        release_folder(out)
        if created:
            out.rmdir()
        raise
    started = time.time()
    _write(out, {"command": command, "scene": scene.name, "scene_sha256": digest,
                 "started": started, "complete": False, "files": [],
                 "pid": os.getpid()})  # fmt: skip
    return out


def _write(out: Path, record: dict) -> None:
    atomic_text(out / RECORD, json.dumps(record, indent=1))


def finish_folder(out_dir: str | os.PathLike[str]) -> list[str]:
    """Record every file written since the claim; returns their relative paths."""
    out = Path(out_dir)
    record = _read(out)
    if record is None:
        return []
    files = sorted(
        p.relative_to(out).as_posix() for p in _written_since(out, float(record["started"]))
    )
    _write(out, {**record, "complete": True, "files": files})
    release_folder(out)
    return files


def add_to_folder(out_dir: str | os.PathLike[str], paths: Iterable[Path]) -> None:
    """Add files another command (``twin track``, ``twin score``) wrote into a claimed
    folder to its record, so a rerun of the folder's command removes them too."""
    out = Path(out_dir)
    record = _read(out)
    if record is None:
        return
    names = set(record.get("files", []))
    for p in paths:
        p = Path(p)
        if p.is_file() and p.resolve().is_relative_to(out.resolve()):
            names.add(p.resolve().relative_to(out.resolve()).as_posix())
    _write(out, {**record, "files": sorted(names)})
