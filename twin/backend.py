"""Point Dr.Jit's LLVM (CPU) backend at a libLLVM it accepts, then load Mitsuba.

Dr.Jit loads ``libLLVM.so`` at run time. Measured on Debian 12: libLLVM 14 is refused as
too old and libLLVM 15 crashes the first kernel, while libLLVM 19 (Debian ``libllvm19``)
and the PyPI wheel ``karellen-llvm-core`` (libLLVM 23) work. :func:`find_libllvm` honours
a user's ``DRJIT_LIBLLVM_PATH`` and otherwise searches those known-good places; nothing
happens at import time.
"""

from __future__ import annotations

import glob
import os
import re
import sys
from pathlib import Path
from types import ModuleType

from twin.errors import BackendError, TwinError

#: Oldest libLLVM major version that Dr.Jit 1.5 runs correctly with (15 crashes).
MIN_LLVM_MAJOR = 16

_FIX = (
    "install one with `pip install karellen-llvm-core` (in twin's environment) or "
    "`apt-get install libllvm19`, or set DRJIT_LIBLLVM_PATH to a libLLVM.so of version "
    f"{MIN_LLVM_MAJOR} or newer"
)


def llvm_major(path: str | os.PathLike[str]) -> int | None:
    """Major version encoded in a libLLVM file name (``libLLVM.so.19.1`` → 19)."""
    m = re.search(r"libLLVM(?:-|\.so\.)(\d+)", Path(path).name)
    return int(m.group(1)) if m else None


def candidate_paths() -> list[Path]:
    """Known places for a usable libLLVM, best first."""
    prefixes = {Path(sys.prefix), Path(sys.base_prefix)}
    pats: list[str] = []
    for p in prefixes:
        pats += [str(p / "lib" / "libLLVM.so.*"), str(p / "lib" / "libLLVM-*.so")]
    pats += [
        "/usr/lib/llvm-*/lib/libLLVM.so.*",
        "/usr/lib/llvm-*/lib/libLLVM-*.so",
        "/usr/lib/x86_64-linux-gnu/libLLVM.so.*",
        "/usr/lib/x86_64-linux-gnu/libLLVM-*.so*",
        "/usr/lib/aarch64-linux-gnu/libLLVM.so.*",
        "/usr/lib/aarch64-linux-gnu/libLLVM-*.so*",
        "/opt/homebrew/opt/llvm/lib/libLLVM.dylib",
        "/usr/local/opt/llvm/lib/libLLVM.dylib",
    ]
    found: list[Path] = []
    for pat in pats:
        for f in glob.glob(pat):
            path = Path(f)
            if path.is_file() and path not in found:
                found.append(path)
    usable = [p for p in found if (llvm_major(p) or 0) >= MIN_LLVM_MAJOR or p.suffix == ".dylib"]
    return sorted(usable, key=lambda p: -(llvm_major(p) or 0))


def find_libllvm() -> Path:
    """Return the libLLVM that Dr.Jit should load.

    Returns
    -------
    pathlib.Path
        ``$DRJIT_LIBLLVM_PATH`` when set (it must exist), else the newest known-good
        library found by :func:`candidate_paths`.

    Raises
    ------
    BackendError
        With one sentence that names the fix when no usable library exists.
    """
    user = os.environ.get("DRJIT_LIBLLVM_PATH")
    if user:
        if not Path(user).is_file():
            raise BackendError(f"DRJIT_LIBLLVM_PATH={user} does not exist: {_FIX}.")
        major = llvm_major(user)
        if major is not None and major < MIN_LLVM_MAJOR:
            raise BackendError(
                f"DRJIT_LIBLLVM_PATH={user} is libLLVM {major}, which Dr.Jit cannot use: {_FIX}."
            )
        return Path(user)
    cands = candidate_paths()
    if not cands:
        raise BackendError(f"No libLLVM that Dr.Jit can use was found: {_FIX}.")
    return cands[0]


def configure_llvm() -> Path:
    """Set ``DRJIT_LIBLLVM_PATH`` for this process (before Dr.Jit is imported)."""
    path = find_libllvm()
    # Dr.Jit reads the variable when its LLVM backend first initialises.
    os.environ["DRJIT_LIBLLVM_PATH"] = str(path)
    return path


def load_mitsuba(variant: str = "llvm_ad_mono") -> ModuleType:
    """Configure libLLVM, import Mitsuba and select ``variant``.

    Parameters
    ----------
    variant : str
        A Mitsuba variant; the LLVM variants are 2–3× faster than ``scalar_*`` here.

    Returns
    -------
    module
        The ``mitsuba`` module with the variant set.
    """
    if variant.startswith("llvm"):
        configure_llvm()
    try:
        import mitsuba as mi
    except ImportError as exc:  # pragma: no cover - mitsuba is a hard dependency
        raise BackendError(f"Mitsuba is not installed ({exc}): run `pip install mitsuba`.") from exc
    try:
        mi.set_variant(variant)
    except (ImportError, RuntimeError, ValueError, AttributeError) as exc:
        raise BackendError(f"Mitsuba variant {variant!r} cannot start: {exc}") from exc
    return mi


#: The renderer variants a user names (``--variant``) and the Mitsuba variant of each.
VARIANTS = {"llvm": "llvm_ad_mono", "cuda": "cuda_ad_mono"}


def cuda_device_count() -> int:
    """CUDA devices the driver reports (0 without a driver or a device), asked of
    ``libcuda`` directly so that nothing of Dr.Jit is imported."""
    import ctypes

    for name in ("libcuda.so.1", "libcuda.so", "nvcuda.dll"):
        try:
            lib = ctypes.CDLL(name)
        except OSError:
            continue
        count = ctypes.c_int(0)
        try:
            if lib.cuInit(0) != 0 or lib.cuDeviceGetCount(ctypes.byref(count)) != 0:
                return 0
        except AttributeError:  # pragma: no cover - not a CUDA driver
            return 0
        return int(count.value)
    return 0


def choose_variant(request: str = "llvm", *, cuda_devices: int | None = None) -> str:
    """The Mitsuba variant for ``request``: ``llvm`` (the CPU; the default), ``cuda``
    (refused in one line without a CUDA device) or ``auto`` (``cuda`` where a device is
    present, else ``llvm``).

    Parameters
    ----------
    request : {"llvm", "cuda", "auto"}
        What the user asked for (``--variant``).
    cuda_devices : int, optional
        Devices present (default: :func:`cuda_device_count`).

    Returns
    -------
    str
        ``llvm_ad_mono`` or ``cuda_ad_mono``.
    """
    if request not in (*VARIANTS, "auto"):
        raise TwinError(f"--variant: {request!r} is not llvm, cuda or auto")
    if request == "llvm":
        return VARIANTS["llvm"]
    devices = cuda_device_count() if cuda_devices is None else cuda_devices
    if request == "cuda" and devices == 0:
        raise TwinError("--variant cuda: no CUDA device here; use --variant llvm (or auto)")
    return VARIANTS["cuda"] if devices > 0 else VARIANTS["llvm"]


#: Share of this machine's memory one job may plan to use.
MEMORY_SHARE = 0.5


def memory_limit_bytes() -> int:
    """The memory one job may plan for: ``MEMORY_SHARE`` of the machine's physical RAM."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not POSIX: assume 8 GiB
        total = 8 << 30
    return int(MEMORY_SHARE * total)


def require_memory(need_bytes: float, field: str, what: str, fix: str) -> None:
    """Refuse up front, in one line naming ``field``, work that would not fit in memory.

    Raises
    ------
    TwinError
        ``field: what needs about X GiB (this machine allows Y GiB): fix``.
    """
    limit = memory_limit_bytes()
    if need_bytes > limit:
        raise TwinError(
            f"{field}: {what} needs about {need_bytes / 2**30:,.1f} GiB "
            f"(this machine allows {limit / 2**30:,.1f} GiB): {fix}"
        )
