"""``twin analyze``: modal identification of a tracks table."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import numpy as np
import typer
from rich.table import Table

from twin.cli.common import console, print_json, require

if TYPE_CHECKING:
    from twin.analysis.identify import Identification, IdentifiedMode
    from twin.scene.models import Scene


TracksArgument = Annotated[
    Path, typer.Argument(help="Tracks table (CSV or Parquet) from twin track.")
]
FsOption = Annotated[float, typer.Option("--fs", help="Sample (frame) rate, Hz.")]
StartOption = Annotated[
    float | None,
    typer.Option(
        "--start",
        help="Skip this many seconds first (default: just after the scene's tap, else 0).",
    ),
]
BlockRowsOption = Annotated[int, typer.Option("--block-rows", help="SSI block rows.")]
MaxOrderOption = Annotated[int, typer.Option("--max-order", help="Largest model order.")]
SceneOption = Annotated[
    Path | None,
    typer.Option(
        "--scene",
        help="Scene of the tracks: adds FE frequencies and MAC, and "
        "torsion channels for dual-side layouts.",
    ),
]
PlotsOption = Annotated[
    Path | None,
    typer.Option("--plots", help="Write spectra, stabilisation and shape PNGs here."),
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print a JSON list.")]
UffOption = Annotated[
    Path | None,
    typer.Option(
        "--uff",
        help="Write the credible modes here as Universal File Format (164, 2411 nodes "
        "with --scene, 55 per mode).",
    ),
]


def analyze_command(
    tracks: TracksArgument,
    fs_hz: FsOption,
    start: StartOption = None,
    block_rows: BlockRowsOption = 40,
    max_order: MaxOrderOption = 60,
    scene: SceneOption = None,
    plots: PlotsOption = None,
    as_json: JsonOption = False,
    uff: UffOption = None,
) -> None:
    """Natural frequencies, damping, direction and shapes by SSI-cov (stable poles).

    Synopsis: twin analyze TRACKS --fs HZ [--start S] [--scene SCENE] [--plots DIR] [--json]

    Modal identification of a tracks table by SSI-cov (exact leading singular vectors,
    stable poles clustered on frequency and shape): the *credible* modes (damping 0–10 %,
    modal phase collinearity ≥ 0.8, stable at ≥ 30 % of the model orders, frequency scatter
    ≤ 1 %, not a harmonic of a stronger mode, not a frame-rate sub-multiple, not a split of
    a better-supported mode; `docs/analysis.md`) with frequency ± spread, damping, MPC,
    direction, stable poles, and apart from them the *other poles* with why each is not
    credible (and, when SSI-cov finds no mode at all, why: the most stable poles any
    frequency holds against the 5 a mode needs — `twin run` lists it among the problems)

    `--json`: every mode with `credible` and `reason`

    `--scene` drops the fiducials, starts just after the tap (unless `--start`), adds each
    mode's nearest FE frequency, kind and MAC and the torsion channels of dual-side layouts
    — the same analysis and the same modes as `twin run`

    `--uff FILE`: the credible modes as UFF datasets (SI units 164; with `--scene` the
    markers' positions as nodes, 2411; one 55 per mode: frequency, damping ratio, the
    shape's lateral component as X and vertical as Y), for ARTeMIS, MEscope, pyOMA2 or
    SDyPy

    `--plots`: spectra with half-power damping, stabilisation diagram, shapes of the
    credible modes per chord, spectrogram (128-sample bins, 33 ms) and, with `--scene`, the
    Eq. 4.2 differential displacement against span/800 and span/1000 with pass/fail per
    event
    """
    from twin.analysis.identify import analyse_tracks, analysis_start_s, read_tracks

    require(fs_hz > 0, "--fs", f"must be > 0 (got {fs_hz:g})")
    require(block_rows >= 2, "--block-rows", f"must be >= 2 (got {block_rows})")
    require(max_order >= 2, "--max-order", f"must be >= 2 (got {max_order})")
    require(uff is None or not uff.is_dir(), "--uff", f"{uff} is a folder: name a .uff file")
    data, chans, unit = read_tracks(tracks)
    sc = None
    if scene is not None:
        from twin.scene.io import load_scene

        sc = load_scene(scene)
    opts = {"start_s": start, "block_rows": block_rows, "max_order": max_order, "unit": unit}
    found, n_torsion = analyse_tracks(data, chans, fs_hz, scene=sc, **opts)
    if n_torsion and not as_json:
        console.print(f"{n_torsion} torsion channels from the two sides")
    if uff is not None:
        _write_modes_uff(uff, found.credible, sc, quiet=as_json)
    if plots is not None:
        begin = analysis_start_s(sc) if start is None else start
        _write_plots(plots, data, chans, fs_hz, begin, found, sc, quiet=as_json)
    if as_json:
        print_json([m.to_dict() for m in found.modes])
    else:
        _print_identification(found, f"{tracks}", len(chans), unit)


def _print_identification(found: Identification, source: str, n_chans: int, unit: str) -> None:
    """The notes (every channel left out, every gap filled), the credible modes and the
    other poles (or why there is no mode at all)."""
    for note in found.notes:
        console.print(note)
    used = n_chans - sum("not analysed" in n for n in found.notes)
    _print_modes(
        found.credible, f"{source}: {used} of {n_chans} channels ({unit}), SSI-cov: identified"
    )
    if found.other:
        _print_others(found.other)
    elif why := found.none_reason():
        console.print(why)


def _write_modes_uff(path: Path, modes: list, scene: Scene | None, *, quiet: bool) -> None:
    from twin.analysis.uff import marker_geometry, mode_datasets, write_uff

    geometry = marker_geometry(scene) if scene is not None else None
    sets = mode_datasets(modes, geometry)
    write_uff(path, sets)
    if not quiet:
        where = "with the markers' positions" if geometry else "no geometry (give --scene)"
        written = sum(d["type"] == 55 for d in sets)
        twist = len(modes) - written  # seen in the twist channels only: no translation
        more = f"; {twist} torsion-only modes left out" if twist else ""
        console.print(f"wrote {written} credible modes to {path} ({where}{more})")


def _write_plots(
    folder: Path,
    data: np.ndarray,
    chans: list[tuple[int, str]],
    fs_hz: float,
    start: float,
    found: Identification,
    scene: Scene | None,
    *,
    quiet: bool,
) -> None:
    from twin.analysis.plots import save_field_plots, save_plots

    written = save_plots(
        folder, data[round(start * fs_hz) :], chans, fs_hz, found.modes, found.poles, scene
    )
    more, events = save_field_plots(folder, data, chans, fs_hz, scene)
    if quiet:
        return
    console.print("wrote " + ", ".join(str(f) for f in [*written, *more]))
    for e in events:
        if e["peak_mm"] is None:  # no number from the part of the event that survived
            console.print(f"event at {e['time_s']:.1f} s: no peak — {e['reason']}")
            continue
        verdict = "pass" if e["passes"] else "FAIL"
        console.print(
            f"event at {e['time_s']:.1f} s: {e['peak_mm']:.3f} mm against "
            f"{e['limit_mm']:.1f} mm (span/800): {verdict}"
        )


def _print_modes(modes: list[IdentifiedMode], title: str) -> None:
    table = Table(title=title)
    cols = ("mode", "frequency Hz", "± Hz", "damping", "MPC", "direction", "stable poles")
    for col in (*cols, "FE Hz", "MAC"):
        table.add_column(col, justify="right")
    for i, m in enumerate(modes, 1):
        table.add_row(
            str(i),
            f"{m.frequency_hz:.3f}",
            _num(m.frequency_std_hz, 3),
            f"{m.damping_ratio:.4f}",
            _num(m.mpc, 2),
            m.direction,
            str(m.stable_poles),
            _num(m.fe_frequency_hz, 3),
            _num(m.mac, 3),
        )
    console.print(table)
    if not modes:
        console.print("no credible mode")


def _print_others(modes: list[IdentifiedMode]) -> None:
    table = Table(title="other poles (not credible)")
    for col in ("frequency Hz", "damping", "direction", "why not"):
        table.add_column(col, justify="right" if col != "why not" else "left")
    for m in modes:
        table.add_row(f"{m.frequency_hz:.3f}", f"{m.damping_ratio:.4f}", m.direction, m.reason)
    console.print(table)


def _num(value: float | None, places: int) -> str:
    return "-" if value is None else f"{value:.{places}f}"
