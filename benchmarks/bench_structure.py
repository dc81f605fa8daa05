"""Benchmark: a 35-minute record of the field girder under a stream of vehicles.

Run: ``.venv/bin/python benchmarks/bench_structure.py``. The record is 35 min at 60 Hz
(126,000 steps) with all 8 markers and ~270 vehicles (Poisson arrivals at the thesis's
4.13 and 3.25 vehicles/min per direction, 5 % of them Table 4.2 trucks). Measured:

- ``girder_record``: :func:`twin.structure.simulate.simulate` end to end (model, modes,
  moving-load modal forces, exact modal superposition, marker motion) — target < 2 s —
  against the same record with the response solved by a plain per-step Python loop over
  the same modes (timed in the same run);
- ``modal_superposition``: the response solve alone, recursive filters against that loop.
"""

from __future__ import annotations

import time

from twin.scene import load_scene
from twin.structure.response import modal_response, modal_response_loop
from twin.structure.simulate import modal_forces, simulate
from twin.traffic.generator import TrafficSpec, with_traffic


def traffic_scene(minutes: float = 35.0, seed: int = 1):
    scene, vehicles, _ = with_traffic(
        load_scene("field_girder"), TrafficSpec(duration_s=minutes * 60, seed=seed), tail_s=0.0
    )
    return scene, len(vehicles)


def main() -> None:
    scene, n_veh = traffic_scene()
    t0 = time.perf_counter()
    gt, model, basis = simulate(scene, keep_nodes=False)
    t_total = time.perf_counter() - t0
    steps = len(gt.times_s)
    print(
        f"# {steps} steps, {n_veh} vehicles, {len(basis.kinds)} modes, "
        f"{len(gt.marker_ids)} markers; peak marker deflection "
        f"{-gt.marker_displacement_m[..., 1].min() * 1e3:.2f} mm"
    )
    dt = 1 / scene.camera.frame_rate_hz
    p = modal_forces(scene, model, basis, gt.times_s)
    t0 = time.perf_counter()
    modal_response(basis.omega, basis.damping_ratios, p, dt)
    t_fast = time.perf_counter() - t0
    t0 = time.perf_counter()
    modal_response_loop(basis.omega, basis.damping_ratios, p, dt)
    t_loop = time.perf_counter() - t0
    t_base = t_total - t_fast + t_loop  # the same record with the per-step loop solver
    print(
        f"girder_record: {t_total:.3f} s (baseline: {t_base:.3f}, ratio: "
        f"{t_base / t_total:.1f}x; target < 2 s)"
    )
    print(
        f"modal_superposition: {t_fast * 1e3:.1f} ms (baseline: {t_loop * 1e3:.1f}, "
        f"ratio: {t_loop / t_fast:.1f}x)"
    )


if __name__ == "__main__":
    main()
