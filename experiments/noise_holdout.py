"""Held-out check of the planner's accuracy model: scenes drawn at random, each measured by
``twin run``, predicted against measured RMSE per marker axis.

The planner's per-axis resolution (:func:`twin.plan.planner.predictions`: the tracking's
error from first principles, :mod:`twin.plan.noise`, and the heat haze) is never fitted to
a run; here it meets set-ups nobody chose: :func:`twin.validate.random_scenes.random_scene`
draws trusses 5–15 m and girders 15–60 m away, corner cubes, LEDs and printed targets,
random lenses, stops, light, sensor noise, haze on or off, taps and trucks. A draw the
planner refuses is drawn again (counted). Every moving marker axis with a figure is a
point (an axis without one is listed with its reason).

Usage: ``python experiments/noise_holdout.py [--out DIR] [--scenes N] [--first SEED] [--spp N]``
(~10 min for 30 scenes at the default 1,024 spp)
→ ``noise_holdout.csv`` (scene, marker, axis, kind, distance, blur, predicted and measured
RMSE, ratio) and ``noise_holdout.png`` (log-log, the 0.67–1.5× band).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from _common import console, save_figure, write_csv

from twin.allocator import keep_freed_memory
from twin.plan.planner import plan, predictions
from twin.scene import save_scene
from twin.validate.random_scenes import random_scene

BAND = (1 / 1.5, 1.5)


def accepted_scenes(count: int, first: int) -> tuple[list[tuple[int, object]], int]:
    """``count`` random scenes the planner accepts, from seed ``first`` on, and how many
    draws it refused."""
    out, refused, seed = [], 0, first
    while len(out) < count:
        sc = random_scene(seed)
        if plan(sc).problems:
            refused += 1
        else:
            out.append((seed, sc))
        seed += 1
    return out, refused


def measure(seed: int, scene, work: Path, spp: int) -> list[dict]:
    """Run ``twin run`` on ``scene`` and pair each scored axis with its prediction."""
    path = save_scene(scene, work / f"scene_{seed}.toml")
    run = work / f"run_{seed}"
    cmd = [sys.executable, "-m", "twin", "run", str(path), "--out", str(run), "--spp", str(spp)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"twin run failed on random scene {seed}: {proc.stderr[-400:]}")
    measured = json.loads((run / "summary.json").read_text())["markers"]
    pred = {p.id: p for p in predictions(scene)}
    kinds = {m.id: m for m in scene.markers}
    rows = []
    for m in measured:
        if m.get("role") == "reference" or kinds[m["marker"]].fiducial:
            continue
        p = pred[m["marker"]]
        lateral = m["axis"] == "lateral"
        noise = p.noise_lateral_mm if lateral else p.noise_vertical_mm
        predicted = float(np.hypot(noise, p.haze_mm or 0.0))
        field_noise = p.field_lateral_mm if lateral else p.field_vertical_mm
        field = float(np.hypot(field_noise, p.haze_mm or 0.0))
        got = m["rmse_mm"]
        rows.append(
            {
                "scene": seed,
                "structure": scene.structure.kind,
                "load": scene.load.kind,
                "haze": scene.atmosphere is not None,
                "marker": m["marker"],
                "axis": m["axis"],
                "kind": kinds[m["marker"]].kind,
                "distance_m": round(p.optical_path_m, 2),
                "blur_px": round(p.blur_px, 2),
                "predicted_mm": predicted,
                "field_mm": field,
                "measured_mm": got,
                "ratio": None if got is None else got / predicted,
                "field_ratio": None if got is None else got / field,
                "reason": m.get("reason"),
            }
        )
    return rows


def plot(scored: list[dict], scenes: int, path: Path) -> None:
    """Log-log predicted against measured RMSE per marker axis, the 0.67–1.5× band."""
    ratios = np.array([r["ratio"] for r in scored])
    inside = float(np.mean((ratios >= BAND[0]) & (ratios <= BAND[1])))
    fig, ax = plt.subplots(figsize=(6, 6))
    for kind, mark in (("corner_cube", "o"), ("led", "s"), ("printed", "^")):
        sub = [r for r in scored if r["kind"] == kind]
        ax.loglog(
            [r["predicted_mm"] for r in sub],
            [r["measured_mm"] for r in sub],
            mark,
            ms=4,
            alpha=0.7,
            label=f"{kind} ({len(sub)} axes)",
        )
    values = [r[k] for r in scored for k in ("predicted_mm", "measured_mm")]
    xs = np.array([min(values) / 1.5, max(values) * 1.5])
    ax.plot(xs, xs, "k-", lw=0.8, label="measured = predicted")
    ax.fill_between(xs, xs * BAND[0], xs * BAND[1], color="0.85", label="0.67–1.5×")
    ax.set_xlabel("predicted RMSE (mm)")
    ax.set_ylabel("measured RMSE, twin run (mm)")
    ax.set_title(f"{scenes} random scenes: {100 * inside:.0f} % of {ratios.size} axes in band")
    ax.legend(fontsize=8)
    save_figure(fig, path)


def main() -> None:
    keep_freed_memory()  # as twin does (twin.allocator)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out") / "noise_holdout")
    parser.add_argument("--scenes", type=int, default=30, help="scenes to measure")
    parser.add_argument("--first", type=int, default=1000, help="first seed drawn")
    parser.add_argument("--spp", type=int, default=1024, help="samples per pixel of the renders")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    scenes, refused = accepted_scenes(args.scenes, args.first)
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (seed, sc) in enumerate(scenes, 1):
            rows += measure(seed, sc, Path(tmp), args.spp)
            console.print(f"[{i}/{len(scenes)}] scene {seed}: {len(rows)} axes so far")
    write_csv(args.out / "noise_holdout.csv", rows)
    scored = [r for r in rows if r["ratio"] is not None]
    ratios = np.array([r["ratio"] for r in scored])
    inside = float(np.mean((ratios >= BAND[0]) & (ratios <= BAND[1])))
    plot(scored, len(scenes), args.out / "noise_holdout.png")
    q = np.percentile(ratios, [0, 5, 25, 50, 75, 95, 100])
    field = np.array([r["field_ratio"] for r in scored])
    console.print(
        f"{len(scenes)} scenes ({refused} draws refused by the planner), {ratios.size} marker "
        f"axes scored, {len(rows) - ratios.size} without a figure; measured/predicted within "
        f"0.67–1.5×: {100 * inside:.1f} % (0.5–2×: {100 * _within(ratios, 0.5, 2):.1f} %); "
        "ratio percentiles 0/5/25/50/75/95/100: "
        + " / ".join(f"{v:.2f}" for v in q)
        + f"; against the field figure (placement unknown): {100 * _within(field, *BAND):.1f} %"
    )
    for label, keep in _groups(scored):
        r = np.array([x["ratio"] for x in scored if keep(x)])
        console.print(
            f"  {label}: {r.size} axes, {100 * _within(r, *BAND):.1f} % within 0.67–1.5×, "
            f"{100 * _within(r, 0.5, 2):.1f} % within 0.5–2×"
        )


def _within(r: np.ndarray, lo: float, hi: float) -> float:
    return float(np.mean((r >= lo) & (r <= hi))) if r.size else float("nan")


def _groups(rows: list[dict]) -> list[tuple[str, object]]:
    """The table's rows in docs/planning.md: by tracker, blur and load."""
    centroid = lambda r: r["kind"] != "printed"  # noqa: E731
    return [
        ("DIC (printed targets)", lambda r: r["kind"] == "printed"),
        ("binarised centroid, blur ≥ 3 px", lambda r: centroid(r) and r["blur_px"] >= 3),
        ("binarised centroid, blur < 3 px", lambda r: centroid(r) and r["blur_px"] < 3),
        ("tap", lambda r: r["load"] == "tap"),
        ("traffic", lambda r: r["load"] == "traffic"),
    ]


if __name__ == "__main__":
    main()
