"""DIC bias and noise against sub-pixel shift, as the DIC Challenge reports them: speckle
moved by an exact Fourier shift (no interpolation kernel), 8-bit, 1 DN noise, 31 px
subsets; 0 … 1 px in 0.1 px steps, 20 noise draws per shift.

Usage: ``python experiments/dic_bias.py [--out DIR]`` → CSV + PNG (mean error and its
standard deviation against the shift, for twin's IC-GN on a cubic B-spline and, as the
reference, OpenCV's pyramidal Lucas–Kanade on the same frames).
"""

from __future__ import annotations

import cv2
import matplotlib.pyplot as plt
import numpy as np
from _common import output_dir, print_table, save_figure, write_csv
from scipy import ndimage

from twin.render.frames import fourier_shift
from twin.tracking.dic import DicOptions, track_dic
from twin.tracking.rois import Roi

N, SUBSET, DRAWS = 256, 31, 20


def frame(pattern: np.ndarray, dx: float, rng: np.random.Generator) -> np.ndarray:
    moved = fourier_shift(pattern, dx, 0.0)
    return np.clip(np.rint(20 + 200 * moved + rng.standard_normal(moved.shape)), 0, 255).astype(
        np.uint8
    )


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "dic_bias")
    rng = np.random.default_rng(0)
    base = ndimage.gaussian_filter(rng.standard_normal((N, N)), 2.0)
    pattern = (base - base.min()) / (base.max() - base.min())
    c = N // 2
    roi = Roi(1, c - SUBSET // 2, c - SUBSET // 2, SUBSET, SUBSET)
    pt = np.array([[[c, c]]], np.float32)
    rows = []
    for s in np.round(np.arange(0.0, 1.01, 0.1), 2):
        frames = [(0, frame(pattern, 0.0, rng))] + [
            (k + 1, frame(pattern, float(s), rng)) for k in range(DRAWS)
        ]
        tr = track_dic(frames, [roi], options=DicOptions(subset_px=SUBSET))
        err = tr.x_px[1:, 0] - tr.x_px[0, 0] - s
        lk = np.array(
            [
                cv2.calcOpticalFlowPyrLK(
                    frames[0][1], f, pt, None, winSize=(SUBSET, SUBSET), maxLevel=2
                )[0][0, 0, 0]
                - c
                - s
                for _, f in frames[1:]
            ]
        )
        rows.append(
            {
                "shift_px": float(s),
                "dic_bias_px": round(float(err.mean()), 5),
                "dic_sd_px": round(float(err.std()), 5),
                "lk_bias_px": round(float(lk.mean()), 5),
                "lk_sd_px": round(float(lk.std()), 5),
            }
        )
    write_csv(out / "dic_bias.csv", rows)
    print_table("DIC bias against sub-pixel shift (Fourier-shifted speckle)", rows)
    fig, ax = plt.subplots(figsize=(6, 3.8))
    s = [r["shift_px"] for r in rows]
    for key, label, c_ in (("dic", "twin IC-GN, cubic B-spline", "C0"), ("lk", "OpenCV LK", "C1")):
        ax.errorbar(
            s,
            [r[f"{key}_bias_px"] for r in rows],
            [r[f"{key}_sd_px"] for r in rows],
            marker="o",
            color=c_,
            capsize=3,
            label=label,
        )
    ax.axhline(0, color="0.5", lw=0.6)
    ax.set_xlabel("imposed sub-pixel shift (px)")
    ax.set_ylabel("mean error ± 1 sd (px)")
    ax.set_title("Systematic error against sub-pixel shift (31 px subsets, 1 DN noise)")
    ax.legend(fontsize=8)
    save_figure(fig, out / "dic_bias.png")
    worst = max(abs(r["dic_bias_px"]) for r in rows)
    print(
        f"largest |bias|: {worst:.4f} px (twin), "
        f"{max(abs(r['lk_bias_px']) for r in rows):.4f} px (LK)"
    )


if __name__ == "__main__":
    main()
