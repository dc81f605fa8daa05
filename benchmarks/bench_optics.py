"""Benchmarks of the optics core.

Run: ``.venv/bin/python benchmarks/bench_optics.py``. Prints
``name: value unit (baseline: value, ratio: x)`` lines; the baseline is measured in the
same run.

- ``project_ground_truth``: projecting 18 markers × 2,400 frames (10 s at 240 fps, the
  main job's ground truth) with the vectorised :meth:`CameraModel.project`, against a
  per-point loop over the same method (what a naive caller would write).
- ``scene_layout``: one full layout of the 18-marker dual-side scene (the planner will
  call it thousands of times), against the plain geometry it needs (unfolding + projection
  of every marker), to show the overhead of the per-marker bookkeeping.
"""

from __future__ import annotations

import numpy as np
from _timing import best_of

from twin.optics.layout import scene_layout
from twin.optics.mirrors import unfold_points
from twin.optics.view import camera_model, mirror_chain
from twin.scene import load_scene


def report(name: str, value: float, unit: str, baseline: float) -> None:
    print(f"{name}: {value:.4g} {unit} (baseline: {baseline:.4g}, ratio: {baseline / value:.1f}x)")


def main() -> None:
    scene = load_scene("dual_side_truss")
    cam = camera_model(scene)
    rng = np.random.default_rng(0)
    rest = np.array([unfold_points(m.position_m, mirror_chain(scene, m)) for m in scene.markers])
    pts = rest[None, :, :] + 1e-3 * rng.standard_normal((2400, len(rest), 3))
    flat = pts.reshape(-1, 3)

    t_vec = best_of(lambda: cam.project(flat))
    t_loop = best_of(lambda: [cam.project(p) for p in flat[:4800]], repeat=2) * len(flat) / 4800
    report("project_ground_truth", t_vec * 1e3, "ms", t_loop * 1e3)

    t_layout = best_of(lambda: scene_layout(scene), repeat=10)
    t_geom = best_of(
        lambda: [
            cam.project(unfold_points(m.position_m, mirror_chain(scene, m))) for m in scene.markers
        ],
        repeat=10,
    )
    print(
        f"scene_layout: {t_layout * 1e3:.3g} ms (baseline: {t_geom * 1e3:.3g}, "
        f"ratio: {t_geom / t_layout:.2f}x; baseline = unfolding + projection only)"
    )


if __name__ == "__main__":
    main()
