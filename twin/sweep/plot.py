"""Accuracy maps of a sweep: a score over two varied parameters (mean over the rest)."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from twin.errors import TwinError
from twin.fileio import save_figure
from twin.sweep.run import RESULTS

PREFERRED_AXES = ("distance_m", "blur_px", "f_number", "focus_distance_m", "marker_diameter_m")


def read_results(folder: str | os.PathLike[str]):
    """The results table of a sweep folder as a pandas DataFrame, and the varied names."""
    import pyarrow.parquet as pq

    root = Path(folder)
    path = root / RESULTS
    if not path.is_file():
        raise TwinError(f"{path}: missing — run `twin sweep SWEEP.toml --out {root}` first")
    spec = json.loads((root / "sweep.json").read_text())["spec"]
    varied = [*spec["grid"], *(spec["random"]["ranges"] if spec["random"]["samples"] else {})]
    return pq.read_table(path).to_pandas(), varied


def _axes(varied: list[str], x: str | None, y: str | None) -> tuple[str, str | None]:
    order = sorted(varied, key=lambda n: PREFERRED_AXES.index(n) if n in PREFERRED_AXES else 99)
    x = x or (order[0] if order else None)
    if x is None:
        raise TwinError("the sweep varies no parameter: nothing to plot")
    y = y or next((n for n in order if n != x), None)
    for name in (x, y):
        if name is not None and name not in varied:
            raise TwinError(f"--x/--y: {name!r} is not a varied parameter ({', '.join(varied)})")
    return x, y


def score_grid(df, score: str, x: str, y: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The map :func:`plot_sweep` draws: the sorted values of ``x`` and ``y`` and the mean
    ``score`` of the finished cases in each (y, x) cell (NaN where no case finished).

    Parameters
    ----------
    df : pandas.DataFrame
        The results table (:func:`read_results`).
    score, x, y : str
        Column names.

    Returns
    -------
    xs, ys : ndarray
        Cell coordinates.
    grid : (len(ys), len(xs)) ndarray
    """
    xs = np.sort(df[x].unique())
    ys = np.sort(df[y].unique())
    grid = np.full((len(ys), len(xs)), np.nan)
    mean = df[df.status == "ok"].groupby([y, x])[score].mean()
    for (yv, xv), v in mean.items():
        grid[np.searchsorted(ys, yv), np.searchsorted(xs, xv)] = v
    return xs, ys, grid


def _saturated_cells(df, x: str, y: str, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """(len(ys), len(xs)) whether every finished case of a cell saturated the sensor."""
    hot = np.zeros((len(ys), len(xs)), bool)
    if "saturated" not in df.columns:
        return hot
    done = df[df.status == "ok"]
    for (yv, xv), v in done.groupby([y, x])["saturated"].min().items():
        hot[np.searchsorted(ys, yv), np.searchsorted(xs, xv)] = bool(v >= 1.0)
    return hot


def plot_sweep(
    folder: str | os.PathLike[str],
    *,
    score: str = "rmse_mm",
    x: str | None = None,
    y: str | None = None,
) -> list[Path]:
    """Draw ``score`` against the sweep's parameters into ``folder/plots``.

    Two varied parameters give a map (cells annotated, failed cases blank); one gives a
    curve. Further parameters are averaged over. Returns the files written.
    """
    from matplotlib.figure import Figure

    df, varied = read_results(folder)
    if score not in df.columns and f"score_{score}" not in df.columns:
        have = [c for c in df.columns if c not in (*varied, "case", "status", "error", "seconds")]
        raise TwinError(f"--score: {score!r} is not in the results ({', '.join(have)})")
    x, y = _axes(varied, x, y)
    ok = df[df.status == "ok"]
    out = Path(folder) / "plots"
    out.mkdir(exist_ok=True)
    fig = Figure(figsize=(7, 4.5))
    ax = fig.subplots()
    scattered = y is not None and max(df[x].nunique(), df[y].nunique()) > 12
    if score not in df.columns and f"score_{score}" in df.columns:
        score = f"score_{score}"
    if y is None:
        g = ok.groupby(x)[score].agg(["mean", "min", "max"]).reset_index()
        ax.plot(g[x], g["mean"], "o-")
        ax.fill_between(g[x], g["min"], g["max"], alpha=0.2)
        ax.set_xlabel(x)
        ax.set_ylabel(score)
    elif scattered:  # random samples: every case a point coloured by its score
        sc = ax.scatter(ok[x], ok[y], c=ok[score], cmap="viridis", s=18)
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        fig.colorbar(sc, ax=ax, label=score)
    else:
        xs, ys, grid = score_grid(df, score, x, y)
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
        ax.set_xlabel(x)
        ax.set_ylabel(y)
        fig.colorbar(im, ax=ax, label=score)
        hot = _saturated_cells(df, x, y, xs, ys)
        for i in range(len(ys)):
            for j in range(len(xs)):
                if np.isfinite(grid[i, j]):
                    ax.text(
                        j, i, f"{grid[i, j]:.3g}", ha="center", va="center", color="w", fontsize=7
                    )
                elif hot[i, j]:  # not scored: the image saturated the sensor
                    ax.text(j, i, "saturated", ha="center", va="center", color="C3", fontsize=7)
    others = [n for n in varied if n not in (x, y)] if not scattered else []
    failed = int((df.status != "ok").sum())
    ax.set_title(
        f"{score} ({len(ok)} cases"
        + (f", {failed} failed" if failed else "")
        + (f"; mean over {', '.join(others)}" if others else "")
        + ")",
        fontsize=9,
    )
    path = out / (f"{score}_{x}" + (f"_{y}" if y else "") + ".png")
    save_figure(fig, path)
    return [path]
