"""Helpers for the experiment scripts: output folder, atomic CSV/PNG writing, printing."""

from __future__ import annotations

import argparse
import csv
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from rich.console import Console
from rich.table import Table

from twin.fileio import atomic_write

console = Console(width=120)


def output_dir(description: str, default: str) -> Path:
    """Parse ``--out DIR`` (default ``out/<default>``) and create the folder."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--out", type=Path, default=Path("out") / default, help="output folder")
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    return out


def _atomic(path: Path, write) -> Path:
    return atomic_write(path, write)


def write_csv(path: Path, rows: Sequence[dict]) -> Path:
    """Write dict rows as CSV (atomically: no half-written file on interruption)."""

    def write(tmp: str) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            w = csv.DictWriter(fh, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)

    return _atomic(path, write)


def save_figure(fig: plt.Figure, path: Path) -> Path:
    """Save a matplotlib figure as PNG atomically and close it."""
    _atomic(path, lambda tmp: fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png"))
    plt.close(fig)
    return path


def print_table(title: str, rows: Sequence[dict]) -> None:
    """Print rows (thesis value beside the twin's) as a table."""
    table = Table(title=title)
    for key in rows[0]:
        table.add_column(str(key), justify="right")
    for r in rows:
        table.add_row(*(f"{v:.6g}" if isinstance(v, float) else str(v) for v in r.values()))
    console.print(table)
