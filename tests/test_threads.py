"""The test workers' share of the cores (tests/conftest.py::share_cores), in fresh
processes: the BLAS pools loaded there are limited, and the processes they start are told."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from conftest import THREAD_VARIABLES

TESTS = Path(__file__).resolve().parent

PROBE = """
import json, os, sys
sys.path.insert(0, sys.argv[1])
import numpy, scipy.linalg, cv2  # each loads an OpenBLAS of its own
from threadpoolctl import threadpool_info
from conftest import THREAD_VARIABLES, share_cores
share = share_cores(int(sys.argv[2]))
print(json.dumps({"share": share, "pools": [p["num_threads"] for p in threadpool_info()],
                  "env": {n: os.environ.get(n) for n in THREAD_VARIABLES}}))
"""


def _probe(workers: int, **env: str) -> dict:
    clean = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, str(TESTS), str(workers)],
        env={**clean, **env},
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(proc.stdout.splitlines()[-1])


def test_each_worker_takes_its_share_of_the_cores():
    cores = os.cpu_count() or 1
    got = _probe(cores)  # as many workers as cores: one thread each
    assert got["share"] == 1
    assert got["pools"] and set(got["pools"]) == {1}
    assert set(got["env"].values()) == {"1"}
    whole = _probe(1)  # one worker: the whole machine
    assert whole["share"] == cores and set(whole["env"].values()) == {str(cores)}


def test_a_thread_count_the_user_set_is_left_alone():
    got = _probe(os.cpu_count() or 1, OMP_NUM_THREADS="3")
    assert got["env"] == {"OPENBLAS_NUM_THREADS": None, "OMP_NUM_THREADS": "3",
                          "MKL_NUM_THREADS": None}  # fmt: skip
