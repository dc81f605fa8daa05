"""``twin dataset …``: labelled frame datasets (generate, verify, info)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated

import typer

from twin.cli.common import (
    about_scene,
    console,
    note_low_spp,
    print_json,
    stage_progress,
)
from twin.errors import TwinError

app = typer.Typer(
    rich_markup_mode=None, help="Labelled datasets of rendered frames.", no_args_is_help=True
)


@app.command("generate")
def generate_command(
    scene: Annotated[Path, typer.Argument(help="Scene TOML file or a name in scenes/.")],
    out: Annotated[Path, typer.Option("--out", help="Dataset folder (resumed if it exists).")],
    frames: Annotated[
        str | None, typer.Option("--frames", help="START:STOP frame range (default all).")
    ] = None,
    fmt: Annotated[
        str, typer.Option("--format", help="png (8-bit) or tiff16 (16-bit TIFF read-out).")
    ] = "png",
    zarr: Annotated[
        bool, typer.Option("--zarr", help="Also write frames.zarr and truth.zarr.")
    ] = False,
    mode: Annotated[
        str, typer.Option("--mode", help="fast (render once, move exactly) or full.")
    ] = "fast",
    spp: Annotated[int, typer.Option("--spp", help="Samples per pixel of each render.")] = 256,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the Monte Carlo and noise.")] = 0,
    chunk: Annotated[int, typer.Option("--chunk", help="Frames per batch and Zarr chunk.")] = 16,
    overwrite: Annotated[
        bool, typer.Option("--overwrite", help="Replace a dataset made with other settings.")
    ] = False,
    variant: Annotated[
        str,
        typer.Option("--variant", help="Mitsuba backend: llvm (CPU), cuda, or auto (GPU if any)."),
    ] = "llvm",
) -> None:
    """Render a labelled dataset: frames, ground truth (NetCDF/Zarr, Parquet, CSV), the scene,
    seeds, versions and a manifest of checksums. Rerunning an interrupted generation resumes
    it; rerunning a finished one does nothing.

    Synopsis: twin dataset generate SCENE --out DIR [--frames START:STOP] [--format
    png|tiff16] [--zarr] [--mode fast|full] [--spp N] [--seed S] [--chunk N] [--overwrite]
    [--variant llvm|cuda|auto]

    (`--variant` as for `twin render`) a labelled dataset other tools can read without twin
    (`docs/datasets.md`): frames as 8-bit PNG or 16-bit TIFF (and `frames.zarr` with
    `--zarr`), the ground truth per frame at mid-exposure (3-D positions, projected pixel
    centres in the frame files' and the sensor's coordinates, displacements in mm, modal
    coordinates, timestamps) as xarray → `truth.nc` (and `truth.zarr`) plus the flat
    `truth.parquet`/`truth.csv`, the scene, seeds, package versions and `manifest.json`
    (SHA-256 and size of every file, written last). Interrupted, it resumes at the first
    unfinished batch of `--chunk` frames (same bytes as an uninterrupted run)

    Rerun on a finished dataset it does nothing

    Other settings in the same folder are refused, and `--overwrite` replaces them by
    removing only the dataset's own files (a folder that is not a dataset is never touched)
    """
    from twin.dataset.generate import generate_dataset
    from twin.render.params import RenderParams
    from twin.scene.io import load_scene

    params = RenderParams.from_options(
        spp=spp, seed=seed, mode=mode, frames=frames, variant=variant
    )
    note_low_spp(spp)
    sc = load_scene(scene)
    with about_scene(scene), stage_progress("dataset: ") as progress:
        res = generate_dataset(
            sc,
            out,
            params,
            fmt=fmt,
            zarr=zarr,
            chunk=chunk,
            overwrite=overwrite,
            progress=progress,
        )
    if res["status"] == "complete":
        console.print(f"{out}: already complete ({res['files']} files); nothing to do")
    else:
        console.print(
            f"{res['status']}: {res['frames']} frames rendered now, {res['frames_total']} in "
            f"all; manifest lists {res['files']} files: {out / 'manifest.json'}"
        )


@app.command("verify")
def verify_command(
    folder: Annotated[Path, typer.Argument(help="Dataset folder.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Check every file against the manifest's SHA-256 and size; exit 1 when a file is missing
    or corrupt.

    Synopsis: twin dataset verify DIR [--json]

    Checks every file against the manifest

    Lists missing, corrupt and unlisted files

    Exit 1 when something is missing or corrupt
    """
    from twin.dataset.manifest import verify

    with stage_progress("dataset: ") as progress:
        rep = verify(folder, progress=None if as_json else progress)
    if as_json:
        print_json(
            {
                "checked": rep.checked,
                "missing": rep.missing,
                "corrupt": rep.corrupt,
                "unlisted": rep.unlisted,
                "ok": rep.ok,
            }
        )
    else:
        for kind, names in (("missing", rep.missing), ("corrupt", rep.corrupt)):
            for n in names:
                console.print(f"{kind}: {folder / n}")
        for n in rep.unlisted:
            console.print(f"not in the manifest: {folder / n}")
        console.print(
            f"{folder}: {rep.checked} files checked, {len(rep.missing)} missing, "
            f"{len(rep.corrupt)} corrupt" + (" — ok" if rep.ok else "")
        )
    if not rep.ok:
        sys.exit(1)


@app.command("info")
def info_command(
    folder: Annotated[Path, typer.Argument(help="Dataset folder.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print as JSON.")] = False,
) -> None:
    """What a dataset holds: scene, frames, markers, format, versions, completeness.

    Synopsis: twin dataset info DIR [--json]

    Scene, frames, markers, format, versions, complete or not
    """
    from twin.dataset.reader import open_dataset

    ds = open_dataset(folder)
    try:
        t = ds.truth
    except (OSError, ValueError) as exc:
        raise TwinError(f"{folder}: ground truth unreadable ({exc})") from None
    row = {
        "scene": t.attrs.get("scene"),
        "frames": int(t.sizes["frame"]),
        "markers": [int(m) for m in t["marker"].values],
        "format": ds.info["config"]["format"],
        "zarr": bool(ds.info["config"]["zarr"]),
        "format_version": ds.format_version,
        "complete": ds.complete,
        "versions": ds.info.get("versions", {}),
    }
    if as_json:
        print_json(row)
        return
    for k, v in row.items():
        console.print(f"{k}: {v}")
