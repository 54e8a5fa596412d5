"""Where numba keeps the compiled kernels: one cache directory per version of their sources.

numba invalidates a cached function only when its own source file changes, not when a kernel
it calls (and inlines) changes in another file; a stale entry can then run old code or crash.
Keying the cache directory on a hash of every kernel source avoids that. A NUMBA_CACHE_DIR set
by the user is respected.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

#: where this package defines numba kernels: every module of these packages, and these modules
KERNEL_PACKAGES = ("md",)
KERNEL_MODULES = ("analysis/collapse.py",)


def kernel_sources() -> list[Path]:
    """The source files whose kernels share the cache (sorted, so the hash is stable)."""
    here = Path(__file__).parent
    files = [p for pkg in KERNEL_PACKAGES for p in (here / pkg).rglob("*.py")]
    files += [here / name for name in KERNEL_MODULES]
    return sorted(files)


def kernel_hash() -> str:
    digest = hashlib.sha256()
    here = Path(__file__).parent
    for path in kernel_sources():
        digest.update(str(path.relative_to(here)).encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def configure() -> None:
    """Point numba's cache at the directory of the current kernel sources."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    import numba

    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    numba.config.CACHE_DIR = str(base / "shearjam" / "numba" / kernel_hash())
