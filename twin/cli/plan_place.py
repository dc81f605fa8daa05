"""``twin plan --place N``: the chosen marker layout, printed or as JSON (and written)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from twin.cli.common import about_scene, console, print_json

#: A mode whose Cramér–Rao frequency 1σ exceeds this share of its frequency is reported as
#: not excited by the record (the load does not move it above the noise).
UNEXCITED_STD = 0.1


def run_place(
    sc,
    path: Path,
    n: int,
    what: tuple[str, str],
    write: Path | None,
    as_json: bool,
    tradeoff: Path | None,
) -> None:
    """``twin plan --place``: the chosen layout against a uniform one and the scene's own;
    ``what`` is (``--modes``, ``--candidates``)."""
    from dataclasses import asdict

    from twin.plan.place import place_markers
    from twin.plan.targets import parse_modes

    modes, candidates = what
    targets = parse_modes(modes)
    with about_scene(path):
        found = place_markers(sc, n, targets, tradeoff=tradeoff is not None, candidates=candidates)
    if write is not None:
        _write(sc, found, write)
    if tradeoff is not None:
        from twin.plan.tradeoff import plot_tradeoff

        title = f"{sc.name}: {len(found.modes_hz)} target modes, {found.usable} usable positions"
        plot_tradeoff(tradeoff, list(found.tradeoff), len(found.modes_hz), title)
    layouts = {"chosen": found.chosen, "uniform": found.uniform, "own": found.own}
    if as_json:
        print_json({
            "modes_hz": found.modes_hz, "nodes": found.nodes, "candidates": found.candidates,
            "usable": found.usable, "problems": found.problems,
            **{k: asdict(v) for k, v in layouts.items()},
            "bounds": {k: asdict(v) for k, v in found.bounds.items()},
            "tradeoff": [asdict(p) for p in found.tradeoff],
        })  # fmt: skip
    else:
        _print(sc, found, n, layouts, write, tradeoff)
    if found.problems:
        raise typer.Exit(1)


def _write(sc, found, write: Path) -> None:
    """The scene with the chosen markers, numbered 1, 2, … around the fiducials' ids."""
    from twin.scene.io import save_scene

    taken = {m.id for m in found.markers if m.fiducial}
    free = (i for i in range(1, 10**6) if i not in taken)
    markers = [m if m.fiducial else m.model_copy(update={"id": next(free)})
               for m in found.markers]  # fmt: skip
    save_scene(sc.model_copy(update={"markers": tuple(markers)}), write)


def _print(sc, found, n: int, layouts: dict, write, tradeoff) -> None:
    modes_hz = ", ".join(f"{f:.2f}" for f in found.modes_hz)
    table = Table(title=f"{n} markers for the modes at {modes_hz} Hz")
    for col in ("layout", "markers", "log10 det Fisher", "condition", "max AutoMAC"):
        table.add_column(col, justify="right")
    counts = {"chosen": n, "uniform": n, "own": sum(not m.fiducial for m in sc.markers)}
    for name, m in layouts.items():
        table.add_row(name, str(counts[name]), f"{m.log10_det_fisher:.2f}",
                      f"{m.condition:.3g}", f"{m.max_off_automac:.3f}")  # fmt: skip
    console.print(table)
    _print_bounds(sc, found)
    where = f"{found.usable} usable of {found.candidates} positions"
    console.print(f"chosen among {where}: " + ", ".join(found.nodes))
    if found.chosen.alike:  # said: these markers cannot tell the pairs apart
        pairs = "; ".join(
            f"{found.modes_hz[a]:.2f} and {found.modes_hz[b]:.2f} Hz (AutoMAC {mac:.2f})"
            for a, b, mac in found.chosen.alike
        )
        console.print(
            f"modes that look alike at these markers: {pairs} — more lines of markers (the "
            "other side, through a mirror or a second camera; another height) would tell "
            "them apart"
        )
    for p in found.problems:
        console.print(f"problem: {escape(p)}")
    if tradeoff is not None:
        console.print(f"wrote the trade-off curve to {tradeoff}")
    if write is not None:
        console.print(f"wrote {write}")


def _cell(std: float | None, mac: float | None, f_hz: float) -> str:
    if std is None:
        return "-"
    if std > UNEXCITED_STD * f_hz:
        return "not excited"
    return f"{100 * std / f_hz:.2g} % | {mac:.1g}"


def _print_bounds(sc, found) -> None:
    """Each mode's Cramér–Rao frequency 1σ and expected 1 − MAC, per layout."""
    load = sc.load
    table = Table(
        title=f"Cramér–Rao 1σ of each frequency (% of f) | expected 1 − MAC of its shape "
        f"(a lower bound), for the scene's {load.kind} record of {load.duration_s:g} s"
    )
    table.add_column("mode Hz", justify="right")
    for name in found.bounds:
        table.add_column(name, justify="right")
    for r, f in enumerate(found.modes_hz):
        cells = [_cell(b.frequency_std_hz[r], b.mac_deficit[r], f) for b in found.bounds.values()]
        table.add_row(f"{f:.2f}", *cells)
    console.print(table)
    reason = next((b.reason for b in found.bounds.values() if b.reason), None)
    if reason:
        console.print(f"bounds -: {escape(reason)}")
