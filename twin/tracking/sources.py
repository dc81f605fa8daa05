"""Frame sources: a rendered run, a folder of PNG/TIFF images, a video file, Photron MRAW."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from twin.errors import TwinError

IMAGE_SUFFIXES = (".png", ".tif", ".tiff")


def _check(frame: np.ndarray | None, name: str, first: np.ndarray | None) -> np.ndarray:
    """The frame as grey, checked against the first frame's size and pixel type."""
    if frame is None:
        raise TwinError(f"{name}: not a readable image")
    if frame.ndim == 3:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    if frame.dtype not in (np.uint8, np.uint16):
        raise TwinError(f"{name}: pixel type {frame.dtype} (need 8- or 16-bit grey)")
    if first is not None and frame.shape != first.shape:
        raise TwinError(
            f"{name}: frame of {frame.shape[1]}×{frame.shape[0]} px, the others are "
            f"{first.shape[1]}×{first.shape[0]}"
        )
    if first is not None and frame.dtype != first.dtype:
        bits = {np.dtype(np.uint8): 8, np.dtype(np.uint16): 16}
        raise TwinError(
            f"{name}: pixel type {bits[frame.dtype]}-bit, the others are "
            f"{bits[first.dtype]}-bit (saturation and θ differ between them)"
        )
    return frame


def _mraw(cih: Path) -> Iterator[tuple[int, np.ndarray]]:
    meta = _cih_header(cih)
    try:
        w, h = int(meta["Image Width"]), int(meta["Image Height"])
        n = int(meta["Total Frame"])
        bits = int(meta.get("Color Bit", meta.get("EffectiveBit Depth", "8")))
    except (KeyError, ValueError) as exc:
        raise TwinError(f"{cih}: not a Photron .cih header ({exc})") from None
    if bits != 8:
        raise TwinError(f"{cih}: only 8-bit MRAW files are supported (got {bits} bits)")
    raw = np.memmap(cih.with_suffix(".mraw"), dtype=np.uint8, mode="r")
    if raw.size < n * w * h:
        raise TwinError(f"{cih.with_suffix('.mraw')}: holds {raw.size} bytes, needs {n * w * h}")
    frames = raw[: n * w * h].reshape(n, h, w)
    for k in range(n):
        yield k, np.asarray(frames[k])


def iter_frames(source: str | os.PathLike[str]) -> Iterator[tuple[int, np.ndarray]]:
    """Yield (index, grey frame) from a run folder, an image folder, a video or a .cih file.

    Raises TwinError naming the file for an unreadable frame, or one whose size or pixel
    type differs from the first.
    """
    p = Path(source)
    if (p / "frames").is_dir():
        p = p / "frames"
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise TwinError(f"{p}: no PNG or TIFF frames")
        first = None
        for i, f in enumerate(files):
            digits = "".join(c for c in f.stem if c.isdigit())
            frame = _check(cv2.imread(str(f), cv2.IMREAD_UNCHANGED), str(f), first)
            first = frame if first is None else first
            yield (int(digits) if digits else i), frame
        return
    if not p.exists():
        raise TwinError(f"{p}: no such file or folder")
    if p.suffix.lower() == ".cih":
        yield from _mraw(p)
        return
    cap = cv2.VideoCapture(str(p))
    if not cap.isOpened():
        raise TwinError(f"{p}: not a readable video")
    first, k = None, 0
    try:
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            frame = _check(frame, f"{p} frame {k}", first)
            first = frame if first is None else first
            yield k, frame
            k += 1
    finally:
        cap.release()
    if k == 0:
        raise TwinError(f"{p}: the video has no frames")


def _cih_header(cih: Path) -> dict[str, str]:
    meta = {}
    for line in cih.read_text(errors="replace").splitlines():
        if ":" in line:
            k, v = line.split(":", 1)
            meta[k.strip()] = v.strip()
    return meta


def source_frame_rate(source: str | os.PathLike[str]) -> float | None:
    """Frames per second of a recording, from its file: a Photron ``.cih`` (record rate over
    the save step), a video's container; None for image folders (give ``--fps``).

    Parameters
    ----------
    source : path-like
        What :func:`iter_frames` reads.

    Returns
    -------
    float or None
        The rate of the frames as stored (a ``.cih`` saving every 100th frame of 15,000 fps
        holds 150 frames/s).
    """
    p = Path(source)
    if p.suffix.lower() == ".cih":
        meta = _cih_header(p)
        try:
            rate = float(meta["Record Rate(fps)"])
            step = float(meta.get("Save Step", "1") or 1)
        except (KeyError, ValueError):
            return None
        return rate / step if rate > 0 and step > 0 else None
    if p.is_file():
        cap = cv2.VideoCapture(str(p))
        try:
            fps = float(cap.get(cv2.CAP_PROP_FPS)) if cap.isOpened() else 0.0
        finally:
            cap.release()
        return fps if fps > 0 else None
    return None
