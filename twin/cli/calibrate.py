"""``twin calibrate``: update a scene's structure from identified modes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.table import Table

from twin.cli.common import about_scene, console, print_json, require
from twin.errors import TwinError
from twin.scene.io import load_scene


def _measured(modes: Path | None, tracks: Path | None, fs_hz: float | None, scene) -> list:
    """The measured modes: a JSON file (``twin run``'s summary.json, or the list
    ``twin analyze --json`` prints), or identified here from a tracks table."""
    from twin.analysis.modes_file import read_modes
    from twin.analysis.updating import MeasuredMode

    if (modes is None) == (tracks is None):
        raise TwinError("--modes / --tracks: give exactly one")
    if tracks is not None:
        from twin.analysis.identify import analyse_tracks, read_tracks

        require(fs_hz is not None and fs_hz > 0, "--fs", "the tracks' frame rate (Hz) is needed")
        data, channels, _ = read_tracks(tracks)
        found, _ = analyse_tracks(data, channels, fs_hz, scene=scene)
        # identified here: shapes pair the modes (MAC), not their directions
        return [MeasuredMode(m.frequency_hz, m.frequency_std_hz, m.shape) for m in found.credible]
    return read_modes(modes)


def _plot(cal, path: Path) -> Path:
    """Frequency error and MAC of every measured mode, before and after the fit."""
    from matplotlib.figure import Figure

    from twin.fileio import save_figure

    f = np.array([m.frequency_hz for m in cal.measured])
    x = np.arange(len(f))
    fig = Figure(figsize=(9, 3.6))
    a1, a2 = fig.subplots(1, 2)
    a1.bar(x - 0.2, (cal.before_hz / f - 1) * 100, 0.4, label="before")
    a1.bar(x + 0.2, (cal.after_hz / f - 1) * 100, 0.4, label="after")
    a1.axhline(0, color="k", lw=0.8)
    a1.set_ylabel("FE − measured, %")
    a1.legend()
    a2.bar(x - 0.2, cal.mac_before, 0.4, label="before")
    a2.bar(x + 0.2, cal.mac_after, 0.4, label="after")
    a2.set_ylim(0, 1.05)
    a2.set_ylabel("MAC")
    for ax in (a1, a2):
        ax.set_xticks(x, [f"{v:.2f}" for v in f], rotation=45)
        ax.set_xlabel("measured mode, Hz")
    fig.tight_layout()
    return save_figure(fig, path, dpi=120)


def _why(cal, i: int) -> str:
    """Why parameter i is not reported as a number."""
    p, sd = cal.params[i], cal.std[i]
    if cal.at_bound[i]:
        side, bound = ("lower", p.lower) if cal.at_bound[i] < 0 else ("upper", p.upper)
        return f"held at its {side} bound {bound:g}: the modes want it beyond; widen the bounds"
    if not np.isfinite(sd):
        return "the modes do not move it"
    at = cal.fitted[i] if cal.fitted is not None else cal.values[i]
    return f"std {sd:.3g} is {sd / max(abs(at), 1e-12):.0%} of the fitted {at:.4g}"


def _report(cal) -> dict:
    params = []
    for i, p in enumerate(cal.params):
        v, sd = cal.values[i], cal.std[i]
        row = {
            "name": p.name,
            "scene": float(cal.scene_values[i]),
            "start": float(cal.start[i]),
            "lower": p.lower,
            "upper": p.upper,
        }
        if cal.identifiable[i]:
            row |= {"value": float(v), "std": float(sd), "identifiable": True}
        else:
            row |= {"value": None, "std": None, "identifiable": False, "reason": _why(cal, i)}
        params.append(row)

    def num(v: float) -> float | None:
        return None if np.isnan(v) else float(v)

    modes = [
        {
            "measured_hz": m.frequency_hz,
            "before_hz": num(b),
            "after_hz": num(a),
            "mac_before": num(mb),
            "mac_after": num(ma),
        }
        for m, b, a, mb, ma in zip(
            cal.measured, cal.before_hz, cal.after_hz, cal.mac_before, cal.mac_after, strict=True
        )
    ]
    return {"parameters": params, "modes": modes, "cost": list(cal.cost)}


def _print_report(report: dict, title: str) -> None:
    """The before/after table of the modes and the table of the fitted parameters."""
    table = Table(title=title)
    for col in ("measured Hz", "FE before", "Δ %", "FE after", "Δ %", "MAC after"):
        table.add_column(col, justify="right")
    for r in report["modes"]:
        f = r["measured_hz"]
        if r["after_hz"] is None:
            table.add_row(f"{f:.3f}", "no FE mode within 25 %", "", "", "", "")
            continue
        table.add_row(
            f"{f:.3f}",
            f"{r['before_hz']:.3f}",
            f"{(r['before_hz'] / f - 1) * 100:+.2f}",
            f"{r['after_hz']:.3f}",
            f"{(r['after_hz'] / f - 1) * 100:+.2f}",
            "—" if r["mac_after"] is None else f"{r['mac_after']:.3f}",
        )
    console.print(table)
    ptable = Table(title="parameters")
    for col in ("parameter", "start", "fitted", "± std", "bounds"):
        ptable.add_column(col, justify="left" if col == "parameter" else "right")
    for r in report["parameters"]:
        fitted = f"{r['value']:.4g}" if r["identifiable"] else "unidentifiable"
        std = f"{r['std']:.2g}" if r["identifiable"] else r["reason"]
        start = f"{r['scene']:.4g}" + (f" → {r['start']:.4g}" if r["start"] != r["scene"] else "")
        ptable.add_row(r["name"], start, fitted, std, f"{r['lower']:g}–{r['upper']:g}")
    console.print(ptable)


def calibrate_command(
    scene: Annotated[Path, typer.Argument(help="Scene TOML file or a name in scenes/.")],
    param: Annotated[
        list[str],
        typer.Option(
            "--param",
            help="NAME=LOW:HIGH, repeatable: stiffness:GROUP (a member group's factor) or "
            "a numeric [structure] field (added_mass_kg, joint_axial_factor, …).",
        ),
    ],
    modes: Annotated[
        Path | None,
        typer.Option("--modes", help="Identified modes: summary.json or twin analyze --json."),
    ] = None,
    tracks: Annotated[
        Path | None, typer.Option("--tracks", help="Or a tracks table to identify here.")
    ] = None,
    fs_hz: Annotated[float | None, typer.Option("--fs", help="Frame rate of --tracks.")] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Write the updated scene here (TOML; a PNG beside it)."),
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print the fit as JSON.")] = False,
) -> None:
    """Fit structure parameters to identified modes (frequencies and MAC, scipy least squares):
    before/after table, parameter ± std (or 'unidentifiable'), updated scene.

    Synopsis: twin calibrate SCENE --param NAME=LOW:HIGH … (--modes MODES.json | --tracks
    TRACKS --fs HZ) [--out UPDATED.toml] [--json]

    Model updating: fits member-group stiffness factors (`stiffness:GROUP`, e.g.
    `stiffness:lower chord=0.5:1.5`; the groups are in `[structure] stiffness_factors`) or
    any numeric `[structure]` field (`added_mass_kg`, `joint_axial_factor`, …) to identified
    modes (`twin run`'s `summary.json`, `twin analyze --json`, or a tracks table identified
    here) by bounded least squares on the frequency errors (σ at least 0.1 %) and 1 − MAC,
    FE modes paired by MAC within 25 % and tracked through the fit (a mode given with a
    `direction` — `lateral`, `vertical`, `torsional` — and no shape, as a thesis table gives
    it, pairs to FE modes of that kind; an unpaired mode costs as much as the worst pairable
    one)

    Prints the before/after table and each parameter ± std — or `unidentifiable` with the
    reason, left at its start value — and writes the updated scene and a PNG beside it
    (`experiments/calibrate_closed_loop.py`: three perturbed factors of the dual-side truss
    recovered within 0.84 % from a rendered run, the untouched one reported unidentifiable;
    `experiments/table_3_4.py`: the truss's unknowns fitted to Table 3.4 over four plate
    counts at once)
    """
    from twin.analysis.updating import calibrate, check_parameters, parse_parameter
    from twin.scene.io import save_scene

    require(bool(param), "--param", "name at least one parameter to fit")
    params = [parse_parameter(p) for p in param]
    sc = load_scene(scene)
    check_parameters(sc, params)
    with about_scene(scene):
        measured = _measured(modes, tracks, fs_hz, sc)
        with console.status(f"fitting {len(params)} parameters to {len(measured)} modes"):
            cal = calibrate(sc, measured, params)
    report = _report(cal)
    if out is not None:
        save_scene(cal.scene, out)
        report["plot"] = str(_plot(cal, out.with_suffix(".png")))
        report["scene"] = str(out)
    if as_json:
        print_json(report)
        return
    _print_report(report, f"{sc.name}: {len(measured)} modes")
    if out is not None:
        console.print(f"updated scene → {out} (plot {report['plot']})")
