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

#: modules of this package that define numba kernels
KERNEL_MODULES = ("_intrinsics", "sllod", "geometry", "neighbors", "forces", "integrator",
                  "initial", "collapse")


def kernel_hash() -> str:
    digest = hashlib.sha256()
    here = Path(__file__).parent
    for name in KERNEL_MODULES:
        digest.update((here / f"{name}.py").read_bytes())
    return digest.hexdigest()[:16]


def configure() -> None:
    """Point numba's cache at the directory of the current kernel sources."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    import numba

    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    numba.config.CACHE_DIR = str(base / "shearjam" / "numba" / kernel_hash())
