"""``twin track`` and ``twin score``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import numpy as np
import typer
from rich.table import Table

from twin.cli.common import console, print_json, require
from twin.errors import TwinError

if TYPE_CHECKING:
    from twin.tracking.tracks import Tracks

ThresholdOption = Annotated[
    float, typer.Option("--threshold", help="Binarisation threshold θ (DN).")
]
ScalingOption = Annotated[
    str, typer.Option("--scaling", help="px → mm: projection (exact) or lut (s(D), Eq. (3.12)).")
]

SubsetOption = Annotated[
    int | None,
    typer.Option("--subset-px", help="DIC subset side, odd (default: the ROI's shorter side)."),
]
SearchOption = Annotated[
    int,
    typer.Option("--search-px", help="DIC integer search ± px around the last displacement."),
]
ReferenceOption = Annotated[
    str,
    typer.Option("--reference", help="DIC reference: first frame, or incremental."),
]
StepOption = Annotated[
    int | None,
    typer.Option(
        "--step",
        help="DIC: a grid of subsets this many px apart in each ROI (ids ROI·1000 + k).",
    ),
]
PolarityOption = Annotated[
    str,
    typer.Option(
        "--polarity",
        help="External frames: targets bright (cubes, LEDs) or dark (printed dots) on "
        "their surround, or auto (read from the first frame).",
    ),
]
BitDepthOption = Annotated[
    int | None,
    typer.Option(
        "--bit-depth",
        min=1,
        max=16,
        help="External frames: bits of the data in a deeper file (12-bit data in 16-bit "
        "PNGs): saturation at 2^N − 1 (default: the file's depth).",
    ),
]
CameraOption = Annotated[
    Path | None,
    typer.Option(
        "--camera",
        help="Camera file (twin camera calibrate): positions undistorted before px → mm.",
    ),
]
RoundTripOption = Annotated[
    bool,
    typer.Option(
        "--forward-backward",
        help="DIC: register every accepted match back into its reference and flag the "
        "sample inconsistent where the round trip misses its start by more than 1 px.",
    ),
]
UffOutOption = Annotated[
    Path | None,
    typer.Option(
        "--uff",
        help="Also write the displacements here as Universal File Format time responses "
        "(58, one per marker axis; metres for a run, pixels for footage).",
    ),
]
ShapeOption = Annotated[
    str,
    typer.Option(
        "--shape",
        help="DIC subset shape function: affine (first order) or quadratic (second order: "
        "a displacement that curves within a subset).",
    ),
]
PrefilterOption = Annotated[
    float,
    typer.Option(
        "--prefilter-px",
        help="DIC: σ (px) of the Gaussian pre-filter against interpolation bias (0: off).",
    ),
]


SourceArgument = Annotated[
    Path,
    typer.Argument(help="A rendered run folder, an image folder, a video, a .cih or a .cine file."),
]
RoisOption = Annotated[
    Path | None, typer.Option("--rois", help="ROI file (JSON) for external frames.")
]
TracksOutOption = Annotated[
    Path | None,
    typer.Option("--out", help="Tracks table, .csv or .parquet (default RUN/tracks.csv)."),
]
TrackThresholdOption = Annotated[
    float | None,
    typer.Option(
        "--threshold",
        help="Binarisation threshold θ (DN; default 10 for a rendered run, Otsu's level of "
        "the first frame's ROIs for external frames).",
    ),
]
MethodOption = Annotated[
    str,
    typer.Option(
        "--method",
        help="binary [Eqs. (3.7)–(3.11)], weighted, ellipse (a conic fitted to the "
        "iso-contour at θ), or dic (ZNCC facets).",
    ),
]
FiducialOption = Annotated[
    int | None,
    typer.Option("--fiducial", help="Marker id for ego-motion compensation [Eq. (4.1)]."),
]
MinZnccOption = Annotated[float, typer.Option("--min-zncc", help="DIC: least ZNCC accepted.")]
FpsOption = Annotated[
    float | None,
    typer.Option("--fps", help="Frame rate of external frames (default: from the file)."),
]


def track_command(
    source: SourceArgument,
    rois: RoisOption = None,
    out: TracksOutOption = None,
    threshold_dn: TrackThresholdOption = None,
    method: MethodOption = "binary",
    scaling: ScalingOption = "projection",
    fiducial: FiducialOption = None,
    subset_px: SubsetOption = None,
    search_px: SearchOption = 10,
    reference: ReferenceOption = "first",
    min_zncc: MinZnccOption = 0.8,
    prefilter_px: PrefilterOption = 1.0,
    step_px: StepOption = None,
    fps: FpsOption = None,
    polarity: PolarityOption = "auto",
    bit_depth: BitDepthOption = None,
    camera: CameraOption = None,
    forward_backward: RoundTripOption = False,
    shape: ShapeOption = "affine",
    uff: UffOutOption = None,
) -> None:
    """Marker centroids in every frame → a tidy CSV (time, marker, axis, px, mm, flags).

    Synopsis: twin track RUN_DIR [--threshold θ] [--method binary|weighted] [--fiducial ID]

    Binarised-moment (Eqs. 3.7–3.11) or intensity-weighted centroids of every marker in a
    rendered run, ROIs from the predicted images

    Writes `RUN_DIR/tracks.csv` (or `--out X.parquet`; columns time_s, frame, marker, axis,
    position_px, px, mm, flags)

    Pixels → mm through each marker's projection (signed, slant-compensated scaling
    factors); `--fiducial` subtracts a reference marker's motion (Eq. 4.1)

    Synopsis: twin track FRAMES --rois FILE --out TRACKS [--method binary|weighted|dic]
    [--subset-px N] [--search-px M] [--reference first|incremental] [--min-zncc Z]
    [--prefilter-px S] [--step P] [--shape affine|quadratic] [--fps F]

    The same on real footage: image frames, a video, a Photron `.cih`/`.mraw` or a Phantom
    `.cine` at its depth (saturation at 2^bits − 1; `--bit-depth N` for data stored deeper)

    ROIs from a JSON list of `{marker_id, x0, y0, width, height}` with optional per-ROI
    `subset_px`, `search_px`, `step_px` and `group` (ROIs declared to move together: DIC
    flags a member > 2 px from its group's median `ambiguous`); unknown keys refused

    `dic`: a subset centred on each ROI (`--subset-px`, default the ROI's shorter side),
    an integer ZNCC search of ±`--search-px` around the last displacement, IC-GN on a cubic
    B-spline after a Gaussian pre-filter (`--prefilter-px`, default 1 px), against the first
    frame or an incremental reference; `--shape quadratic` adds second derivatives to the
    warp (a 60 px-wavelength sine in 31 px subsets: gain 0.98, affine 0.63); `--step P` a
    grid P px apart (ids ROI·1000 + k), measured reliability-guided (Pan 2009)

    Every sample that cannot be believed is flagged (`low_correlation`, `search_edge`,
    `ill_conditioned` — the axis along an edge NaN —, `ambiguous`, `inconsistent` — a grid
    subset its neighbours contradict, or a failed `--forward-backward` round trip —,
    `saturated`, `lost`), each counted in the summary line; docs/tracking.md

    `time_s` from the `.cih`/`.cine` or the video (`--fps` otherwise); `.parquet` TRACKS as
    Parquet, else CSV; `--uff FILE` also as UFF 58 time responses (m for a run, px for
    footage; lost samples filled and counted, channels under 90 % valid left out, said)

    `--camera FILE` (from `twin camera calibrate`, at the frames' full resolution): every
    position undistorted before its displacement (and, for a run, before pixels → mm)
    """
    from twin.jobs.track import is_run

    method = _checked(threshold_dn, method, fps, scaling, uff)
    if is_run(source):
        settings = (threshold_dn, method, fiducial, scaling, camera)
        tracks, dest = _run_folder(source, out, settings, uff)
    else:
        settings = (subset_px, search_px, reference, min_zncc, prefilter_px, step_px)
        dic = _dic_options(*settings, forward_backward, shape) if method == "dic" else None
        reading = (polarity, bit_depth, camera, fps)
        tracks, dest = _external(source, rois, out, method, threshold_dn, dic, reading, uff)
    _report(tracks, dest)


def _report(tracks, dest) -> None:
    """The summary: markers, frames, flags' counts, where written; the markers valid in
    fewer than 90 % of the frames (:func:`_weak_markers`)."""
    n, t = len(tracks.marker_ids), len(tracks.frame_index)
    console.print(f"tracked {n} markers in {t} frames ({_flag_counts(tracks.flags)}) → {dest}")
    weak = _weak_markers(tracks)
    if weak:
        console.print(weak)


def _checked(
    threshold_dn: float | None, method: str, fps: float | None, scaling: str, uff: Path | None
) -> str:
    """``twin track``'s options checked (one line naming the option); the method, lower
    case."""
    if uff is not None:
        require(not uff.is_dir(), "--uff", f"{uff} is a folder: name a .uff file")
        require(uff.parent.is_dir(), "--uff", f"{uff.parent} is not a folder")
    positive = threshold_dn is None or threshold_dn >= 0
    require(positive, "--threshold", f"must be >= 0 (got {threshold_dn})")
    method = method.lower()
    known = method in ("binary", "weighted", "ellipse", "dic")
    require(known, "--method", f"{method!r}: not binary|weighted|ellipse|dic")
    require(fps is None or fps > 0, "--fps", f"must be > 0 (got {fps})")
    require(scaling in ("projection", "lut"), "--scaling", f"{scaling!r} is not projection or lut")
    return method


def _run_folder(source: Path, out: Path | None, settings: tuple, uff: Path | None):
    """Track a rendered run (θ = 10 DN unless given) into ``out`` (default RUN/tracks.csv)
    with pixels and millimetres; the tracks and where they went."""
    from twin.jobs.track import track_run, write_tracks

    threshold_dn, method, fiducial, scaling, camera = settings
    theta = 10.0 if threshold_dn is None else threshold_dn
    tracks, d_px, d_m, scene = track_run(
        source, threshold_dn=theta, method=method, fiducial=fiducial, scaling=scaling, camera=camera
    )
    dest = out or source / "tracks.csv"
    write_tracks(dest, tracks, scene.camera.frame_rate_hz, d_px, d_m)
    if uff is not None:
        _tracks_uff(uff, tracks, scene.camera.frame_rate_hz, d_px, d_m)
    return tracks, dest


def _tracks_uff(path: Path, tracks, rate: float | None, d_px, d_m) -> None:
    """``--uff``: the displacements as UFF 58, each channel not written whole named."""
    from twin.jobs.track import write_tracks_uff

    for note in write_tracks_uff(path, tracks, rate, d_px, d_m):
        console.print(f"{path}: {note}")
    unit = "m" if d_m is not None else "px"
    console.print(f"wrote {len(tracks.marker_ids) * 2} time responses ({unit}) to {path}")


def _dic_options(
    subset_px, search_px, reference, min_zncc, prefilter_px, step_px, round_trip, shape
):
    """The DIC options of ``twin track --method dic``, checked."""
    from twin.tracking.dic import DicOptions

    dic = DicOptions(
        subset_px=subset_px,
        search_px=search_px,
        reference=reference,
        min_zncc=min_zncc,
        prefilter_sigma_px=prefilter_px,
        step_px=step_px,
        forward_backward=round_trip,
        shape=shape,
    )
    dic.check()
    return dic


def _external(source: Path, rois, out, method, threshold_dn, dic, reading, uff=None):
    """Track external footage into ``out`` (pixels only); the tracks and where they went."""
    from twin.jobs.track import write_tracks
    from twin.tracking.sources import source_frame_rate

    if rois is None:
        raise TwinError(f"{source}: --rois: needed for frames that are not a rendered run")
    if out is None:
        raise TwinError(f"{source}: --out: name the tracks file")
    if out.is_dir():
        raise TwinError(f"--out: {out} is a folder: name a .csv or .parquet file")
    if not out.parent.is_dir():
        raise TwinError(f"--out: {out.parent} is not a folder")
    rate = reading[3] or source_frame_rate(source)
    if uff is not None and rate is None:  # before any tracking
        raise TwinError(f"--uff {uff}: the frame rate of {source} is unknown (give --fps)")
    tracks = _track_external(source, rois, method, threshold_dn, dic, reading)
    if reading[2] is not None:  # positions as an ideal pinhole would see them
        from twin.tracking.camera_calibration import load_camera, undistort_tracks
        from twin.tracking.sources import iter_frames

        shape = next(iter_frames(source))[1].shape[:2]
        tracks = undistort_tracks(tracks, load_camera(reading[2]), shape)
    uv = np.stack([tracks.x_px, tracks.y_px], axis=-1)
    d_px = uv - uv[:1]  # from the first frame (NaN where it was lost)
    if rate is None:  # said, not silently left out
        console.print(
            f"no frame rate in {source} (an image folder, or a record rate of 0): "
            "time_s is left empty — give --fps"
        )
    write_tracks(out, tracks, rate, d_px, None)
    if uff is not None:
        _tracks_uff(uff, tracks, rate, d_px, None)
    return tracks, out


def _depth(source: Path, first, bit_depth: int | None) -> int:
    """The footage's bit depth: ``--bit-depth`` when given (within the file's container,
    and no pixel of the first frame above it), else the file's own."""
    from twin.tracking.sources import source_bit_depth

    bits = source_bit_depth(source, first[1])
    if bit_depth is None:
        return bits
    if bit_depth > bits:
        raise TwinError(f"--bit-depth: {bit_depth} exceeds the {bits}-bit file {source.name}")
    if int(first[1].max()) > 2**bit_depth - 1:
        raise TwinError(
            f"--bit-depth: frame {first[0]} of {source.name} holds {int(first[1].max())} DN, "
            f"above the {2**bit_depth - 1} of {bit_depth}-bit data"
        )
    return bit_depth


def _track_external(
    source: Path, rois: Path, method: str, threshold_dn: float | None, dic, reading: tuple
) -> Tracks:
    """Track real footage (frames, video, .cih) in the ROIs of a JSON file, at the
    footage's own bit depth (a 12-bit recording saturates at 4095 DN); dark targets on the
    inverted frames, θ from Otsu where not given (:mod:`twin.tracking.polarity`)."""
    from dataclasses import replace

    from twin.tracking.polarity import frames_polarity, invert, otsu_threshold, rois_pixels
    from twin.tracking.rois import load_rois, overlapping
    from twin.tracking.sources import describe_source, iter_frames
    from twin.tracking.track import track

    polarity, bit_depth = reading[:2]
    frames = iter_frames(source)
    first = next(frames)
    roi_list = load_rois(rois, first[1].shape)
    for a, b in overlapping(roi_list):
        console.print(f"warning: ROIs of markers {a} and {b} overlap")
    bits = _depth(source, first, bit_depth)
    saturation_dn = 2**bits - 1
    console.print(f"read {describe_source(source)}: {bits}-bit (saturation at {saturation_dn} DN)")
    if dic is not None:
        from twin.tracking.borders import describe_borders, picture_box

        dic = replace(dic, saturation_dn=saturation_dn)
        borders = describe_borders(picture_box(first[1]), first[1].shape)
        if borders:
            console.print(
                f"black borders around the picture ({borders}): DIC measures inside them; "
                "a subset that reaches them is lost"
            )

    def chained():
        yield first
        for k, f in frames:
            if bit_depth is not None and int(f.max()) > saturation_dn:
                raise TwinError(
                    f"--bit-depth: frame {k} of {source.name} holds {int(f.max())} DN, "
                    f"above the {saturation_dn} of {bits}-bit data"
                )
            yield k, f

    if dic is not None:
        from twin.tracking.dic import track_dic

        return track_dic(chained(), roi_list, options=dic)
    kind = frames_polarity(first[1], roi_list, polarity)
    if kind == "dark":  # measured on full scale − I: a pixel clipped at black (0) flags it
        source_frames = ((k, invert(f, saturation_dn)) for k, f in chained())
        theta = None if threshold_dn is None else saturation_dn - threshold_dn
    else:
        source_frames, theta = chained(), threshold_dn
    first_seen = invert(first[1], saturation_dn) if kind == "dark" else first[1]
    if theta is None:
        theta = otsu_threshold(rois_pixels(first_seen, roi_list), saturation_dn)
    shown = theta if kind == "bright" else saturation_dn - theta
    console.print(
        f"{kind} targets, θ = {shown:g} DN"
        + (" (Otsu's level of the first frame's ROIs)" if threshold_dn is None else "")
        + (": pixels darker than θ are the target" if kind == "dark" else "")
    )
    return track(
        source_frames, roi_list, threshold_dn=theta, method=method, saturation_dn=saturation_dn
    )


def _weak_markers(tracks, shown: int = 5) -> str:
    """'valid in < 90 % of the frames: marker 2 0 % (ill_conditioned), …' for the markers
    (at most ``shown``, the worst first) whose position is measured on both axes in fewer
    than 90 % of the frames, with each one's most frequent flag; '' where none is."""
    from collections import Counter

    from twin.tracking.centroid import FLAG_NAMES

    valid = (np.isfinite(tracks.x_px) & np.isfinite(tracks.y_px)).mean(axis=0)
    weak = [j for j in np.argsort(valid, kind="stable") if valid[j] < 0.9]
    parts = []
    for j in weak[:shown]:
        common = Counter(int(f) for f in tracks.flags[:, j] if f).most_common(1)
        why = "+".join(n for b, n in FLAG_NAMES.items() if common and common[0][0] & b)
        share = f"marker {tracks.marker_ids[j]} {100 * valid[j]:.0f} %"
        parts.append(share + (f" ({why})" if why else ""))
    if not parts:
        return ""
    more = f" and {len(weak) - shown} more" if len(weak) > shown else ""
    return "valid in < 90 % of the frames: " + ", ".join(parts) + more


def _flag_counts(flags: np.ndarray) -> str:
    """'12 flagged samples: 8 low_correlation, 4 search_edge' (or 'no flagged sample')."""
    from twin.tracking.centroid import FLAG_NAMES

    n = int((flags != 0).sum())
    if not n:
        return "no flagged sample"
    parts = [f"{int((flags & bit != 0).sum())} {name}" for bit, name in FLAG_NAMES.items()]
    return f"{n} flagged samples: " + ", ".join(p for p in parts if not p.startswith("0 "))


def score_command(
    run: Annotated[Path, typer.Argument(help="A rendered run folder (twin render).")],
    threshold_dn: ThresholdOption = 10.0,
    scaling: ScalingOption = "projection",
    as_json: Annotated[bool, typer.Option("--json", help="Print JSON.")] = False,
) -> None:
    """Track a rendered run and score it against its ground truth (per marker and axis).

    Synopsis: twin score RUN_DIR [--json]

    Tracks a rendered run and scores it against its ground truth: per marker and axis
    `rmse_mm`, `max_error_mm`, `bias_mm`, `noise_mm`, `rmse_px`, flagged frames

    Writes `score.json` and `score.png` (tracked against true)
    """
    from twin.jobs.track import score_run

    require(scaling in ("projection", "lut"), "--scaling", f"{scaling!r} is not projection or lut")
    result = score_run(run, threshold_dn=threshold_dn, scaling=scaling)
    if as_json:
        print_json(result)
        return
    table = Table(title=f"{run}: tracked against true displacement ({result['frames']} frames)")
    for col in ("marker", "axis", "RMSE mm", "max mm", "bias mm", "noise mm", "RMSE px", "flagged"):
        table.add_column(col, justify="right")
    for r in result["markers"]:
        f = lambda v, p=4: "-" if v is None else f"{v:.{p}f}"  # noqa: E731
        table.add_row(
            str(r["marker"]),
            r["axis"],
            f(r["rmse_mm"]),
            f(r["max_error_mm"]),
            f(r["bias_mm"]),
            f(r["noise_mm"]),
            f(r["rmse_px"], 3),
            str(r["flagged"]),
        )
    console.print(table)
    console.print(f"wrote {run / 'score.json'} and {run / 'score.png'}")
