"""``twin plan``: choose the lens settings for a layout and predict what it will measure."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.markup import escape
from rich.table import Table

from twin.cli.common import about_scene, console, print_json, stage_progress
from twin.errors import TwinError
from twin.scene.io import load_scene

if TYPE_CHECKING:
    from twin.plan.planner import Plan
    from twin.plan.search import Search


def _floats(text: str, option: str, n: int | None = None) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise TwinError(f"{option}: {text!r} is not a comma-separated list of numbers") from None
    if n is not None and len(vals) != n:
        raise TwinError(f"{option}: {text!r} needs {n} numbers")
    if option == "--focal-lengths-m" and any(v <= 0 for v in vals):
        raise TwinError(f"{option}: focal lengths must be > 0 (got {text})")
    return vals


SceneArgument = Annotated[Path, typer.Argument(help="Scene TOML file or a name in scenes/.")]
FocalLengthsOption = Annotated[
    str | None,
    typer.Option("--focal-lengths-m", help="Candidate focal lengths, e.g. 0.3,0.41,0.6."),
]
CamerasOption = Annotated[
    list[str] | None,
    typer.Option("--camera-m", help="Candidate camera position X,Y,Z (repeatable)."),
]
OffsetsOption = Annotated[
    bool, typer.Option("--offsets/--no-offsets", help="Propose jig offsets for overlaps.")
]
WriteOption = Annotated[
    Path | None, typer.Option("--write", help="Save the chosen set-up as a scene file.")
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print a JSON object.")]
PlaceOption = Annotated[
    int | None,
    typer.Option(
        "--place",
        min=1,
        help="Choose N marker positions along the lines of the scene's markers for the first "
        "--modes FE modes (Effective Independence, weighted by each position's planned noise).",
    ),
]
ModesOption = Annotated[
    str,
    typer.Option(
        "--modes",
        help="--place: the first K global FE modes to identify, or kinds and counts "
        "(vertical:3,torsional:1).",
    ),
]
CandidatesOption = Annotated[
    str,
    typer.Option(
        "--candidates",
        help="--place: lines (along the markers' lines), all (every node), or node names "
        "and prefixes ending in * (edge_left_*,lower_right_3).",
    ),
]
TradeoffOption = Annotated[
    Path | None,
    typer.Option(
        "--tradeoff",
        help="--place: plot the identifiable modes against N (chosen and uniform) to this PNG.",
    ),
]
DamageOption = Annotated[
    str | None,
    typer.Option(
        "--damage", help="GROUP=FACTOR: can the markers see this member group's stiffness × FACTOR?"
    ),
]


def plan_command(
    scene: SceneArgument,
    focal_lengths: FocalLengthsOption = None,
    cameras: CamerasOption = None,
    offsets: OffsetsOption = True,
    write: WriteOption = None,
    as_json: JsonOption = False,
    damage: DamageOption = None,
    place: PlaceOption = None,
    modes: ModesOption = "6",
    tradeoff: TradeoffOption = None,
    candidates: CandidatesOption = "lines",
) -> None:
    """Focus distance and F-number that keep every marker within the permissible blur, the
    capacity of the sensor line, and per-marker predictions (diameter, blur, scaling
    factors, brightness, displacement resolution); problems stated plainly. With candidate
    focal lengths and/or camera positions it picks the set-up with the finest resolution
    that measures every marker, proposing lateral jig offsets where images overlap.

    Synopsis: twin plan SCENE [--focal-lengths-m F1,F2,…] [--camera-m X,Y,Z …]
    [--offsets/--no-offsets] [--write SCENE_OUT] [--damage GROUP=FACTOR] [--json]

    Synopsis: twin plan SCENE --place N [--modes K] [--candidates lines|all|NODES]
    [--tradeoff PNG] [--write SCENE_OUT] [--json]

    The focus distance (equal blur at the nearest and furthest marker) and the brightest
    F-number within the permissible blur and below `sensor.saturation_dn`, the depth of
    field, the sensor line's capacity, and per marker the apparent and binarised diameter
    (Eq. 3.5), blur, scaling factors, peak brightness (`sat`), the expected resolution
    (with haze: `haze mm`) and the calibrated gain's 1σ (`gain ±%`); docs/planning.md

    Exit status 1 while a problem remains, with the fix named

    With candidate focal lengths and/or camera positions (look-at kept): the finest set-up
    that measures every marker, jig offsets where images overlap (Eq. 3.6); `--write`

    `--damage GROUP=FACTOR`: the first 10 FE modes before and after that member group's
    stiffness × FACTOR at the markers (Δf, MAC; visible beyond 0.3 % or 1 − MAC ≥ 0.06)

    `--place N`: N marker positions for the first K FE modes (`--modes K` or
    `vertical:3,torsional:1`) by noise-weighted Effective Independence, compared with a
    uniform and the scene's own layout (Fisher determinant, AutoMAC, Cramér–Rao 1σ per
    mode for the scene's record); `--tradeoff` plots identifiable modes against N;
    docs/planning.md
    """
    import contextlib

    from twin.plan.planner import capacity_note
    from twin.plan.search import search_layout
    from twin.scene.io import save_scene

    sc = load_scene(scene)
    if tradeoff is not None and place is None:
        raise TwinError("--tradeoff: only with --place N")
    if place is not None:
        from twin.cli.plan_place import run_place

        return run_place(sc, scene, place, (modes, candidates), write, as_json, tradeoff)
    changes = _damage(sc, damage, scene) if damage else None
    fls = _floats(focal_lengths, "--focal-lengths-m") if focal_lengths else None
    cams = tuple(_floats(c, "--camera-m", 3) for c in cameras) if cameras else None
    quiet = contextlib.nullcontext(lambda stage, done, total: None)
    with quiet if as_json else stage_progress() as step:  # a bar over the candidates
        found = search_layout(
            sc,
            focal_lengths_m=fls,
            cameras_m=cams,
            offsets=offsets,
            progress=lambda done, total: step("candidates", done, total),
        )
    if write is not None:
        save_scene(found.scene, write)
    cap = capacity_note(found.scene, found.best.plan)
    rows = _candidate_rows(found)
    if as_json:
        print_json(_plan_json(found, cap, rows, changes))
    else:
        _print_plan(sc, found, rows, cap, (damage, changes), write)
    _exit_on_problems(found)


def _print_plan(sc, found: Search, rows: list, cap: int, damage: tuple, write) -> None:
    """The plan as tables: candidates, the chosen settings, predictions, the verdict."""
    p = found.best.plan
    if len(rows) > 1:
        _print_candidates(rows)
        console.print(f"chosen: camera at {', '.join(f'{v:g}' for v in found.best.camera_m)} m")
    console.print(
        f"focus {p.focus_distance_m:.2f} m, F/{p.f_number:g}, f = {p.focal_length_m * 1e3:g} mm: "
        f"depth of field {p.near_m:.2f}–{p.far_m:.2f} m at {sc.lens.permissible_blur_px:g} px; "
        f"about {cap} markers of Ø {sc.markers[0].diameter_m * 1e3:g} mm fit along the sensor"
    )
    _print_predictions(sc.name, p)
    _print_verdict(found)
    if damage[1] is not None:
        _print_damage(*damage)
    if write is not None:
        console.print(f"wrote the chosen set-up to {write}")


def _plan_json(found, capacity: int, rows: list, changes: list | None) -> dict:
    """What ``twin plan --json`` prints: the chosen plan, its capacity, offsets, problems,
    camera, every candidate and (with ``--damage``) the mode changes."""
    from dataclasses import asdict

    out = {**asdict(found.best.plan), "marker_capacity": capacity, "offsets": found.best.offsets}
    out["problems"] = found.best.problems
    out["camera_m"] = list(found.best.camera_m)
    out["candidates"] = rows
    if changes is not None:
        out["damage"] = [c.to_dict() for c in changes]
    return out


def _damage(sc, spec: str, scene: Path) -> list:
    """The mode changes a stiffness loss makes at the scene's markers."""
    from twin.analysis.damage import damage_changes, parse_damage

    group, factor = parse_damage(spec)
    with about_scene(scene):
        return damage_changes(sc, group, factor)


def _print_damage(spec: str, changes: list) -> None:
    """The FE modes before and after the damage, and whether an identification sees it."""
    from twin.analysis.damage import VISIBLE_SIGMAS
    from twin.analysis.updating import MAC_STD, MIN_FREQUENCY_STD

    table = Table(title=f"--damage {spec}: the modes at the markers")
    for col in ("mode", "intact Hz", "damaged Hz", "Δf %", "MAC", "visible"):
        table.add_column(col, justify="right")
    for c in changes:
        table.add_row(
            str(c.mode),
            f"{c.frequency_hz:.3f}",
            f"{c.damaged_hz:.3f}",
            f"{100 * c.change:+.2f}",
            f"{c.mac:.4f}",
            "yes" if c.visible else "no",
        )
    console.print(table)
    seen = [c for c in changes if c.visible]
    limit = f"{VISIBLE_SIGMAS:g} × {100 * MIN_FREQUENCY_STD:g} % in frequency or "
    limit += f"1 − MAC ≥ {VISIBLE_SIGMAS * MAC_STD:g}"
    if seen:
        big = max(seen, key=lambda c: abs(c.change))
        console.print(
            f"visible: {len(seen)} of {len(changes)} modes move beyond what an identification "
            f"resolves ({limit}); the most, mode {big.mode} ({big.frequency_hz:.2f} Hz), "
            f"by {100 * big.change:+.2f} %"
        )
    else:
        console.print(f"not visible: no mode moves beyond {limit}")


def _exit_on_problems(found: Search) -> None:
    """Exit status 1 while a problem remains (the set-up would not measure every marker)."""
    if found.best.problems:
        raise typer.Exit(1)


def _candidate_rows(found: Search) -> list[dict]:
    return [
        {
            "focal_length_m": c.focal_length_m,
            "camera_m": list(c.camera_m),
            "look_at_m": list(c.look_at_m) if c.look_at_m else None,
            "f_number": c.plan.f_number,
            "focus_distance_m": c.plan.focus_distance_m,
            "mean_resolution_mm": c.mean_resolution_mm,
            "offsets": c.offsets,
            "problems": c.problems,
        }
        for c in found.candidates
    ]


def _print_candidates(rows: list[dict]) -> None:
    cand = Table(title="candidates")
    for col in ("f mm", "camera m", "aim m", "F", "focus m", "mean resolution mm", "problems"):
        cand.add_column(col, justify="right")
    for r in rows:
        cand.add_row(
            f"{r['focal_length_m'] * 1e3:g}",
            ", ".join(f"{v:g}" for v in r["camera_m"]),
            ", ".join(f"{v:.3g}" for v in r["look_at_m"] or ()),
            f"{r['f_number']:g}",
            f"{r['focus_distance_m']:.2f}",
            "-" if r["mean_resolution_mm"] is None else f"{r['mean_resolution_mm']:.5f}",
            escape("; ".join(r["problems"])) or "-",  # each named, not counted
        )
    console.print(cand)


def _print_predictions(name: str, p: Plan) -> None:
    table = Table(title=f"{name}: predictions")
    cols = ("id", "path m", "blur px", "φ px", "φ(θ) px", "SF lat", "SF vert", "peak DN")
    for col in (*cols, "resolution mm", "field mm", "haze mm", "gain ±%"):
        table.add_column(col, justify="right")
    for r in p.markers:
        phi_theta = r.binarised_diameter_px
        table.add_row(
            str(r.id),
            f"{r.optical_path_m:.3f}",
            f"{r.blur_px:.1f}",
            f"{r.apparent_diameter_px:.1f}",
            "-" if phi_theta is None else f"{phi_theta:.1f}",
            f"{r.sf_lateral_mm_per_px:.4f}",
            f"{r.sf_vertical_mm_per_px:.4f}",
            f"{r.peak_dn:.0f}" + (" sat" if r.saturated else ""),
            f"{r.resolution_mm:.4f}",
            f"{r.field_resolution_mm:.4f}",
            "-" if r.haze_mm is None else f"{r.haze_mm:.4f}",
            f"{r.gain_uncertainty_percent:.2f}",
        )
    console.print(table)
    console.print(
        "resolution mm: what a run of this scene reads, its images where its geometry puts "
        "them on the pixel grid; field mm: the mean over the images' sub-pixel placements — "
        "what the same set-up reads in the field, where that is not known to a pixel"
    )
    if p.markers and p.markers[0].haze_mm is None:
        console.print(f"haze mm -: {escape(p.markers[0].haze_note)}")
    hazy_rows = [r for r in p.markers if r.haze_mm is not None]
    worse = [r.id for r in hazy_rows if r.haze_mm > 1.2 * r.haze_without_fiducial_mm]
    if worse:
        console.print(
            f"the Eq. 4.1 fiducial adds its own heat haze to {len(worse)} markers "
            f"({', '.join(map(str, worse))}): its line of sight does not share their "
            "turbulence (haze only near the lens is shared)"
        )
    hazy = [r.id for r in hazy_rows if r.haze_mm > r.noise_resolution_mm]
    if hazy:
        console.print(
            f"heat haze dominates the resolution of {len(hazy)} of {len(p.markers)} markers "
            f"({', '.join(map(str, hazy))}): its image motion exceeds the tracking's scatter"
        )
    console.print(
        "gain ±%: 1σ of the calibrated scaling factor from the scene's \\[calibration] budget "
        "(docs/calibration.md) — a reading of x mm is x ± x·gain beside the noise resolution"
    )


def _print_verdict(found: Search) -> None:
    for row in found.best.offsets:
        console.print(
            f"offset marker {row['id']} sideways by {row['moved_mm']:+.1f} mm "
            f"(jig_offset_m = {[round(v, 4) for v in row['jig_offset_m']]}) to clear its neighbour"
        )
    for prob in found.best.problems:
        console.print(f"[bold red]problem:[/] {escape(prob)}", soft_wrap=True)
    if not found.best.problems:
        console.print("every marker is measurable with these settings")
