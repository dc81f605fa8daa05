"""Fig. 3.13 / Table 2.4 replica with rendered frames: a virtual 10 mm optical-jig motion.

Each of the 18 dual-side markers is rendered (Mitsuba) at rest and moved 10 mm up; the
intensity-centroid shift gives the scaling factor. With the lens as a Gaussian thin lens
(v/d scale) it is compared with the thin-lens value, and with the scenes' default pinhole
scale (f/d, which the thesis's measured 104.8 → 63.5 px follow) with Eq. (2.6)–(2.7).
Usage: ``python experiments/fig_3_13_render.py [--out DIR]`` → CSV + PNG.
"""

from __future__ import annotations

from types import ModuleType

import matplotlib.pyplot as plt
import numpy as np
from _common import output_dir, print_table, save_figure, write_csv

from twin.backend import load_mitsuba
from twin.optics.layout import scene_layout
from twin.optics.view import camera_model
from twin.render.appearance import centered_crop, render_crop, virtual_position
from twin.render.mitsuba_scene import CropSpec
from twin.scene import load_scene
from twin.scene.models import Scene
from twin.tracking.centroid import weighted_centroid


def centroid(img: np.ndarray, crop: CropSpec) -> np.ndarray:
    """Intensity-weighted centroid in full-sensor pixels."""
    x, y = weighted_centroid(img)
    return np.array([x + crop.u0, y + crop.v0])


def jig_scaling_factors(mi: ModuleType, scene: Scene, spp: int = 64) -> list[float]:
    """mm/px from a rendered 10 mm vertical motion of every marker."""
    cam = camera_model(scene)
    out = []
    for mk in scene.markers:
        pts = []
        for dy in (0.0, 0.010):
            virt = virtual_position(scene, mk, mk.position_m + np.array([0.0, dy, 0.0]))
            uv = cam.project(virt)
            crop = centered_crop(scene, uv, 140)
            pts.append(centroid(render_crop(mi, scene, mk, virt, crop, spp=spp, seed=mk.id), crop))
        out.append(10.0 / float(np.linalg.norm(pts[1] - pts[0])))
    return out


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "fig_3_13_render")
    mi = load_mitsuba("llvm_ad_mono")
    pin = load_scene("dual_side_truss")
    thin = pin.model_copy(update={"lens": pin.lens.model_copy(update={"scale_model": "thin_lens"})})
    rows = []
    sf_pin, sf_thin = jig_scaling_factors(mi, pin), jig_scaling_factors(mi, thin)
    for lp, lt, a, b in zip(
        scene_layout(pin).markers, scene_layout(thin).markers, sf_pin, sf_thin, strict=True
    ):
        rows.append(
            {
                "id": lp.id,
                "side": lp.side,
                "optical_path_m": round(lp.optical_path_m, 4),
                "rendered_thin_lens_mm_per_px": round(b, 5),
                "thin_lens_mm_per_px": round(lt.sf_vertical_projection_mm_per_px, 5),
                "thin_error_percent": round(100 * (b / lt.sf_vertical_projection_mm_per_px - 1), 3),
                "eq_2_7_vs_thin_percent": round(100 * (lp.sf_vertical_mm_per_px / b - 1), 2),
                "rendered_pinhole_mm_per_px": round(a, 5),
                "eq_2_7_mm_per_px": round(lp.sf_vertical_mm_per_px, 5),
                "pinhole_error_percent": round(100 * (a / lp.sf_vertical_mm_per_px - 1), 3),
            }
        )
    write_csv(out / "fig_3_13_render.csv", rows)
    fig, ax = plt.subplots(figsize=(6, 4))
    d = [r["optical_path_m"] for r in rows]
    ax.plot(d, [r["rendered_thin_lens_mm_per_px"] for r in rows], "o", label="rendered, thin lens")
    ax.plot(
        d,
        [r["rendered_pinhole_mm_per_px"] for r in rows],
        "s",
        mfc="none",
        label="rendered, pinhole scale",
    )
    ax.plot(d, [r["eq_2_7_mm_per_px"] for r in rows], "k+", label="Eq. 2.7")
    ax.plot([7.095, 11.729], [0.095, 0.158], "k*", ms=10, label="thesis, measured")
    ax.set_xlabel("optical path length (m)")
    ax.set_ylabel("scaling factor (mm/px)")
    ax.legend(fontsize=8)
    save_figure(fig, out / "fig_3_13_render.png")
    print_table("10 mm jig, rendered (Fig. 3.13 / Table 2.4 replica)", rows)
    print(
        f"max |rendered − thin lens| {max(abs(r['thin_error_percent']) for r in rows):.3f} %; "
        f"max |rendered − Eq. 2.7| (pinhole scale) "
        f"{max(abs(r['pinhole_error_percent']) for r in rows):.3f} %; Eq. 2.7 against the "
        f"thin lens: {np.mean([r['eq_2_7_vs_thin_percent'] for r in rows]):+.2f} % on average"
    )
    print(f"wrote {out / 'fig_3_13_render.csv'} and {out / 'fig_3_13_render.png'}")


if __name__ == "__main__":
    main()
