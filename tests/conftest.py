"""Shared fixtures: run the CLI in-process and capture its output and exit code."""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest

from twin.allocator import keep_freed_memory
from twin.cli.main import main
from twin.scene.io import SCENES_DIR

#: The thread pools a test worker shares out: OpenBLAS (and an MKL or OpenMP build) read
#: these when they load — in the processes the tests start — and threadpoolctl sets the
#: ones already loaded here.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def share_cores(workers: int) -> int:
    """Give each of ``workers`` test processes its share of the cores for BLAS threads
    (at least one), in this process and in those it starts; a thread count the user set
    is left alone. Two workers on two cores each running two OpenBLAS threads left the
    spinning threads a core between them: ``experiments/table_3_4.py`` beside a busy
    core took 26 s with two threads, 12.7 s with one. Returns the share."""
    share = max(1, (os.cpu_count() or 1) // workers)
    if any(name in os.environ for name in THREAD_VARIABLES):
        return share
    for name in THREAD_VARIABLES:
        os.environ[name] = str(share)
    from threadpoolctl import threadpool_limits

    threadpool_limits(share)  # kept for the process's life: the limit is never undone
    return share


def pytest_configure(config) -> None:
    """Each test process keeps freed memory for reuse, as ``twin`` does (twin.allocator),
    and, where pytest-xdist runs several, takes its share of the cores' BLAS threads."""
    keep_freed_memory()
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    if workers > 1:
        share_cores(workers)


@dataclass
class CliResult:
    code: int
    out: str
    err: str


@pytest.fixture
def cli(capsys):
    """Call ``twin`` with a list of arguments; returns its exit code and output."""

    def run(*args: str) -> CliResult:
        code = 0
        try:
            main(list(args))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        cap = capsys.readouterr()
        return CliResult(code, cap.out, cap.err)

    return run


@pytest.fixture
def scene_copy(tmp_path) -> callable:
    """Copy a shipped scene into a temporary folder and return its path."""

    def copy(name: str = "dual_side_truss") -> Path:
        dst = tmp_path / f"{name}.toml"
        shutil.copy(SCENES_DIR / f"{name}.toml", dst)
        return dst

    return copy
