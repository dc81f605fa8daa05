"""Helpers shared by the CLI commands: consoles, JSON output, argument checks."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

from rich.console import Console

from twin.errors import TwinError

console = Console()
if not console.is_terminal:  # pipes and CI logs: do not squeeze tables into 80 columns
    console = Console(width=120)
err_console = Console(stderr=True)


def _clean(obj: Any) -> Any:
    """Replace non-finite floats by None so the output is strict JSON."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return obj


def print_json(obj: Any) -> None:
    """Write ``obj`` as strict JSON (``inf`` → ``null``) to standard output."""
    sys.stdout.write(json.dumps(_clean(obj), indent=2) + "\n")


@contextmanager
def about_scene(path: object) -> Iterator[None]:
    """Prefix one-line errors raised while working on a scene with the scene's file."""
    try:
        yield
    except TwinError as exc:
        if str(exc).startswith(str(path)):
            raise
        raise TwinError(f"{path}: {exc}") from None


def require(condition: bool, option: str, reason: str) -> None:
    """Raise a one-line :class:`TwinError` about ``option`` unless ``condition`` holds."""
    if not condition:
        raise TwinError(f"{option}: {reason}")


def progress_columns(extra: str | None = None) -> tuple:
    """The columns of twin's progress bars: description, bar, done/total, an optional
    text field ``extra`` of the task, elapsed and remaining time."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    more = (TextColumn(f"{{task.fields[{extra}]}}"),) if extra else ()
    return (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        *more,
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )


@contextmanager
def stage_progress(prefix: str = "") -> Iterator[Callable[[str, int, int], None]]:
    """A rich progress display with one bar per stage; yields ``progress(stage, done,
    total)``, the callback the long-running library functions take."""
    from rich.progress import Progress

    with Progress(*progress_columns(), console=console) as bar:
        tasks: dict[str, Any] = {}

        def progress(stage: str, done: int, total: int) -> None:
            if stage not in tasks:
                tasks[stage] = bar.add_task(f"{prefix}{stage}", total=total)
            bar.update(tasks[stage], completed=done)

        yield progress


def note_low_spp(spp: int) -> None:
    """Say (on stderr) when ``spp`` is too low for accuracy figures."""
    from twin.render.params import ACCURATE_SPP

    if spp < ACCURATE_SPP:
        err_console.print(
            f"[yellow]note:[/] --spp {spp} < {ACCURATE_SPP}: the rendered edges keep Monte Carlo "
            "noise above the sensor's, so binarised-centroid errors come out wrong (too low "
            f"below ~32 spp, up to 2x too high at 64); use --spp {ACCURATE_SPP} or more for "
            "accuracy figures",
            highlight=False,
            soft_wrap=True,
        )
