"""The on-disk layout of a dataset, its journal of finished work and its manifest.

``DIR/manifest.json`` lists every file of a *complete* dataset with its SHA-256 and size;
it is written last, atomically, and removed before any change, so a manifest never lists
a file that is not there. While a generation runs, finished frame batches are appended
(and flushed) to ``DIR/.journal`` after their files are renamed into place; a rerun reads
it to resume.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

from twin.errors import TwinError
from twin.fileio import atomic_text, sha256_file

#: Version of the layout; readers accept this and every older version they know.
FORMAT_VERSION = 1
MANIFEST = "manifest.json"
INFO = "dataset.json"
JOURNAL = ".journal"


def frame_name(index: int, fmt: str) -> str:
    """Relative path of a frame file.

    Parameters
    ----------
    index : int
        Frame index.
    fmt : {"png", "tiff16"}
        The dataset's format.

    Returns
    -------
    str
        ``frames/frame_NNNNNN.png`` or ``.tiff``.
    """
    ext = "png" if fmt == "png" else "tiff"
    return f"frames/frame_{index:06d}.{ext}"


@dataclass
class Journal:
    """Append-only record of finished frames: ``relpath sha256 size`` per line."""

    path: Path
    entries: dict[str, tuple[str, int]] = field(default_factory=dict)

    @classmethod
    def read(cls, folder: Path) -> Journal:
        j = cls(folder / JOURNAL)
        if j.path.exists():
            for line in j.path.read_text().splitlines():
                parts = line.split()
                if len(parts) == 3 and parts[2].isdigit():  # a torn last line is ignored
                    j.entries[parts[0]] = (parts[1], int(parts[2]))
        return j

    def done(self, folder: Path, rel: str) -> bool:
        """Journalled and still on disk with the journalled size."""
        e = self.entries.get(rel)
        p = folder / rel
        return e is not None and p.exists() and p.stat().st_size == e[1]

    def add(self, records: list[tuple[str, str, int]]) -> None:
        with open(self.path, "a") as fh:
            for rel, digest, size in records:
                fh.write(f"{rel} {digest} {size}\n")
                self.entries[rel] = (digest, size)
            fh.flush()
            os.fsync(fh.fileno())


def data_files(folder: Path) -> list[str]:
    """Relative paths of every file of a dataset (the manifest, the journal and temporary
    files of unfinished writes aside)."""
    out = []
    for p in sorted(folder.rglob("*")):
        temporary = p.name.startswith(".") and p.name.endswith(".tmp")
        if p.is_file() and not temporary and p.name not in (MANIFEST, JOURNAL):
            out.append(p.relative_to(folder).as_posix())
    return out


def write_manifest(folder: Path, known: dict[str, tuple[str, int]]) -> dict:
    """Checksum every file of a dataset and write ``manifest.json`` (atomically, last).

    Parameters
    ----------
    folder : Path
        The dataset.
    known : dict
        Relative path → (SHA-256, size) already journalled (not read again).

    Returns
    -------
    dict
        The manifest written.
    """
    files = {}
    for rel in data_files(folder):
        size = (folder / rel).stat().st_size
        k = known.get(rel)
        digest = k[0] if k and k[1] == size else sha256_file(folder / rel)
        files[rel] = {"sha256": digest, "bytes": size}
    manifest = {"format_version": FORMAT_VERSION, "files": files}
    atomic_text(folder / MANIFEST, json.dumps(manifest, indent=1))
    return manifest


def read_manifest(folder: Path) -> dict:
    """The manifest of a complete dataset; every entry must name a file inside it."""
    if not folder.is_dir():
        raise TwinError(f"{folder}: no such dataset folder")
    p = folder / MANIFEST
    if not p.exists():
        raise TwinError(f"{p}: missing — the dataset is incomplete (rerun the generation)")
    try:
        m = json.loads(p.read_text())
        names = list(m["files"])
    except (ValueError, KeyError, TypeError):
        raise TwinError(f"{p}: not a twin dataset manifest") from None
    root = folder.resolve()
    for rel in names:
        if Path(rel).is_absolute() or not (root / rel).resolve().is_relative_to(root):
            raise TwinError(f"{p}: files: {rel!r} points outside the dataset (tampered manifest)")
    return m


@dataclass(frozen=True)
class VerifyReport:
    """Outcome of :func:`verify`."""

    checked: int
    missing: list[str]
    corrupt: list[str]
    unlisted: list[str]

    @property
    def ok(self) -> bool:
        return not (self.missing or self.corrupt)


def verify(folder: str | os.PathLike[str], progress=None) -> VerifyReport:
    """Check every file listed in the manifest against its size and SHA-256.

    Parameters
    ----------
    folder : path-like
        The dataset.
    progress : callable, optional
        ``progress("verify", done, total)``.

    Returns
    -------
    VerifyReport
        Missing files, corrupt files (size or checksum differ) and files on disk that the
        manifest does not list.
    """
    root = Path(folder)
    m = read_manifest(root)
    missing, corrupt = [], []
    files = m["files"]
    for n, (rel, e) in enumerate(files.items()):
        p = root / rel
        if not p.exists():
            missing.append(rel)
        elif p.stat().st_size != e["bytes"] or sha256_file(p) != e["sha256"]:
            corrupt.append(rel)
        if progress:
            progress("verify", n + 1, len(files))
    unlisted = [r for r in data_files(root) if r not in files]
    return VerifyReport(len(files), missing, corrupt, unlisted)
