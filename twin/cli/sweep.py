"""``twin sweep``: parameter studies on Dask, and their accuracy maps."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from twin.cli.common import console, print_json, progress_columns, require
from twin.errors import TwinError


def _run(
    sweep_file: Path,
    out: Path,
    scheduler: str | None,
    workers: int | None,
    as_json: bool,
) -> None:
    from rich.progress import Progress

    from twin.scene.io import load_scene
    from twin.sweep.run import run_sweep
    from twin.sweep.spec import load_sweep

    spec, scene_path = load_sweep(sweep_file)
    base = load_scene(scene_path)
    ids = [m.id for m in base.markers]
    require(
        spec.marker in ids,
        f"{sweep_file}: marker",
        f"the base scene {scene_path.name} has no marker {spec.marker} (it has {ids})",
    )
    with Progress(*progress_columns("state"), console=console, disable=as_json) as bar:
        task = bar.add_task("sweep", total=len(spec.cases()), state="")

        def progress(finished: int, failed: int, total: int) -> None:
            left = total - finished - failed
            bar.update(
                task,
                completed=finished + failed,
                state=f"finished {finished} · failed {failed} · remaining {left}",
            )

        res = run_sweep(spec, base, out, scheduler=scheduler, workers=workers, progress=progress)
    if as_json:
        print_json(res)
    else:
        _say(res, out)
    if res["ran"] and res["failed"] == res["ran"]:
        raise typer.Exit(1)  # not one case of this run gave a result


def _say(res: dict, out: Path) -> None:
    console.print(
        f"{res['cases']} cases: {res['ran']} run now ({res['failed']} failed), "
        f"{res['skipped']} finished before; {res['seconds']:.1f} s; results: {res['results']}"
    )
    if res["failed"]:
        console.print(f"failed cases keep their error in {out / 'cases'}; rerun to retry them")


def sweep_command(
    target: Annotated[
        str, typer.Argument(help="SWEEP.toml to run, or `plot` to draw a finished sweep.")
    ],
    folder: Annotated[
        Path | None, typer.Argument(help="With `plot`: the sweep's output folder.")
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (rerun: skips finished cases).")
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", help="Address of a running Dask scheduler (tcp://host:8786)."),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option("--workers", help="LocalCluster processes (default: cores; 0: plain loop)."),
    ] = None,
    score: Annotated[str, typer.Option("--score", help="With `plot`: the score to map.")] = (
        "rmse_mm"
    ),
    x: Annotated[str | None, typer.Option("--x", help="With `plot`: parameter on x.")] = None,
    y: Annotated[str | None, typer.Option("--y", help="With `plot`: parameter on y.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the outcome as JSON.")] = False,
) -> None:
    """Run a parameter sweep (`twin sweep SWEEP.toml --out DIR`) or draw its accuracy maps
    (`twin sweep plot DIR`).

    Synopsis: twin sweep SWEEP.toml --out DIR [--scheduler ADDRESS] [--workers N] [--json]

    A parameter study (`docs/sweeps.md`; examples in `sweeps/`): a base scene's marker alone
    on the optical axis, grids and/or random samples of `distance_m`, `f_number`,
    `focus_distance_m`, `focal_length_m`, `blur_px` (sets the focus, Eq. 3.4 inverted),
    `marker_diameter_m`, `read_noise_e`, `radiance`, `exposure_s`, `amplitude_m`, `cn2_m23`
    and `crosswind_m_s` (heat haze: the marker's image moves with the turbulence, the truth
    does not; `sweeps/heat_haze.toml`)

    Each case (render → track → score, or `kind = "optics"`) is a Dask task on an in-process
    LocalCluster (`--workers`, default the cores; `0`: a plain loop) or on the cluster at
    `--scheduler`

    A progress bar shows finished/failed/remaining

    Each case is recorded in `DIR/cases/` as it finishes and `DIR/results.parquet` is
    rebuilt as cases finish

    A rerun skips finished cases and retries failed ones

    A failing case is recorded with its error

    Synopsis: twin sweep plot DIR [--score rmse_mm] [--x P] [--y P]

    Accuracy maps: the score over two varied parameters (cells annotated; random samples as
    a scatter), mean over the others → `DIR/plots/*.png`
    """
    if target == "plot":
        from twin.sweep.plot import plot_sweep

        require(folder is not None, "plot", "needs the sweep's output folder: twin sweep plot DIR")
        paths = plot_sweep(folder, score=score, x=x, y=y)
        for p in paths:
            console.print(f"wrote {p}")
        return
    require(folder is None, "SWEEP", f"unexpected extra argument {folder}")
    if out is None:
        raise TwinError("--out: required (the folder for the results)")
    require(workers is None or workers >= 0, "--workers", f"must be >= 0 (got {workers})")
    _run(Path(target), out, scheduler, workers, as_json)
