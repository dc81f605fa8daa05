"""``twin analyze``: modal identification of a tracks table."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from twin.cli.common import console, print_json, require


def analyze_command(
    tracks: Annotated[Path, typer.Argument(help="Tracks table (CSV or Parquet) from twin track.")],
    fs: Annotated[float, typer.Option("--fs", help="Sample (frame) rate, Hz.")],
    start: Annotated[float, typer.Option("--start", help="Skip this many seconds first.")] = 0.0,
    block_rows: Annotated[int, typer.Option("--block-rows", help="SSI block rows.")] = 40,
    max_order: Annotated[int, typer.Option("--max-order", help="Largest model order.")] = 60,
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
    if plots is not None:
        from twin.analysis.plots import save_plots

        written = save_plots(plots, data[round(start * fs) :], chans, fs, modes, diagram)
        if not as_json:
            console.print("wrote " + ", ".join(str(f) for f in written))
    if as_json:
        print_json(modes)
        return
    table = Table(title=f"{tracks}: {len(chans)} channels ({unit}), SSI-cov")
    for col in ("mode", "frequency Hz", "damping", "direction", "stable poles"):
        table.add_column(col, justify="right")
    for i, m in enumerate(modes, 1):
        table.add_row(
            str(i),
            f"{m['frequency_hz']:.3f}",
            f"{m['damping_ratio']:.4f}",
            m["direction"],
            str(m["stable_poles"]),
        )
    console.print(table)
