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

import numpy as np

from twin.scene import load_scene
from twin.scene.models import Load, Vehicle
from twin.structure.response import modal_response, modal_response_loop
from twin.structure.simulate import modal_forces, simulate


def traffic_scene(minutes: float = 35.0, seed: int = 1):
    base = load_scene("field_girder")
    rng = np.random.default_rng(seed)
    vehicles = []
    for direction, rate, lane in ((1, 4.13, 6.5), (-1, 3.25, 2.3)):
        t = rng.exponential(60 / rate)
        while t < minutes * 60 - 10:
            cls = "three_axle_truck" if rng.random() < 0.05 else rng.choice(["kei_car", "car"])
            vehicles.append(
                Vehicle(
                    vehicle_class=str(cls),
                    speed_m_s=rng.uniform(10, 14),
                    lane_x_m=lane,
                    entry_time_s=t,
                    direction=direction,
                )
            )
            t += rng.exponential(60 / rate)
    load = Load(kind="traffic", duration_s=minutes * 60, vehicles=tuple(vehicles), seed=seed)
    return base.model_copy(update={"load": load}), len(vehicles)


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
