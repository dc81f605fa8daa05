"""The main job end to end: ``twin run`` on the default scene, warm.

Run: ``.venv/bin/python benchmarks/bench_run.py [--repeat N]``. Each run is a fresh
``python -m twin run`` into a new folder (after one warm-up run that fills the compiled
kernels' and Dr.Jit's disk caches, as a user's second run finds them). Prints
- ``twin_run_s``: wall seconds of the default run (its frame workers measure the frames
  they draw; figures beside the modal analysis), the median of ``--repeat`` runs, against
  the same run in one frame process (``TWIN_FRAME_WORKERS=1``: every frame drawn and
  tracked by the main process) measured in the same session, alternating. Target ≤ 15 s
  warm (issue 19; ~35 s when it was filed).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _run_s(out: Path, env: dict[str, str]) -> float:
    """Wall seconds of one ``twin run`` into ``out``."""
    t0 = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "twin", "run", "--out", str(out)],
        check=True,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description="twin run end to end")
    parser.add_argument("--repeat", type=int, default=3)
    repeat = parser.parse_args().repeat
    base = {k: v for k, v in os.environ.items() if k != "TWIN_FRAME_WORKERS"}
    one = {**base, "TWIN_FRAME_WORKERS": "1"}
    fast, slow = [], []
    with tempfile.TemporaryDirectory() as tmp:
        _run_s(Path(tmp) / "warm", base)
        for i in range(repeat):
            fast.append(_run_s(Path(tmp) / f"default_{i}", base))
            slow.append(_run_s(Path(tmp) / f"one_{i}", one))
    f, s = statistics.median(fast), statistics.median(slow)
    spread = f"runs {min(fast):.1f}–{max(fast):.1f} s"
    print(
        f"twin_run_s: {f:.1f} s (baseline: {s:.1f}, ratio: {s / f:.2f}x; one frame process; "
        f"{spread}; target ≤ 15 s, {os.cpu_count()} cores)"
    )


if __name__ == "__main__":
    main()
