"""Modes of a tidy tracks table: SSI-cov on every marker × axis channel."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from twin.analysis.ssi import Mode, ssi_cov
from twin.errors import TwinError
from twin.scene.models import Scene


def read_tracks(path: str | os.PathLike[str]) -> tuple[np.ndarray, list[tuple[int, str]], str]:
    """Channels (T, C) of a tracks table (CSV or Parquet): millimetres when present, else
    pixels; returns the data, the (marker, axis) of each channel and the unit."""
    p = Path(path)
    if not p.is_file():
        raise TwinError(f"{p}: no such tracks file")
    if p.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        rows = pq.read_table(p).to_pylist()
    else:
        with p.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
    if not rows or not {"frame", "marker", "axis"} <= set(rows[0]):
        raise TwinError(f"{p}: not a tracks table (needs frame, marker, axis, px/mm columns)")

    def num(v: object) -> float:
        return float(v) if v not in ("", None) else float("nan")

    unit = "mm" if any(r.get("mm") not in ("", None) for r in rows[:50]) else "px"
    frames = sorted({int(r["frame"]) for r in rows})
    chans = sorted({(int(r["marker"]), str(r["axis"])) for r in rows})
    fi = {f: i for i, f in enumerate(frames)}
    ci = {c: i for i, c in enumerate(chans)}
    data = np.full((len(frames), len(chans)), np.nan)
    for r in rows:
        data[fi[int(r["frame"])], ci[(int(r["marker"]), str(r["axis"]))]] = num(r[unit])
    return data, chans, unit


def identify_modes(
    data: np.ndarray,
    channels: list[tuple[int, str]],
    fs_hz: float,
    *,
    start_s: float = 0.0,
    block_rows: int = 40,
    max_order: int = 60,
    diagram: list | None = None,
) -> list[dict]:
    """SSI-cov modes of the channels (NaN gaps filled by interpolation), each with its
    direction (the axis carrying most of the shape's energy) and its shape per marker.
    Pass a list as ``diagram`` to receive the stabilisation diagram's poles."""
    y = np.asarray(data, float)[round(start_s * fs_hz) :]
    keep = [
        j
        for j in range(y.shape[1])
        if np.isfinite(y[:, j]).sum() > 0.9 * len(y) and np.nanstd(y[:, j]) > 0
    ]
    if len(keep) < 1:
        raise TwinError("no channel has enough valid samples to analyse")
    y = y[:, keep]
    t = np.arange(len(y))
    for j in range(y.shape[1]):  # fill the few gaps (lost markers) linearly
        bad = ~np.isfinite(y[:, j])
        if bad.any():
            y[bad, j] = np.interp(t[bad], t[~bad], y[~bad, j])
    scale = y.std(axis=0)
    modes, poles = ssi_cov(y / scale, fs_hz, block_rows=block_rows, max_order=max_order)
    if diagram is not None:  # the stabilisation diagram, for plots
        diagram.extend(poles)
    chans = [channels[j] for j in keep]
    out = []
    for m in modes:
        shape = m.shape * scale
        energy = {
            axis: float(sum(shape[i] ** 2 for i, c in enumerate(chans) if c[1] == axis))
            for axis in ("lateral", "vertical")
        }
        entry: dict = {
            "frequency_hz": m.frequency_hz,
            "damping_ratio": m.damping_ratio,
            "direction": max(energy, key=energy.get),
            "stable_poles": m.poles,
            "shape": {},
        }
        norm = np.abs(shape).max()
        for (marker, axis), v in zip(chans, shape / norm, strict=True):
            entry["shape"].setdefault(str(marker), {})[axis] = float(v)
        out.append(entry)
    return out


__all__ = ["Mode", "identify_modes", "read_tracks"]


def torsion_channels(
    data: np.ndarray, channels: list[tuple[int, str]], scene: Scene
) -> tuple[np.ndarray, list[tuple[int, str]]]:
    """Twist channels of a dual-side layout: (y_left − y_right) / lateral distance for
    every pair of a right and a left marker at the same station along the bridge (within
    0.1 m), in the tracks' unit per metre; named (right marker id, "torsion")."""
    pos = {m.id: np.asarray(m.position_m) for m in scene.markers}
    side = {m.id: m.side for m in scene.markers if not m.fiducial}
    vert = {c[0]: j for j, c in enumerate(channels) if c[1] == "vertical"}
    cols, names = [], []
    for r in [i for i, s in side.items() if s == "right" and i in vert]:
        lefts = [
            i
            for i, s in side.items()
            if s == "left" and i in vert and abs(pos[i][2] - pos[r][2]) < 0.1
        ]
        if lefts:
            lft = lefts[0]
            width = abs(pos[lft][0] - pos[r][0])
            cols.append((data[:, vert[lft]] - data[:, vert[r]]) / width)
            names.append((r, "torsion"))
    return (np.stack(cols, axis=1) if cols else np.empty((len(data), 0))), names


def compare_with_fe(modes: list[dict], scene: Scene) -> None:
    """Add the nearest FE mode's frequency, kind and the MAC of the marker shapes to each
    identified mode (in place)."""
    from twin.analysis.mac import mac
    from twin.structure.build import build_model, scene_modes
    from twin.structure.kinematics import marker_shapes

    model = build_model(scene)
    basis = scene_modes(scene, model)
    fe = marker_shapes(model, basis.shapes, scene.markers)  # (markers, 3, modes)
    index = {m.id: i for i, m in enumerate(scene.markers)}
    for entry in modes:
        ids = [int(k) for k in entry["shape"]]
        vec, ref_rows = [], []
        for mid in ids:
            for a, axis in enumerate(("lateral", "vertical")):
                if axis in entry["shape"][str(mid)]:
                    vec.append(entry["shape"][str(mid)][axis])
                    ref_rows.append((index[mid], a))
        best = max(
            range(len(basis.kinds)),
            key=lambda k: (
                mac(np.array(vec), np.array([fe[i, a, k] for i, a in ref_rows]))
                - abs(basis.frequencies_hz[k] / entry["frequency_hz"] - 1)
            ),
        )
        entry["fe_frequency_hz"] = float(basis.frequencies_hz[best])
        entry["fe_kind"] = basis.kinds[best]
        entry["mac"] = mac(np.array(vec), np.array([fe[i, a, best] for i, a in ref_rows]))
