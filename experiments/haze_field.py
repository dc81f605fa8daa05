"""The field girder (ch. 4) under heat haze: DIC RMSE with and without turbulence, with the
Eq. (4.1) fiducial and without it, beside the planner's prediction.

Runs of the main job on ``field_girder`` (720 frames, 60 fps, seven DIC targets at 40–60 m
and the abutment fiducial at 64 m): no atmosphere, the scene's overcast default (Cn² =
1e-15, L₀ = 2 m, 2 m/s) and a sunny day over asphalt (1e-13, same L₀ and wind), three
atmospheres (seeds) each of the two.
Each run's tracks are scored twice against the ground truth: with the fiducial's image
motion subtracted (Eq. 4.1, as ``twin run`` does) and without. The planner's resolution
(tracking scatter and, in quadrature, the haze error of a displacement measured from a
rest frame and less the fiducial) is set beside the Eq. 4.1 scores' RMS over the three
atmospheres (the table's RMSE figures are seed 0's).
Usage: ``python experiments/haze_field.py [--out DIR]`` → ``haze_field.csv``, ``.png``
(~10 min).
"""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from _common import console, output_dir, print_table, save_figure, write_csv

from twin.plan.planner import predictions
from twin.scene import load_scene
from twin.scene.atmosphere_models import Atmosphere
from twin.scene.io import save_scene
from twin.structure.truth import load_ground_truth
from twin.tracking.convert import displacements_m
from twin.tracking.tracks import Tracks
from twin.validate.score import score_tracks

ROOT = Path(__file__).resolve().parents[1]
#: atmospheres (``twin run --seed``) per hazy condition: one 12 s record is a few outer
#: scales of wind travel, its RMSE scatters by ~±25 % about the expectation
SEEDS = (0, 1, 2)
CONDITIONS = {
    "none": None,
    "overcast (scene default)": "default",
    "sunny": Atmosphere(cn2_m23=1e-13, outer_scale_m=2.0, crosswind_m_s=2.0),
}


def read_tracks(path: Path) -> Tracks:
    """A run's tracks.csv back into centroids (NaN where a frame was flagged)."""
    rows = list(csv.DictReader(path.open()))
    frames = sorted({int(r["frame"]) for r in rows})
    ids = sorted({int(r["marker"]) for r in rows})
    fi, mi = {f: i for i, f in enumerate(frames)}, {m: i for i, m in enumerate(ids)}
    xy = np.full((2, len(frames), len(ids)), np.nan)
    flags = np.zeros((len(frames), len(ids)), int)
    for r in rows:
        a = 0 if r["axis"] == "lateral" else 1
        t, m = fi[int(r["frame"])], mi[int(r["marker"])]
        if r["position_px"]:
            xy[a, t, m] = float(r["position_px"])
        if r["flags"]:
            flags[t, m] = 1
    return Tracks(np.array(frames), np.array(ids), xy[0], xy[1], np.full_like(xy[0], np.nan), flags)


def run(scene, out: Path, seed: int = 0) -> Path:
    path = out / "scene.toml"
    out.mkdir(parents=True, exist_ok=True)
    save_scene(scene, path)
    folder = out / f"run_seed{seed}"
    cmd = [sys.executable, "-m", "twin", "run", str(path), "--out", str(folder), "--force"]
    cmd += ["--seed", str(seed)]
    subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=ROOT)
    return folder


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "haze_field")
    base = load_scene("field_girder")
    fid = next(m.id for m in base.markers if m.fiducial)
    rows = []
    for name, atm in CONDITIONS.items():
        scene = base if atm == "default" else base.model_copy(update={"atmosphere": atm})
        plan = {p.id: p for p in predictions(scene)}
        for seed in SEEDS if atm is not None else SEEDS[:1]:
            with console.status(f"twin run field_girder, {name}, seed {seed} …"):
                folder = run(scene, out / name.split()[0], seed)
            tracks = read_tracks(folder / "tracks.csv")
            gt = load_ground_truth(folder)
            for label, ref in (("eq_4_1", fid), ("no_fiducial", None)):
                _, d_m = displacements_m(tracks, scene, fiducial=ref)
                for s in score_tracks(tracks, d_m, gt, scene, reference=ref):
                    if s.marker == fid:
                        continue
                    rows.append(
                        {
                            "condition": name,
                            "seed": seed,
                            "compensation": label,
                            "marker": s.marker,
                            "axis": s.axis,
                            "rmse_mm": s.rmse_mm,
                            "planned_mm": (
                                plan[s.marker].resolution_mm if ref is not None else None
                            ),
                        }
                    )
    write_csv(out / "haze_field.csv", rows)
    summary = []
    for name in CONDITIONS:
        for comp in ("eq_4_1", "no_fiducial"):
            sub = [r for r in rows if r["condition"] == name and r["compensation"] == comp]
            first = [r["rmse_mm"] for r in sub if r["seed"] == 0 and r["rmse_mm"] is not None]
            # the planner predicts the expected RMSE: against the RMS over the atmospheres
            pooled = {}
            for r in sub:
                if r["rmse_mm"] is not None and r["planned_mm"]:
                    pooled.setdefault((r["marker"], r["axis"]), []).append(r)
            ratio = [
                np.sqrt(np.mean([r["rmse_mm"] ** 2 for r in rs])) / rs[0]["planned_mm"]
                for rs in pooled.values()
            ]
            summary.append(
                {
                    "condition": name,
                    "compensation": comp,
                    "min_rmse_mm": round(float(np.min(first)), 4),
                    "median_rmse_mm": round(float(np.median(first)), 4),
                    "worst_rmse_mm": round(float(np.max(first)), 4),
                    "measured_over_planned": (
                        f"{min(ratio):.2f}–{max(ratio):.2f}" if ratio else "-"
                    ),
                }
            )
    print_table("Field girder: DIC RMSE (mm) per marker axis", summary)
    fig, ax = plt.subplots(figsize=(6.4, 4))
    for i, name in enumerate(CONDITIONS):
        for comp, mk in (("eq_4_1", "o"), ("no_fiducial", "x")):
            sub = [
                r
                for r in rows
                if r["condition"] == name and r["compensation"] == comp and r["seed"] == 0
            ]
            ax.semilogy(
                [r["marker"] + (0.15 if r["axis"] == "vertical" else 0) for r in sub],
                [r["rmse_mm"] for r in sub],
                f"C{i}{mk}",
                label=f"{name}, {comp}",
            )
    ax.set_xlabel("marker (vertical axis offset right)")
    ax.set_ylabel("DIC RMSE (mm)")
    ax.legend(fontsize=7)
    save_figure(fig, out / "haze_field.png")
    console.print(f"wrote {out / 'haze_field.csv'} and .png")


if __name__ == "__main__":
    main()
