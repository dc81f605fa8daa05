"""``twin render``: physically based frames of a scene (Mitsuba 3)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from twin.cli.common import about_scene, console, note_low_spp, require, stage_progress
from twin.scene.io import load_scene


def render_command(
    scene: Annotated[Path, typer.Argument(help="Scene TOML file or a name in scenes/.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder.")],
    frames: Annotated[
        str | None, typer.Option("--frames", help="START:STOP frame range (default all).")
    ] = None,
    mode: Annotated[
        str, typer.Option("--mode", help="fast (render once, move exactly) or full (render all).")
    ] = "fast",
    spp: Annotated[int, typer.Option("--spp", help="Samples per pixel of each render.")] = 256,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the Monte Carlo and noise.")] = 0,
    workers: Annotated[int, typer.Option("--workers", help="Processes for the fast path.")] = min(
        2, os.cpu_count() or 1
    ),
    variant: Annotated[
        str,
        typer.Option("--variant", help="Mitsuba backend: llvm (CPU), cuda, or auto (GPU if any)."),
    ] = "llvm",
) -> None:
    """Render the scene's frames to DIR/frames/*.png with the ground truth beside them.

    Synopsis: twin render SCENE --out DIR [--frames START:STOP] [--mode fast|full] [--spp N]
    [--seed S] [--workers N] [--variant llvm|cuda|auto]

    (`--variant`: Mitsuba on the CPU — the default —, on a CUDA GPU, or on the GPU where one
    is present; `cuda` without a device is refused) simulates the load case, renders every
    marker with Mitsuba 3 and writes 8-bit ROI frames `DIR/frames/frame_NNNNNN.png` with the
    ground truth (`ground_truth.npz`, `markers.csv`, `modes.json`), `scene.toml` and
    `render.json` (crops, rest positions, photometric factors, expected peak DN, saturated
    or not, `saturation_dn`), with a warning naming the markers that will saturate

    Progress bars per stage. `fast` renders each marker once and moves it by its exact sub-
    pixel motion

    `full` re-renders every frame
    """
    from twin.jobs.render import render_run
    from twin.render.params import RenderParams

    params = RenderParams.from_options(
        spp=spp, seed=seed, mode=mode, frames=frames, variant=variant
    )
    note_low_spp(spp)
    require(workers >= 1, "--workers", f"must be >= 1 (got {workers})")
    sc = load_scene(scene)
    with about_scene(scene), stage_progress("render: ") as progress:
        meta = render_run(sc, out, params, workers=workers, progress=progress)
    peaks = [m["peak_mean_dn"] for m in meta["markers"]]
    console.print(
        f"wrote {meta['frames'][1] - meta['frames'][0]} frames ({mode}, {spp} spp) to "
        f"{out / 'frames'}; expected marker peaks {min(peaks):.0f}–{max(peaks):.0f} DN"
    )
    hot = [m["id"] for m in meta["markers"] if m["saturated"]]
    if hot:
        console.print(
            f"[bold red]warning:[/] markers {hot} reach the sensor's {meta['saturation_dn']}-DN "
            "saturation level: the tracker will reject their samples (stop down, shorten "
            "the exposure or lower the light; `twin plan` names the setting)",
            soft_wrap=True,
        )
