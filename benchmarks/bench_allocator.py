"""Benchmark: glibc's malloc kept from giving freed arrays back (:mod:`twin.allocator`).

Run: ``bin/bench allocator``. Each workload runs in fresh processes, three with
:func:`twin.allocator.keep_freed_memory` (what ``twin``, the tests and the experiments
do) and three with glibc's defaults (the baseline), alternating, each timed as the best
of five after a warm-up, the best process of each kind reported:

- ``modal_analysis_dual_side_truss``: :func:`twin.structure.build.scene_modes` of the
  shipped truss (dense generalised eigenproblem, mode kinds);
- ``dic_8_facets_640x480``: :func:`twin.tracking.dic.dic_displacements`, eight 41 px
  subsets through 20 speckle frames shifted by whole pixels;

with the minor page faults per call beside each.
"""

from __future__ import annotations

import os
import subprocess
import sys

from twin.allocator import user_malloc_settings

_SETUP = {
    "modal_analysis_dual_side_truss": """
from twin.scene import load_scene
from twin.structure.build import build_model, scene_modes
scene = load_scene("dual_side_truss")
model = build_model(scene)
work = lambda: scene_modes(scene, model)
""",
    "dic_8_facets_640x480": """
import numpy as np
from scipy.ndimage import gaussian_filter
from twin.tracking.dic import dic_displacements
from twin.tracking.facets import Facet
rng = np.random.default_rng(0)
speckle = gaussian_filter(rng.random((520, 700)), 2.0)
speckle = (40 + 180 * (speckle - speckle.min()) / np.ptp(speckle)).astype(np.uint8)
frames = [speckle[20 + k % 3 : 500 + k % 3, 30 : 670] for k in range(20)]
facets = [Facet(i, 100 + 60 * i, 200, 41) for i in range(8)]
work = lambda: dic_displacements(frames[0], frames, facets)
""",
}

_TIMER = """
import resource, sys, time
from twin.allocator import keep_freed_memory
if sys.argv[1] == "tuned":
    assert keep_freed_memory()
{setup}
work()
best, faults = float("inf"), []
for _ in range(5):
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t0 = time.perf_counter()
    work()
    best = min(best, time.perf_counter() - t0)
    faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0)
print(best, min(faults))
"""


def _timed(name: str, mode: str) -> tuple[float, int]:
    env = {k: v for k, v in os.environ.items() if not user_malloc_settings({k: v})}
    code = _TIMER.format(setup=_SETUP[name])
    out = subprocess.run(
        [sys.executable, "-c", code, mode], capture_output=True, text=True, check=True, env=env
    ).stdout.split()
    return float(out[0]), int(out[1])


def main() -> None:
    for name in _SETUP:
        # three processes of each, alternating (this machine's speed drifts within minutes)
        runs = [_timed(name, mode) for _ in range(3) for mode in ("tuned", "default")]
        (t, f), (t0, f0) = min(runs[0::2]), min(runs[1::2])
        print(
            f"{name}: {1e3 * t:.1f} ms, {f} page faults (baseline: {1e3 * t0:.1f} ms, "
            f"{f0} page faults with glibc's defaults, ratio: {t0 / t:.2f}x)"
        )


if __name__ == "__main__":
    main()
