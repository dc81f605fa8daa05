"""``twin analyze``: modal identification of a tracks table."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.table import Table

from twin.cli.common import console, print_json, require


def analyze_command(
    tracks: Annotated[Path, typer.Argument(help="Tracks table (CSV or Parquet) from twin track.")],
    fs: Annotated[float, typer.Option("--fs", help="Sample (frame) rate, Hz.")],
    start: Annotated[float, typer.Option("--start", help="Skip this many seconds first.")] = 0.0,
    block_rows: Annotated[int, typer.Option("--block-rows", help="SSI block rows.")] = 40,
    max_order: Annotated[int, typer.Option("--max-order", help="Largest model order.")] = 60,
    scene: Annotated[
        Path | None,
        typer.Option(
            "--scene",
            help="Scene of the tracks: adds FE frequencies and MAC, and "
            "torsion channels for dual-side layouts.",
        ),
    ] = None,
    plots: Annotated[
        Path | None,
        typer.Option("--plots", help="Write spectra, stabilisation and shape PNGs here."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list.")] = False,
) -> None:
    """Natural frequencies, damping, direction and shapes by SSI-cov (stable poles)."""
    from twin.analysis.identify import identify_modes, read_tracks

    require(fs > 0, "--fs", f"must be > 0 (got {fs:g})")
    require(block_rows >= 2, "--block-rows", f"must be >= 2 (got {block_rows})")
    require(max_order >= 2, "--max-order", f"must be >= 2 (got {max_order})")
    data, chans, unit = read_tracks(tracks)
    sc, names, twist = None, [], None
    if scene is not None:
        from twin.analysis.identify import torsion_channels
        from twin.scene.io import load_scene

        sc = load_scene(scene)
        twist, names = torsion_channels(data, chans, sc)
        vert = [j for j, c in enumerate(chans) if c[1] == "vertical"]
        if names and vert:
            # skip a twist that is only measurement noise (e.g. a symmetric tap)
            half_width = 0.5 * sc.structure.width_m if sc.structure else 0.15
            if np.nanstd(twist * half_width) < 0.05 * np.nanstd(data[:, vert]):
                names = []
        if names:
            console.print(
                f"{len(names)} torsion channels from the two sides"
            ) if not as_json else None
    diagram: list = []
    modes = identify_modes(
        data,
        chans,
        fs,
        start_s=start,
        block_rows=block_rows,
        max_order=max_order,
        diagram=diagram,
    )
    if sc is not None:
        from twin.analysis.identify import compare_with_fe

        compare_with_fe(modes, sc)
        if names:
            tor = identify_modes(
                twist, names, fs, start_s=start, block_rows=block_rows, max_order=max_order
            )
            for m in tor:
                m["direction"] = "torsion"
            modes = sorted(modes + tor, key=lambda m: m["frequency_hz"])
    if plots is not None:
        from twin.analysis.plots import save_field_plots, save_plots

        written = save_plots(plots, data[round(start * fs) :], chans, fs, modes, diagram)
        more, events = save_field_plots(plots, data, chans, fs, sc)
        written += more
        if not as_json:
            console.print("wrote " + ", ".join(str(f) for f in written))
            for e in events:
                verdict = "pass" if e["passes"] else "FAIL"
                console.print(
                    f"event at {e['time_s']:.1f} s: {e['peak_mm']:.3f} mm against "
                    f"{e['limit_mm']:.1f} mm (span/800): {verdict}"
                )
    if as_json:
        print_json(modes)
        return
    table = Table(title=f"{tracks}: {len(chans)} channels ({unit}), SSI-cov")
    for col in ("mode", "frequency Hz", "damping", "direction", "stable poles", "FE Hz", "MAC"):
        table.add_column(col, justify="right")
    for i, m in enumerate(modes, 1):
        table.add_row(
            str(i),
            f"{m['frequency_hz']:.3f}",
            f"{m['damping_ratio']:.4f}",
            m["direction"],
            str(m["stable_poles"]),
            f"{m['fe_frequency_hz']:.3f}" if "fe_frequency_hz" in m else "-",
            f"{m['mac']:.3f}" if "mac" in m else "-",
        )
    console.print(table)
