"""Benchmark of ``twin plan --place`` (issue 32).

Run: ``.venv/bin/python benchmarks/bench_place.py``. Prints ``name: value unit
(baseline: value, ratio: x)``; the baseline is measured in the same run.

- ``place_dual_side_8_of_6``: one ``place_markers`` of the dual-side truss, N = 8, K = 6
  (candidates, their FE shapes and planned noise, Effective Independence, the planner's
  check of the kept set), against an exhaustive search of the same noise-weighted rows
  for the largest Fisher determinant over every 8 of the usable candidates (the rows
  computed once, the determinants in batches) — target ≤ 30 s;
- ``efi_det_over_exhaustive_optimum``: log10 of the chosen set's determinant minus the
  exhaustive optimum's (0: the optimum; the exhaustive set may still fail the planner's
  overlap checks, EfI's does not).
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from twin.plan.place import candidate_markers, candidate_rows, place_markers
from twin.plan.placement import metrics
from twin.scene import load_scene
from twin.structure.build import build_model

N, K = 8, 6


def exhaustive(rows: np.ndarray, owner: np.ndarray, usable: np.ndarray, n: int) -> float:
    """The largest log10 det of the Fisher information over every n of the usable."""
    per = {int(i): rows[owner == i].T @ rows[owner == i] for i in usable}
    ids = sorted(per)
    q = np.stack([per[i] for i in ids])  # (C, K, K)
    best = -np.inf
    combos = itertools.combinations(range(len(ids)), n)
    while True:
        batch = np.array(list(itertools.islice(combos, 200_000)))
        if not len(batch):
            return best
        sign, logdet = np.linalg.slogdet(q[batch].sum(axis=1))
        best = max(best, float(np.max(np.where(sign > 0, logdet, -np.inf)) / np.log(10)))


def main() -> None:
    sc = load_scene("dual_side_truss")
    t0 = time.perf_counter()
    found = place_markers(sc, N, K)
    t_place = time.perf_counter() - t0
    cands, _ = candidate_markers(sc, build_model(sc))
    rows, owner, allowed, _ = candidate_rows(sc, cands, K)
    t0 = time.perf_counter()
    best = exhaustive(rows, owner, np.flatnonzero(allowed), N)
    t_all = time.perf_counter() - t0
    chosen = metrics(rows[np.isin(owner, [c.id - 1000 for c in found.markers if not c.fiducial])])
    print(
        f"place_dual_side_8_of_6: {t_place:.2f} s (baseline: {t_all:.2f} s, ratio: "
        f"{t_all / t_place:.1f}x; baseline = exhaustive search of the Fisher determinant "
        f"over every {N} of {int(allowed.sum())} usable positions; target <= 30 s)"
    )
    print(
        f"efi_det_over_exhaustive_optimum: {chosen.log10_det_fisher - best:+.3f} decades "
        f"(baseline: 0, the optimum 10^{best:.2f}; EfI 10^{chosen.log10_det_fisher:.2f})"
    )


if __name__ == "__main__":
    main()
