"""The version of shearjam, and the commit of the source it runs from.

A release is its number. A development version adds the git commit of its source as a
PEP 440 local label, ``0.2.0.dev0+g163e365a1b2c`` (``.dirty`` where tracked files of the
package had uncommitted changes; results, docs and tests elsewhere in the tree do not count),
so that every result names the code that made it, not only the
release it leads to. The commit is written into ``_build_commit.py`` when the package is
built (``setup.py``), or read from git when the package runs from its own work tree (an
editable install); where neither is there, the version is the bare number.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

BASE_VERSION = "0.2.0.dev0"


def git_commit(directory: Path) -> str | None:
    """``g<12 hex digits>[.dirty]`` of the git work tree holding this file in ``directory``,
    or None (no git, not a work tree, or this file not tracked there: a package installed
    into some other repository's folder must not take that repository's commit)."""

    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(directory), *args], capture_output=True,
                              text=True, check=True, timeout=10).stdout.strip()

    try:
        git("ls-files", "--error-unmatch", Path(__file__).name)
        commit = git("rev-parse", "--short=12", "HEAD")
        # only the package's own folder: a changed result table is not changed code
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", ".")
    except (OSError, subprocess.SubprocessError):
        return None
    return f"g{commit}" + (".dirty" if dirty else "")


def _commit() -> str | None:
    try:
        from shearjam._build_commit import COMMIT  # type: ignore[import-not-found]
    except ImportError:
        return git_commit(Path(__file__).resolve().parent)
    return str(COMMIT) or None


def _full_version() -> str:
    if ".dev" not in BASE_VERSION:
        return BASE_VERSION
    commit = _commit()
    return f"{BASE_VERSION}+{commit}" if commit else BASE_VERSION


__version__ = _full_version()
