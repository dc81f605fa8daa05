"""Model updating in a closed loop: the dual-side truss with three member groups'
stiffness changed by known factors is rendered, tracked and identified by ``twin run``;
``twin calibrate`` then fits four factors (the three changed ones and one left alone) to
the identified modes, starting from the unchanged model.

Usage: ``python experiments/calibrate_closed_loop.py [--out DIR]`` → ``damaged.toml``,
the run in ``run/``, ``calibration.json``, ``updated.toml`` + ``updated.png`` and
``closed_loop.csv`` (truth, fitted, std, error per factor).
"""

from __future__ import annotations

import json
import subprocess
import sys

from _common import console, output_dir, print_table, write_csv

from twin.scene import load_scene
from twin.scene.io import save_scene

TRUTH = {"lower chord": 0.8, "diagonal": 1.15, "upper strut": 0.9, "vertical": 1.0}


def twin(*args: str) -> str:
    """Run the twin CLI as a user would; its stdout."""
    cmd = [sys.executable, "-m", "twin", *args]
    return subprocess.run(cmd, check=True, capture_output=True, text=True).stdout


def main() -> None:
    out = output_dir(__doc__.splitlines()[0], "calibrate_closed_loop")
    sc = load_scene("dual_side_truss")
    changed = {g: f for g, f in TRUTH.items() if f != 1.0}
    st = sc.structure.model_copy(update={"stiffness_factors": changed})
    damaged = save_scene(sc.model_copy(update={"structure": st}), out / "damaged.toml")
    run = out / "run"
    console.print(f"twin run {damaged} (rendered, tracked, identified) …")
    twin("run", str(damaged), "--out", str(run))
    params = [f"--param=stiffness:{g}=0.5:1.5" for g in TRUTH]
    report = json.loads(
        twin(
            "calibrate",
            "dual_side_truss",
            "--modes",
            str(run / "summary.json"),
            *params,
            "--out",
            str(out / "updated.toml"),
            "--json",
        )
    )
    (out / "calibration.json").write_text(json.dumps(report, indent=1))
    rows = []
    for p in report["parameters"]:
        truth = TRUTH[p["name"].split(":", 1)[1]]
        fitted = p["value"]
        rows.append(
            {
                "parameter": p["name"],
                "truth": truth,
                "fitted": fitted if fitted is not None else "unidentifiable",
                "std": p["std"] if p["std"] is not None else p.get("reason", ""),
                "error_percent": None if fitted is None else round((fitted / truth - 1) * 100, 2),
            }
        )
    write_csv(out / "closed_loop.csv", rows)
    print_table("closed loop: stiffness factors", rows)
    print_table("modes", report["modes"])


if __name__ == "__main__":
    main()
