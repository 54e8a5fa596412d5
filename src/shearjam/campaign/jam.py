"""Jamming-point studies: many packings per system size through ``md.jamming``, kept in a
store like a campaign's (one file per finished packing, ids from the physics, resumable,
local processes or a Dask cluster).

A store holds ``store.json`` (kind "jam", its format), ``study.json`` (the last study run into
it), ``packings/<id>.json`` (one finished packing: its configuration, the version, the scalar
results and the sha256 of its ``<id>.npz``, the jammed configuration) and the derived tables
``packings.parquet`` / ``packings.csv``, rebuilt from ``packings/`` whenever a run ends. The
JSON file is written last, atomically: a packing is finished exactly when it exists.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from shearjam import _locks
from shearjam._files import atomic_write, sha256_file
from shearjam._processes import worker_context
from shearjam._version import __version__
from shearjam.config import DEFAULT_DIAMETERS, DEFAULT_FRACTIONS, RunConfig
from shearjam.errors import ConfigError, StoreError
from shearjam.md.jamming import PHI_START, JammedPacking, JamProtocol

#: version of the packing id's recipe (change it only with the physics of a packing)
JAM_ID_SCHEMA = 1
#: format of a jam store's files
JAM_STORE_FORMAT = 1
MAX_PACKINGS = 100_000
#: FIRE cost per particle and iteration, and iterations per packing ~ c N^p, fitted to 2D
#: packings of 256 .. 4096 particles on one core (for --dry-run; a store with finished
#: packings uses its own measured times); D = 3, 4 scaled as the MD kernels' cost
_NS_PER_PARTICLE_ITERATION = 65.0
_ITERATIONS = (1800.0, 0.6)
_DIMENSION_COST = {2: 1.0, 3: 1.9, 4: 3.2}


@dataclass(frozen=True)
class JamStudy:
    """Packings of one mixture in one dimension at several sizes.

    dim: D in 2..4. sizes: particle numbers N (each valid for the mixture). packings: packings
    per size (seeds seed_offset .. seed_offset + packings - 1). diameters, fractions: the
    mixture [sigma0]. delta: contact exponent (the energy k delta^(Delta+1) / (Delta+1) that is
    minimised). protocol: ``md.jamming.JamProtocol``.
    """

    dim: int = 2
    sizes: tuple[int, ...] = (64, 256, 1024)
    packings: int = 10
    diameters: tuple[float, ...] = DEFAULT_DIAMETERS
    fractions: tuple[float, ...] = DEFAULT_FRACTIONS
    delta: float = 1.0
    seed_offset: int = 0
    protocol: JamProtocol = field(default_factory=JamProtocol)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.dim not in PHI_START or isinstance(self.dim, bool):
            raise ConfigError(f"dim must be 2, 3 or 4, got {self.dim!r}")
        sizes = tuple(self.sizes)
        if not sizes:
            raise ConfigError("sizes must name at least one particle number")
        set_(self, "sizes", tuple(sorted(set(sizes))))
        set_(self, "diameters", tuple(float(d) for d in self.diameters))
        set_(self, "fractions", tuple(float(f) for f in self.fractions))
        if not isinstance(self.packings, int) or not 1 <= self.packings <= MAX_PACKINGS:
            raise ConfigError(f"packings must be an integer in 1..{MAX_PACKINGS}, "
                              f"got {self.packings!r}")
        if not isinstance(self.seed_offset, int) or self.seed_offset < 0:
            raise ConfigError(f"seed_offset must be an integer >= 0, got {self.seed_offset!r}")
        for n in self.sizes:  # RunConfig checks D, N against the mixture, Delta, the mixture
            self.config(n, self.seed_offset)

    def config(self, n: int, seed: int) -> RunConfig:
        """The configuration that draws packing ``seed`` of size ``n`` (phi is the protocol's
        start; rate and the MD protocol fields are unused)."""
        return RunConfig(dim=self.dim, n=n, phi=self.protocol.start_for(self.dim), rate=0.0,
                         delta=self.delta, diameters=self.diameters, fractions=self.fractions,
                         seed=seed)

    def physics(self, n: int, seed: int) -> dict[str, Any]:
        """What a packing's result depends on, and nothing else (its id's source)."""
        return {"dim": self.dim, "n": n, "seed": seed, "delta": self.delta,
                "diameters": list(self.diameters), "fractions": list(self.fractions),
                "protocol": self.protocol.to_dict(), "id_schema": JAM_ID_SCHEMA}

    def tasks(self) -> list[tuple[str, int, int]]:
        """(id, N, seed) of every packing, largest N first (the longest run first)."""
        seeds = range(self.seed_offset, self.seed_offset + self.packings)
        return [(packing_id(self.physics(n, s)), n, s) for n in reversed(self.sizes)
                for s in seeds]

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["protocol"] = self.protocol.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> JamStudy:
        data = dict(data)
        data["protocol"] = JamProtocol(**data.get("protocol", {}))
        for key in ("sizes", "diameters", "fractions"):
            if key in data:
                data[key] = tuple(data[key])
        return cls(**data)


def packing_id(physics: dict[str, Any]) -> str:
    """12 hex digits of the sha256 of the packing's physics as canonical JSON."""
    text = json.dumps(physics, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:12]


class JamStore:
    """A folder of finished packings (see the module docstring); ``with JamStore(p) as s``
    creates or opens it and holds its lock."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._lock: int | None = None

    @property
    def packings_dir(self) -> Path:
        return self.path / "packings"

    def open(self) -> JamStore:
        meta = self.path / "store.json"
        if self.path.exists() and not self.path.is_dir():
            raise StoreError(f"{self.path} is a file, not a jam store")
        if self.path.is_dir() and any(self.path.iterdir()) and not meta.exists():
            raise StoreError(f"{self.path} is a non-empty folder that is not a jam store "
                             "(no store.json): choose a new or empty folder")
        if meta.exists():
            self._check_meta(meta)
        self.packings_dir.mkdir(parents=True, exist_ok=True)
        try:
            self._lock = _locks.acquire(self.path / "lock")
        except _locks.LockHeld as held:
            raise StoreError(f"jam store {self.path} is in use by process {held.holder}") \
                from None
        if not meta.exists():
            data = {"kind": "jam", "format": JAM_STORE_FORMAT, "created_by": __version__}
            atomic_write(meta, lambda p: p.write_text(json.dumps(data, indent=2)))
        return self

    def _check_meta(self, meta: Path) -> None:
        try:
            data = json.loads(meta.read_text())
        except (OSError, ValueError) as exc:
            raise StoreError(f"{meta} is damaged ({exc}): move the store aside") from None
        if data.get("kind") != "jam":
            raise StoreError(f"{self.path} is a store of kind {data.get('kind', 'campaign')!r}"
                             ", not a jam store: give `shearjam jam` a store of its own")
        if data.get("format") != JAM_STORE_FORMAT:
            raise StoreError(f"{self.path} has jam store format {data.get('format')!r}; this "
                             f"shearjam ({__version__}) reads format {JAM_STORE_FORMAT}")

    def close(self) -> None:
        if self._lock is not None:
            _locks.release(self._lock)
            self._lock = None

    def __enter__(self) -> JamStore:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def write_study(self, study: JamStudy) -> None:
        text = json.dumps({"study": study.to_dict(), "version": __version__}, indent=2)
        atomic_write(self.path / "study.json", lambda p: p.write_text(text))

    def write_packing(self, pid: str, physics: dict[str, Any], result: JammedPacking) -> None:
        """The jammed configuration first, then the record that completes the packing."""
        npz = self.packings_dir / f"{pid}.npz"
        atomic_write(npz, lambda p: _save_npz(p, result))
        record = {"id": pid, "config": physics, "version": __version__,
                  "results": result.row(), "npz_sha256": sha256_file(npz)}
        text = json.dumps(record, indent=2)
        atomic_write(self.packings_dir / f"{pid}.json", lambda p: p.write_text(text))

    def done_ids(self) -> set[str]:
        return {p.stem for p in self.packings_dir.glob("*.json")} \
            if self.packings_dir.is_dir() else set()

    def records(self) -> Iterator[dict[str, Any]]:
        """Every finished packing's record; a damaged one raises StoreError naming it."""
        for path in sorted(self.packings_dir.glob("*.json")):
            try:
                record = json.loads(path.read_text())
                record["results"]["phi_j"]
            except (OSError, ValueError, KeyError, TypeError) as exc:
                raise StoreError(f"{path} is damaged ({type(exc).__name__}: {exc}): move it "
                                 "aside (the next run computes that packing again)") from None
            yield record

    def table(self) -> pd.DataFrame:
        """One row per finished packing: id, D, N, seed, Delta, mixture, protocol, results."""
        rows = []
        for rec in self.records():
            cfg = rec["config"]
            rows.append({"id": rec["id"], "dim": cfg["dim"], "n": cfg["n"], "seed": cfg["seed"],
                         "delta": cfg["delta"], "mixture": mixture_label(cfg),
                         "protocol": json.dumps(cfg["protocol"], sort_keys=True),
                         **rec["results"], "version": rec["version"]})
        columns = ["id", "dim", "n", "seed", "delta", "mixture", "protocol", "phi_j"]
        return pd.DataFrame(rows) if rows else pd.DataFrame(columns=columns)

    def rebuild_tables(self) -> pd.DataFrame:
        """packings.parquet and packings.csv from packings/ (never trusted stale)."""
        df = self.table().sort_values(["dim", "n", "seed"], ignore_index=True) \
            if len(self.done_ids()) else self.table()
        atomic_write(self.path / "packings.parquet", lambda p: df.to_parquet(p, index=False))
        atomic_write(self.path / "packings.csv", lambda p: df.to_csv(p, index=False))
        return df


def mixture_label(cfg: dict[str, Any]) -> str:
    """E.g. "0.7,0.8,0.9,1:0.25,0.25,0.25,0.25" (diameters:fractions)."""
    def fmt(values: list[float]) -> str:
        return ",".join(f"{v:g}" for v in values)
    return f"{fmt(cfg['diameters'])}:{fmt(cfg['fractions'])}"


def _save_npz(path: Path, result: JammedPacking) -> None:
    with open(path, "wb") as fh:
        np.savez(fh, positions=result.positions, diameters=result.diameters,
                 box=np.float64(result.box), phi=np.float64(result.phi_jammed))


def _jam_one(study: dict[str, Any], n: int, seed: int) -> JammedPacking:
    """One packing, in a worker process (numba single-threaded there)."""
    from shearjam.md.jamming import jam_packing

    s = JamStudy.from_dict(study)
    return jam_packing(s.config(n, seed), s.protocol)


def estimate_seconds(n: int, dim: int, measured: pd.DataFrame | None = None) -> float:
    """Wall time of one packing of N particles on one core: from the store's packings of the
    same D (time per particle^1.6, the growth of FIRE's iterations) or the default model."""
    if measured is not None and len(measured):
        same = measured[measured["dim"] == dim]
        if len(same):
            per = float(np.median(same["wall_s"] / same["n"] ** (1.0 + _ITERATIONS[1])))
            return per * n ** (1.0 + _ITERATIONS[1])
    c, p = _ITERATIONS
    return _DIMENSION_COST[dim] * _NS_PER_PARTICLE_ITERATION * 1e-9 * c * n ** (1.0 + p)


@dataclass
class JamReport:
    """What a run did: packings finished now, found done, failed (id -> error), and the
    core-seconds the remaining ones would cost (dry run: all of them)."""

    done_now: int = 0
    done_before: int = 0
    failed: dict[str, str] = field(default_factory=dict)
    todo: int = 0
    cost_s: float = 0.0


def run_study(study: JamStudy, store: JamStore | str | Path, workers: int = 1,
              scheduler: str | None = None, dry_run: bool = False,
              progress: Callable[[int, int], None] | None = None) -> JamReport:
    """Compute the study's packings that the store lacks, ``workers`` processes at a time (or
    on the Dask scheduler at ``scheduler``); each finished packing is stored at once."""
    if not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
    st = store if isinstance(store, JamStore) else JamStore(store)
    if dry_run:
        done = st.done_ids() if st.path.exists() else set()
        todo = [t for t in study.tasks() if t[0] not in done]
        measured = st.table() if done else None
        cost = sum(estimate_seconds(n, study.dim, measured) for _, n, _ in todo)
        return JamReport(done_before=len(study.tasks()) - len(todo), todo=len(todo),
                         cost_s=cost)
    own = st._lock is None
    if own:
        st.open()
    try:
        st.write_study(study)
        done = st.done_ids()
        tasks = study.tasks()
        todo = [t for t in tasks if t[0] not in done]
        report = JamReport(done_before=len(tasks) - len(todo), todo=len(todo))
        if progress:
            progress(report.done_before, len(tasks))

        def finished(task: tuple[str, int, int], outcome: JammedPacking | BaseException) -> None:
            pid, n, seed = task
            if isinstance(outcome, BaseException):
                report.failed[pid] = f"N = {n}, seed {seed}: {type(outcome).__name__}: {outcome}"
            else:
                st.write_packing(pid, study.physics(n, seed), outcome)
                report.done_now += 1
            report.todo -= 1
            if progress:
                progress(report.done_before + report.done_now + len(report.failed), len(tasks))

        if scheduler is not None:
            _run_dask(scheduler, study, todo, finished)
        else:
            _run_local(workers, study, todo, finished)
        return report
    finally:
        with contextlib.suppress(StoreError, OSError):
            st.rebuild_tables()
        if own:
            st.close()


def _jam_task(args: tuple[dict[str, Any], tuple[str, int, int]]
              ) -> tuple[tuple[str, int, int], Any]:
    """``_jam_one`` for a pool: the task back with its packing or the exception it raised."""
    spec, task = args
    try:
        return task, _jam_one(spec, task[1], task[2])
    except Exception as exc:  # one packing's failure is reported, the others go on
        return task, exc


def _run_local(workers: int, study: JamStudy, todo: list[tuple[str, int, int]],
               finished: Callable[[tuple[str, int, int], Any], None]) -> None:
    context = worker_context()
    old = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = "1"  # inherited by the workers: one core each
    try:
        pool = context.Pool(workers)
        try:
            spec = study.to_dict()
            jobs = pool.imap_unordered(_jam_task, [(spec, task) for task in todo], chunksize=1)
            for task, outcome in jobs:
                finished(task, outcome)
            pool.close()
        except BaseException:
            pool.terminate()  # an interrupt: the running packings are lost, the stored kept
            raise
        finally:
            pool.join()
    finally:
        if old is None:
            os.environ.pop("NUMBA_NUM_THREADS", None)
        else:
            os.environ["NUMBA_NUM_THREADS"] = old


def _run_dask(scheduler: str, study: JamStudy, todo: list[tuple[str, int, int]],
              finished: Callable[[tuple[str, int, int], Any], None]) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError as exc:
        raise ConfigError(f"--scheduler needs dask distributed ({exc}): "
                          'pip install ".[cluster]"') from None
    try:
        client = Client(scheduler, timeout="30s")
    except OSError as exc:
        raise StoreError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
    try:
        spec = study.to_dict()
        futures = {client.submit(_jam_one, spec, n, seed, pure=False): (pid, n, seed)
                   for pid, n, seed in todo}
        for fut in as_completed(list(futures)):
            task = futures[fut]
            try:
                outcome: Any = fut.result()
            except Exception as exc:  # a failed packing, a lost worker
                outcome = exc
            finished(task, outcome)
    finally:
        client.close()


def wall_time_text(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"

