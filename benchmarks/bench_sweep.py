"""Sweep benchmark: cases per minute of the accuracy-vs-blur sweep on Dask.

Run: ``.venv/bin/python benchmarks/bench_sweep.py``. The sweep of
``sweeps/accuracy_vs_blur.toml`` (16 render → track → score cases, 40 frames each),
doubled to 32 cases by a second seed, is run
- in a plain loop in this process (``run_one`` called directly: the baseline),
- on a LocalCluster of 1 worker process and of 2 worker processes.
Each worker (and the loop) is warmed by one case first, so the figures are steady-state
throughput (best of two runs each); cluster start-up is printed apart. Targets: 2 workers
≥ 1.8× 1 worker, and Dask's overhead per case ≤ 10 % of the plain loop.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

from twin.scene import load_scene
from twin.sweep.run import local_cluster, read_records, run_one, run_sweep
from twin.sweep.spec import SweepSpec, case_id, load_sweep

ROOT = Path(__file__).parents[1]


def _spec() -> tuple[SweepSpec, object]:
    spec, scene_path = load_sweep(ROOT / "sweeps" / "accuracy_vs_blur.toml")
    grid = dict(spec.grid)
    grid["amplitude_m"] = (0.5e-3, 0.3e-3)  # 32 cases
    return spec.model_copy(update={"grid": grid}), load_scene(scene_path)


def _warm(client, base, spec) -> None:
    """Run one small case on every worker (imports, Mitsuba, kernel compilation)."""
    small = spec.model_copy(update={"frames": 4})
    workers = list(client.scheduler_info()["workers"])
    futs = [
        client.submit(run_one, base, small, {"distance_m": 10.0}, "0", workers=[w], pure=False)
        for w in workers
    ]
    client.gather(futs)


def main() -> None:
    spec, base = _spec()
    cases = spec.cases()
    n = len(cases)
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    try:
        run_one(base, spec.model_copy(update={"frames": 4}), {"distance_m": 10.0}, "0")
        loop_s = float("inf")
        for _ in range(2):
            t0 = time.perf_counter()
            for p in cases:
                run_one(base, spec, p, case_id(p))
            loop_s = min(loop_s, time.perf_counter() - t0)
        rates = {}
        for w in (1, 2):
            t0 = time.perf_counter()
            client, cluster = local_cluster(w)
            _warm(client, base, spec)
            start_s = time.perf_counter() - t0
            best = float("inf")
            for rep in range(2):  # best of two runs: this machine's timing noise is ±5 %
                res = run_sweep(spec, base, tmp / f"w{w}_{rep}", client=client)
                if res["failed"] or res["ran"] != n:
                    errors = {r.get("error") for r in read_records(tmp / f"w{w}_{rep}").values()}
                    raise SystemExit(f"sweep benchmark: {res} {errors}")
                best = min(best, res["seconds"])
            rates[w] = (best, start_s)
            client.close()
            cluster.close()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    loop_cpm = n / loop_s * 60
    one_s, two_s = rates[1][0], rates[2][0]
    print(f"cases: {n} (accuracy vs blur, {spec.frames} frames, {spp(spec)} spp)")
    print(f"sweep_plain_loop: {loop_cpm:.1f} cases/min (baseline: {loop_cpm:.1f}, ratio: 1.00)")
    for w, (sec, start) in rates.items():
        cpm = n / sec * 60
        print(
            f"sweep_dask_{w}_worker{'s' if w > 1 else ''}: {cpm:.1f} cases/min "
            f"(baseline: {loop_cpm:.1f}, ratio: {cpm / loop_cpm:.2f}); start-up + warm-up "
            f"{start:.1f} s"
        )
    print(
        f"speed_up_2_workers: {one_s / two_s:.2f} x (baseline: 1 worker {n / one_s * 60:.1f} "
        f"cases/min, ratio: {one_s / two_s:.2f}; target >= 1.8)"
    )
    overhead = (one_s - loop_s) / n
    print(
        f"dask_overhead_per_case: {overhead * 1e3:.1f} ms (baseline: {loop_s / n * 1e3:.1f} ms "
        f"per case in the loop, ratio: {overhead / (loop_s / n):.3f}; target <= 0.10)"
    )


def spp(spec: SweepSpec) -> int:
    return spec.spp


if __name__ == "__main__":
    main()
