"""``twin scene …``: validate and normalise scene files."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from twin.cli.common import console
from twin.scene.io import SCENES_DIR, load_scene, save_scene, scene_to_toml

app = typer.Typer(rich_markup_mode=None, help="Scene files (TOML).", no_args_is_help=True)


@app.command("check")
def check_command(
    scenes: Annotated[list[Path], typer.Argument(help="Scene files to validate.")],
) -> None:
    """Validate scene files: every field, every cross-reference (mirrors, nodes, sensors, tap
    nodes) and the structural model itself. The first bad file gives a one-line error
    listing all its problems, and exit code 2.

    Synopsis: twin scene check FILE…

    Validates scene files: every field, every cross-reference (mirrors, structure nodes,
    sensors, tap nodes, each marker within reach of its node), the FE model's size, and
    its modes — so it refuses what `twin modes` refuses (mass on a DOF nothing stiffens, a
    rigid-body motion, a mechanism)
    """
    from twin.cli.common import about_scene
    from twin.structure.build import build_model, scene_modes

    for path in scenes:
        sc = load_scene(path)
        if sc.structure is not None:
            with about_scene(path):
                scene_modes(sc, build_model(sc))  # references, size, and the model itself
        console.print(f"{path}: ok ({sc.name}; {len(sc.markers)} markers)")


@app.command("dump")
def dump_command(
    scene: Annotated[Path, typer.Argument(help="Scene file.")],
    out: Annotated[
        Path | None, typer.Option("--out", help="Write here instead of printing.")
    ] = None,
) -> None:
    """Print (or write) the scene with every default filled in.

    Synopsis: twin scene dump FILE [--out PATH]

    The scene with every default filled in (round-trips)
    """
    sc = load_scene(scene)
    if out is None:
        typer.echo(scene_to_toml(sc), nl=False)
    else:
        save_scene(sc, out)
        console.print(f"wrote {out}")


@app.command("list")
def list_command() -> None:
    """List the scene files shipped in scenes/.

    Synopsis: twin scene list

    The shipped scenes
    """
    for p in sorted(SCENES_DIR.glob("*.toml")):
        console.print(f"{p.stem:20s} {load_scene(p).name}")


@app.command("schema")
def schema_command(
    as_json: Annotated[bool, typer.Option("--json", help="Print the JSON Schema.")] = False,
) -> None:
    """Every field of the scene format with its type, default and meaning.

    Synopsis: twin scene schema [--json]

    Every field of the scene format: type, default, allowed range, meaning (`--json`: JSON
    Schema)
    """
    from rich.table import Table

    from twin.cli.common import print_json
    from twin.scene.models import Scene, field_reference

    if as_json:
        print_json(Scene.model_json_schema())
        return
    table = Table(title="scene file fields (SI units; unit in the name)")
    for col in ("field", "type", "default", "range", "description"):
        table.add_column(col, overflow="fold")
    for row in field_reference():
        table.add_row(*row.values())
    console.print(table)
