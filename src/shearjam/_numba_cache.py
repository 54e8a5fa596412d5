"""Where numba keeps the compiled kernels, and how processes share them safely.

numba invalidates a cached function only when its own source file changes, not when a kernel
it calls (and inlines) changes in another file; a stale entry can then run old code or crash.
Keying the cache directory on a hash of every kernel source avoids that. A NUMBA_CACHE_DIR set
by the user is respected.

numba's cache is also not safe for processes that compile the same function at once (numba
issues 4807 and 10128): saving an entry reads the function's index, picks the first free data
file number, writes the index and then the data, so two processes saving two signatures can
both take number 1, and the index then names for one signature the machine code of the
other. The next process that loads it runs the wrong code: a TypeError at best, a
segmentation fault in the engine at worst. Sweep workers, pytest-xdist workers and two sweeps
started together all compile the same kernels on a cold cache. ``lock_cache_files`` makes
each save and load of a function's entries one step, under an flock on ``<index>.lock``
beside numba's index file.

A cached caller of a ``parallel=True`` kernel can also be saved without the note that
numba's threading layer must start when it is loaded; ``start_threading_layer`` starts it
first (``kernels.compiled`` calls it).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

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


#: the lock of each numba cache method: exclusive for writing, shared for reading
_LOCKED_METHODS = {"save": "LOCK_EX", "flush": "LOCK_EX", "load": "LOCK_SH"}


@contextlib.contextmanager
def _flocked(index_path: str | None, mode: int) -> Iterator[None]:
    """Hold an flock on ``index_path + '.lock'``; where that file cannot be opened (a
    read-only cache directory, which numba then does not write either) run unlocked."""
    import fcntl

    fd = None
    if index_path is not None:
        with contextlib.suppress(OSError):
            fd = os.open(f"{index_path}.lock", os.O_RDWR | os.O_CREAT, 0o666)
    try:
        if fd is not None:
            fcntl.flock(fd, mode)
        yield
    finally:
        if fd is not None:
            os.close(fd)  # releases the lock


def _locked(method: Callable[..., Any], mode: int) -> Callable[..., Any]:
    def wrapper(self: Any, *args: Any, **kwargs: Any) -> Any:
        with _flocked(getattr(self, "_index_path", None), mode):
            return method(self, *args, **kwargs)

    wrapper.__wrapped__ = method  # type: ignore[attr-defined]
    wrapper.__doc__ = method.__doc__
    return wrapper


def lock_cache_files() -> bool:
    """Put numba's cache file methods (``numba.core.caching.IndexDataCacheFile``: ``save``,
    ``flush``, ``load``) under an inter-process flock, once per process. Returns whether the
    lock is in place: False where ``fcntl`` is missing (not POSIX) or numba's class is not
    as expected (then numba runs as it is)."""
    try:
        import fcntl
    except ImportError:
        return False
    from numba.core import caching

    cls = getattr(caching, "IndexDataCacheFile", None)
    if cls is None or not all(callable(getattr(cls, m, None)) for m in _LOCKED_METHODS):
        return False
    if getattr(cls, "_shearjam_locked", False):
        return True
    for name, mode in _LOCKED_METHODS.items():
        setattr(cls, name, _locked(getattr(cls, name), getattr(fcntl, mode)))
    cls._shearjam_locked = True
    return True


def start_threading_layer() -> None:
    """Start numba's threading layer (the pool that runs ``prange`` loops) in this process,
    before any kernel runs.

    numba starts the pool when it compiles a ``parallel=True`` function, or when it loads one
    from the cache whose entry says that it needs the pool. A cached caller records that need
    only when its parallel callees were compiled in the same process: a caller compiled while
    they came from the cache is saved without it (numba issues 8578 and 9938). A process that
    then loads only that caller (``integrator.advance`` calls ``forces.thread_forces``) calls
    into a pool that never started and dies of a segmentation fault in its first step, with one
    thread as with many. Which entry a cache holds depends on which process compiled what
    first, so two runs of the same command can differ; starting the pool here makes every
    entry safe. (Workers start by forkserver or spawn, so no forked child inherits the pool.)
    """
    import numba

    numba.get_num_threads()  # starts the pool where it has not started
