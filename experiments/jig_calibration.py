"""Table 2.4 / Fig. 3.13 end to end: a virtual 10 mm optical-jig motion of every marker,
rendered, read out with sensor noise, tracked (binarised moments, θ = 10), and turned into
a scaling factor — beside Eq. (2.7)'s calculated factor and the thesis's numbers.

Usage: ``python experiments/jig_calibration.py [--out DIR]`` → CSV + PNG. Error (%) is
(tracked − calculated) / calculated, as Table 2.4 reports it (thesis: 0.29–3.54 %).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from _common import output_dir, print_table, save_figure, write_csv

from twin.backend import load_mitsuba
from twin.optics.layout import scene_layout
from twin.scene import load_scene
from twin.validate.virtual import measure_positions


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "jig_calibration")
    mi = load_mitsuba("llvm_ad_mono")
    sc = load_scene("dual_side_truss")
    rows = []
    for mk, lay in zip(sc.markers, scene_layout(sc).markers, strict=True):
        vt = measure_positions(
            mi, sc, mk, np.array([[0, 0, 0], [0, 0.010, 0]]), spp=64, full=True, seed=mk.id
        )
        shift = float(np.linalg.norm(vt.tracked_px[1] - vt.tracked_px[0]))
        sf = 10.0 / shift
        calc = lay.sf_vertical_mm_per_px
        rows.append(
            {
                "id": mk.id,
                "side": mk.side,
                "optical_path_m": round(lay.optical_path_m, 4),
                "tracked_shift_px": round(shift, 3),
                "tracked_sf_mm_per_px": round(sf, 6),
                "calculated_sf_mm_per_px": round(calc, 6),
                "error_percent": round(100 * (sf - calc) / calc, 3),
            }
        )
    write_csv(out / "jig_calibration.csv", rows)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    d = [r["optical_path_m"] for r in rows]
    ax1.plot(d, [r["tracked_shift_px"] for r in rows], "o", label="tracked (rendered + noise)")
    ax1.plot([7.095, 11.729], [104.8, 63.5], "k*", ms=10, label="thesis, measured")
    ax1.set_ylabel("image shift of 10 mm (px)")
    ax2.plot(d, [r["error_percent"] for r in rows], "o")
    ax2.axhspan(0.29, 3.54, color="grey", alpha=0.2, label="Table 2.4 errors (thesis)")
    ax2.set_ylabel("scaling-factor error (%)")
    for ax in (ax1, ax2):
        ax.set_xlabel("optical path length (m)")
        ax.legend(fontsize=8)
    save_figure(fig, out / "jig_calibration.png")
    print_table("Virtual 10 mm jig, tracked (thesis: 104.8 → 63.5 px; errors 0.29–3.54 %)", rows)
    err = [abs(r["error_percent"]) for r in rows]
    print(f"scaling-factor error: max {max(err):.3f} %, mean {np.mean(err):.3f} %")
    print(f"wrote {out / 'jig_calibration.csv'} and {out / 'jig_calibration.png'}")


if __name__ == "__main__":
    main()
