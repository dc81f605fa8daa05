"""``twin optics …``: depth of field and the per-marker optics layout of a scene."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from twin.cli.common import console, print_json, require
from twin.optics.dof import depth_of_field, depth_of_field_exact
from twin.optics.layout import SceneLayout, scene_layout
from twin.scene.io import load_scene

app = typer.Typer(
    rich_markup_mode=None,
    help="Depth of field, blur, image size and scaling factors (thesis Eqs 2.1–2.8, 3.1–3.6).",
    no_args_is_help=True,
)


@app.command("dof")
def dof_command(
    focal_length: Annotated[float, typer.Option("--focal-length", help="Focal length f, metres.")],
    f_number: Annotated[float, typer.Option("--f-number", help="Aperture number F (≥ 1).")],
    focus_distance: Annotated[
        float, typer.Option("--focus-distance", help="Focus distance D, metres.")
    ],
    blur_px: Annotated[float, typer.Option("--blur-px", help="Permissible blur ε, pixels.")],
    pixel_pitch: Annotated[float, typer.Option("--pixel-pitch", help="Pixel pitch, metres.")],
    exact: Annotated[
        bool, typer.Option("--exact", help="Solve Eq. (3.4) exactly instead of Eqs. (3.2)–(3.3).")
    ] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON object.")] = False,
) -> None:
    """Near and far limits and depth of field [Eqs. (3.1)–(3.3)]. Far = inf past hyperfocal.

    Synopsis: twin optics dof --focal-length F_M --f-number N --focus-distance D_M --blur-px
    E --pixel-pitch P_M [--exact] [--json]

    Near/far limits and depth of field, Eqs. (3.1)–(3.3)

    `--json`: `{"near_m", "far_m", "depth_m"}` (`null` past the hyperfocal distance)

    `--exact` solves Eq. (3.4) for a thin lens instead
    """
    require(focal_length > 0, "--focal-length", f"must be > 0 (got {focal_length:g})")
    require(f_number >= 1, "--f-number", f"must be >= 1 (got {f_number:g})")
    require(
        focus_distance > focal_length,
        "--focus-distance",
        f"must exceed the focal length (got {focus_distance:g} m)",
    )
    require(blur_px >= 0, "--blur-px", f"must be >= 0 (got {blur_px:g})")
    require(pixel_pitch > 0, "--pixel-pitch", f"must be > 0 (got {pixel_pitch:g})")
    fn = depth_of_field_exact if exact else depth_of_field
    near, far, depth = (
        float(x) for x in fn(focal_length, f_number, focus_distance, blur_px * pixel_pitch)
    )
    if as_json:
        print_json({"near_m": near, "far_m": far, "depth_m": depth})
        return
    model = "exact thin lens [Eq. (3.4) solved]" if exact else "Eqs. (3.1)–(3.3)"
    console.print(
        f"blur {blur_px:g} px = {blur_px * pixel_pitch * 1e3:.4g} mm, {model}\n"
        f"near limit  {near:.4f} m\nfar limit   {far:.4f} m\ndepth       {depth:.4f} m"
    )


def layout_rows(layout: SceneLayout) -> list[dict]:
    """JSON rows of ``twin optics layout`` (contract keys first)."""
    return [m.as_dict() for m in layout.markers]


def print_layout(layout: SceneLayout, title: str) -> None:
    """Rich table of a scene layout."""
    table = Table(title=title, show_lines=False, pad_edge=False)
    for col in ("id", "view", "path m", "blur px", "φ px", "u px", "v px", "SF lat", "SF vert"):
        table.add_column(col, justify="right", no_wrap=True)
    table.add_column("DOF", justify="center", no_wrap=True)
    table.add_column("overlaps", justify="left")
    for m in layout.markers:
        view = "direct" if m.view == "direct" else f"{m.view.count('→') + 1} mirr."
        note = "" if m.in_roi else " out"
        note += "" if m.mirrors_hit else " miss"
        table.add_row(
            str(m.id),
            view,
            f"{m.optical_path_m:.3f}",
            f"{m.blur_px:.1f}",
            f"{m.apparent_diameter_px:.1f}",
            f"{m.u_px:.0f}",
            f"{m.v_px:.0f}{note}",
            f"{m.sf_lateral_mm_per_px:.5f}",
            f"{m.sf_vertical_mm_per_px:.5f}",
            "yes" if m.in_depth_of_field else "NO",
            ",".join(map(str, m.overlaps)) or "-",
        )
    console.print(table)
    if layout.scale_model == "pinhole":
        console.print(
            "a Gaussian thin lens focused at D would scale the image by D/(D − f) = "
            f"{layout.thin_lens_ratio:.4f}: its scaling factors are "
            f"{1 / layout.thin_lens_ratio:.4f}× these"
        )
    console.print(
        f"depth of field at {layout.permissible_blur_px:g} px blur: "
        f"{layout.near_m:.3f}–{layout.far_m:.3f} m ({layout.depth_m:.3f} m); "
        f"scale model: {layout.scale_model}; SF in mm/px [Eqs. (2.6)–(2.8)]; "
        "'out' = outside the ROI, 'miss' = ray misses a mirror; --json has the exact "
        "projection scaling factors too"
    )


@app.command("layout")
def layout_command(
    scene: Annotated[Path, typer.Argument(help="Scene TOML file (or a name in scenes/).")],
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list.")] = False,
) -> None:
    """Per marker: optical path, blur, apparent diameter, scaling factors, DOF, overlaps.

    Synopsis: twin optics layout SCENE [--json]

    Per marker: optical path length, blur (px), apparent diameter (px), image position,
    lateral/vertical scaling factors (mm/px), in the depth of field or not, overlapping
    markers (Eq. 3.6)

    `--json`: list of objects with `id`, `optical_path_m`, `blur_px`,
    `apparent_diameter_px`, `sf_lateral_mm_per_px`, `sf_vertical_mm_per_px`,
    `in_depth_of_field`, `overlaps`, plus `u_px`, `v_px`, `in_roi`, `mirrors_hit`, `view`,
    `side`, `scale_model` and the exact projection factors `sf_*_projection_mm_per_px`
    """
    sc = load_scene(scene)
    layout = scene_layout(sc)
    if as_json:
        print_json(layout_rows(layout))
    else:
        print_layout(layout, sc.name)
