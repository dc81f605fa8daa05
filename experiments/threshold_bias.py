"""The binarisation threshold θ against centroid bias and apparent size for blurred markers.

A Ø 8 mm corner cube of the thesis set-up at 7.3, 9.3 and 11.3 m (blur 29, 0 and 19 px),
rendered once, placed at 40 random sub-pixel positions, read out with noise and tracked
at θ = 5 … 100 DN. Reported: mean and RMS of (binarised centroid − true projection),
the same for the intensity-weighted centroid, and the equivalent diameter (Eq. 3.8).
Usage: ``python experiments/threshold_bias.py [--out DIR]`` → CSV + PNG.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from _common import output_dir, print_table, save_figure, write_csv

from twin.backend import load_mitsuba
from twin.scene import load_scene
from twin.validate.virtual import measure_positions, single_marker_scene

THRESHOLDS = (5, 10, 20, 40, 60, 80, 100)


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "threshold_bias")
    mi = load_mitsuba("llvm_ad_mono")
    base = load_scene("cc_truss")
    rng = np.random.default_rng(0)
    rows = []
    for d in (7.3, 9.3, 11.3):
        sc = single_marker_scene(base, base.markers[4], d)
        moves = np.zeros((40, 3))
        moves[:, :2] = rng.uniform(-0.2e-3, 0.2e-3, size=(40, 2))  # ± ~2 px
        for theta in THRESHOLDS:
            vt = measure_positions(mi, sc, sc.markers[0], moves, spp=64, threshold_dn=theta, seed=3)
            e = vt.tracked_px - vt.true_px
            w = vt.weighted_px - vt.true_px
            rows.append(
                {
                    "distance_m": d,
                    "theta_dn": theta,
                    "bias_u_px": round(float(np.nanmean(e[:, 0])), 4),
                    "bias_v_px": round(float(np.nanmean(e[:, 1])), 4),
                    "scatter_px": round(float(np.nanstd(e - np.nanmean(e, axis=0))), 4),
                    "weighted_bias_v_px": round(float(np.mean(w[:, 1])), 4),
                    "diameter_px": round(float(np.nanmean(vt.diameter_px)), 2),
                }
            )
    write_csv(out / "threshold_bias.csv", rows)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    for d in (7.3, 9.3, 11.3):
        sub = [r for r in rows if r["distance_m"] == d]
        th = [r["theta_dn"] for r in sub]
        ax1.plot(th, [r["scatter_px"] for r in sub], "o-", label=f"{d:g} m")
        ax2.plot(th, [r["diameter_px"] for r in sub], "o-", label=f"{d:g} m")
    ax1.set_ylabel("centroid scatter about its mean (px)")
    ax2.set_ylabel("equivalent diameter (px)")
    for ax in (ax1, ax2):
        ax.set_xlabel("threshold θ (DN)")
        ax.legend(fontsize=8)
    save_figure(fig, out / "threshold_bias.png")
    print_table("Binarisation threshold against centroid bias and size", rows)
    print(f"wrote {out / 'threshold_bias.csv'} and {out / 'threshold_bias.png'}")


if __name__ == "__main__":
    main()
