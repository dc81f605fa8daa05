"""``twin plan``: choose the lens settings for a layout and predict what it will measure."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from twin.cli.common import console, print_json
from twin.scene.io import load_scene


def plan_command(
    scene: Annotated[Path, typer.Argument(help="Scene TOML file or a name in scenes/.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object.")] = False,
) -> None:
    """Focus distance and F-number that keep every marker within the permissible blur, the
    capacity of the sensor line, and per-marker predictions (diameter, blur, scaling
    factors, brightness, displacement resolution); problems stated plainly."""
    from dataclasses import asdict

    from twin.planner import capacity_note, plan

    sc = load_scene(scene)
    p = plan(sc)
    cap = capacity_note(sc, p)
    if as_json:
        print_json({**asdict(p), "marker_capacity": cap})
        return
    console.print(
        f"focus {p.focus_distance_m:.2f} m, F/{p.f_number:g}, f = {p.focal_length_m * 1e3:g} mm: "
        f"depth of field {p.near_m:.2f}–{p.far_m:.2f} m at {sc.lens.permissible_blur_px:g} px; "
        f"about {cap} markers of Ø {sc.markers[0].diameter_m * 1e3:g} mm fit along the sensor"
    )
    table = Table(title=f"{sc.name}: predictions")
    for col in ("id", "path m", "blur px", "φ px", "SF lat", "SF vert", "peak DN", "resolution mm"):
        table.add_column(col, justify="right")
    for r in p.markers:
        table.add_row(
            str(r["id"]),
            f"{r['optical_path_m']:.3f}",
            f"{r['blur_px']:.1f}",
            f"{r['apparent_diameter_px']:.1f}",
            f"{r['sf_lateral_mm_per_px']:.4f}",
            f"{r['sf_vertical_mm_per_px']:.4f}",
            f"{r['peak_dn']:.0f}",
            f"{r['resolution_mm']:.4f}",
        )
    console.print(table)
    for prob in p.problems:
        console.print(f"[bold red]problem:[/] {prob}", soft_wrap=True)
    if not p.problems:
        console.print("every marker is measurable with these settings")
