"""Issue 32: the Cramér–Rao frequency 1σ that ``twin plan --place`` predicts for each
target mode, against the spread of the frequencies ``twin run`` identifies over seeds.

The chosen layout of N markers for K modes (:func:`twin.plan.place.place_markers`) is
run through the whole twin (render, track, SSI) ``--seeds`` times with an ambient load of
``--ambient-s`` seconds, each seed drawing new ambient forces and new sensor noise
(``load.seed`` and ``--seed``); per target mode, the standard deviation of the identified
frequency (credible, within 1 % of the FE frequency, MAC ≥ 0.9) against the bound.

Usage: ``python experiments/placement_crb_seeds.py [--scene S] [--n 8] [--modes 6]
[--seeds 10] [--ambient-s 30 [--ambient-prefix P] [--ambient-rms-n F]] [--spp 64] [--out
DIR]`` (~35 s per run of 30 s on the dual-side truss) → ``placement_crb.csv`` (mode, FE
Hz, predicted σ, measured σ, ratio, runs identifying it).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from _common import ambient_scene, console, identified_hz, placement_parser, write_csv

from twin.plan.place import place_markers
from twin.scene import load_scene


def main() -> None:
    parser = placement_parser(__doc__.splitlines()[0], modes=6, ambient_s=30.0, out="placement_crb")
    parser.add_argument("--seeds", type=int, default=10)
    args = parser.parse_args()
    sc = ambient_scene(load_scene(args.scene), args)
    found = place_markers(sc, args.n, args.modes)
    bound = found.bounds["chosen"].frequency_std_hz
    chosen = sc.model_copy(update={"markers": found.markers})
    seen: list[list[float | None]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.seeds):
            load = chosen.load.model_copy(update={"seed": seed})
            hz = identified_hz(chosen.model_copy(update={"load": load}), Path(tmp),
                               f"seed_{seed}", args.spp, found.modes_hz, seed=seed)  # fmt: skip
            seen.append(hz)
            console.print(
                f"seed {seed}: " + ", ".join("-" if h is None else f"{h:.4f}" for h in hz)
            )
    rows = []
    for r, f in enumerate(found.modes_hz):
        got = [s[r] for s in seen if s[r] is not None]
        measured = float(np.std(got, ddof=1)) if len(got) >= 3 else None
        ratio = measured / bound[r] if measured and bound[r] else None
        mean = float(np.mean(got)) if got else None
        rows.append({"mode_hz": f, "predicted_std_hz": bound[r], "measured_std_hz": measured,
                     "ratio": ratio, "runs": len(got), "mean_hz": mean})  # fmt: skip
        console.print(
            f"{f:.3f} Hz: predicted ±{bound[r] or float('nan'):.4f} Hz, measured "
            f"±{measured or float('nan'):.4f} Hz over {len(got)} runs (ratio "
            f"{ratio or float('nan'):.2f})"
        )
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "placement_crb.csv", rows)


if __name__ == "__main__":
    main()
