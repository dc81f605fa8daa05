"""Helpers for the experiment scripts: output folder, atomic CSV/PNG writing, printing."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from rich.console import Console
from rich.table import Table

from twin.allocator import keep_freed_memory
from twin.fileio import atomic_write, write_csv_rows

console = Console(width=120)


def output_dir(description: str, default: str) -> Path:
    """Parse ``--out DIR`` (default ``out/<default>``) and create the folder (and keep
    freed memory for reuse, :mod:`twin.allocator`, as ``twin`` does)."""
    keep_freed_memory()
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", type=Path, default=Path("out") / default, help="output folder")
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    return out


def placement_parser(description: str, *, modes: int, ambient_s: float | None, out: str):
    """The options the placement experiments share: ``--scene``, ``--n``, ``--modes``,
    ``--spp``, ``--out`` and the ambient load (``--ambient-s``, ``--ambient-prefix``,
    ``--ambient-rms-n``); freed memory kept for reuse (:mod:`twin.allocator`)."""
    keep_freed_memory()
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--scene", default="dual_side_truss")
    parser.add_argument("--n", type=int, default=8)
    parser.add_argument("--modes", type=int, default=modes)
    parser.add_argument("--spp", type=int, default=64)
    parser.add_argument("--out", type=Path, default=Path("out") / out)
    parser.add_argument(
        "--ambient-s",
        type=float,
        default=ambient_s,
        help="replace the scene's load by ambient forces on its nodes for this many seconds "
        "(the scene's own tap may not excite every target mode)",
    )
    parser.add_argument(
        "--ambient-prefix",
        default=None,
        help="with --ambient-s: the nodes the ambient forces act on (name prefix; e.g. edge_ "
        "on the field girder, whose nodes have no lower_)",
    )
    parser.add_argument(
        "--ambient-rms-n", type=float, default=None, help="with --ambient-s: the force RMS per node"
    )
    return parser


def ambient_scene(scene, args):
    """``scene`` with its load replaced by the ambient forces ``args`` ask for (unchanged
    without ``--ambient-s``)."""
    if args.ambient_s is None:
        return scene
    update = {"kind": "ambient", "duration_s": args.ambient_s}
    if args.ambient_prefix:
        update["ambient_nodes_prefix"] = args.ambient_prefix
    if args.ambient_rms_n is not None:
        update["ambient_rms_n"] = args.ambient_rms_n
    return scene.model_copy(update={"load": scene.load.model_copy(update=update)})


def write_csv(path: Path, rows: Sequence[dict]) -> Path:
    """Write dict rows as CSV (atomically: no half-written file on interruption)."""
    return write_csv_rows(path, list(rows))


def save_figure(fig: plt.Figure, path: Path) -> Path:
    """Save a matplotlib figure as PNG atomically and close it."""
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png"))
    plt.close(fig)
    return path


def identified_hz(
    scene, work: Path, name: str, spp: int, targets, *, seed: int | None = None
) -> list[float | None]:
    """Run ``twin run`` on ``scene`` (frames not kept) and give, per target frequency, the
    nearest credible mode it identifies within 1 % with MAC ≥ 0.9 against the FE mode, or
    None."""
    import json
    import subprocess
    import sys

    from twin.scene import save_scene

    path = save_scene(scene, work / f"{name}.toml")
    run = work / name
    cmd = [sys.executable, "-m", "twin", "run", str(path), "--out", str(run), "--spp", str(spp),
           "--sample-every", "100000"]  # fmt: skip
    if seed is not None:
        cmd += ["--seed", str(seed)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"twin run failed on {name}: {proc.stderr[-400:]}")
    modes = json.loads((run / "summary.json").read_text())["modes"]
    out = []
    for f in targets:
        hit = [m for m in modes if abs(m["frequency_hz"] / f - 1) < 0.01 and (m["mac"] or 0) >= 0.9]
        out.append(
            min(hit, key=lambda m: abs(m["frequency_hz"] - f))["frequency_hz"] if hit else None
        )
    return out


def print_table(title: str, rows: Sequence[dict]) -> None:
    """Print rows (thesis value beside the twin's) as a table."""
    table = Table(title=title)
    for key in rows[0]:
        table.add_column(str(key), justify="right")
    for r in rows:
        table.add_row(*(f"{v:.6g}" if isinstance(v, float) else str(v) for v in r.values()))
    console.print(table)
