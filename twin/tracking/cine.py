"""Phantom ``.cine`` recordings read at their own depth (Vision Research's documented
layout, as FFmpeg's and pims' readers read it).

A file is a 44-byte ``CINEFILEHEADER`` ("CI", image count, offsets of the bitmap header,
the setup block and the image-offset table), a 40-byte ``BITMAPINFOHEADER`` (width,
height, bits per stored pixel, packing), the ``SETUP`` block ("ST" mark at byte 140; the
frame rate at byte 768, the sensor's real bit depth ``RealBPP`` at byte 896) and, per
image, a 64-bit offset to an annotation (its size, then ``ImageSize`` bytes of pixels).

Pixels are stored as 8-bit, as 16-bit little-endian words holding ``RealBPP`` bits, or
packed (``biCompression`` ≠ 0): 10-bit as 4 pixels in 5 bytes and 12-bit as 2 pixels in
3 bytes, most significant bit first. Rows run bottom-up (the bitmap convention) unless the
setup's ``bFlipV`` or a negative height says otherwise. Saturation is 2^RealBPP − 1.
Phantom cameras' 10-bit packed mode is companded (a table maps its codes to 12-bit
linear); that table is the camera's, not the file's, so the codes are read as they are and
the reader says so (:func:`describe_cine`).
"""

from __future__ import annotations

import os
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from twin.errors import TwinError

HEADER = struct.Struct("<2sHHHiIiIIIIII")  # CINEFILEHEADER, 44 bytes
BITMAP = struct.Struct("<IiiHHIIiiII")  # BITMAPINFOHEADER, 40 bytes
SETUP_MARK_AT, FLIP_V_AT, FRAME_RATE_AT, REAL_BPP_AT = 140, 760, 768, 896
#: Largest image side or frame count a header may give (as for a .cih).
MAX_SIDE_OR_FRAMES = 1 << 22


@dataclass(frozen=True)
class CineLayout:
    """What a ``.cine`` header says about its frames."""

    width: int
    height: int
    bits: int  # the sensor's real depth (RealBPP)
    stored_bits: int  # bits per stored pixel: 8, 16, or 10 / 12 when packed
    bottom_up: bool
    frame_rate_hz: float | None
    offsets: tuple[int, ...]

    @property
    def frame_bytes(self) -> int:
        """Bytes of pixels per image."""
        return self.width * self.height * self.stored_bits // 8


def _unpack(raw: np.ndarray, bits: int) -> np.ndarray:
    """10-bit (4 px in 5 bytes) or 12-bit (2 px in 3 bytes) codes, MSB first → uint16."""
    b = raw.astype(np.uint16)
    if bits == 12:
        b = b.reshape(-1, 3)
        first = (b[:, 0] << 4) | (b[:, 1] >> 4)
        second = ((b[:, 1] & 0x0F) << 8) | b[:, 2]
        return np.stack([first, second], axis=1).ravel()
    b = b.reshape(-1, 5)
    out = np.empty((len(b), 4), np.uint16)
    out[:, 0] = (b[:, 0] << 2) | (b[:, 1] >> 6)
    out[:, 1] = ((b[:, 1] & 0x3F) << 4) | (b[:, 2] >> 4)
    out[:, 2] = ((b[:, 2] & 0x0F) << 6) | (b[:, 3] >> 2)
    out[:, 3] = ((b[:, 3] & 0x03) << 8) | b[:, 4]
    return out.ravel()


def _u32(data: bytes, at: int) -> int:
    return struct.unpack_from("<I", data, at)[0]


def _setup(p: Path, block: bytes, off_setup: int) -> tuple[int, float | None, bool]:
    """(RealBPP, frame rate or None, bFlipV) from the SETUP block read at ``off_setup``."""
    if len(block) < REAL_BPP_AT + 4 or block[SETUP_MARK_AT : SETUP_MARK_AT + 2] != b"ST":
        raise TwinError(f'{p}: OffSetup: no setup block ("ST") at byte {off_setup}')
    rate = _u32(block, FRAME_RATE_AT) or struct.unpack_from("<H", block, 0)[0]
    return _u32(block, REAL_BPP_AT), (float(rate) if rate else None), bool(_u32(block, FLIP_V_AT))


def cine_layout(path: str | os.PathLike[str]) -> CineLayout:
    """Read and check a ``.cine`` file's headers (the pixels are not read).

    Parameters
    ----------
    path : path-like
        The file.

    Returns
    -------
    CineLayout

    Raises
    ------
    TwinError
        One line naming the file and the header field: not a cine file, a compressed or
        colour one, sizes or depths out of range, offsets beyond the file.
    """
    p = Path(path)
    size = p.stat().st_size
    with open(p, "rb") as fh:
        head = fh.read(HEADER.size + BITMAP.size)
        if len(head) < HEADER.size + BITMAP.size or head[:2] != b"CI":
            raise TwinError(f'{p}: not a Phantom .cine file (no "CI" header)')
        h = HEADER.unpack_from(head)
        compression, count, off_bitmap, off_setup, off_offsets = h[2], h[7], h[8], h[9], h[10]
        fh.seek(off_bitmap)
        bm = BITMAP.unpack(fh.read(BITMAP.size).ljust(BITMAP.size, b"\0"))
        fh.seek(off_setup)
        setup = fh.read(REAL_BPP_AT + 4)
        fh.seek(off_offsets)
        table = fh.read(8 * min(count, MAX_SIDE_OR_FRAMES))
    if compression != 0:
        raise TwinError(f"{p}: Compression: {compression} (JPEG or raw colour; grey cines only)")
    width, height, stored, packed = bm[1], bm[2], bm[4], bm[5] != 0
    bits, rate, flip = _setup(p, setup, off_setup)
    for name, v in (("ImageCount", count), ("biWidth", width), ("biHeight", abs(height))):
        if not 1 <= v <= MAX_SIDE_OR_FRAMES:
            raise TwinError(f"{p}: {name}: {v} (must be 1 … {MAX_SIDE_OR_FRAMES:,})")
    if packed and bits in (10, 12):
        stored = bits
    if stored not in (8, 16, 10, 12) or not 8 <= bits <= 16 or bits > max(stored, 8):
        raise TwinError(f"{p}: biBitCount {bm[4]}, RealBPP {bits}: not a grey 8–16-bit cine")
    if (width * abs(height) * stored) % 8:
        raise TwinError(f"{p}: {width}×{abs(height)} px at {stored} bits is not whole bytes")
    if len(table) < 8 * count:
        raise TwinError(f"{p}: OffImageOffsets: the table of {count} images runs past the end")
    offsets = struct.unpack(f"<{count}q", table)
    layout = CineLayout(width, abs(height), bits, stored, (height > 0) != flip, rate, offsets)
    last = max(offsets)
    if min(offsets) < 0 or last + 8 + layout.frame_bytes > size:
        raise TwinError(f"{p}: an image offset points past the end of the file ({size} bytes)")
    return layout


def iter_cine(path: str | os.PathLike[str]) -> Iterator[tuple[int, np.ndarray]]:
    """(index, frame) of a ``.cine`` file: uint8 for 8-bit, uint16 holding the real bits
    otherwise, top row first.

    Raises
    ------
    TwinError
        A header problem (:func:`cine_layout`) or an image whose annotation or size does
        not match the header.
    """
    p = Path(path)
    lay = cine_layout(p)
    raw = np.memmap(p, dtype=np.uint8, mode="r")
    for k, off in enumerate(lay.offsets):
        annotation = int(raw[off : off + 4].view("<u4")[0])
        at = off + annotation - 4  # the annotation's size counts itself and ImageSize
        if annotation < 8 or at + 4 + lay.frame_bytes > len(raw):
            raise TwinError(f"{p}: image {k}: annotation of {annotation} bytes runs past the end")
        image_size = int(raw[at : at + 4].view("<u4")[0])
        if image_size < lay.frame_bytes:
            raise TwinError(
                f"{p}: image {k}: ImageSize {image_size} below the {lay.frame_bytes} bytes "
                "the header's size and depth need"
            )
        pix = raw[at + 4 : at + 4 + lay.frame_bytes]
        if lay.stored_bits == 8:
            frame = np.array(pix)
        elif lay.stored_bits == 16:
            frame = pix.view("<u2").astype(np.uint16)
        else:
            frame = _unpack(np.asarray(pix), lay.stored_bits)
        frame = frame.reshape(lay.height, lay.width)
        yield k, (frame[::-1].copy() if lay.bottom_up else frame)


def describe_cine(path: str | os.PathLike[str]) -> str:
    """The recording in words, for the summary (depth, packing, the 10-bit caveat)."""
    lay = cine_layout(path)
    how = {8: "8-bit", 16: f"{lay.bits}-bit in 16-bit words"}.get(
        lay.stored_bits, f"packed {lay.bits}-bit"
    )
    text = f"a Phantom .cine recording ({len(lay.offsets)} frames, {how})"
    if lay.stored_bits == 10:
        text += ", its 10-bit codes read as stored (Phantom's companding table is not applied)"
    return text
