"""glibc's malloc set to reuse freed arrays (twin.allocator), measured in fresh processes
by the page faults a modal analysis of a shipped scene costs."""

from __future__ import annotations

import os
import platform
import subprocess
import sys

import pytest

from twin.allocator import user_malloc_settings

GLIBC = platform.system() == "Linux" and platform.libc_ver()[0] == "glibc"

#: Ten modal analyses of the dual-side truss after one to warm up: prints whether the
#: allocator was set and the minor page faults per analysis.
_PROBE = """
import resource, sys
from twin.allocator import keep_freed_memory
from twin.scene import load_scene
from twin.structure.build import build_model, scene_modes
tuned = keep_freed_memory() if sys.argv[1] == "tuned" else False
scene = load_scene("dual_side_truss")
model = build_model(scene)
scene_modes(scene, model)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(10):
    scene_modes(scene, model)
print(tuned, (resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 10)
"""


def _probe(mode: str, env: dict) -> tuple[str, float]:
    out = subprocess.run(
        [sys.executable, "-c", _PROBE, mode], capture_output=True, text=True, check=True, env=env
    ).stdout.split()
    return out[0], float(out[1])


@pytest.mark.skipif(not GLIBC, reason="glibc's malloc only")
def test_freed_arrays_are_reused_not_faulted_in_again():
    clean = {k: v for k, v in os.environ.items() if not user_malloc_settings({k: v})}
    tuned, faults = _probe("tuned", clean)
    default_tuned, default_faults = _probe("default", clean)
    # glibc's defaults give each analysis's dense matrices back to the system and fault
    # them in again (1,478 faults per analysis when written); kept, they are reused
    assert tuned == "True" and default_tuned == "False"
    assert default_faults > 100 and faults <= 10, (default_faults, faults)
    # the user's own malloc settings are left as they are
    user = {**clean, "MALLOC_TRIM_THRESHOLD_": "131072"}
    assert _probe("tuned", user)[0] == "False"


def test_user_malloc_settings_are_recognised():
    assert user_malloc_settings({"MALLOC_TRIM_THRESHOLD_": "0"})
    assert user_malloc_settings({"GLIBC_TUNABLES": "glibc.malloc.mmap_threshold=65536"})
    assert not user_malloc_settings({"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2"})
    assert not user_malloc_settings({"MALLOC_ARENA_MAX": "2", "PATH": "/bin"})
