"""SSI-cov on the hard ambient cases of issue 31, the stability criteria from Au's
uncertainty law against the fixed 1 % / 5 % ones.

Each case is an 18-channel record of three modes driven by white noise
(:func:`twin.validate.oma.ambient_record`), identified by
:func:`twin.analysis.identify.identify_modes` with its defaults; a true mode is found when
a credible mode lies within 3 % of it with MAC ≥ 0.9, a credible mode within 3 % of none is
spurious. The cases: ``anchor`` (9.8 / 15.6 / 41.8 Hz, ζ 2 / 4 / 1.5 %, 1 % noise, 10 s),
``close`` (9.85 / 10.05 / 31 Hz, ζ 1 / 1 / 1.5 %, 60 s), ``clean60`` (the anchor's modes over
60 s), ``forced`` (a 12.5 Hz force 10× the white one's spread, the 15.6 Hz mode damped
0.3 %, 5 % noise, 40 s). ``fixed`` is the same identification with every pole's tolerance
the old fixed Δf ≤ 1 %, Δζ ≤ 5 %.

Usage: ``python experiments/oma_hard_cases.py [--out DIR] [--seeds N] [--first SEED]``
(~1 min for 10 seeds) → ``oma_hard_cases.csv`` (case, criteria, seed, found, spurious).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _common import console, write_csv

import twin.analysis.ssi as ssi
from twin.allocator import keep_freed_memory
from twin.analysis.identify import identify_modes
from twin.validate.oma import ambient_record, score_identification

CASES = {
    "anchor": dict(frequencies_hz=(9.8, 15.6, 41.8), damping=(0.02, 0.04, 0.015),
                   noise_ratio=0.01, duration_s=10.0),
    "close": dict(frequencies_hz=(9.85, 10.05, 31.0), damping=(0.01, 0.01, 0.015),
                  noise_ratio=0.01, duration_s=60.0),
    "clean60": dict(frequencies_hz=(9.8, 15.6, 41.8), damping=(0.02, 0.04, 0.015),
                    noise_ratio=0.01, duration_s=60.0),
    "forced": dict(damping=(0.02, 0.003, 0.015), noise_ratio=0.05, duration_s=40.0,
                   forcing_hz=12.5),
}  # fmt: skip


def fixed_tolerances(f: np.ndarray, z: np.ndarray, duration_s: float) -> tuple:
    """The old criteria: Δf ≤ 1 %, Δζ ≤ 5 % for every pole."""
    return np.full(len(f), 0.01), np.full(len(f), 0.05)


def score(case: str, seed: int) -> tuple[int, int]:
    """(true modes found, spurious credible modes) of one record."""
    rec = ambient_record(seed, **CASES[case])
    n = rec.y.shape[1]
    found = identify_modes(rec.y, [(j, "vertical") for j in range(n)], rec.fs_hz)
    modes = found.credible
    shapes = [np.array([m.shape[str(j)]["vertical"] for j in range(n)]) for m in modes]
    s = score_identification([m.frequency_hz for m in modes], shapes, rec, tolerance=0.03)
    return s.found, s.spurious


def main() -> None:
    keep_freed_memory()  # as twin does (twin.allocator)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out") / "oma_hard_cases")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--first", type=int, default=0)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows, au = [], ssi.au_tolerances
    for criteria in ("au", "fixed"):
        ssi.au_tolerances = au if criteria == "au" else fixed_tolerances
        for case in CASES:
            found = spurious = 0
            for seed in range(args.first, args.first + args.seeds):
                f, s = score(case, seed)
                found, spurious = found + f, spurious + s
                rows.append(dict(case=case, criteria=criteria, seed=seed, found=f, spurious=s))
            console.print(
                f"{case:8s} {criteria:5s}: found {found}/{3 * args.seeds}, "
                f"spurious {spurious / args.seeds:.1f} per run"
            )
    ssi.au_tolerances = au
    write_csv(args.out / "oma_hard_cases.csv", rows)


if __name__ == "__main__":
    main()
