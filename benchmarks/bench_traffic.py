"""Counting benchmark: frames per second of the §4.3.3 pipeline on 1920 × 1080 frames.

Run: ``.venv/bin/python benchmarks/bench_traffic.py``. 300 full side-view frames of a busy
stream (rendered once, held in memory) go through :class:`VehicleCounter` (background
subtraction, merge within 10 px, blobs, tracks, two lines), best of 3. Baseline in the same
run: OpenCV's MOG2 background subtractor (the mixture-of-Gaussians method the thesis
cites as the usual alternative, [131]) with the same morphology and blob extraction on the
same deck ROI. Target: >= 120 frames/s (the thesis's implementation: 80 frames/s on an
8-thread laptop; 60 fps is real time).
"""

from __future__ import annotations

import cv2
from _timing import best_of

from twin.traffic.counting import CountingConfig, VehicleCounter, _blobs
from twin.traffic.generator import Direction, TrafficSpec, generate_traffic
from twin.traffic.sideview import SideView, SideViewRenderer

N = 300


def main() -> None:
    view = SideView()
    busy = (Direction("eastbound", 1, 6.5, 12.0), Direction("westbound", -1, 2.3, 10.0))
    veh, ped = generate_traffic(TrafficSpec(duration_s=60, directions=busy, seed=5), 39.0, 25.0)
    r = SideViewRenderer(view, veh, ped)
    frames = [r.frame(k) for k in range(600, 600 + N)]
    cfg = CountingConfig.from_view(view)
    r0, r1 = view.roi_rows

    def ours() -> None:
        c = VehicleCounter(cfg, view.width_px)
        c.set_background(frames[0][r0:r1], 0)
        for k, f in enumerate(frames):
            c.update(k, f)

    kernel = cv2.getStructuringElement(cv2.MORPH_RECT, (cfg.merge_px + 1, cfg.merge_px + 1))

    def mog2() -> None:
        sub = cv2.createBackgroundSubtractorMOG2(history=500, detectShadows=False)
        for f in frames:
            m = sub.apply(f[r0:r1])
            m = cv2.morphologyEx((m > 0).astype("uint8"), cv2.MORPH_CLOSE, kernel)
            _blobs(m, 40)

    t_ours = best_of(ours, 3)
    t_mog = best_of(mog2, 3)
    fps, base = N / t_ours, N / t_mog
    print(
        f"counting_fps: {fps:.0f} frames/s on 1920x1080 (baseline: MOG2 {base:.0f} frames/s, "
        f"ratio: {fps / base:.2f}); target >= 120, thesis 80"
    )


if __name__ == "__main__":
    main()
