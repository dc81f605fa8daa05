"""The ground truth of a simulated record: what the structure did, on disk and back.

Five stages (render, tracking, validate, dataset, jobs) read it; it depends on nothing but
numpy and :mod:`twin.fileio`.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twin.fileio import atomic_write


@dataclass(frozen=True)
class GroundTruth:
    """What the structure did: sampled at the camera's frame times t_k = k / fps."""

    times_s: np.ndarray  # (T,)
    marker_ids: np.ndarray  # (M,)
    marker_rest_m: np.ndarray  # (M, 3) world positions at rest
    marker_displacement_m: np.ndarray  # (T, M, 3)
    modal_coordinates: np.ndarray  # (T, n)
    frequencies_hz: np.ndarray
    kinds: tuple[str, ...]
    damping_ratios: np.ndarray
    node_displacement_m: np.ndarray | None  # (T, N, 3) or None when too large
    sensors: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    @property
    def marker_positions_m(self) -> np.ndarray:
        return self.marker_rest_m[None] + self.marker_displacement_m


def _write_npz(gt: GroundTruth, tmp: str) -> None:
    arrays = {k: v for k, v in vars(gt).items() if isinstance(v, np.ndarray)}
    arrays["kinds"] = np.array(gt.kinds)
    for name, (ts, vals) in gt.sensors.items():
        arrays[f"sensor_{name}_times_s"] = ts
        arrays[f"sensor_{name}_values"] = vals
    with open(tmp, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def _write_markers_csv(gt: GroundTruth, tmp: str) -> None:
    t, m = gt.marker_displacement_m.shape[:2]
    ids = np.repeat(gt.marker_ids[None, :], t, axis=0).ravel()
    times = np.repeat(gt.times_s, m)
    d = gt.marker_displacement_m.reshape(-1, 3) * 1e3
    np.savetxt(
        tmp,
        np.column_stack([times, ids, d]),
        delimiter=",",
        fmt=["%.6f", "%d", "%.6e", "%.6e", "%.6e"],
        header="time_s,marker,dx_mm,dy_mm,dz_mm",
        comments="",
    )


def _write_modes_json(gt: GroundTruth, tmp: str) -> None:
    rows = [
        {"mode": i + 1, "frequency_hz": float(f), "kind": k, "damping_ratio": float(z)}
        for i, (f, k, z) in enumerate(
            zip(gt.frequencies_hz, gt.kinds, gt.damping_ratios, strict=True)
        )
    ]
    Path(tmp).write_text(json.dumps(rows, indent=2))


def save_ground_truth(gt: GroundTruth, out_dir: str | os.PathLike[str]) -> list[Path]:
    """Write ``ground_truth.npz``, ``markers.csv`` and ``modes.json`` into ``out_dir``.

    Parameters
    ----------
    gt : GroundTruth
        The record to write.
    out_dir : path-like
        Folder (created when missing).

    Returns
    -------
    list of Path
        The files written, each atomically (an interrupted run leaves no half-written file).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [
        atomic_write(out / "ground_truth.npz", lambda tmp: _write_npz(gt, tmp)),
        atomic_write(out / "markers.csv", lambda tmp: _write_markers_csv(gt, tmp)),
        atomic_write(out / "modes.json", lambda tmp: _write_modes_json(gt, tmp)),
    ]


def load_ground_truth(folder: str | os.PathLike[str]) -> GroundTruth:
    """Read the ``ground_truth.npz`` that :func:`save_ground_truth` wrote into ``folder``
    (node displacements and sensor records are not read back)."""
    data = np.load(Path(folder) / "ground_truth.npz")
    return GroundTruth(
        times_s=data["times_s"],
        marker_ids=data["marker_ids"],
        marker_rest_m=data["marker_rest_m"],
        marker_displacement_m=data["marker_displacement_m"],
        modal_coordinates=data["modal_coordinates"],
        frequencies_hz=data["frequencies_hz"],
        kinds=tuple(data["kinds"]),
        damping_ratios=data["damping_ratios"],
        node_displacement_m=None,
    )
