"""Issue 32's closed loop: the layout ``twin plan --place`` chooses, measured by ``twin run``
against a uniform layout and random feasible ones of the same size.

For a scene (default the dual-side truss), N markers and K modes: the chosen layout
(:func:`twin.plan.place.place_markers`), the uniform one, and ``--random`` layouts of N
candidates drawn at random among the usable ones (redrawn while the planner finds a
problem), each run through the whole twin (same seed, same record), scored by how many of
the K target FE modes it identifies as credible within 1 % and MAC ≥ 0.9 — beside each
layout's Fisher determinant and largest off-diagonal AutoMAC.

Usage: ``python experiments/placement_closed_loop.py [--scene S] [--n 8] [--modes 6]
[--random 20] [--spp 64] [--ambient-s T [--ambient-prefix P] [--ambient-rms-n F]] [--out
DIR]`` (~11 s per 10 s run on the dual-side truss)
→ ``placement.csv`` (layout, nodes, log10 det, AutoMAC, modes identified).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from _common import ambient_scene, console, identified_hz, placement_parser, write_csv

from twin.plan.checks import measurability_problems
from twin.plan.place import candidate_markers, candidate_rows, place_markers, uniform_layout
from twin.plan.placement import metrics
from twin.scene import load_scene
from twin.structure.build import build_model


def identified(scene, work: Path, name: str, spp: int, targets: np.ndarray) -> int:
    """How many target FE modes ``twin run`` of ``scene`` identifies (1 %, MAC ≥ 0.9)."""
    return sum(h is not None for h in identified_hz(scene, work, name, spp, targets))


def main() -> None:
    parser = placement_parser(__doc__.splitlines()[0], modes=6, ambient_s=None, out="placement")
    parser.add_argument("--random", type=int, default=20)
    args = parser.parse_args()
    sc = ambient_scene(load_scene(args.scene), args)
    found = place_markers(sc, args.n, args.modes)
    cands, nodes = candidate_markers(sc, build_model(sc))
    rows, owner, allowed, freqs = candidate_rows(sc, cands, args.modes)
    fid = [m for m in sc.markers if m.fiducial]
    layouts = {"chosen": list(found.markers)}
    rng = np.random.default_rng(0)
    usable = np.flatnonzero(allowed)
    while len(layouts) < args.random + 1:
        pick = sorted(rng.choice(usable, args.n, replace=False))
        trial = sc.model_copy(update={"markers": tuple(fid + [cands[i] for i in pick])})
        if not measurability_problems(trial):
            layouts[f"random_{len(layouts)}"] = list(trial.markers)
    by_id = {m.id: i for i, m in enumerate(cands)}
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, markers in layouts.items():
            idx = [by_id[m.id] for m in markers if m.id in by_id]
            lay = metrics(rows[np.isin(owner, idx)])
            scene = sc.model_copy(update={"markers": tuple(markers)})
            n_id = identified(scene, Path(tmp), name, args.spp, freqs)
            out.append({"layout": name, "nodes": " ".join(nodes[i] for i in idx),
                        "log10_det_fisher": lay.log10_det_fisher,
                        "max_off_automac": lay.max_off_automac, "identified": n_id})  # fmt: skip
            figures = f"log10 det {lay.log10_det_fisher:.2f}, AutoMAC {lay.max_off_automac:.3f}"
            console.print(f"{name}: {n_id} of {len(freqs)} modes, {figures}")
        # the uniform layout (placement's own definition), and the scene's own
        own = [("uniform", None), ("own", list(sc.markers))]
        for name, markers in own:
            if markers is None:
                idx = uniform_layout(cands, allowed, args.n)
                markers = fid + [cands[i] for i in idx]
            scene = sc.model_copy(update={"markers": tuple(markers)})
            n_id = identified(scene, Path(tmp), name, args.spp, freqs)
            console.print(f"{name}: {n_id} of {len(freqs)} modes")
            out.append({"layout": name, "nodes": "", "log10_det_fisher": float("nan"),
                        "max_off_automac": float("nan"), "identified": n_id})  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(args.out / "placement.csv", out)
    rand = [r["identified"] for r in out if r["layout"].startswith("random")]
    console.print(
        f"chosen {out[0]['identified']} of {len(freqs)}; random best {max(rand)}, median "
        f"{np.median(rand):g}; uniform {out[-2]['identified']}; own {out[-1]['identified']}"
    )


if __name__ == "__main__":
    main()
