"""Shared fixtures: run the CLI in-process and capture its output and exit code."""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest

from twin.allocator import keep_freed_memory
from twin.cli.main import main
from twin.scene.io import SCENES_DIR


def pytest_configure(config) -> None:
    """Each test process keeps freed memory for reuse, as ``twin`` does (twin.allocator)."""
    keep_freed_memory()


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
