"""``twin modes`` and ``twin simulate``: the structural model of a scene."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from twin.cli.common import about_scene, console, print_json, require
from twin.scene.io import load_scene


def modes_command(
    scene: Annotated[Path, typer.Argument(help="Scene TOML file or a name in scenes/.")],
    count: Annotated[int, typer.Option("--count", help="Number of modes.")] = 10,
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list.")] = False,
) -> None:
    """Natural frequencies, kinds and damping of the scene's structure (FE model).

    Synopsis: twin modes SCENE [--count N] [--json]

    Natural frequencies, kinds (vertical, lateral, torsional, axial, local) and damping of
    the scene's FE model (or, for `kind = "modal"`, of its modal file)

    `--json`: list of `{"mode", "frequency_hz", "kind", "damping_ratio"}`
    """
    from twin.structure.build import build_model, scene_modes

    require(count >= 1, "--count", f"must be >= 1 (got {count})")
    sc = load_scene(scene)
    with about_scene(scene):
        model = build_model(sc)
        basis = scene_modes(sc, model, n_modes=count)
    rows = [
        {"mode": i + 1, "frequency_hz": float(f), "kind": k, "damping_ratio": float(z)}
        for i, (f, k, z) in enumerate(
            zip(basis.frequencies_hz, basis.kinds, basis.damping_ratios, strict=True)
        )
    ]
    if as_json:
        print_json(rows)
        return
    # a modal structure's mass is in its mass-normalised shapes, not in the nodes
    what = (
        f"modes from {Path(sc.structure.modal_file).name}"
        if sc.structure.kind == "modal"
        else f"{model.total_mass():.1f} kg"
    )
    table = Table(title=f"{sc.name}: {len(model.nodes)} nodes, {what}")
    for col in ("mode", "frequency Hz", "kind", "damping"):
        table.add_column(col, justify="right")
    for r in rows:
        table.add_row(
            str(r["mode"]), f"{r['frequency_hz']:.3f}", r["kind"], f"{r['damping_ratio']:.4f}"
        )
    console.print(table)


def simulate_command(
    scene: Annotated[Path, typer.Argument(help="Scene TOML file or a name in scenes/.")],
    out: Annotated[Path, typer.Option("--out", help="Output folder for the ground truth.")],
) -> None:
    """Solve the scene's load case and write the ground truth (marker motion, modes).

    Synopsis: twin simulate SCENE --out DIR

    Solves the scene's `[load]` (tap, ambient, traffic) by modal superposition, with a
    progress bar

    Writes `DIR/ground_truth.npz` (times, marker rest positions and displacements, modal
    coordinates, node displacements when small, contact-sensor records), `DIR/markers.csv`
    (time, marker, dx/dy/dz in mm) and `DIR/modes.json`
    """
    from twin.structure.simulate import simulate
    from twin.structure.truth import save_ground_truth

    sc = load_scene(scene)
    progress = Progress(
        TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(), console=console
    )
    from twin.jobs.folder import claim_folder, finish_folder

    with about_scene(scene), progress as bar:
        task = bar.add_task("structure: modal superposition", total=4)
        gt, _, basis = simulate(
            sc, progress=lambda done, total: bar.update(task, completed=done, total=total)
        )
        claim_folder(out, "simulate", sc)  # after the checks: a refused scene writes nothing
        files = save_ground_truth(gt, out)
        finish_folder(out)
    peak = abs(gt.marker_displacement_m).max(axis=(0, 1)) * 1e3
    console.print(
        f"{len(gt.times_s)} frames × {len(gt.marker_ids)} markers, {len(basis.kinds)} modes "
        f"(first {basis.frequencies_hz[0]:.2f} Hz); peak marker motion x/y/z = "
        f"{peak[0]:.3f}/{peak[1]:.3f}/{peak[2]:.3f} mm"
    )
    for f in files:
        console.print(f"wrote {f}")


structure_app = typer.Typer(
    rich_markup_mode=None,
    help="The structural model: its nodes (what markers, masses and sensors attach to).",
    no_args_is_help=True,
)


@structure_app.command("nodes")
def nodes_command(
    scene: Annotated[Path, typer.Argument(help="Scene TOML file or a name in scenes/.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print a JSON list.")] = False,
) -> None:
    """Every named node of the scene's structure: position, held DOFs, springs, point mass and
    the markers / contact sensors / taps on it (names a scene can refer to; members split
    into segments name their inner nodes "N1-N2/k").

    Synopsis: twin structure nodes SCENE [--json]

    Every named node of the scene's FE model (generated inner nodes of segmented members are
    `N1-N2/k`): position, held DOFs, springs, point mass and the markers, contact sensors
    and taps on it

    A structure with mass on a DOF nothing stiffens, a rigid-body motion or a mechanism is
    refused by `scene check`, `modes`, `simulate` and `run` in one line naming the node, the
    DOF and the fix (restrain it, brace it, or add a spring)
    """
    from twin.structure.build import build_model
    from twin.structure.model import DOF_NAMES

    sc = load_scene(scene)
    with about_scene(scene):
        model = build_model(sc)
    users: dict[str, list[str]] = {}
    for m in sc.markers:
        if m.node is not None and not m.fiducial:
            users.setdefault(m.node, []).append(f"marker {m.id}")
    for i, c in enumerate(sc.contact_sensors):
        users.setdefault(c.node, []).append(f"sensor {i}")
    for n in sc.load.tap_nodes if sc.load is not None else ():
        users.setdefault(n, []).append("tap")
    masses: dict[int, float] = {}
    for idx, kg in model.point_masses:
        masses[idx] = masses.get(idx, 0.0) + kg
    springs: dict[int, list[str]] = {}
    for idx, dof, k in model.springs:
        springs.setdefault(idx, []).append(f"{DOF_NAMES[dof]} {k:.3g}")
    rows = []
    for name, idx in sorted(model.node_names.items(), key=lambda kv: kv[1]):
        held = model.supports.get(idx, (False,) * 6)
        x, y, z = model.nodes[idx]
        rows.append(
            {
                "name": name,
                "x_m": x,
                "y_m": y,
                "z_m": z,
                "held": [d for d, h in zip(DOF_NAMES, held, strict=True) if h],
                "springs": springs.get(idx, []),
                "mass_kg": masses.get(idx, 0.0),
                "used_by": users.get(name, []),
            }
        )
    if as_json:
        print_json(rows)
        return
    unnamed = len(model.nodes) - len(rows)
    table = Table(
        title=f"{sc.name}: {len(rows)} named nodes"
        + (f" (+{unnamed} unnamed inner nodes)" if unnamed else "")
    )
    for col in ("name", "x m", "y m", "z m", "held", "springs", "mass kg", "used by"):
        table.add_column(col, justify="left" if col in ("name", "held", "used by") else "right")
    for r in rows:
        table.add_row(
            r["name"],
            f"{r['x_m']:.3f}",
            f"{r['y_m']:.3f}",
            f"{r['z_m']:.3f}",
            " ".join(r["held"]) or "—",
            ", ".join(r["springs"]) or "—",
            f"{r['mass_kg']:.3g}" if r["mass_kg"] else "—",
            ", ".join(r["used_by"]) or "—",
        )
    console.print(table)
