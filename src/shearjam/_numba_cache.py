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


#: records the NUMBA_CACHE_DIR that ``configure`` set (a user's own value differs from it)
AUTO_ENV = "SHEARJAM_AUTO_NUMBA_CACHE_DIR"


def user_cache_dir() -> str | None:
    """NUMBA_CACHE_DIR when the user set it (not when ``configure`` did), else None."""
    value = os.environ.get("NUMBA_CACHE_DIR")
    return value if value and value != os.environ.get(AUTO_ENV) else None


def configure() -> None:
    """Point numba's cache at the directory of the current kernel sources.

    numba is not imported here (that takes most of a second): before its import the
    directory goes into NUMBA_CACHE_DIR, which numba reads when it is imported (and which
    worker processes inherit); when it is already imported, into ``numba.config``.
    """
    import sys

    if user_cache_dir() is not None:
        return
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    directory = str(base / "shearjam" / "numba" / kernel_hash())
    numba = sys.modules.get("numba")
    if numba is None:
        os.environ["NUMBA_CACHE_DIR"] = os.environ[AUTO_ENV] = directory
    else:
        numba.config.CACHE_DIR = directory
