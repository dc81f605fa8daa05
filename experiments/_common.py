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

from twin.fileio import atomic_write, write_csv_rows

console = Console(width=120)


def output_dir(description: str, default: str) -> Path:
    """Parse ``--out DIR`` (default ``out/<default>``) and create the folder."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", type=Path, default=Path("out") / default, help="output folder")
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    return out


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
