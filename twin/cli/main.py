"""Entry point of the ``twin`` command."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from twin import __version__
from twin.cli import analysis as analysis_cli
from twin.cli import calibrate as calibrate_cli
from twin.cli import camera as camera_cli
from twin.cli import dataset as dataset_cli
from twin.cli import optics as optics_cli
from twin.cli import plan as plan_cli
from twin.cli import render as render_cli
from twin.cli import scene as scene_cli
from twin.cli import structure as structure_cli
from twin.cli import sweep as sweep_cli
from twin.cli import tracking as tracking_cli
from twin.cli import traffic as traffic_cli
from twin.cli.common import console, err_console, print_json
from twin.errors import TwinError

DEFAULT_SCENE = "dual_side_truss"

app = typer.Typer(
    rich_markup_mode=None,
    help="twin — digital twin of vision-based distributed displacement measurement of bridges.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
app.add_typer(optics_cli.app, name="optics")
app.add_typer(scene_cli.app, name="scene")
app.add_typer(dataset_cli.app, name="dataset")
app.add_typer(traffic_cli.app, name="traffic")
app.add_typer(structure_cli.structure_app, name="structure")
app.add_typer(camera_cli.app, name="camera")
app.command("modes")(structure_cli.modes_command)
app.command("simulate")(structure_cli.simulate_command)
app.command("render")(render_cli.render_command)
app.command("track")(tracking_cli.track_command)
app.command("score")(tracking_cli.score_command)
app.command("analyze")(analysis_cli.analyze_command)
app.command("plan")(plan_cli.plan_command)
app.command("calibrate")(calibrate_cli.calibrate_command)
app.command("sweep")(sweep_cli.sweep_command)


SceneArgument = Annotated[Path, typer.Argument(help="Scene TOML file or a name in scenes/.")]
RunOutOption = Annotated[
    Path | None, typer.Option("--out", help="Run the whole twin and write everything here.")
]
SppOption = Annotated[int, typer.Option("--spp", help="Samples per pixel of the renders.")]
SeedOption = Annotated[int, typer.Option("--seed", help="Seed of the Monte Carlo and noise.")]
SampleEveryOption = Annotated[
    int, typer.Option("--sample-every", help="Keep every N-th frame as PNG.")
]
ForceOption = Annotated[
    bool, typer.Option("--force", help="Run even if the scene fails the measurability checks.")
]
LayoutJsonOption = Annotated[bool, typer.Option("--json", help="Print the layout as JSON.")]
VariantOption = Annotated[
    str, typer.Option("--variant", help="Mitsuba backend: llvm (CPU), cuda, or auto (GPU if any).")
]


@app.command("run")
def run_command(
    scene: SceneArgument = Path(DEFAULT_SCENE),
    out: RunOutOption = None,
    spp: SppOption = 256,
    seed: SeedOption = 0,
    sample_every: SampleEveryOption = 100,
    force: ForceOption = False,
    as_json: LayoutJsonOption = False,
    variant: VariantOption = "llvm",
) -> None:
    """The main job on a scene (default: the dual-side truss).

    Synopsis: twin run [SCENE] --out DIR [--spp N] [--seed S] [--sample-every N] [--force]
    [--variant llvm|cuda|auto]

    The main job (a scene that cannot be measured — markers outside the ROI, beyond the
    permissible blur, overlapping, missing a mirror, or saturating the sensor — is refused
    before rendering with exit 2 and the fix named, unless `--force`): structure → render →
    track → score → SSI (`--variant` as for `twin render`; `cuda` without a device is
    refused before anything is written), with a progress bar per stage (on two or more
    cores, records of ≥ 480 frames are drawn by two worker processes that measure the frames
    themselves and send back the moments (DIC scenes: the ROI windows) and write the PNG
    samples themselves — the same tracks and files bit for bit; `TWIN_FRAME_WORKERS=1` keeps
    it in one process; the score plots and 3-D views are drawn by a forked child beside the
    modal analysis)

    Ends with a one-line verdict (what the layout measures: the worst RMSE per axis, the
    worst marker with its distance and blur, unmeasured axes, the credible modes)

    Writes the ground truth, every N-th frame as PNG, `tracks.csv` and `tracks.uff`
    (Universal File Format 58 time responses, m), `modes.uff` (the credible modes as UFF
    55 with the markers as 2411 nodes, SI units 164), `summary.json` (per
    marker axis `rmse_mm`, `max_error_mm`, `bias_mm`, `noise_mm`, `rmse_px`, valid `frames`,
    `flagged`, `role`, `reason` — an axis with no valid sample has `null` figures and the
    reason, e.g. "saturated in 2,400 of 2,400 frames", and is listed in `problems`; the Eq.
    4.1 fiducial is `role: reference`; `modes`: only the credible ones, each with
    `frequency_hz` ± `frequency_std_hz`, `damping_ratio` ± `damping_std`, `mpc`,
    `stable_poles`, `reason`, `fe_frequency_hz`, `fe_kind`, `mac` (an FE mode only within 25
    % in frequency), `shape` (marker → axis → component: what `twin calibrate --modes` pairs
    by MAC); `other_poles`: the rest, each with why it is not credible; optics checks: depth
    of field, ROI and image overlaps, per marker the blur, Eq. 3.5 diameter, the diameter
    binarisation at θ should see and the measured one, peak DN, scaling factors), plots,
    off-screen 3-D views (pyvista: structure, markers, camera with the chief rays folded at
    the mirrors; FE mode shapes) and a self-contained `report.html` that opens with the
    verdict (measured accuracy, worst marker, depth of field, overlaps, saturation, credible
    modes, problems). A scene with traffic (`field_girder`) adds the counting camera:
    `side_view.avi` + `counting.json`, `traffic.csv` (counted vehicles),
    `vehicle_effects.csv` and `large_vehicles.csv` (≥ 7.9 m, Table 4.3-style: time, id,
    length, speed, peak and differential displacement), Fig. 4.12/4.13 plots, and
    `summary.json`'s `traffic` section with the counts scored against the truth (precision,
    recall, length and speed errors per direction)

    Synopsis: twin run [SCENE] [--json]

    Without `--out`: the per-marker optics layout of SCENE (default `dual_side_truss`)
    """
    from twin.scene.io import load_scene

    sc = load_scene(scene)
    if out is not None:
        _run_job(sc, scene, out, (spp, seed, variant), sample_every, force)
    else:
        _show_layout(sc, as_json)


def _run_job(sc, scene: Path, out: Path, render: tuple, sample_every: int, force: bool) -> None:
    """``twin run --out``: the main job, its progress and its one-line verdict."""
    from twin.cli.common import about_scene, note_low_spp, require, stage_progress
    from twin.jobs.main import run_scene
    from twin.render.params import RenderParams

    spp, seed, variant = render
    params = RenderParams.from_options(spp=spp, seed=seed, variant=variant)
    note_low_spp(spp)
    require(sample_every >= 1, "--sample-every", f"must be >= 1 (got {sample_every})")
    with about_scene(scene), stage_progress() as progress:
        summary = run_scene(
            sc, out, params, sample_every=sample_every, progress=progress, force=force
        )
    console.print(f"{summary.verdict()}; report: {out / 'report.html'}", soft_wrap=True)


def _show_layout(sc, as_json: bool) -> None:
    """``twin run`` without ``--out``: the scene's per-marker optics layout."""
    from twin.optics.layout import scene_layout

    layout = scene_layout(sc)
    if as_json:
        print_json(optics_cli.layout_rows(layout))
        return
    optics_cli.print_layout(layout, sc.name)
    outside = [m.id for m in layout.markers if not m.in_depth_of_field]
    clashes = [m.id for m in layout.markers if m.overlaps]
    console.print(
        f"{len(layout.markers)} markers; outside the depth of field: {outside or 'none'}; "
        f"overlapping images: {clashes or 'none'}"
    )


@app.command("backend")
def backend_command() -> None:
    """Check that Dr.Jit's LLVM backend and Mitsuba work here; print the libLLVM used and the
    variant ``--variant auto`` would pick (CUDA where a device is present).

    Synopsis: twin backend

    Checks Dr.Jit's LLVM backend and Mitsuba

    Prints the libLLVM used, the CUDA devices found and the variant `--variant auto` would
    pick
    """
    from twin.backend import choose_variant, cuda_device_count, load_mitsuba

    mi = load_mitsuba("llvm_ad_mono")
    import drjit as dr

    value = dr.llvm.Float([1.0, 2.0, 3.0]) * 2.0
    devices = cuda_device_count()
    console.print(
        f"libLLVM: {os.environ['DRJIT_LIBLLVM_PATH']}\nmitsuba {mi.__version__} "
        f"variant {mi.variant()}; test kernel gave {list(value)}\nCUDA devices: {devices}; "
        f"--variant auto → {choose_variant('auto', cuda_devices=devices)}"
    )


@app.command("version")
def version_command() -> None:
    """Print twin's version."""
    console.print(__version__)


def main(argv: list[str] | None = None) -> None:
    """Run the CLI; user errors print one line and exit with code 2."""
    from rich.markup import escape

    from twin.allocator import keep_freed_memory

    keep_freed_memory()  # freed arrays reused, not faulted in again (twin.allocator)
    try:
        app(args=argv, prog_name="twin")
    except TwinError as exc:
        # escaped: "[structure]" in a message is text, not console markup
        err_console.print(
            f"[bold red]error:[/] {escape(str(exc))}", highlight=False, soft_wrap=True
        )
        sys.exit(exc.exit_code)
    except OSError as exc:
        if exc.filename is None:
            raise  # not about a path the user gave: a fault to see in full
        # a path the user gave that the system refuses (under a file, a symlink loop, a
        # read-only or full disc): one line naming the path, as for any other user error
        where = f"{exc.filename} → {exc.filename2}" if exc.filename2 else str(exc.filename)
        err_console.print(
            f"[bold red]error:[/] {escape(where)}: {escape(exc.strerror or str(exc))}",
            highlight=False,
            soft_wrap=True,
        )
        sys.exit(2)
