"""Universal File Format (UFF) out and back: the modal-testing world's exchange format.

ARTeMIS, MEscope, pyOMA2 users and SDyPy exchange geometry, mode shapes and time series as
UFF datasets (read and written here through pyuff, SDyPy's implementation):

- **164** the unit system: SI (metre, newton, second), so every length in the file is in
  metres;
- **2411** the nodes: one per marker, its id the marker's, its (x, y, z) the marker's
  position in the scene's world frame (x lateral, y up, z along the bridge), m;
- **55** one per credible mode ("normal mode", 3-DOF translation, displacement): the
  frequency (Hz), the viscous damping ratio, and the shape at each marker — image lateral
  motion as the global X component, vertical as Y, Z zero (a camera in front of the bridge
  does not see motion along it);
- **58** one per marker axis (a time response): evenly sampled from the record's first
  frame at 1 / frame rate, the displacement in metres (or pixels, where a record has no
  scale: length exponent 0, unit label "px"), response node the marker, direction +X
  lateral or +Y vertical; a lost sample is NaN.

UFF modes are read back by :func:`twin.scene.modal_file.read_modal_file` (a modal
structure's file), time responses by :func:`read_uff_tracks`. The ASCII forms are written
(frequencies, damping and time base with six significant digits, the 58 ordinates in
double precision); every file is written atomically.

References
----------
.. [1] Structural Dynamics Research Lab, University of Cincinnati, "Universal File
   Format" dataset descriptions 15, 55, 58, 164, 2411.
.. [2] SDyPy / pyuff, https://github.com/ladisk/pyuff.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from twin.errors import TwinError
from twin.fileio import atomic_write

if TYPE_CHECKING:
    from twin.scene.models import Scene

#: The image axes and their UFF global directions (1: +X, 2: +Y).
AXIS_DIRECTION = {"lateral": 1, "vertical": 2}
_DIRECTION_AXIS = {v: k for k, v in AXIS_DIRECTION.items()}
#: UFF specific data types: displacement, time.
_DISPLACEMENT, _TIME = 8, 17


def _units() -> dict:
    import pyuff

    return pyuff.prepare_164(
        units_code=1,
        units_description="SI: m, N, s",
        temp_mode=2,
        length=1.0,
        force=1.0,
        temp=1.0,
        temp_offset=273.15,
    )


def _nodes(geometry: dict[int, tuple[float, float, float]]) -> dict:
    import pyuff

    ids = sorted(geometry)
    xyz = np.array([geometry[i] for i in ids], float).reshape(-1, 3)
    return pyuff.prepare_2411(
        node_nums=np.array(ids, int),
        def_cs=np.zeros(len(ids), int),
        disp_cs=np.zeros(len(ids), int),
        color=np.ones(len(ids), int),
        x=xyz[:, 0],
        y=xyz[:, 1],
        z=xyz[:, 2],
    )


def mode_datasets(modes, geometry: dict[int, tuple[float, float, float]] | None) -> list[dict]:
    """The 164, 2411 (where ``geometry`` is given: marker id → (x, y, z) m) and one 55 per
    mode of ``modes`` (:class:`twin.analysis.identify.IdentifiedMode`), in that order; a
    mode with no lateral or vertical component (found only in a dual-side layout's twist
    channels) is left out: a 55 here holds translations."""
    import pyuff

    out = [_units()] + ([_nodes(geometry)] if geometry else [])
    # a mode seen only in a dual-side layout's twist channels has no translation shape
    modes = [m for m in modes if any(set(a) & set(AXIS_DIRECTION) for a in m.shape.values())]
    for n, m in enumerate(modes, 1):
        ids = sorted(int(k) for k in m.shape)
        comp = np.zeros((len(ids), 3))
        for i, k in enumerate(ids):
            for axis, v in m.shape[str(k)].items():
                if axis in AXIS_DIRECTION:
                    comp[i, AXIS_DIRECTION[axis] - 1] = v
        out.append(
            pyuff.prepare_55(
                id1=f"twin: credible mode {n}",
                id2=f"{m.frequency_hz:.6g} Hz, damping {m.damping_ratio:.4g}, {m.direction}",
                id3="SSI-cov",
                id4="NONE",
                id5="NONE",
                model_type=1,
                analysis_type=2,
                data_ch=2,
                spec_data_type=_DISPLACEMENT,
                data_type=2,
                n_data_per_node=3,
                r1=comp[:, 0],
                r2=comp[:, 1],
                r3=comp[:, 2],
                node_nums=np.array(ids, int),
                load_case=1,
                mode_n=n,
                modal_m=0.0,
                freq=float(m.frequency_hz),
                modal_damp_vis=float(m.damping_ratio),
                modal_damp_his=0.0,
            )
        )
    return out


def track_datasets(
    data: np.ndarray, channels: list[tuple[int, str]], frame_rate_hz: float, unit: str,
    *, start_s: float = 0.0,
) -> tuple[list[dict], list[str]]:  # fmt: skip
    """The 164 and one 58 per (marker, axis) channel of ``data`` ((T, C), in ``unit``: "m"
    or "px"), sampled at ``frame_rate_hz`` from ``start_s``, and a note per channel that
    is not written whole. A 58 holds no missing value (pyuff writes NaN as 0.0): a channel
    with lost samples is written with them filled linearly between its neighbours and the
    count in its ID line 3 (and the note), one with too few valid samples
    (:data:`twin.analysis.channels.MIN_VALID_FRACTION`) is left out; torsion or other
    channels that are not an image axis are left out."""

    from twin.analysis.channels import MIN_VALID_FRACTION, filled_linearly

    if unit not in ("m", "px"):
        raise TwinError(f"UFF tracks: unit {unit!r} is not m or px")
    out, notes = [_units()], []
    n = len(data)
    for j, (marker, axis) in enumerate(channels):
        if axis not in AXIS_DIRECTION:
            continue
        y, lost = filled_linearly(data[:, j])
        if lost.mean() >= 1 - MIN_VALID_FRACTION:
            notes.append(f"marker {marker} {axis}: {lost.sum()} of {n} samples lost: not written")
            continue
        if lost.any():
            notes.append(
                f"marker {marker} {axis}: {lost.sum()} of {n} samples lost, filled linearly"
            )
        id3 = f"{lost.sum()} of {n} samples lost, filled linearly" if lost.any() else "complete"
        out.append(_time_response(marker, axis, y, frame_rate_hz, unit, start_s, id3))
    return out, notes


#: The 58's fields a displacement time response leaves unused (no denominator, no z axis;
#: no force or temperature in its units).
_UNUSED_58 = {
    **{f"{ax}_{k}_unit_exp": 0 for ax in ("abscissa", "ordinate") for k in ("force", "temp")},
    **{f"orddenom_{k}": 0 for k in ("spec_data_type", "len_unit_exp", "force_unit_exp")},
    "orddenom_temp_unit_exp": 0,
    "orddenom_axis_units_lab": "NONE",
    **{f"z_axis_{k}": 0 for k in ("spec_data_type", "len_unit_exp", "force_unit_exp")},
    "z_axis_temp_unit_exp": 0,
    "z_axis_axis_units_lab": "NONE",
    "z_axis_value": 0.0,
}


def _time_response(
    marker: int, axis: str, y: np.ndarray, frame_rate_hz: float, unit: str, start_s: float, id3: str
) -> dict:
    """One channel's dataset 58 (time response, double precision, even abscissa)."""
    import pyuff

    n = len(y)
    return pyuff.prepare_58(
        id1=f"twin: marker {marker} {axis} displacement",
        id2="time response",
        id3=id3,
        id4="NONE",
        id5="NONE",
        func_type=1,
        ver_num=0,
        load_case_id=0,
        rsp_ent_name="marker",
        rsp_node=int(marker),
        rsp_dir=AXIS_DIRECTION[axis],
        ref_ent_name="NONE",
        ref_node=0,
        ref_dir=0,
        ord_data_type=4,
        num_pts=n,
        abscissa_spacing=1,
        abscissa_min=float(start_s),
        abscissa_inc=1.0 / frame_rate_hz,
        abscissa_spec_data_type=_TIME,
        abscissa_len_unit_exp=0,
        abscissa_axis_units_lab="s",
        ordinate_spec_data_type=_DISPLACEMENT,
        ordinate_len_unit_exp=1 if unit == "m" else 0,
        ordinate_axis_units_lab=unit,
        data=y,
        x=float(start_s) + np.arange(n) / frame_rate_hz,
        **_UNUSED_58,
    )


def marker_geometry(scene: Scene) -> dict[int, tuple[float, float, float]]:
    """Every marker's position (x, y, z) in the scene's world frame, m, by id."""
    return {int(m.id): tuple(float(c) for c in m.position_m) for m in scene.markers}


def write_uff(path: str | os.PathLike[str], datasets: list[dict]) -> Path:
    """Write ``datasets`` (pyuff dicts) as one ASCII UFF file, atomically."""
    import pyuff

    def write(tmp: str) -> None:
        Path(tmp).unlink(missing_ok=True)  # pyuff refuses to overwrite an existing file
        pyuff.UFF(tmp).write_sets(datasets, mode="add")

    return atomic_write(path, write)


def _read_sets(path: str | os.PathLike[str]) -> list[dict]:
    """Every dataset of a UFF file, or a one-line error naming it."""
    import pyuff

    p = Path(path)
    if not p.is_file():
        raise TwinError(f"{p}: no such UFF file")
    try:
        sets = pyuff.UFF(str(p)).read_sets()
    except Exception as exc:  # pyuff raises bare Exception on a malformed file
        raise TwinError(f"{p}: not a readable UFF file ({type(exc).__name__}: {exc})") from None
    return [sets] if isinstance(sets, dict) else list(sets)


def read_uff_tracks(
    path: str | os.PathLike[str],
) -> tuple[np.ndarray, list[tuple[int, str]], float, str, float]:
    """The time responses (58) of a UFF file as channels: (T, C) data, (marker, axis) per
    channel, the frame rate (Hz), the unit ("m", or the file's label) and the first
    sample's time (s). All channels must share one time base (one line otherwise)."""
    sets = [s for s in _read_sets(path) if s.get("type") == 58 and s.get("func_type") == 1]
    if not sets:
        raise TwinError(f"{path}: no time-response dataset (UFF 58, function type 1)")
    base = {(len(s["data"]), float(s["abscissa_inc"]), float(s["abscissa_min"])) for s in sets}
    if len(base) > 1:
        raise TwinError(f"{path}: the time responses do not share one time base ({len(base)})")
    _, inc, t0 = base.pop()
    units = {str(s.get("ordinate_axis_units_lab", "")).strip() for s in sets}
    unit = units.pop() if len(units) == 1 else "mixed"
    chans = [
        (int(s["rsp_node"]), _DIRECTION_AXIS.get(int(s["rsp_dir"]), str(s["rsp_dir"])))
        for s in sets
    ]
    data = np.stack([np.asarray(s["data"], float) for s in sets], axis=1)
    return data, chans, 1.0 / inc, unit, t0
