"""The output directory of one ``shearjam run --out DIR``: checked, locked, finished atomically.

Layout::

    DIR/run.json          marker: format, status ("running" or "complete"), configuration,
                          run options; when complete, the sha256 of every result file
    DIR/lock              fcntl.flock'ed by the run that writes here; holds its pid
    DIR/checkpoint/       the engine checkpoint (its file removed once the run is complete;
                          the folder too when nothing else is in it)
    DIR/trajectory.gsd    frames (--trajectory-every), flushed with every checkpoint
    DIR/summary.json, timeseries.h5, final_state.npz, final_state.gsd   the results

Before any work the directory is checked: it must be a directory (or creatable), writable,
and either empty or a shearjam run directory (``--force`` overrides the last). The results are
written first and ``run.json`` is marked complete last, so a directory is finished exactly
when ``run.json`` says so; a run killed before that is resumed (or its final write redone)
by running the same command again.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
from pathlib import Path
from typing import Any

from shearjam import _locks
from shearjam._files import atomic_write_text, sha256_file, storage_error, write_problem
from shearjam._version import __version__
from shearjam.errors import DamagedFileError, RunDirError

MARKER = "run.json"
LOCK = "lock"
CHECKPOINT = "checkpoint"
TRAJECTORY = "trajectory.gsd"
RESULT_FILES = ("timeseries.h5", "final_state.npz", "final_state.gsd", "summary.json")
#: names a run directory may hold besides its results (anything else: not ours)
OWN_NAMES = {MARKER, LOCK, CHECKPOINT, TRAJECTORY, *RESULT_FILES, "snapshot.png",
             "snapshot.pdf"}
FORMAT = 1


def is_tmp(name: str) -> bool:
    """A temporary file of an atomic write (left by a kill or a full disk)."""
    return name.endswith((".tmp", ".tmp.npz", ".tmp.h5")) or ".tmp." in name


def write_json_atomic(path: Path, data: Any) -> None:
    """``data`` as JSON at ``path``, replaced in one step; a failed write (a full disk)
    leaves the previous file and is a ``StorageError`` naming it."""
    atomic_write_text(path, json.dumps(data, indent=2), kept=f"{path.name} is as it was")


def probe_writable(directory: Path, what: str) -> None:
    """Create and remove a file in ``directory``; RunDirError naming it when that fails."""
    problem = write_problem(directory)
    if problem is not None:
        raise RunDirError(f"{what} {directory} is not writable ({problem}); "
                          "choose another directory or fix its permissions")


class RunDir:
    """``DIR`` of ``shearjam run --out DIR`` (see the module docstring).

    ``RunDir(path)`` touches nothing; ``open()`` checks the directory, creates it and takes
    the lock; ``close()`` releases it.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._lock_fd: int | None = None

    @property
    def marker_path(self) -> Path:
        return self.path / MARKER

    @property
    def checkpoint_dir(self) -> Path:
        return self.path / CHECKPOINT

    @property
    def trajectory_path(self) -> Path:
        return self.path / TRAJECTORY

    # -- what is there ---------------------------------------------------------------------
    def marker(self) -> dict[str, Any] | None:
        """The contents of run.json, None when there is none; DamagedFileError if garbled."""
        try:
            text = self.marker_path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise RunDirError(f"cannot read {self.marker_path}: {exc.strerror or exc}") from None
        try:
            data = json.loads(text)
            if not isinstance(data, dict) or data.get("status") not in ("running", "complete") \
                    or not isinstance(data.get("config"), dict):
                raise ValueError("not a run marker")
        except ValueError as exc:
            raise DamagedFileError(
                f"{self.marker_path} is damaged ({exc}); move it aside and run again with "
                "--force to start the run over", str(self.marker_path)) from None
        return data

    def is_run_dir(self) -> bool:
        """A directory written by shearjam run: run.json, or (shearjam 0.1, no marker) only
        the names such a directory holds, with a checkpoint or a summary.json; or one that
        holds only a lock (a run starting there)."""
        if self.marker_path.is_file():
            return True
        names = {p.name for p in self.path.iterdir() if not is_tmp(p.name)}
        if names <= {LOCK}:  # empty, or another run is just starting here (its lock says who)
            return True
        return names <= OWN_NAMES and bool(names & {CHECKPOINT, "summary.json"})

    def is_complete(self) -> bool:
        with contextlib.suppress(DamagedFileError, RunDirError):
            marker = self.marker()
            return marker is not None and marker["status"] == "complete"
        return False

    # -- opening -----------------------------------------------------------------------------
    def open(self, *, force: bool = False) -> RunDir:
        """Check that the directory may be written (module docstring), create it, lock it,
        remove leftovers of a killed write. Raises RunDirError before anything is written."""
        p = self.path
        if p.is_symlink() and not p.exists():
            raise RunDirError(f"--out {p} is a symbolic link to {os.readlink(p)}, which does "
                              "not exist; create that directory or choose another --out")
        if p.exists() and not p.is_dir():
            kind = "a file" if p.is_file() else "not a directory"
            raise RunDirError(f"--out {p} is {kind}; give a directory (new or empty, or one "
                              "written by shearjam run)")
        if p.is_dir():
            try:
                ours = self.is_run_dir() or not any(p.iterdir())
            except OSError as exc:
                raise RunDirError(f"cannot read the directory {p}: {exc.strerror}") from None
            if not ours and not force:
                raise RunDirError(
                    f"--out {p} is a non-empty directory that was not written by shearjam "
                    "run; choose a new directory, or add --force to write into it anyway "
                    "(files of the same names are then overwritten)")
        try:
            p.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunDirError(f"cannot create the output directory {p}: "
                              f"{exc.strerror or exc}") from None
        probe_writable(p, "the output directory")
        if self.checkpoint_dir.is_dir():
            probe_writable(self.checkpoint_dir, "the checkpoint directory")
        for name in (MARKER, TRAJECTORY, *RESULT_FILES):
            target = p / name
            if target.is_dir():
                raise RunDirError(f"{target} is a directory; shearjam writes a file there: "
                                  "move it away or choose another --out")
        self._lock()
        self.clean_tmp()
        return self

    def _lock(self) -> None:
        try:
            self._lock_fd = _locks.acquire(self.path / LOCK)
        except _locks.LockHeld as held:
            raise RunDirError(
                f"--out {self.path} is in use by pid {held.holder}; wait for "
                "that run to finish or choose another directory") from None
        except OSError as exc:
            raise storage_error(exc, self.path / LOCK, "nothing was written") from None

    def clean_tmp(self) -> None:
        for d in (self.path, self.checkpoint_dir):
            if d.is_dir():
                for entry in d.iterdir():
                    if is_tmp(entry.name) and entry.is_file():
                        with contextlib.suppress(OSError):
                            entry.unlink()

    def close(self) -> None:
        if self._lock_fd is not None:
            fd, self._lock_fd = self._lock_fd, None
            _locks.release(fd)

    def __enter__(self) -> RunDir:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- writing -------------------------------------------------------------------------------
    def clear(self) -> None:
        """Remove the results, checkpoint and trajectory of an earlier run (``--force``):
        the files a run writes, nothing else (a user's files in DIR/checkpoint/ stay)."""
        for name in (*RESULT_FILES, TRAJECTORY, MARKER):
            with contextlib.suppress(FileNotFoundError):
                (self.path / name).unlink()
        self._remove_checkpoint()

    def _remove_checkpoint(self) -> None:
        """Remove the checkpoint file and its temporaries; the folder only when that leaves
        it empty (a damaged copy set aside there, or anyone's file, is kept)."""
        from shearjam.md.checkpoint import FILENAME

        if not self.checkpoint_dir.is_dir():
            return
        for entry in self.checkpoint_dir.iterdir():
            if entry.name == FILENAME or (is_tmp(entry.name) and entry.is_file()):
                with contextlib.suppress(FileNotFoundError):
                    entry.unlink()
        with contextlib.suppress(OSError):  # not empty: what is left is not ours to remove
            self.checkpoint_dir.rmdir()

    def start(self, config: dict[str, Any], options: dict[str, Any]) -> None:
        """Mark the directory as holding a run in progress of ``config``."""
        old = self.marker() if self.marker_path.exists() else None
        started = old.get("started") if old and old.get("config") == config else None
        write_json_atomic(self.marker_path, {
            "format": FORMAT, "status": "running", "config": config, "options": options,
            "version": __version__, "started": started or time.time(),
            "pid": os.getpid(), "host": socket.gethostname()})

    def complete(self, files: list[Path]) -> None:
        """Mark the run complete with the checksums of its result files (all written and
        fsynced before), then remove its checkpoint, which is no longer needed."""
        marker = self.marker() or {}
        marker.update({"status": "complete", "finished": time.time(), "version": __version__,
                       "files": {Path(f).name: sha256_file(Path(f)) for f in files
                                 if Path(f).is_file()}})
        write_json_atomic(self.marker_path, marker)
        self._remove_checkpoint()

    def verify(self) -> list[str]:
        """Problems of a complete directory: result files missing or changed since."""
        marker = self.marker()
        if marker is None or marker["status"] != "complete":
            return [f"{self.path} holds no finished run"]
        problems = []
        for name, digest in (marker.get("files") or {}).items():
            path = self.path / name
            if not path.is_file():
                problems.append(f"{path} is missing")
            elif sha256_file(path) != digest:
                problems.append(f"{path} has changed since it was written (checksum)")
        return problems
