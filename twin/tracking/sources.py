"""Frame sources: a rendered run, a folder of images (PNG, TIFF, JPEG, BMP, PGM/PPM, WebP;
colour read as its luminance), a video file, Photron MRAW."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from twin.errors import TwinError

#: Image files a frame folder may hold (read by OpenCV, at their own depth).
IMAGE_SUFFIXES = (
    ".png",
    ".tif",
    ".tiff",
    ".jpg",
    ".jpeg",
    ".bmp",
    ".pgm",
    ".ppm",
    ".pnm",
    ".webp",
    ".jp2",
)


def _check(frame: np.ndarray | None, name: str, first: np.ndarray | None) -> np.ndarray:
    """The frame as grey, checked against the first frame's size and pixel type."""
    if frame is None:
        raise TwinError(f"{name}: not a readable image")
    if frame.ndim == 3 and frame.shape[2] == 1:
        frame = frame[..., 0]
    elif frame.ndim == 3:  # colour: its luminance (Rec. 601 weights, OpenCV's grey)
        code = cv2.COLOR_BGRA2GRAY if frame.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        frame = cv2.cvtColor(frame, code)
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


#: Largest image side or frame count a .cih header may give.
MAX_MRAW_SIDE_OR_FRAMES = 10_000_000

#: Bytes per pixel of a Photron MRAW at each "Color Bit" (12-bit is packed: 3 bytes, 2 px).
MRAW_BYTES_PER_PX = {8: 1.0, 12: 1.5, 16: 2.0}


def unpack_12bit(packed: np.ndarray) -> np.ndarray:
    """Photron's packed 12-bit pixels (two pixels in three bytes, most significant bits
    first: AAAAAAAA AAAABBBB BBBBBBBB) as uint16 values 0–4095."""
    b = np.asarray(packed, np.uint16).reshape(-1, 3)
    out = np.empty((b.shape[0], 2), np.uint16)
    out[:, 0] = (b[:, 0] << 4) | (b[:, 1] >> 4)
    out[:, 1] = ((b[:, 1] & 0x0F) << 8) | b[:, 2]
    return out.ravel()


def _mraw_layout(cih: Path) -> tuple[int, int, int, int]:
    """(width, height, frames, bits per pixel) from a .cih header."""
    meta = _cih_header(cih)
    try:
        w, h = int(meta["Image Width"]), int(meta["Image Height"])
        n = int(meta["Total Frame"])
        bits = int(meta.get("Color Bit", meta.get("EffectiveBit Depth", "8")))
    except (KeyError, ValueError) as exc:
        raise TwinError(f"{cih}: not a Photron .cih header ({exc})") from None
    for key, value in (("Image Width", w), ("Image Height", h), ("Total Frame", n)):
        if not 1 <= value <= MAX_MRAW_SIDE_OR_FRAMES:
            raise TwinError(f"{cih}: {key}: {value} (must be 1 … {MAX_MRAW_SIDE_OR_FRAMES:,})")
    if bits not in MRAW_BYTES_PER_PX:
        raise TwinError(f"{cih}: Color Bit: {bits} (MRAW files hold 8, 12 or 16 bits)")
    if bits == 12 and (w * h) % 2:
        raise TwinError(f"{cih}: 12-bit frames of {w}×{h} px (an odd pixel count) cannot be packed")
    return w, h, n, bits


def _mraw(cih: Path) -> Iterator[tuple[int, np.ndarray]]:
    """Frames of a Photron .cih + .mraw pair at their own depth: 8-bit as uint8, 12-bit
    (packed) and 16-bit (little-endian) as uint16."""
    w, h, n, bits = _mraw_layout(cih)
    mraw = cih.with_suffix(".mraw")
    if not mraw.is_file():
        raise TwinError(f"{mraw}: no such file (the frames of {cih.name})")
    frame_bytes = int(w * h * MRAW_BYTES_PER_PX[bits])
    size = mraw.stat().st_size
    if size < n * frame_bytes:
        raise TwinError(
            f"{mraw}: holds {size} bytes, needs {n * frame_bytes} "
            f"({n} frames of {w}×{h} px at {bits} bits)"
        )
    raw = np.memmap(mraw, dtype=np.uint8, mode="r")
    for k in range(n):
        chunk = raw[k * frame_bytes : (k + 1) * frame_bytes]
        if bits == 8:
            frame = np.asarray(chunk)
        elif bits == 12:
            frame = unpack_12bit(chunk)
        else:
            frame = np.frombuffer(chunk.tobytes(), "<u2").astype(np.uint16)
        yield k, frame.reshape(h, w)


def source_bit_depth(source: str | os.PathLike[str], first: np.ndarray) -> int:
    """Bits per pixel of a recording: a .cih's Color Bit (12-bit frames come as uint16
    holding 0–4095), else the first frame's type (8 or 16)."""
    p = Path(source)
    if p.suffix.lower() == ".cih":
        return _mraw_layout(p)[3]
    if p.suffix.lower() == ".cine":
        from twin.tracking.cine import cine_layout

        return cine_layout(p).bits
    return 8 if first.dtype == np.uint8 else 16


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
            kinds = ", ".join(x.lstrip(".").upper() for x in IMAGE_SUFFIXES)
            raise TwinError(f"{p}: no image frames (looked for {kinds})")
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
    if p.suffix.lower() == ".cine":  # natively, at its depth (not through a video decoder)
        from twin.tracking.cine import iter_cine

        yield from iter_cine(p)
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


def describe_source(source: str | os.PathLike[str]) -> str:
    """What :func:`iter_frames` reads from ``source``, in words: "a folder of 240 JPEG
    frames, colour read as luminance", "a video (.mp4)", "a Photron .cih/.mraw"."""
    p = Path(source)
    if (p / "frames").is_dir():
        p = p / "frames"
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        kinds = sorted({f.suffix.lower().lstrip(".").upper().replace("JPEG", "JPG") for f in files})
        first = cv2.imread(str(files[0]), cv2.IMREAD_UNCHANGED) if files else None
        colour = first is not None and first.ndim == 3 and first.shape[2] > 1
        return f"a folder of {len(files)} {'/'.join(kinds)} frames" + (
            ", colour read as luminance" if colour else ""
        )
    if p.suffix.lower() == ".cih":
        return "a Photron .cih/.mraw recording"
    if p.suffix.lower() == ".cine":
        from twin.tracking.cine import describe_cine

        return describe_cine(p)
    return f"a video ({p.suffix.lower() or 'no extension'})"


def _cih_header(cih: Path) -> dict[str, str]:
    meta = {}
    for line in cih.read_text(errors="replace").splitlines():
        if ":" in line:
            k, v = line.split(":", 1)
            meta[k.strip()] = v.strip()
    return meta


def source_frame_rate(source: str | os.PathLike[str]) -> float | None:
    """Frames per second of a recording, from its file: a Photron ``.cih`` (record rate over
    the save step), a ``.cine``'s setup, a video's container; None for image folders (give
    ``--fps``).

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
    if p.suffix.lower() == ".cine":
        from twin.tracking.cine import cine_layout

        return cine_layout(p).frame_rate_hz
    if p.is_file():
        cap = cv2.VideoCapture(str(p))
        try:
            fps = float(cap.get(cv2.CAP_PROP_FPS)) if cap.isOpened() else 0.0
        finally:
            cap.release()
        return fps if fps > 0 else None
    return None
