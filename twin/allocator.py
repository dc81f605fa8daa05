"""Keep freed memory for reuse: glibc's malloc set for many large, short-lived arrays.

glibc serves an allocation above its mmap threshold (128 KiB at start, raised as large
blocks are freed) with a fresh ``mmap`` and gives it back with ``munmap`` when it is
freed, and it returns the top of the heap to the system once more than the trim
threshold lies free there. The twin's numerical work allocates and frees arrays of
0.1–30 MB thousands of times (an FE model's dense matrices and the eigensolver's work
arrays per modal analysis), so each of them is faulted in page by page again. Measured
here (2 cores): ``experiments/table_3_4.py`` (610 modal analyses of a 372-DOF truss)
21.5 s with 6.9 s in the kernel → 14.1–16.3 s with 0.3 s once freed blocks are kept (the
peak memory the same, 190 MB); ``twin run`` of the guide's scene 12.7 → 11.0 s (peak
468 MB either way); work that allocates its arrays once (DIC tracking, the traffic
counter) is unchanged.

:func:`keep_freed_memory` sets the mmap threshold to 32 MiB (glibc's largest) and the trim
threshold to 256 MiB; the twin's entry points call it (``twin`` itself, the test
processes, the experiment scripts; ``benchmarks/bench_allocator.py`` times it against
glibc's defaults), importing this module does nothing. A user's own settings
(:data:`USER_SETTINGS`, a ``glibc.malloc`` tunable) are left as they are, and where the C
library is not glibc nothing is changed.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import platform
from collections.abc import Mapping
from functools import cache

#: Blocks below this many bytes come from the heap and are reused when freed (glibc's
#: maximum on 64-bit systems: a larger value is refused).
MMAP_THRESHOLD_BYTES = 32 * 1024 * 1024
#: Free memory at the heap's top kept before it is returned to the system.
TRIM_THRESHOLD_BYTES = 256 * 1024 * 1024
#: ``mallopt`` parameter numbers (glibc's malloc.h).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3


#: The environment variables by which glibc's malloc takes these settings from a user.
USER_SETTINGS = (
    "MALLOC_MMAP_THRESHOLD_",
    "MALLOC_TRIM_THRESHOLD_",
    "MALLOC_TOP_PAD_",
    "MALLOC_MMAP_MAX_",
)


def user_malloc_settings(environ: Mapping[str, str] | None = None) -> bool:
    """Whether the environment sets glibc's malloc thresholds itself (:data:`USER_SETTINGS`
    or a ``glibc.malloc`` tunable): then :func:`keep_freed_memory` leaves them alone."""
    env = os.environ if environ is None else environ
    return "glibc.malloc." in env.get("GLIBC_TUNABLES", "") or any(k in env for k in USER_SETTINGS)


@cache
def keep_freed_memory() -> bool:
    """Set glibc's mmap and trim thresholds so that freed arrays are reused (see the
    module's text), once per process (``twin``'s ``main`` runs it on every call, and the
    tests call ``main`` in-process). Returns whether the settings were made: False where
    the C library is not glibc, or where the user's environment already sets malloc."""
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    if user_malloc_settings():
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    ok = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES) == 1
    return mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES) == 1 and ok
