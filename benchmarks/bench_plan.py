"""Benchmark of the planner with heat haze.

Run: ``.venv/bin/python benchmarks/bench_plan.py`` (or ``bin/bench plan``). Prints
``name: value unit (baseline: value, ratio: x)``; the baseline is measured in the same run.

- ``plan_with_haze``: one ``twin plan`` set-up of the field girder (8 markers, an
  ``[atmosphere]`` with a 2 m outer scale: every tilt variance and every marker–fiducial
  covariance by von Kármán's κ integral), against the same planner with the integrals as
  they were (3,000 wavenumbers, 2,001 path samples for each variance).
- ``haze_numbers_max_rel_change``: the largest relative change of the planned haze figures
  between the two (not a speed: what the speed cost in accuracy).
- ``plan_dual_side_with_haze``: one set-up of the 18-cube dual-side truss with an
  ``[atmosphere]`` — every marker's binarised-centroid error from first principles
  (twin.plan.noise: 9 placements × the record's instants) — against the same model as it
  was first written (4 × 4 sub-samples for every image, every instant evaluated).
- ``noise_numbers_max_rel_change``: the largest relative change of its per-axis noise.
"""

from __future__ import annotations

import time

import numpy as np

import twin.optics.atmosphere_path as atmosphere_path
import twin.optics.turbulence as turbulence
import twin.optics.turbulence_field as turbulence_field
import twin.plan.noise as noise
from twin.plan.planner import plan
from twin.plan.windows import peak_displacement_m
from twin.scene import load_scene


def _timed(scene) -> tuple[float, np.ndarray]:
    t0 = time.perf_counter()
    p = plan(scene)
    return time.perf_counter() - t0, np.array([m.haze_mm for m in p.markers], float)


def _as_before(scene) -> tuple[float, np.ndarray]:
    """The planner with the integrals' previous sampling."""
    samples, grid = turbulence.KAPPA_SAMPLES, turbulence_field.profile_grid
    turbulence.KAPPA_SAMPLES = 3000
    turbulence_field.profile_grid = lambda atm, path, n=2001: atmosphere_path.profile_grid(
        atm, path, 2001
    )
    try:
        return _timed(scene)
    finally:
        turbulence.KAPPA_SAMPLES, turbulence_field.profile_grid = samples, grid


def _noise_timed(scene) -> tuple[float, np.ndarray]:
    t0 = time.perf_counter()
    p = plan(scene)
    axes = [(m.noise_lateral_mm, m.noise_vertical_mm) for m in p.markers]
    return time.perf_counter() - t0, np.array(axes)


def _noise_as_first_written(scene) -> tuple[float, np.ndarray]:
    image, same = noise.disk_image, noise.SAME_PLACE_PX
    noise.disk_image = lambda *a, **k: image(*a, subsamples=8 if a[1] < 1.0 else 4)
    noise.SAME_PLACE_PX = 0.0
    try:
        return _noise_timed(scene)
    finally:
        noise.disk_image, noise.SAME_PLACE_PX = image, same


def dual_side_with_haze() -> None:
    from twin.scene.atmosphere_models import Atmosphere

    scene = load_scene("dual_side_truss")
    scene = scene.model_copy(update={"atmosphere": Atmosphere(cn2_m23=1e-14, outer_scale_m=0.5)})
    peak_displacement_m(scene)
    now, axes = _noise_timed(scene)
    before, axes_before = _noise_as_first_written(scene)
    print(
        f"plan_dual_side_with_haze: {now:.3g} s (baseline: {before:.3g}, ratio: "
        f"{before / now:.1f}x)"
    )
    change = float(np.max(np.abs(axes / axes_before - 1)))
    print(f"noise_numbers_max_rel_change: {change:.2g} (baseline: 0, ratio: -)")


def main() -> None:
    scene = load_scene("field_girder")
    peak_displacement_m(scene)  # the record's FE response, simulated once for both
    now, haze = _timed(scene)
    before, haze_before = _as_before(scene)
    print(f"plan_with_haze: {now:.3g} s (baseline: {before:.3g}, ratio: {before / now:.1f}x)")
    ok = haze_before > 0
    change = float(np.max(np.abs(haze[ok] / haze_before[ok] - 1)))
    print(f"haze_numbers_max_rel_change: {change:.2g} (baseline: 0, ratio: -)")
    dual_side_with_haze()


if __name__ == "__main__":
    main()
