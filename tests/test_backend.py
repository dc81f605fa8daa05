"""Dr.Jit's libLLVM is found by twin itself, and a missing one is one clear sentence."""

from __future__ import annotations

import glob
import os
import subprocess
import sys

import pytest

from twin import backend
from twin.errors import BackendError, TwinError


def test_llvm_major_from_names():
    assert backend.llvm_major("/usr/lib/llvm-19/lib/libLLVM.so.19.1") == 19
    assert backend.llvm_major("/x/libLLVM-15.so") == 15
    assert backend.llvm_major("/env/lib/libLLVM.so.23.1") == 23


def test_user_path_is_honoured(monkeypatch, tmp_path):
    lib = tmp_path / "libLLVM.so.19.1"
    lib.write_bytes(b"")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(lib))
    assert backend.find_libllvm() == lib


@pytest.mark.parametrize("name", ["missing.so", "libLLVM-15.so"])
def test_bad_user_path_is_refused(monkeypatch, tmp_path, name):
    lib = tmp_path / name
    if name != "missing.so":
        lib.write_bytes(b"")
    monkeypatch.setenv("DRJIT_LIBLLVM_PATH", str(lib))
    with pytest.raises(BackendError, match="karellen-llvm-core"):
        backend.find_libllvm()


def test_none_found_names_the_fix(monkeypatch):
    monkeypatch.delenv("DRJIT_LIBLLVM_PATH", raising=False)
    monkeypatch.setattr(backend, "candidate_paths", lambda: [])
    with pytest.raises(BackendError) as info:
        backend.find_libllvm()
    msg = str(info.value)
    assert "\n" not in msg and "apt-get install libllvm19" in msg and msg.endswith(".")


def test_old_libraries_are_not_candidates(monkeypatch, tmp_path):
    monkeypatch.setattr(sys, "prefix", str(tmp_path))
    monkeypatch.setattr(sys, "base_prefix", str(tmp_path))
    (tmp_path / "lib").mkdir()
    for v in ("14", "15", "19.1", "23.1"):
        (tmp_path / "lib" / f"libLLVM.so.{v}").write_bytes(b"")
    found = [p for p in backend.candidate_paths() if str(p).startswith(str(tmp_path))]
    assert [p.name for p in found] == ["libLLVM.so.23.1", "libLLVM.so.19.1"]


def _run_twin(*args: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "twin", *args],
        capture_output=True,
        text=True,
        env=env,
        check=False,
        timeout=300,
    )


def test_mitsuba_runs_with_the_library_twin_finds():
    env = {k: v for k, v in os.environ.items() if k != "DRJIT_LIBLLVM_PATH"}
    proc = _run_twin("backend", env=env)
    assert proc.returncode == 0, proc.stderr
    assert "variant llvm_ad_mono" in proc.stdout and "[2.0, 4.0, 6.0]" in proc.stdout


def test_backend_command_with_a_bad_path_is_one_line():
    env = dict(os.environ, DRJIT_LIBLLVM_PATH="/nonexistent/libLLVM.so.19")
    proc = _run_twin("backend", env=env)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1
    assert "DRJIT_LIBLLVM_PATH=/nonexistent/libLLVM.so.19 does not exist" in proc.stderr


def test_variant_choice_never_needs_a_gpu(cli, tmp_path):
    """llvm is the default; auto takes CUDA only where a device is present; cuda without
    one is refused in one line (this machine has none: the selection is what CI checks)."""
    from twin.backend import choose_variant, cuda_device_count

    assert choose_variant() == "llvm_ad_mono"
    assert choose_variant("auto", cuda_devices=0) == "llvm_ad_mono"
    assert choose_variant("auto", cuda_devices=2) == "cuda_ad_mono"
    assert choose_variant("cuda", cuda_devices=1) == "cuda_ad_mono"
    with pytest.raises(TwinError, match="--variant cuda: no CUDA device here"):
        choose_variant("cuda", cuda_devices=0)
    with pytest.raises(TwinError, match="is not llvm, cuda or auto"):
        choose_variant("metal")
    # the driver's count against the device files the NVIDIA driver makes, one per GPU
    assert cuda_device_count() == len(glob.glob("/dev/nvidia[0-9]*"))
    if cuda_device_count() == 0:
        res = cli("render", "cc_truss", "--out", str(tmp_path / "r"), "--variant", "cuda")
        assert res.code == 2 and "no CUDA device here" in res.err
        assert not (tmp_path / "r").exists()  # refused before anything is written


@pytest.mark.parametrize(
    "args",
    [
        ["run", "cc_truss", "--out"],
        ["dataset", "generate", "cc_truss", "--frames", "0:4", "--out"],
    ],
)
def test_run_and_dataset_take_the_variant_and_refuse_cuda_before_writing(
    cli, tmp_path, monkeypatch, args
):
    monkeypatch.setattr(backend, "cuda_device_count", lambda: 0)
    res = cli(*args, str(tmp_path / "o"), "--variant", "cuda")
    assert res.code == 2 and "no CUDA device here" in res.err
    assert not (tmp_path / "o").exists()
    res = cli(*args, str(tmp_path / "o"), "--variant", "metal")
    assert res.code == 2 and "--variant" in res.err


@pytest.mark.parametrize("value", ["two", "0"])
def test_a_bad_frame_worker_count_is_refused_before_writing(cli, tmp_path, monkeypatch, value):
    monkeypatch.setenv("TWIN_FRAME_WORKERS", value)
    res = cli("run", "cc_truss", "--out", str(tmp_path / "o"))
    assert res.code == 2 and "TWIN_FRAME_WORKERS" in res.err
    assert not (tmp_path / "o").exists()
