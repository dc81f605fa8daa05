"""``twin traffic …``: vehicle counting from a side-view video or a rendered run."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from twin.cli.common import console, print_json
from twin.errors import TwinError

app = typer.Typer(
    rich_markup_mode=None, help="Traffic counting (thesis §4.3.3).", no_args_is_help=True
)


def _config(path: Path):
    from twin.fileio import read_json
    from twin.traffic.counting import CountingConfig

    doc = read_json(path, "counting configuration")
    if not isinstance(doc, dict):
        raise TwinError(f"{path}: not a counting configuration (a JSON object)")
    return CountingConfig.from_dict(doc, source=str(path))


@app.command("count")
def count_command(
    source: Annotated[
        Path, typer.Argument(help="A video file, a folder of frames, or a field run folder.")
    ],
    out: Annotated[Path, typer.Option("--out", help="Table to write (.csv or .parquet).")],
    config: Annotated[
        Path | None,
        typer.Option("--config", help="Counting configuration JSON (default: the run's own)."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the table as JSON.")] = False,
) -> None:
    """Count vehicles: background subtraction, blobs merged within 10 px, vehicles ≥ 60 px
    wide, two detection lines; per vehicle the direction, crossing time, speed and length
    (per-lane mm/px).

    Synopsis: twin traffic count VIDEO_OR_RUN --out TABLE [--config FILE] [--json]

    The §4.3.3 counting pipeline on a video file (or a folder of frames; `--config` names
    the lanes, rows, detection lines and per-lane m/px) or on a field run folder (uses its
    `side_view.avi` and `counting.json`): per vehicle id, direction, crossing time, speed
    (km/h) and length (m)

    `.csv` or `.parquet`
    """
    from rich.progress import Progress

    from twin.tracking.sources import iter_frames
    from twin.traffic.counting import count_vehicles
    from twin.traffic.field import RUN_CONFIG, RUN_VIDEO
    from twin.traffic.table import count_rows, write_counts

    video = source
    if source.is_dir() and (source / RUN_VIDEO).is_file():
        video = source / RUN_VIDEO
        config = config or source / RUN_CONFIG
    if config is None:
        raise TwinError(
            f"{source}: --config FILE is needed for a video (lanes, detection lines, mm/px); "
            "`twin traffic config --out FILE` writes the thesis's set-up to start from"
        )
    cfg = _config(config)
    with Progress(console=console, disable=as_json) as bar:
        task = bar.add_task("count: frames", total=None)
        vehicles = count_vehicles(
            iter_frames(video), cfg, progress=lambda n: bar.update(task, completed=n)
        )
    write_counts(out, vehicles)
    rows = count_rows(vehicles)
    if as_json:
        print_json(rows)
        return
    by = {d: sum(r["direction"] == d for r in rows) for d in sorted({r["direction"] for r in rows})}
    console.print(f"{len(rows)} vehicles counted ({by}); table: {out}")


@app.command("config")
def config_command(
    out: Annotated[
        Path | None, typer.Option("--out", help="Write here instead of printing.")
    ] = None,
) -> None:
    """The counting configuration of the thesis's side camera (1920×1080, 60 fps, lanes at
    36.55 and 38.38 mm/px): edit its rows, lines and scales for another camera.

    Synopsis: twin traffic config [--out FILE]

    The counting configuration of the thesis's side camera (1920 × 1080, 60 fps, 36.55 /
    38.38 mm/px) to edit for another camera
    """
    from twin.fileio import atomic_text
    from twin.traffic.counting import CountingConfig
    from twin.traffic.sideview import SideView

    text = json.dumps(CountingConfig.from_view(SideView()).to_dict(), indent=2)
    if out is None:
        console.print(text, highlight=False)
    else:
        atomic_text(out, text + "\n")
        console.print(f"wrote {out}")
