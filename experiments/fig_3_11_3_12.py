"""Figs. 3.11 and 3.12 replicas: apparent diameter and brightness of the 18 rendered corner
cubes of the dual-side scene against their optical path length.

Each marker is rendered physically (Mitsuba, coaxial light, mirrors' photometry), read out
by the sensor model (noise, 8 bits) and binarised at θ = 10 DN as in §3.3.3; the diameter
is Eq. (3.8). Beside it: the thin-lens prediction at that threshold (disk ⊗ pillbox) and
Eq. (3.5). The thesis measured peaks of 115–128 (direct) and 105–120 (mirrors).
Usage: ``python experiments/fig_3_11_3_12.py [--out DIR] `` → CSV + PNG.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from _common import output_dir, print_table, save_figure, write_csv

from twin.backend import load_mitsuba
from twin.data import fig_3_12_peaks
from twin.optics.layout import scene_layout
from twin.optics.psf import binarised_diameter
from twin.render.appearance import render_appearances
from twin.render.sensor_model import SensorResponse
from twin.scene import load_scene

THETA_DN = 10


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "fig_3_11_3_12")
    sc = load_scene("dual_side_truss")
    mi = load_mitsuba("llvm_ad_mono")
    apps = render_appearances(mi, sc, spp=128)
    sensor = SensorResponse.from_scene(sc)
    rng = np.random.default_rng(0)
    pitch, lens = sc.sensor.pixel_pitch_m, sc.lens
    rows = []
    for app, lay in zip(apps, scene_layout(sc).markers, strict=True):
        frame = sensor.expose(app.image, sc.camera.exposure_s, rng).astype(float)
        bright = frame >= THETA_DN
        measured = 2 / np.sqrt(np.pi) * np.sqrt(bright.sum())
        plateau = float(np.median(app.image[app.image > 0.5 * app.image.max()]))
        mean_peak = float(sensor.mean_dn(np.float32(plateau), sc.camera.exposure_s))
        frac = (THETA_DN - 0.5 - sensor.dark_level_dn) / (mean_peak - sensor.dark_level_dn)
        d = lay.optical_path_m
        a = lens.focal_length_m / d * 0.008 / pitch / 2
        predicted = binarised_diameter(a, lay.blur_px / 2, frac)
        rows.append(
            {
                "id": lay.id,
                "side": lay.side,
                "optical_path_m": round(d, 4),
                "diameter_px": round(measured, 2),
                "thin_lens_px": round(predicted, 2),
                "eq_3_5_px": round(lay.apparent_diameter_px, 2),
                "peak_dn": int(frame.max()),
                "mean_dn": round(float(frame[bright].mean()), 1),
            }
        )
    write_csv(out / "fig_3_11_3_12.csv", rows)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for side, mk in (("right", "o"), ("left", "s")):
        sub = [r for r in rows if r["side"] == side]
        d = [r["optical_path_m"] for r in sub]
        ax1.plot(d, [r["diameter_px"] for r in sub], mk, label=f"rendered, {side}")
        ax1.plot(d, [r["thin_lens_px"] for r in sub], "k+", ms=9)
        ax1.plot(d, [r["eq_3_5_px"] for r in sub], "x", color="grey")
        ax2.plot(d, [r["peak_dn"] for r in sub], mk, label=f"max, {side}")
        ax2.plot(d, [r["mean_dn"] for r in sub], mk, mfc="none", label=f"mean ≥ 10, {side}")
    ax1.plot([], [], "k+", label="thin lens at θ = 10")
    ax1.plot([], [], "x", color="grey", label="Eq. 3.5")
    thesis = fig_3_12_peaks()
    ax2.axhspan(*thesis["right"], color="C0", alpha=0.1, label="thesis, direct")
    ax2.axhspan(*thesis["left"], color="C1", alpha=0.1, label="thesis, mirrors")
    ax1.set_ylabel("apparent diameter (px)")
    ax2.set_ylabel("brightness (DN)")
    for ax in (ax1, ax2):
        ax.set_xlabel("optical path length (m)")
        ax.legend(fontsize=7)
    save_figure(fig, out / "fig_3_11_3_12.png")
    print_table("Figs. 3.11 / 3.12 — rendered dual-side corner cubes", rows)
    err = [r["diameter_px"] - r["thin_lens_px"] for r in rows]
    eq35 = np.mean([r["diameter_px"] - r["eq_3_5_px"] for r in rows])
    print(
        f"rendered − thin lens: mean {np.mean(err):+.2f} px, max |.| {np.max(np.abs(err)):.2f} px;"
        f" rendered − Eq. 3.5: mean {eq35:+.2f} px"
    )
    print(f"wrote {out / 'fig_3_11_3_12.csv'} and {out / 'fig_3_11_3_12.png'}")


if __name__ == "__main__":
    main()
