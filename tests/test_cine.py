"""Footage at its own depth: Phantom ``.cine`` files written here in the documented layout
(8-, 10-, 12- and 16-bit, packed and unpacked, bottom-up rows) read back exactly, with
saturation at 2^bits − 1, malformed headers refused in one line; 12-bit data in 16-bit
PNGs saturating at 4095 with ``--bit-depth 12`` (issue 29)."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from twin.errors import TwinError
from twin.tracking.cine import cine_layout, describe_cine, iter_cine
from twin.tracking.sources import iter_frames, source_bit_depth, source_frame_rate

SETUP_LENGTH = 1024


def _pack(codes: np.ndarray, bits: int) -> bytes:
    """Pixels packed most significant bit first, one big integer per row of pixels —
    written without the reader's shifts and masks."""
    out = bytearray()
    for row in codes.reshape(-1, 8 // np.gcd(8, bits) * 1):
        value = 0
        for c in row:
            value = (value << bits) | int(c)
        out += value.to_bytes(len(row) * bits // 8, "big")
    return bytes(out)


def write_cine(path, frames: np.ndarray, bits: int, *, packed: bool, fps: int = 100) -> None:
    """A grey cine: CINEFILEHEADER, BITMAPINFOHEADER, SETUP ("ST"), offsets, images (an
    annotation of 8 bytes, then ImageSize and the rows bottom-up)."""
    n, h, w = frames.shape
    stored = bits if packed else (8 if bits == 8 else 16)
    images = []
    for f in frames[:, ::-1]:  # bottom-up
        if packed:
            pix = _pack(f.ravel(), bits)
        elif stored == 8:
            pix = f.astype(np.uint8).tobytes()
        else:
            pix = f.astype("<u2").tobytes()
        images.append(struct.pack("<I", 8) + struct.pack("<I", len(pix)) + pix)
    off_bitmap, off_setup = 44, 84
    off_offsets = off_setup + SETUP_LENGTH
    first = off_offsets + 8 * n
    offsets, at = [], first
    for img in images:
        offsets.append(at)
        at += len(img)
    header = struct.pack("<2sHHHiIiIIIIII", b"CI", 44, 0, 1, 0, n, 0, n, off_bitmap,
                         off_setup, off_offsets, 0, 0)  # fmt: skip
    bitmap = struct.pack("<IiiHHIIiiII", 40, w, h, 1, stored, 256 if packed else 0,
                         len(images[0]) - 8, 0, 0, 0, 2**bits - 1)  # fmt: skip
    setup = bytearray(SETUP_LENGTH)
    setup[140:144] = b"ST" + struct.pack("<H", SETUP_LENGTH)
    struct.pack_into("<I", setup, 768, fps)
    struct.pack_into("<I", setup, 896, bits)
    body = header + bitmap + bytes(setup) + struct.pack(f"<{n}q", *offsets) + b"".join(images)
    path.write_bytes(body)


@pytest.mark.parametrize(
    "bits, packed", [(8, False), (10, True), (12, True), (12, False), (16, False)]
)
def test_round_trip_at_the_files_own_depth(tmp_path, bits, packed):
    rng = np.random.default_rng(bits)
    frames = rng.integers(0, 2**bits, size=(3, 6, 16))
    frames[1, 2, 3] = 2**bits - 1  # a saturated pixel
    path = tmp_path / "rec.cine"
    write_cine(path, frames, bits, packed=packed)
    read = [f for _, f in iter_cine(path)]
    np.testing.assert_array_equal(np.stack(read), frames)
    assert read[0].dtype == (np.uint8 if bits == 8 else np.uint16)
    assert cine_layout(path).bits == bits and source_bit_depth(path, read[0]) == bits
    assert source_frame_rate(path) == 100.0
    assert [k for k, _ in iter_frames(path)] == [0, 1, 2]
    assert ("packed" in describe_cine(path)) == packed


def test_a_cine_tracked_saturates_at_its_own_depth(cli, tmp_path):
    """A 12-bit cine with a bright dot at 4095: tracked from the file, the saturation is
    flagged at 2^12 − 1 (was: read through the video decoder as companded 8-bit)."""
    frames = np.full((4, 40, 40), 100, np.int64)
    yy, xx = np.mgrid[:40, :40]
    for k in range(4):
        frames[k][(xx - 20 - 0.5 * k) ** 2 + (yy - 20) ** 2 < 16] = 4095
    path = tmp_path / "rec.cine"
    write_cine(path, frames, 12, packed=True)
    rois = tmp_path / "rois.json"
    rois.write_text(json.dumps([{"marker_id": 1, "x0": 5, "y0": 5, "width": 30, "height": 30}]))
    res = cli("track", str(path), "--rois", str(rois), "--out", str(tmp_path / "t.csv"))
    assert res.code == 0, res.err
    said = " ".join(res.out.split())
    assert "Phantom .cine" in said and "saturation at 4095 DN" in said, said


@pytest.mark.parametrize(
    "edit, expected",
    [
        (lambda b: b"XX" + b[2:], "not a Phantom .cine file"),
        (lambda b: b[:4] + struct.pack("<H", 1) + b[6:], "Compression: 1"),
        (lambda b: b[: 84 + 140] + b"XX" + b[84 + 142 :], "no setup block"),
        (lambda b: b[:48] + struct.pack("<i", 0) + b[52:], "biWidth: 0"),
        (lambda b: b[:-10], "past the end"),
    ],
    ids=["magic", "compressed", "no setup", "zero width", "truncated"],
)
def test_malformed_headers(tmp_path, edit, expected):
    path = tmp_path / "rec.cine"
    write_cine(path, np.zeros((2, 4, 8), np.int64), 8, packed=False)
    path.write_bytes(edit(path.read_bytes()))
    with pytest.raises(TwinError, match=expected):
        list(iter_cine(path))


def test_bit_depth_of_a_sequence_stored_deeper(cli, tmp_path):
    """12-bit data in 16-bit PNGs: without ``--bit-depth`` the saturation is 65535 and a
    clipped dot at 4095 passes unflagged; with ``--bit-depth 12`` it is flagged, and a frame
    holding more than 4095 is refused naming it."""
    import cv2

    folder = tmp_path / "frames"
    folder.mkdir()
    yy, xx = np.mgrid[:40, :40]
    for k in range(3):
        f = np.full((40, 40), 200, np.uint16)
        f[(xx - 20 - 0.5 * k) ** 2 + (yy - 20) ** 2 < 16] = 4095
        cv2.imwrite(str(folder / f"f_{k:03d}.png"), f)
    rois = tmp_path / "rois.json"
    rois.write_text(json.dumps([{"marker_id": 1, "x0": 5, "y0": 5, "width": 30, "height": 30}]))
    args = ["track", str(folder), "--rois", str(rois), "--out", str(tmp_path / "t.csv")]
    plain = cli(*args)
    assert plain.code == 0 and "saturation at 65535 DN" in " ".join(plain.out.split())
    assert "saturated" not in " ".join(plain.out.split()).split("→")[0].split("tracked")[1]
    deep = cli(*args, "--bit-depth", "12")
    said = " ".join(deep.out.split())
    assert deep.code == 0 and "16-bit" not in said and "saturation at 4095 DN" in said
    assert "3 saturated" in said, said
    f = np.full((40, 40), 5000, np.uint16)
    cv2.imwrite(str(folder / "f_003.png"), f)
    res = cli(*args, "--bit-depth", "12")
    assert res.code == 2 and "frame 3 of frames holds 5000 DN, above the 4095" in res.err
    res = cli(*args, "--bit-depth", "16", "--out", str(tmp_path / "u.csv"))
    assert res.code == 0
