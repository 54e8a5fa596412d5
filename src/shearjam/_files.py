"""File checks shared by the store and the run directory: checksums and a write probe."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def sha256_file(path: Path) -> str:
    """sha256 of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def write_problem(directory: Path) -> str | None:
    """Why a file cannot be created in ``directory`` (None: it can), found by making and
    removing one, since permission bits do not tell (root, read-only mounts, full disks)."""
    probe = directory / f".shearjam-probe.{os.getpid()}.tmp"
    try:
        with open(probe, "wb") as fh:
            fh.write(b"x")
        probe.unlink()
    except OSError as exc:
        return str(exc.strerror or exc)
    return None
