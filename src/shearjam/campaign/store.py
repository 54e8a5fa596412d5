"""A result store: one directory per campaign, safe against crashes and concurrent sweeps.

Layout::

    STORE/store.json               marker (format version); a directory without it is not a store
    STORE/campaign.toml            the campaign last run here (older ones: campaign.<time>.toml)
    STORE/lock                     fcntl.flock'ed by the sweep that writes here; holds its pid
    STORE/points/<point_id>/       one finished point: summary.json (with config and version),
                                   timeseries.h5, final_state.npz, ... -- complete or absent
    STORE/failed/<point_id>.json   the error of a point that failed (removed once it succeeds)
    STORE/failed/<point_id>.damaged.<time>/   a finished point found damaged, set aside
    STORE/failed/<point_id>.checkpoint.<time>.npz   a damaged checkpoint, set aside
    STORE/checkpoints/<point_id>/  engine checkpoints of unfinished points
    STORE/tmp/                     work area; emptied whenever a sweep opens the store
    STORE/summary.parquet, summary.csv   one row per finished point, rebuilt from points/
                                   (Parquet: nested fields as structs and lists, each
                                   column's units and description as field metadata;
                                   CSV: nested fields as JSON)

A point is written into ``tmp/<id>.<pid>/``, every file and the directory fsynced, and then
renamed to ``points/<id>`` in one ``os.rename``, so a point directory exists only when
complete. Its summary.json carries the sha256 of every other file of the point
(``files_sha256``) and of its own content (``summary_sha256``); ``check_points`` verifies
them, and a sweep sets a damaged point aside into ``failed/`` (``repair``) and runs it again.
The summary files are written to ``tmp/`` and moved with ``os.replace``, so a reader
sees either the old or the new table, never a partial one. Reading (``done_ids``, ``table``)
needs no lock; writing needs the lock (``with Store(path) as store: ...``).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import socket
import time
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import pandas as pd

from shearjam import _locks
from shearjam._files import (
    atomic_write,
    atomic_write_text,
    fsync_path,
    sha256_file,
    write_problem,
)
from shearjam._version import __version__
from shearjam.campaign.spec import (
    Campaign,
    canonical_json,
    legacy_point_id,
    point_id,
    point_label,
)
from shearjam.config import RunConfig, split_settings
from shearjam.errors import ConfigError, ShearjamError, StoreError
from shearjam.model import DEFAULT_LAW, inactive_params
from shearjam.units import current_names

#: 2: point ids of id schema 2 (``campaign.spec.ID_SCHEMA``); 1: shearjam 0.1
FORMAT = 2
MARKER = "store.json"

#: Leading columns of the summary table (the rest follow in alphabetical order).
LEADING_COLUMNS = ("point_id", "label", "dim", "n", "phi", "rate", "seed", "T", "T_err", "S",
                   "S_err", "P", "P_err", "Z", "Z_err", "omega", "omega_err", "viscosity")
#: Keys of summary.json that are not table columns (the config is flattened separately).
NON_COLUMNS = ("config", "run_info", "files_sha256", "summary_sha256")
#: what ``Store.open`` creates before the marker (a directory holding only these is a store
#: that another process is creating)
_LAYOUT_NAMES = frozenset({"lock", "points", "failed", "tmp", "checkpoints"})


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


def _fsync_tree(root: Path) -> None:
    for dirpath, _dirnames, filenames in os.walk(root):
        for name in filenames:
            fsync_path(Path(dirpath) / name)
        fsync_path(Path(dirpath), directory=True)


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

    def format(self) -> int:
        """The store format in the marker (1 for a store of shearjam 0.1)."""
        try:
            marker = json.loads((self.path / MARKER).read_text(encoding="utf-8"))
            return int(marker["format"])
        except FileNotFoundError:
            raise StoreError(f"{self.path} is not a shearjam store (no {MARKER})") from None
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise StoreError(f"{self.path / MARKER} is unreadable: {exc}") from None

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

    def open(self, *, migrating: bool = False) -> Store:
        """Create the store if needed, take the lock (non-blocking) and clean ``tmp/``.

        A store of an older format is refused (its point ids differ) unless ``migrating``.
        """
        if self._lock_fd is not None:
            return self
        self.check_openable(migrating=migrating)
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StoreError(f"cannot create the store {self.path}: {exc}") from None
        try:
            self._lock_fd = _locks.acquire(self.lock_path)
        except _locks.LockHeld as held:
            raise StoreError(
                f"store {self.path} is in use by pid {held.holder}; wait for that sweep to "
                "finish or use another --store"
            ) from None
        except OSError as exc:
            raise StoreError(f"cannot lock the store {self.path}: {exc}") from None
        try:
            for d in (self.points_dir, self.failed_dir, self.tmp_dir, self.checkpoints_dir):
                d.mkdir(exist_ok=True)
            for d in (self.path, self.points_dir, self.failed_dir, self.tmp_dir,
                      self.checkpoints_dir):
                _probe_writable(d)
            if not self.exists():
                self._write_json(self.path / MARKER, {"format": FORMAT, "created": time.time(),
                                                      "version": __version__})
            self.clean_tmp()
            self.clean_checkpoints()
        except BaseException:
            self.close()
            raise
        return self

    def check_openable(self, *, migrating: bool = False) -> None:
        """StoreError unless ``open`` could use this path: a store of this version's format
        (any format when ``migrating``), or a new or empty directory. Writes nothing (a
        dry run asks this too, so that it refuses what the sweep would)."""
        if self.exists() and not migrating:
            self.require_current_format()
        if self.path.exists() and not self.path.is_dir():
            raise StoreError(f"store {self.path} exists and is not a directory")
        if self.path.is_dir() and not self.exists() and not self._being_created():
            raise StoreError(
                f"{self.path} is a non-empty directory but not a shearjam store (no {MARKER}); "
                "choose another --store"
            )

    def format_problem(self) -> str | None:
        """Why this version cannot use the store's format, with what to do; None: it can."""
        fmt = self.format()
        if fmt == FORMAT:
            return None
        if fmt == 1:
            return (f"store {self.path} has format 1 (shearjam 0.1), whose point ids this "
                    f"version does not use; run `shearjam store migrate {self.path}` once "
                    "(every finished point is kept, under its new id)")
        if fmt > FORMAT:
            return (f"store {self.path} has format {fmt}, written by a newer shearjam than "
                    f"this one ({__version__}, which reads format {FORMAT}); use that "
                    "version, or upgrade shearjam")
        return (f"store {self.path} has format {fmt}, which no shearjam writes; its "
                f"{MARKER} is damaged or not shearjam's")

    def require_current_format(self) -> None:
        """StoreError (``format_problem``) unless the store has this version's format."""
        problem = self.format_problem()
        if problem is not None:
            raise StoreError(problem)

    def require_readable_format(self) -> None:
        """StoreError (``format_problem``) unless this version can read the store's points:
        its own format, or shearjam 0.1's (read as it is, before any migration)."""
        if self.format() != 1:
            self.require_current_format()

    def _being_created(self) -> bool:
        """An empty directory, or one that holds only what ``open`` creates before the marker
        (another process is creating the store: its lock then says who)."""
        return all(p.name in _LAYOUT_NAMES for p in self.path.iterdir())

    def close(self) -> None:
        """Release the lock."""
        if self._lock_fd is not None:
            fd, self._lock_fd = self._lock_fd, None
            _locks.release(fd)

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

    def clean_checkpoints(self) -> list[str]:
        """Remove the checkpoints of finished points (left by a sweep killed right after
        storing one); returns their ids."""
        self._require_lock()
        done = self.done_ids()
        stale = [p.name for p in self.checkpoints_dir.iterdir() if p.name in done]
        for pid in stale:
            shutil.rmtree(self.checkpoint_dir(pid), ignore_errors=True)
        return stale

    # -- writing ------------------------------------------------------------------------
    def _write_json(self, path: Path, data: Any) -> None:
        """Atomic JSON write through tmp/ (the store's folder before tmp/ exists)."""
        self._write_text(path, json.dumps(_jsonable(data), indent=2))

    def _write_text(self, path: Path, text: str) -> None:
        atomic_write_text(path, text, tmp_dir=self.tmp_dir if self.tmp_dir.is_dir() else None)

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
            summary["files_sha256"] = {
                path.relative_to(tmp).as_posix(): sha256_file(path)
                for path in sorted(tmp.rglob("*"))
                if path.is_file() and path.relative_to(tmp).as_posix() != "summary.json"}
            summary["summary_sha256"] = summary_digest(summary)
            with open(tmp / "summary.json", "w", encoding="utf-8") as fh:
                json.dump(summary, fh, indent=2)
            _fsync_tree(tmp)
            os.rename(tmp, final)
            fsync_path(self.points_dir, directory=True)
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
        """The summary of a finished point; StoreError naming the file when it is missing or
        damaged (not a JSON object with the point's configuration, or changed since)."""
        path = self.point_dir(pid) / "summary.json"
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise StoreError(f"point {pid} is not in store {self.path}") from None
        except (OSError, ValueError) as exc:
            raise StoreError(f"{path} is unreadable: {exc}") from None
        problem = _summary_problem(pid, data)
        if problem:
            raise StoreError(f"{path} is damaged: {problem}")
        return current_names(data)  # a point stored before issue 35: today's names

    def point_problem(self, pid: str, files: bool = True) -> str | None:
        """Why the finished point ``pid`` is damaged (naming the file), or None when it is
        sound: its summary.json (readable, its own configuration, unchanged since it was
        stored) and, with ``files``, every file listed in it (present, same sha256). Points
        stored before checksums were kept pass on their summary alone."""
        try:
            summary = self.read_summary(pid)
        except StoreError as exc:
            return str(exc)
        for rel, digest in (summary.get("files_sha256") or {}).items() if files else ():
            path = self.point_dir(pid) / rel
            try:
                if sha256_file(path) != digest:
                    return f"{path} has changed since the point was stored (sha256 differs)"
            except FileNotFoundError:
                return f"{path} is missing"
            except OSError as exc:
                return f"{path} is unreadable: {exc}"
        return None

    def check_points(self, files: bool = True) -> dict[str, str]:
        """The damaged finished points: id -> what is wrong (``point_problem``)."""
        if self.exists():  # points of a newer or unknown format would be misread
            self.require_readable_format()
        out = {}
        for pid in sorted(self.done_ids()):
            problem = self.point_problem(pid, files=files)
            if problem:
                out[pid] = problem
        return out

    def set_aside(self, pid: str, reason: str) -> Path:
        """Move the damaged point ``pid`` to ``failed/<pid>.damaged.<time>/`` and record why
        in ``failed/<pid>.json``: the next sweep runs it again."""
        self._require_lock()
        stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
        aside = self.failed_dir / f"{pid}.damaged.{stamp}"
        k = 1
        while aside.exists():
            k += 1
            aside = self.failed_dir / f"{pid}.damaged.{stamp}.{k}"
        os.rename(self.point_dir(pid), aside)
        fsync_path(self.points_dir, directory=True)
        self.record_failure(pid, None, f"damaged finished point: {reason}; its files were "
                            f"moved to {aside}; the next sweep computes it again")
        return aside

    def repair(self) -> dict[str, str]:
        """Set every damaged point aside (``set_aside``); returns id -> reason."""
        self._require_lock()
        damaged = self.check_points()
        for pid, reason in damaged.items():
            self.set_aside(pid, reason)
        return damaged

    def iter_summaries(self, skip: set[str] | frozenset[str] = frozenset()
                       ) -> Iterator[dict[str, Any]]:
        """The summaries of the finished points; damaged ones are left out with a warning."""
        for pid in sorted(self.done_ids() - set(skip)):
            try:
                yield self.read_summary(pid)
            except StoreError as exc:
                warnings.warn(f"{exc}; left out (`shearjam store verify {self.path} --repair` "
                              "sets it aside to be computed again)", stacklevel=2)

    def table(self, skip: set[str] | frozenset[str] = frozenset(),
              nested: bool = False) -> pd.DataFrame:
        """One row per finished point, built from ``points/`` (the source of truth); the ids
        in ``skip`` and damaged summaries are left out. Nested fields (``n_eff``,
        ``halves_z``, ``engine``, the mixture) are JSON strings, or with ``nested`` the
        dicts and lists themselves."""
        if self.exists():  # points of a newer or unknown format would be misread
            self.require_readable_format()
        rows = [_row(s, nested) for s in self.iter_summaries(skip)]
        df = pd.DataFrame(rows)
        if df.empty:
            return pd.DataFrame(columns=list(LEADING_COLUMNS))
        lead = [c for c in LEADING_COLUMNS if c in df.columns]
        rest = sorted(c for c in df.columns if c not in lead)
        df = df[lead + rest]
        keys = [c for c in ("dim", "phi", "rate", "n", "seed", "point_id") if c in df.columns]
        return df.sort_values(keys, kind="stable").reset_index(drop=True)

    def read_table(self) -> pd.DataFrame:
        """The last written ``summary.parquet`` (fast; may lag the points by one write); an
        unreadable one is named in a warning and the table built from the points instead."""
        if not self.summary_parquet.exists():
            return self.table()
        try:
            return current_names(pd.read_parquet(self.summary_parquet))
        except MemoryError:
            raise
        except Exception as exc:  # ArrowInvalid, OSError, ...: a derived file, rebuilt
            warnings.warn(f"{_table_problem(self.summary_parquet, exc)}; read from the points "
                          "instead", stacklevel=2)
            return self.table()

    def table_problems(self) -> list[str]:
        """Why ``summary.parquet`` or ``summary.csv`` cannot be read (each naming the file
        and what rebuilds it); empty when both can (or are not there yet)."""
        problems = []
        for path, read in ((self.summary_parquet, pd.read_parquet),
                           (self.summary_csv, pd.read_csv)):
            if not path.exists():
                continue
            try:
                read(path)
            except MemoryError:
                raise
            except Exception as exc:  # ArrowInvalid, ParserError, EmptyDataError, OSError
                problems.append(_table_problem(path, exc))
        return problems

    def rebuild_summary(self, csv: bool = True) -> pd.DataFrame:
        """Rewrite summary.parquet (and summary.csv) from the points, atomically."""
        self._require_lock()
        nested = self.table(nested=True)
        df = nested.copy()
        for col in df.columns:
            if df[col].dtype == object:
                df[col] = [_cell(v) for v in df[col]]
        targets = [(self.summary_parquet, lambda p: _write_parquet(nested, p))]
        if csv:
            targets.append((self.summary_csv, lambda p: df.to_csv(p, index=False)))
        for final, write in targets:
            atomic_write(final, write, tmp_dir=self.tmp_dir)
        return df


def _table_problem(path: Path, exc: Exception) -> str:
    why = " ".join(f"{type(exc).__name__}: {exc}".split())
    return (f"{path} is unreadable ({why}); `shearjam store verify {path.parent} --repair` "
            "rebuilds it from the points")


def summary_digest(summary: Mapping[str, Any]) -> str:
    """sha256 of a summary's content (sorted keys, without ``summary_sha256`` itself)."""
    body = {k: v for k, v in summary.items() if k != "summary_sha256"}
    return hashlib.sha256(json.dumps(_jsonable(body), sort_keys=True,
                                     separators=(",", ":")).encode()).hexdigest()


def _summary_problem(pid: str, data: Any) -> str | None:
    """What makes ``data`` unfit as the summary.json of point ``pid`` (None: fit)."""
    if not isinstance(data, dict):
        return f"a JSON {type(data).__name__}, not an object"
    config = data.get("config")
    if not isinstance(config, dict):
        return "it has no configuration"
    try:
        # a point of a 0.1 store (format 1, not yet migrated) has the id of id schema 1
        if pid not in (point_id(config), legacy_point_id(config)):
            return f"its configuration belongs to point {point_id(config)}"
    except (ConfigError, TypeError, ValueError, AttributeError) as exc:
        return f"its configuration is invalid ({exc})"
    for key in ("dim", "n", "phi", "rate"):
        value = data.get(key, config.get(key))
        if isinstance(value, bool) or not isinstance(value, int | float) \
                or not math.isfinite(value):
            return f"{key} = {value!r} is not a number"
    digest = data.get("summary_sha256")
    if digest is None and "files_sha256" in data:
        # (both are written together since checksums were kept: a summary with the one and
        # not the other had its own checksum's key damaged, not a point from before them)
        return "its content checksum (summary_sha256) is missing"
    if digest is not None and digest != summary_digest(data):
        return "its content changed since the point was stored (sha256 differs)"
    return None


def _probe_writable(directory: Path) -> None:
    problem = write_problem(directory)
    if problem is not None:
        raise StoreError(f"{directory} is not writable ({problem}); a sweep "
                         "writes there: fix its permissions or use another --store")


def _row(summary: Mapping[str, Any], nested: bool = False) -> dict[str, Any]:
    cell = (lambda v: v) if nested else _cell
    row: dict[str, Any] = {}
    for k, v in summary.items():
        if k in NON_COLUMNS:
            continue
        row[k] = cell(v)
    config = summary.get("config") or {}
    unused = set(inactive_params(config.get("contact_law", DEFAULT_LAW)))
    for k, v in config.items():
        if k not in row and k not in unused:  # (no friction parameters for frictionless)
            row[k] = cell(v)
    return row


def _cell(v: Any) -> Any:
    if v is None or isinstance(v, bool | int | float | str):
        return v
    return json.dumps(v)


def _parquet_safe(df: pd.DataFrame) -> pd.DataFrame:
    """Object columns mixing types become strings (JSON for nested values) so that pyarrow
    can write them."""
    out = df.copy()
    for col in out.columns:
        if out[col].dtype == object:
            kinds = {type(v) for v in out[col] if v is not None and v == v}
            if len(kinds) > 1:
                out[col] = [v if v is None or isinstance(v, str) else
                            json.dumps(_jsonable(v)) if isinstance(v, dict | list) else str(v)
                            for v in out[col]]
    return out


def _write_parquet(df: pd.DataFrame, path: Path) -> None:
    """Write ``df`` (``Store.table(nested=True)``) as Parquet: nested fields as structs and
    lists, and each known column's unit and description (``units.field_info``; the units in
    terms of D where the table mixes dimensions) as its field metadata."""
    import pyarrow as pa

    from shearjam.units import UNITS_NOTE, field_info

    dims = df["dim"].dropna().unique() if "dim" in df.columns else ()
    dim = int(dims[0]) if len(dims) == 1 else None
    safe = _parquet_safe(df)
    schema = pa.Schema.from_pandas(safe, preserve_index=False)
    fields = []
    for column in schema:
        info = field_info(column.name, dim)
        fields.append(column if info is None else
                      column.with_metadata({"units": info[0], "description": info[1]}))
    schema = pa.schema(fields, metadata={**(schema.metadata or {}), b"units": UNITS_NOTE})
    safe.to_parquet(path, index=False, schema=schema)


# -- migration ----------------------------------------------------------------------------
@dataclass
class Migration:
    """What ``migrate`` did: old id -> new id of each point, and what was set aside."""

    store: Path
    from_format: int
    renamed: dict[str, str] = field(default_factory=dict)
    unchanged: list[str] = field(default_factory=list)
    duplicates: dict[str, str] = field(default_factory=dict)  # old id -> where it was put
    checkpoints: dict[str, str] = field(default_factory=dict)

    def text(self) -> str:
        lines = [f"store {self.store}: format {self.from_format} -> {FORMAT}",
                 f"  {len(self.renamed)} points under new ids, {len(self.unchanged)} unchanged, "
                 f"{len(self.checkpoints)} checkpoints of unfinished points moved"]
        for old, where in self.duplicates.items():
            lines.append(f"  point {old} has the same physics as another (it differed only in "
                         f"engine settings); kept in {where}")
        return "\n".join(lines)


def migrate(path: str | Path) -> Migration:
    """Bring a store of shearjam 0.1 (format 1) to the current format, keeping every point.

    Each finished point is moved to the id of its physics (``point_id``): its summary.json is
    rewritten first (engine settings moved to ``engine``, ``migrated_from`` the old id), then
    its directory renamed, so a killed migration is simply run again. A second point with the
    same physics (0.1 told them apart by their skins) is kept in ``duplicates/``. Checkpoints
    and failure records follow their points; the marker is updated last.
    """
    store = Store(path)
    if not store.exists():
        raise StoreError(f"{store.path} is not a shearjam store (no {MARKER})")
    with store.open(migrating=True):
        old_format = store.format()
        report = Migration(store.path, old_format)
        if old_format == FORMAT:
            return report
        if old_format != 1:
            raise StoreError(f"{store.format_problem()}; this version converts stores of format 1 "
                             "only")
        legacy_to_new: dict[str, str] = {}
        for entry in sorted(store.points_dir.iterdir()):
            if entry.name.startswith(".") or not (entry / "summary.json").is_file():
                continue
            new = _migrate_point(store, entry, report)
            if new is not None:
                legacy_to_new[entry.name] = new
        for entry in sorted(store.checkpoints_dir.iterdir()):
            new_id = _checkpoint_point_id(entry)
            if new_id is None or new_id == entry.name:
                continue
            target = store.checkpoint_dir(new_id)
            if store.point_dir(new_id).exists() or target.exists():
                shutil.rmtree(entry, ignore_errors=True)  # finished, or a copy
            else:
                os.rename(entry, target)
                report.checkpoints[entry.name] = new_id
        for record in sorted(store.failed_dir.glob("*.json")):
            new_id = legacy_to_new.get(record.stem) or _failure_point_id(record)
            if new_id is None or new_id == record.stem:
                continue
            target = store.failed_dir / f"{new_id}.json"
            if store.point_dir(new_id).exists() or target.exists():
                record.unlink()
            else:
                os.replace(record, target)
        marker = json.loads((store.path / MARKER).read_text(encoding="utf-8"))
        marker.update({"format": FORMAT, "migrated": {"from_format": old_format,
                                                      "time": time.time(),
                                                      "version": __version__}})
        store._write_json(store.path / MARKER, marker)
        store.rebuild_summary()
    return report


def _physics_of(config: Mapping[str, Any]) -> tuple[RunConfig, dict[str, Any]]:
    physics, engine = split_settings(dict(config))
    return RunConfig.from_dict(physics), engine


def _migrate_point(store: Store, entry: Path, report: Migration) -> str | None:
    summary = json.loads((entry / "summary.json").read_text(encoding="utf-8"))
    try:
        cfg, engine = _physics_of(summary["config"])
    except (KeyError, TypeError, ConfigError) as exc:
        raise StoreError(f"{entry / 'summary.json'}: its config cannot be read ({exc}); "
                         "nothing of this point was changed") from None
    new = point_id(cfg)
    if new == entry.name:
        report.unchanged.append(new)
        return new
    summary["config"] = cfg.to_dict()
    summary.setdefault("engine", engine)
    summary.setdefault("migrated_from", summary.get("point_id", entry.name))
    summary["point_id"] = new
    store._write_json(entry / "summary.json", summary)
    target = store.point_dir(new)
    if target.exists():
        aside = store.path / "duplicates" / entry.name
        aside.parent.mkdir(exist_ok=True)
        os.rename(entry, aside)
        report.duplicates[entry.name] = str(aside)
        return None
    os.rename(entry, target)
    fsync_path(store.points_dir, directory=True)
    report.renamed[summary["migrated_from"]] = new
    return new


def _checkpoint_point_id(directory: Path) -> str | None:
    """The current id of the point a checkpoint directory belongs to (None if unreadable)."""
    from shearjam.md import checkpoint

    try:
        return point_id(checkpoint.load_config(directory))
    except (ShearjamError, OSError, ValueError, KeyError, TypeError):
        return None  # an unreadable checkpoint stays where it is


def _failure_point_id(record: Path) -> str | None:
    try:
        return point_id(_physics_of(json.loads(record.read_text(encoding="utf-8"))["config"])[0])
    except (ShearjamError, OSError, ValueError, KeyError, TypeError):
        return None  # a record without a readable config stays as it is
