"""A result store: one directory per campaign, safe against crashes and concurrent sweeps.

Layout::

    STORE/store.json               marker (format version); a directory without it is not a store
    STORE/campaign.toml            the campaign last run here (older ones: campaign.<time>.toml)
    STORE/lock                     fcntl.flock'ed by the sweep that writes here; holds its pid
    STORE/points/<point_id>/       one finished point: summary.json (with config and version),
                                   timeseries.h5, final_state.npz, ... -- complete or absent
    STORE/failed/<point_id>.json   the error of a point that failed (removed once it succeeds)
    STORE/checkpoints/<point_id>/  engine checkpoints of unfinished points
    STORE/tmp/                     work area; emptied whenever a sweep opens the store
    STORE/summary.parquet, summary.csv   one row per finished point, rebuilt from points/

A point is written into ``tmp/<id>.<pid>/``, every file and the directory fsynced, and then
renamed to ``points/<id>`` in one ``os.rename``, so a point directory exists only when
complete. The summary files are written to ``tmp/`` and moved with ``os.replace``, so a reader
sees either the old or the new table, never a partial one. Reading (``done_ids``, ``table``)
needs no lock; writing needs the lock (``with Store(path) as store: ...``).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import shutil
import socket
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, Protocol

import pandas as pd

from shearjam._version import __version__
from shearjam.campaign.spec import Campaign, canonical_json, point_id, point_label
from shearjam.config import RunConfig
from shearjam.errors import StoreError

FORMAT = 1
MARKER = "store.json"

#: Leading columns of the summary table (the rest follow in alphabetical order).
LEADING_COLUMNS = ("point_id", "label", "dim", "n", "phi", "rate", "seed", "T", "T_err", "S",
                   "S_err", "P", "P_err", "Z", "Z_err", "omega", "omega_err", "mu")
#: Keys of summary.json that are not table columns (the config is flattened separately).
NON_COLUMNS = ("config", "run_info")


class Result(Protocol):
    """What ``write_point`` needs: the engine's RunResult or anything alike."""

    summary: Mapping[str, Any]

    def save(self, directory: Path) -> Any: ...


def _jsonable(value: Any) -> Any:
    """JSON-able copy: numpy scalars and arrays to Python, tuples to lists."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist") and callable(value.tolist):  # numpy scalar or array
        return _jsonable(value.tolist())
    if isinstance(value, Path):
        return str(value)
    return value


def _fsync_path(path: Path, directory: bool = False) -> None:
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:  # some filesystems refuse fsync on directories
        if exc.errno not in (errno.EINVAL, errno.EBADF, errno.EACCES, errno.EPERM):
            raise
    finally:
        os.close(fd)


def _fsync_tree(root: Path) -> None:
    for dirpath, _dirnames, filenames in os.walk(root):
        for name in filenames:
            _fsync_path(Path(dirpath) / name)
        _fsync_path(Path(dirpath), directory=True)


class Store:
    """The result directory of a campaign (see the module docstring).

    ``Store(path)`` touches nothing; ``open()`` (or ``with``) creates the layout, takes the
    lock and removes stale temporary files; ``close()`` releases the lock.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path).absolute()
        self._lock_fd: int | None = None

    # -- paths --------------------------------------------------------------------------
    @property
    def points_dir(self) -> Path:
        return self.path / "points"

    @property
    def failed_dir(self) -> Path:
        return self.path / "failed"

    @property
    def tmp_dir(self) -> Path:
        return self.path / "tmp"

    @property
    def checkpoints_dir(self) -> Path:
        return self.path / "checkpoints"

    @property
    def lock_path(self) -> Path:
        return self.path / "lock"

    @property
    def summary_parquet(self) -> Path:
        return self.path / "summary.parquet"

    @property
    def summary_csv(self) -> Path:
        return self.path / "summary.csv"

    def point_dir(self, pid: str) -> Path:
        return self.points_dir / pid

    def checkpoint_dir(self, pid: str) -> Path:
        """Where the engine keeps the checkpoint of an unfinished point (not created here)."""
        return self.checkpoints_dir / pid

    def exists(self) -> bool:
        return (self.path / MARKER).is_file()

    def __repr__(self) -> str:
        return f"Store({str(self.path)!r})"

    # -- lock ---------------------------------------------------------------------------
    @property
    def locked(self) -> bool:
        """True while this object holds the lock."""
        return self._lock_fd is not None

    @property
    def lock_fd(self) -> int | None:
        return self._lock_fd

    def open(self) -> Store:
        """Create the store if needed, take the lock (non-blocking) and clean ``tmp/``."""
        if self._lock_fd is not None:
            return self
        if self.path.exists() and not self.path.is_dir():
            raise StoreError(f"store {self.path} exists and is not a directory")
        if self.path.is_dir() and not self.exists() and any(self.path.iterdir()):
            raise StoreError(
                f"{self.path} is a non-empty directory but not a shearjam store (no {MARKER}); "
                "choose another --store"
            )
        try:
            self.path.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise StoreError(f"cannot create the store {self.path}: {exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                holder = self._lock_holder()
                raise StoreError(
                    f"store {self.path} is in use by pid {holder}; wait for that sweep to "
                    "finish or use another --store"
                ) from None
            raise StoreError(f"cannot lock the store {self.path}: {exc}") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
        os.fsync(fd)
        self._lock_fd = fd
        try:
            for d in (self.points_dir, self.failed_dir, self.tmp_dir, self.checkpoints_dir):
                d.mkdir(exist_ok=True)
            if not self.exists():
                self._write_json(self.path / MARKER, {"format": FORMAT, "created": time.time(),
                                                      "version": __version__})
            self.clean_tmp()
        except BaseException:
            self.close()
            raise
        return self

    def _lock_holder(self) -> str:
        try:
            text = self.lock_path.read_text().split()
        except OSError:
            return "?"
        if not text:
            return "?"
        return text[0] if len(text) < 2 else f"{text[0]} on {text[1]}"

    def close(self) -> None:
        """Release the lock."""
        if self._lock_fd is not None:
            fd, self._lock_fd = self._lock_fd, None
            with contextlib.suppress(OSError):
                fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)

    def __enter__(self) -> Store:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _require_lock(self) -> None:
        if self._lock_fd is None:
            raise StoreError(f"store {self.path} must be opened (locked) before writing")

    def clean_tmp(self) -> list[Path]:
        """Remove leftovers of killed writers from ``tmp/`` (lock held, so none is alive)."""
        self._require_lock()
        removed = []
        for entry in self.tmp_dir.iterdir():
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)
            removed.append(entry)
        return removed

    # -- writing ------------------------------------------------------------------------
    def _write_json(self, path: Path, data: Any) -> None:
        """Atomic JSON write through tmp/."""
        tmp = self.tmp_dir / f".{path.name}.{os.getpid()}.tmp" if self.tmp_dir.is_dir() \
            else path.with_name(f".{path.name}.{os.getpid()}.tmp")
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(_jsonable(data), fh, indent=2)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        _fsync_path(path.parent, directory=True)

    def _write_text(self, path: Path, text: str) -> None:
        tmp = self.tmp_dir / f".{path.name}.{os.getpid()}.tmp"
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        _fsync_path(path.parent, directory=True)

    def write_campaign(self, campaign: Campaign) -> Path:
        """Copy the campaign into ``campaign.toml`` (a different previous one is kept)."""
        self._require_lock()
        text = campaign.to_toml()
        final = self.path / "campaign.toml"
        if final.exists():
            old = final.read_text(encoding="utf-8")
            if old == text:
                return final
            stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime(final.stat().st_mtime))
            keep = self.path / f"campaign.{stamp}.toml"
            if not keep.exists():
                os.replace(final, keep)
        self._write_text(final, text)
        return final

    def write_point(self, pid: str, result: Result, config: RunConfig | None = None,
                    extra: Mapping[str, Any] | None = None) -> Path:
        """Store one finished point atomically: all of it in ``points/<pid>`` or nothing.

        ``result.save(directory)`` writes the files; summary.json is then completed with the
        config, version, point_id and label (and ``extra`` under ``run_info``).
        """
        self._require_lock()
        final = self.point_dir(pid)
        if final.exists():
            raise StoreError(f"point {pid} is already in store {self.path}")
        tmp = self.tmp_dir / f"{pid}.{os.getpid()}"
        if tmp.exists():
            shutil.rmtree(tmp)
        tmp.mkdir(parents=True)
        try:
            result.save(tmp)
            summary = self._completed_summary(pid, tmp, result, config, extra)
            with open(tmp / "summary.json", "w", encoding="utf-8") as fh:
                json.dump(summary, fh, indent=2)
            _fsync_tree(tmp)
            os.rename(tmp, final)
            _fsync_path(self.points_dir, directory=True)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        (self.failed_dir / f"{pid}.json").unlink(missing_ok=True)
        shutil.rmtree(self.checkpoint_dir(pid), ignore_errors=True)
        return final

    def _completed_summary(self, pid: str, tmp: Path, result: Result,
                           config: RunConfig | None,
                           extra: Mapping[str, Any] | None) -> dict[str, Any]:
        saved = tmp / "summary.json"
        if saved.exists():
            try:
                summary = json.loads(saved.read_text(encoding="utf-8"))
            except ValueError as exc:
                raise StoreError(f"the engine wrote an unreadable summary.json: {exc}") from None
        else:
            summary = _jsonable(dict(result.summary))
        if not isinstance(summary, dict):
            raise StoreError(f"the summary of point {pid} is not a mapping")
        if config is not None:
            expected = _jsonable(config.to_dict())
            given = summary.get("config")
            if given is not None and canonical_json(given) != canonical_json(expected):
                raise StoreError(
                    f"point {pid}: the engine's summary has another config than the one run"
                )
            summary["config"] = expected
        if "config" not in summary:
            raise StoreError(f"point {pid}: the summary has no config and none was given")
        if point_id(summary["config"]) != pid:
            raise StoreError(f"point {pid}: its config hashes to {point_id(summary['config'])}")
        summary.setdefault("version", __version__)
        summary["point_id"] = pid
        with contextlib.suppress(Exception):
            summary["label"] = point_label(RunConfig.from_dict(summary["config"]))
        info = dict(summary.get("run_info") or {})
        info.update({"stored_at": time.time(), "store_version": __version__})
        if extra:
            info.update(_jsonable(dict(extra)))
        summary["run_info"] = info
        return _jsonable(summary)

    def record_failure(self, pid: str, config: RunConfig | None, error: str,
                       traceback: str = "", extra: Mapping[str, Any] | None = None) -> Path:
        """Write ``failed/<pid>.json`` with the error of a point."""
        self._require_lock()
        record: dict[str, Any] = {
            "point_id": pid, "error": error, "traceback": traceback, "time": time.time(),
            "host": socket.gethostname(), "version": __version__,
        }
        if config is not None:
            record["label"] = point_label(config)
            record["config"] = config.to_dict()
        if extra:
            record.update(extra)
        path = self.failed_dir / f"{pid}.json"
        self._write_json(path, record)
        return path

    # -- reading ------------------------------------------------------------------------
    def done_ids(self) -> set[str]:
        """Ids of the finished points (no lock needed)."""
        if not self.points_dir.is_dir():
            return set()
        return {p.name for p in self.points_dir.iterdir()
                if not p.name.startswith(".") and (p / "summary.json").is_file()}

    def failed(self) -> dict[str, dict[str, Any]]:
        """Failure records by point id."""
        out: dict[str, dict[str, Any]] = {}
        if not self.failed_dir.is_dir():
            return out
        for path in sorted(self.failed_dir.glob("*.json")):
            try:
                out[path.stem] = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                out[path.stem] = {"point_id": path.stem, "error": "unreadable failure record"}
        return out

    def read_summary(self, pid: str) -> dict[str, Any]:
        path = self.point_dir(pid) / "summary.json"
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise StoreError(f"point {pid} is not in store {self.path}") from None
        except (OSError, ValueError) as exc:
            raise StoreError(f"{path} is unreadable: {exc}") from None

    def iter_summaries(self) -> Iterator[dict[str, Any]]:
        for pid in sorted(self.done_ids()):
            yield self.read_summary(pid)

    def table(self) -> pd.DataFrame:
        """One row per finished point, built from ``points/`` (the source of truth)."""
        rows = [_row(s) for s in self.iter_summaries()]
        df = pd.DataFrame(rows)
        if df.empty:
            return pd.DataFrame(columns=list(LEADING_COLUMNS))
        lead = [c for c in LEADING_COLUMNS if c in df.columns]
        rest = sorted(c for c in df.columns if c not in lead)
        df = df[lead + rest]
        keys = [c for c in ("dim", "phi", "rate", "n", "seed", "point_id") if c in df.columns]
        return df.sort_values(keys, kind="stable").reset_index(drop=True)

    def read_table(self) -> pd.DataFrame:
        """The last written ``summary.parquet`` (fast; may lag the points by one write)."""
        if not self.summary_parquet.exists():
            return self.table()
        return pd.read_parquet(self.summary_parquet)

    def rebuild_summary(self, csv: bool = True) -> pd.DataFrame:
        """Rewrite summary.parquet (and summary.csv) from the points, atomically."""
        self._require_lock()
        df = self.table()
        targets = [(self.summary_parquet, lambda p: _parquet_safe(df).to_parquet(p, index=False))]
        if csv:
            targets.append((self.summary_csv, lambda p: df.to_csv(p, index=False)))
        for final, write in targets:
            tmp = self.tmp_dir / f".{final.name}.{os.getpid()}.tmp"
            try:
                write(tmp)
                _fsync_path(tmp)
                os.replace(tmp, final)
            finally:
                tmp.unlink(missing_ok=True)
        _fsync_path(self.path, directory=True)
        return df


def _row(summary: Mapping[str, Any]) -> dict[str, Any]:
    row: dict[str, Any] = {}
    for k, v in summary.items():
        if k in NON_COLUMNS:
            continue
        row[k] = _cell(v)
    for k, v in (summary.get("config") or {}).items():
        if k not in row:
            row[k] = _cell(v)
    return row


def _cell(v: Any) -> Any:
    if v is None or isinstance(v, bool | int | float | str):
        return v
    return json.dumps(v)


def _parquet_safe(df: pd.DataFrame) -> pd.DataFrame:
    """Object columns mixing types become strings so that pyarrow can write them."""
    out = df.copy()
    for col in out.columns:
        if out[col].dtype == object:
            kinds = {type(v) for v in out[col] if v is not None and v == v}
            if len(kinds) > 1:
                out[col] = [None if v is None else str(v) for v in out[col]]
    return out
