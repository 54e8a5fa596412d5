"""Run a campaign into a store: every unfinished point exactly once, the points that resume
from a checkpoint first (the nearest to done first), then the others longest first.

Locally the points run in a ``ProcessPoolExecutor`` (one single-threaded point per worker
process, all cores by default); with ``scheduler=`` they go to an existing Dask distributed
cluster. Workers only compute: each returns the files its result wrote and the parent stores
them atomically (``Store.write_point``) as they complete, so the store needs no shared
filesystem for results (checkpoints, ``STORE/checkpoints/<id>``, do: a worker that cannot
create that directory runs without checkpoints). Rerunning a sweep continues where it
stopped: finished points are skipped, failed and interrupted ones are run again.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import functools
import importlib.util
import math
import multiprocessing
import os
import signal
import socket
import sys
import tempfile
import threading
import time
import traceback as tb
import uuid
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shearjam import model
from shearjam._processes import worker_context
from shearjam.campaign.spec import Campaign, point_id, point_label
from shearjam.campaign.store import Store, _jsonable
from shearjam.campaign.tables import load_done_tables
from shearjam.config import EngineSettings, RunConfig
from shearjam.errors import ConfigError, Interrupted, ShearjamError, StoreError

#: Single-core speed used for cost estimates [ns per particle per time step], by dimension.
#: The engine on one core of the 2-core CI machine (benchmarks/bench_engine.py, N = 4000 near
#: phi_J, rate 1e-5); override by editing this dict,
#: or pass ``ns_per_particle_step=`` to ``run_campaign``/``plan_campaign``. A store with
#: finished points gives measured values (``measured_speed``), which a dry run prefers.
NS_PER_PARTICLE_STEP: dict[int, float] = {2: 15.0, 3: 27.0, 4: 46.0}
#: Frictional runs (``md.friction``) cost this many times a frictionless one, by dimension:
#: their force loop reads the whole Verlet list and carries the springs and rotations
#: (benchmarks/bench_engine.py --mu 1 against the frictionless run, N = 4000 near phi_J, the
#: same shared 2-core machine, best of the runs: 54 against 15 ns in 2D, 128 against 27 in
#: 3D).
FRICTION_COST_FACTOR: dict[int, float] = {2: 4.0, 3: 5.0}

#: Plan statuses of points that are not run: in the store, or in a done table
DONE_STATUSES = ("done", "table")

#: Seconds the workers get to write a checkpoint after an interrupt before they are killed.
INTERRUPT_GRACE_S = 30.0
#: Least seconds between two rebuilds of the summary table while a sweep runs.
SUMMARY_INTERVAL_S = 10.0

EngineFn = Callable[[RunConfig, "Path | None"], Any]


def run_point(config: RunConfig, checkpoint_dir: Path | None = None,
              settings: EngineSettings | None = None) -> Any:
    """Run one point with the real engine (the default engine hook); ``settings`` are the
    campaign's (default: one thread)."""
    from shearjam.errors import DamagedFileError
    from shearjam.md.engine import simulate

    try:
        return simulate(config, settings, progress=False, checkpoint_dir=checkpoint_dir)
    except DamagedFileError as exc:
        damaged = Path(exc.path) if exc.path else None
        if checkpoint_dir is None or damaged is None \
                or damaged.parent != Path(checkpoint_dir):
            raise
        set_aside_checkpoint(damaged, point_id(config))
    return simulate(config, settings, progress=False, checkpoint_dir=checkpoint_dir)


def set_aside_checkpoint(path: Path, pid: str) -> Path:
    """Move a damaged checkpoint of a store's point to ``STORE/failed/<id>.checkpoint.<time>.npz``
    (beside it where there is no such folder), so that the point starts again."""
    failed = path.parent.parent.parent / "failed"
    stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime())
    aside = failed / f"{pid}.checkpoint.{stamp}.npz" if failed.is_dir() else \
        path.with_name(f"{path.name}.damaged.{stamp}")
    os.replace(path, aside)
    print(f"shearjam: damaged checkpoint {path} moved to {aside}; point {pid} starts again",
          file=sys.stderr)
    return aside


_DEFAULT_RUN_POINT = run_point


# -- cost -----------------------------------------------------------------------------------
def ns_per_particle_step(dim: int, table: Mapping[int, float] | None = None) -> float:
    """Speed for dimension ``dim`` [ns / (particle step)] from ``table`` or the defaults."""
    for source in (table or {}, NS_PER_PARTICLE_STEP):
        if dim in source:
            return float(source[dim])
    return max(NS_PER_PARTICLE_STEP.values()) * 2.0 ** (dim - max(NS_PER_PARTICLE_STEP))


def point_cost_s(config: RunConfig, table: Mapping[int, float] | None = None) -> float:
    """Estimated single-core seconds: n * total_steps * ns_per_particle_step(dim), times
    ``FRICTION_COST_FACTOR[dim]`` for frictional contacts."""
    factor = FRICTION_COST_FACTOR[config.dim] if model.has_rotations(config.contact_law) else 1.0
    return config.n * config.total_steps * ns_per_particle_step(config.dim, table) * 1e-9 * factor


def measured_speed(store: Store) -> dict[int, float]:
    """Median ``ns_per_particle_step`` per dimension of the finished frictionless points of a
    store (frictional ones are costed from it with ``FRICTION_COST_FACTOR``)."""
    try:
        df = store.table()
    except (StoreError, OSError):
        return {}
    if df.empty or "ns_per_particle_step" not in df.columns or "dim" not in df.columns:
        return {}
    if "contact_law" in df.columns:
        df = df[~df["contact_law"].fillna(model.DEFAULT_LAW).map(model.has_rotations)]
    out = {}
    for dim, group in df.groupby("dim"):
        values = [float(v) for v in group["ns_per_particle_step"]
                  if isinstance(v, int | float) and math.isfinite(v) and v > 0]
        if values:
            values.sort()
            out[int(dim)] = values[len(values) // 2]
    return out


# -- plan and report -----------------------------------------------------------------------
@dataclass(frozen=True)
class PlanRow:
    """One run of a campaign as a dry run lists it."""

    point_id: str
    label: str
    dim: int
    phi: float
    rate: float
    n: int
    seed: int
    steps: int
    core_hours: float  # what is left of the run: less its checkpoint's share
    status: str  # "todo", "resume" (from a checkpoint), "failed" (to be retried), "done"
    #              (in the store) or "table" (in a done table: not run)
    progress: float = 0.0  # share of the run's steps a checkpoint holds


@dataclass
class SweepReport:
    """What ``run_campaign`` did (or, for a dry run, would do)."""

    campaign: str
    store: Path
    total: int
    already_done: int = 0  # in the store or in a done table
    in_tables: int = 0  # of already_done: held by a done table, not by the store
    completed: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    interrupted: list[str] = field(default_factory=list)
    damaged: dict[str, str] = field(default_factory=dict)  # set aside, to be run again
    dry_run: bool = False
    plan: list[PlanRow] = field(default_factory=list)
    estimated_core_hours: float = 0.0
    speeds: dict[int, float] = field(default_factory=dict)
    workers: int = 0
    wall_s: float = 0.0

    @property
    def remaining(self) -> int:
        return self.total - self.already_done - len(self.completed)

    @property
    def ok(self) -> bool:
        return not self.failed and not self.interrupted and self.remaining == 0

    def format(self) -> str:
        """Human summary of a finished (or interrupted) sweep."""
        if self.dry_run:
            return self.format_plan()
        lines = [
            f"campaign {self.campaign}: {self.total} points; {self.already_done} were already "
            f"done{self._in_tables()}, {len(self.completed)} finished now, "
            f"{len(self.failed)} failed, "
            f"{self.remaining} not done ({_duration(self.wall_s)} wall)"
        ]
        for pid, why in self.damaged.items():
            lines.append(f"  damaged {pid} set aside into {self.store / 'failed'} and run "
                         f"again: {why}")
        for pid, err in self.failed.items():
            first = err.strip().splitlines()[-1] if err.strip() else "?"
            lines.append(f"  failed {pid}: {first}  (see {self.store / 'failed' / pid}.json)")
        if self.interrupted:
            lines.append(f"  interrupted (checkpointed where possible): {len(self.interrupted)}")
        lines.append(f"store: {self.store}  (summary.parquet, summary.csv)")
        if self.remaining:
            lines.append("rerun the same command to run the points not done")
        return "\n".join(lines)

    def _in_tables(self) -> str:
        return f" ({self.in_tables} of them in the done tables)" if self.in_tables else ""

    def format_plan(self, limit: int | None = None) -> str:
        """The dry-run table: every run with its estimated cost."""
        todo = [r for r in self.plan if r.status not in DONE_STATUSES]
        longest = max((r.core_hours for r in todo), default=0.0)
        speeds = ", ".join(f"D={d}: {v:.3g}" for d, v in sorted(self.speeds.items()))
        resuming = [r for r in todo if r.progress > 0.0]
        lines = [
            f"campaign {self.campaign}: {self.total} runs, {len(todo)} to run"
            + (f" ({len(resuming)} from a checkpoint: "
               + ", ".join(f"{r.progress:.0%}" for r in resuming) + " done)" if resuming
               else "")
            + f", {self.already_done} already done{self._in_tables()} (store {self.store})",
            f"estimated cost: {self.estimated_core_hours:.3g} core-hours "
            f"(speeds in ns/particle-step: {speeds}); longest run {longest:.3g} h",
        ]
        if self.workers and todo:
            wall = max(self.estimated_core_hours / self.workers, longest)
            lines.append(f"with {self.workers} workers: at least {wall:.3g} h wall")
        lines.append("")
        lines.append(f"{'id':<12}  {'status':<6}  {'D':>1}  {'phi':>8}  {'rate':>8}  "
                     f"{'N':>6}  {'steps':>12}  {'core-h':>8}  label")
        rows = self.plan if limit is None else self.plan[:limit]
        for r in rows:
            lines.append(f"{r.point_id:<12}  {r.status:<6}  {r.dim:>1}  {r.phi:>8.5g}  "
                         f"{r.rate:>8.3g}  {r.n:>6}  {r.steps:>12}  {r.core_hours:>8.3g}  "
                         f"{r.label}")
        if limit is not None and len(self.plan) > limit:
            lines.append(f"... and {len(self.plan) - limit} more")
        return "\n".join(lines)


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds) or seconds < 0:
        return "?"
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


@dataclass(frozen=True)
class _Task:
    pid: str
    config: RunConfig
    cost_s: float
    resumes: bool = False


def _run_order(resumes: bool, cost: float, index: int) -> tuple[bool, float, int]:
    """Sort key of a point still to run, ``cost`` being what is left of it: points with a
    checkpoint first, the nearest to done first (their progress lives only in that
    checkpoint, which a lost machine or store takes with it; finished, it is a result), then
    the others longest first (so that no long point starts last), then campaign order."""
    return (not resumes, cost if resumes else -cost, index)


def _checkpoint_share(store: Store, pid: str) -> float:
    """The share of a point's run that its checkpoint in ``store`` holds (0 without one)."""
    if not store.checkpoint_dir(pid).is_dir():
        return 0.0
    from shearjam.md import checkpoint  # the engine's modules only where a run has started

    return checkpoint.progress(store.checkpoint_dir(pid)) or 0.0


def plan_campaign(campaign: Campaign, store: Store | None = None,
                  ns_table: Mapping[int, float] | None = None,
                  in_tables: set[str] | frozenset[str] = frozenset(),
                  ) -> tuple[list[PlanRow], dict[int, float]]:
    """Rows of every run (in the order they run, ``_run_order``; then the done ones) and the
    speeds.
    ``in_tables``: ids of points a done table holds (status "table" unless in the store)."""
    done = store.done_ids() if store is not None else set()
    failed = set(store.failed()) if store is not None else set()
    speeds = dict(NS_PER_PARTICLE_STEP)
    if store is not None:
        speeds.update(measured_speed(store))
    if ns_table:
        speeds.update(ns_table)
    rows = []
    for cfg in campaign.points():
        pid = point_id(cfg)
        status = ("done" if pid in done else "table" if pid in in_tables
                  else "failed" if pid in failed else "todo")
        share = (_checkpoint_share(store, pid)
                 if store is not None and status not in DONE_STATUSES else 0.0)
        if share > 0.0 and status == "todo":
            status = "resume"
        rows.append(PlanRow(pid, point_label(cfg), cfg.dim, cfg.phi, cfg.rate, cfg.n, cfg.seed,
                            cfg.total_steps, (1.0 - share) * point_cost_s(cfg, speeds) / 3600.0,
                            status, share))
    order = {r.point_id: i for i, r in enumerate(rows)}
    rows.sort(key=lambda r: (r.status in DONE_STATUSES,
                             *_run_order(r.progress > 0.0, r.core_hours, order[r.point_id])))
    dims = sorted({c.dim for c in campaign.points()})
    return rows, {d: ns_per_particle_step(d, speeds) for d in dims}


# -- what runs in a worker -----------------------------------------------------------------
@dataclass
class PointOutput:
    """A finished point as a worker returns it: the files its result wrote, as bytes."""

    point_id: str
    summary: dict[str, Any]
    files: dict[str, bytes]
    info: dict[str, Any]

    def save(self, directory: Path) -> list[Path]:
        out = []
        for rel, data in self.files.items():
            path = Path(directory) / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
            out.append(path)
        return out


@dataclass
class PointFailure:
    """A point that raised (``interrupted``: stopped by a signal, to be run again)."""

    point_id: str
    error: str
    traceback: str = ""
    interrupted: bool = False
    info: dict[str, Any] = field(default_factory=dict)


_START_QUEUE: Any = None
_STOP_EVENT: Any = None


def _init_worker(queue: Any, stop: Any, grace_s: float = INTERRUPT_GRACE_S) -> None:
    """Pool-worker set-up: start notices, a stop flag, one thread, ignore Ctrl-C while idle
    (the parent decides), and stop when the parent dies: SIGTERM to itself, so that the
    engine writes a checkpoint, then exit after ``grace_s``. (A forkserver/spawn worker would
    otherwise outlive a SIGKILLed parent, its pipes being held open by the other workers.)"""
    global _START_QUEUE, _STOP_EVENT
    _START_QUEUE = queue
    _STOP_EVENT = stop
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        from multiprocessing.connection import wait

        wait([parent.sentinel])
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(grace_s)
        os._exit(1)

    threading.Thread(target=watch, name="shearjam-parent-watch", daemon=True).start()


def execute_point(config: RunConfig, checkpoint_dir: str | None = None,
                  engine: EngineFn | None = None) -> PointOutput | PointFailure:
    """Run one point (in a worker) and return its files, or the error; never raises."""
    engine = engine or run_point
    pid = point_id(config)
    info: dict[str, Any] = {"host": socket.gethostname(), "worker_pid": os.getpid(),
                            "started_at": time.time()}
    if _STOP_EVENT is not None and _STOP_EVENT.is_set():
        return PointFailure(pid, "Interrupted: the sweep is stopping", interrupted=True)
    if _START_QUEUE is not None:
        with contextlib.suppress(Exception):
            _START_QUEUE.put((pid, os.getpid()))
    ckpt: Path | None = None
    if checkpoint_dir is not None:
        try:
            Path(checkpoint_dir).mkdir(parents=True, exist_ok=True)
            ckpt = Path(checkpoint_dir)
        except OSError:
            ckpt = None
    t0 = time.perf_counter()
    try:
        result = engine(config, ckpt)
        files: dict[str, bytes] = {}
        with tempfile.TemporaryDirectory(prefix=f"shearjam-{pid}-") as tmp:
            result.save(Path(tmp))
            for path in sorted(Path(tmp).rglob("*")):
                if path.is_file():
                    files[path.relative_to(tmp).as_posix()] = path.read_bytes()
        summary = _jsonable(dict(result.summary))
    except (Interrupted, KeyboardInterrupt) as exc:
        info["wall_s"] = time.perf_counter() - t0
        return PointFailure(pid, f"{type(exc).__name__}: {exc}", tb.format_exc(),
                            interrupted=True, info=info)
    except Exception as exc:
        info["wall_s"] = time.perf_counter() - t0
        return PointFailure(pid, f"{type(exc).__name__}: {exc}", tb.format_exc(), info=info)
    info["wall_s"] = time.perf_counter() - t0
    info["checkpointed"] = ckpt is not None
    return PointOutput(pid, summary, files, info)


# -- progress --------------------------------------------------------------------------------
class _Display:
    """One progress display for the campaign: rich on a terminal, plain lines for "log",
    nothing otherwise."""

    def __init__(self, mode: bool | str, name: str, tasks: list[_Task], done_before: int,
                 total: int, workers: int):
        self.name = name
        self.total_cost = sum(t.cost_s for t in tasks) or 1.0
        self.done_cost = 0.0
        self.total = total
        self.done = done_before
        self.failed = 0
        self.workers = max(1, workers)
        self.pending_costs = sorted((t.cost_s for t in tasks), reverse=True)
        self.t0 = time.monotonic()
        self.running = 0
        self._progress = None
        self._task = None
        self.log = mode == "log"
        if mode and not self.log:
            from rich.console import Console

            console = Console(stderr=True)
            if console.is_terminal:
                from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

                self._progress = Progress(
                    TextColumn("[bold]{task.description}"), BarColumn(),
                    TextColumn("{task.fields[done]}/{task.fields[npoints]} points"),
                    TextColumn("{task.fields[running]} running"),
                    TextColumn("{task.fields[failed]} failed"),
                    TimeElapsedColumn(), TextColumn("ETA {task.fields[eta]}"),
                    console=console, refresh_per_second=2, transient=False,
                )

    def __enter__(self) -> _Display:
        if self._progress is not None:
            self._progress.start()
            self._task = self._progress.add_task(
                f"sweep {self.name}", total=self.total_cost, done=self.done, npoints=self.total,
                running=0, failed=0, eta="?")
        return self

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._refresh()
            self._progress.stop()

    def eta(self) -> str:
        elapsed = time.monotonic() - self.t0
        remaining = self.total_cost - self.done_cost
        if remaining <= 0:
            return "0s"
        if self.done_cost > 0 and elapsed > 0:
            return "~" + _duration(remaining * elapsed / self.done_cost)
        longest = self.pending_costs[0] if self.pending_costs else 0.0
        return "~" + _duration(max(remaining / self.workers, longest) - elapsed)

    def _refresh(self) -> None:
        if self._progress is not None and self._task is not None:
            self._progress.update(self._task, completed=self.done_cost, done=self.done,
                                  running=self.running, failed=self.failed, eta=self.eta())

    def set_running(self, running: int) -> None:
        if running != self.running:
            self.running = running
        self._refresh()

    def finished(self, task: _Task, status: str, detail: str = "") -> None:
        self.done_cost += task.cost_s
        with contextlib.suppress(ValueError):
            self.pending_costs.remove(task.cost_s)
        if status == "done":
            self.done += 1
        elif status == "failed":
            self.failed += 1
        self._refresh()
        if self.log:
            print(f"[{self.done}/{self.total}] {status} {task.pid} {point_label(task.config)}"
                  f"{': ' + detail if detail else ''} (ETA {self.eta()})",
                  file=sys.stderr, flush=True)


# -- the sweep -------------------------------------------------------------------------------
class _Collector:
    """Parent side: stores each outcome as it arrives."""

    def __init__(self, store: Store, report: SweepReport, display: _Display):
        self.store = store
        self.report = report
        self.display = display
        self._last_summary = time.monotonic()

    def handle(self, task: _Task, out: PointOutput | PointFailure) -> None:
        if isinstance(out, PointOutput):
            try:
                self.store.write_point(task.pid, out, task.config, extra=out.info)
            except StoreError as exc:
                out = PointFailure(task.pid, f"storing the result failed: {exc}",
                                   tb.format_exc(), info=out.info)
            else:
                self.report.completed.append(task.pid)
                self.display.finished(task, "done")
                now = time.monotonic()
                if now - self._last_summary >= SUMMARY_INTERVAL_S:
                    self.store.rebuild_summary()
                    self._last_summary = now
                return
        if out.interrupted:
            self.report.interrupted.append(task.pid)
            self.display.finished(task, "interrupted")
            return
        self.store.record_failure(task.pid, task.config, out.error, out.traceback,
                                  extra={"run_info": out.info})
        self.report.failed[task.pid] = out.error
        self.display.finished(task, "failed", out.error.splitlines()[0] if out.error else "")


def default_workers() -> int:
    """Cores this process may use (its CPU affinity where known, else os.cpu_count())."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Any:
    """Turn SIGTERM into KeyboardInterrupt in the main thread for the sweep's duration."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt(f"signal {signum}")

    old = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def run_campaign(campaign: Campaign, store: Store | str | Path, workers: int | None = None,
                 scheduler: Any = None, dry_run: bool = False, progress: bool | str = True,
                 *, engine: EngineFn | None = None,
                 ns_per_particle_step: Mapping[int, float] | None = None,
                 backend: str | None = None,
                 done_tables: Sequence[str | Path] = ()) -> SweepReport:
    """Run every point of ``campaign`` not yet in ``store``; return a SweepReport.

    workers: local worker processes (default: all cores); ignored with ``scheduler``.
    scheduler: a Dask scheduler address ("tcp://host:8786") or a ``distributed.Client``.
    dry_run: only plan (``report.plan``, ``report.estimated_core_hours``); writes nothing.
    progress: True for a rich display when stderr is a terminal, "log" for a line per
        point on stderr, False for none.
    engine: ``engine(config, checkpoint_dir) -> result`` with ``.summary`` and
        ``.save(dir)``; default ``run_point`` (the real engine, single-threaded). It must be
        picklable (a module-level function) as it is sent to the workers.
    backend: replaces the campaign's engine setting ``backend``; "cuda" runs the points in
        batches on this machine's GPU instead of worker processes (``campaign.gpu_sweep``), one
        dimension per batch, and refuses a campaign with a point it cannot run before any
        work; "auto" chooses per point (``md.backend.choose_backend``): the points the cuda
        backend supports go to the GPU where one is present (and no scheduler or engine
        hook is given), the others to the CPU workers.
    done_tables: results tables (CSV or Parquet, exported from a store of this or any
        earlier version): the campaign's points with a row there count as done and are not
        run (``campaign.tables``), so a campaign goes on from its committed tables on a
        machine without its store. ``tables.merged_table`` joins their rows to the store's.
    Raises Interrupted after Ctrl-C/SIGTERM (finished points are kept; rerun to go on) and
    StoreError if another sweep holds the store.
    """
    t_start = time.monotonic()
    if not isinstance(campaign, Campaign):
        raise ConfigError(f"campaign must be a Campaign, got {type(campaign).__name__}")
    st = store if isinstance(store, Store) else Store(store)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ConfigError(f"workers must be an integer >= 1, got {workers!r}")
    n_workers = workers or default_workers()
    settings = campaign.settings if backend is None else campaign.settings.replace(
        backend=backend)
    configs = campaign.points()
    on_gpu: set[str] = set()  # the ids of the points that run in the GPU batches
    if not dry_run:
        on_gpu = _gpu_points(configs, settings, scheduler is not None or engine is not None)
        if settings.backend != "cpu":  # chosen per point: the rest runs on the CPU
            settings = settings.replace(backend="cpu")
    in_tables = load_done_tables(campaign, done_tables).ids  # read before any work
    report = SweepReport(campaign=campaign.name, store=st.path, total=len(configs),
                         workers=0 if scheduler is not None else n_workers)

    if dry_run:
        st.check_openable()  # what the sweep would refuse, the plan refuses too
        plan, speeds = plan_campaign(campaign, st if st.exists() else None,
                                     ns_per_particle_step, in_tables)
        report.dry_run = True
        report.plan = plan
        report.speeds = speeds
        report.already_done = sum(r.status in DONE_STATUSES for r in plan)
        report.in_tables = sum(r.status == "table" for r in plan)
        report.estimated_core_hours = sum(r.core_hours for r in plan
                                          if r.status not in DONE_STATUSES)
        return report

    engine_fn = engine if engine is not None else run_point
    if engine_fn is _DEFAULT_RUN_POINT:
        if importlib.util.find_spec("shearjam.md.engine") is None:
            raise ShearjamError("the MD engine (shearjam.md.engine) is not available")
        engine_fn = functools.partial(run_point, settings=settings)

    opened_here = not st.locked
    if opened_here:
        st.open()
    try:
        st.write_campaign(campaign)
        report.damaged = st.repair()
        for pid, why in report.damaged.items():
            print(f"shearjam sweep: point {pid} is damaged ({why}); set aside into "
                  f"{st.failed_dir}, it runs again", file=sys.stderr)
        done = st.done_ids()
        speeds = dict(ns_per_particle_step or {})
        # what is left of each run: the order (_run_order) and the display's ETA
        tasks = []
        for c in configs:
            pid = point_id(c)
            share = 0.0 if pid in done or pid in in_tables else _checkpoint_share(st, pid)
            tasks.append(_Task(pid, c, (1.0 - share) * point_cost_s(c, speeds), share > 0.0))
        report.in_tables = sum(t.pid in in_tables and t.pid not in done for t in tasks)
        done = done | in_tables
        report.already_done = sum(t.pid in done for t in tasks)
        order = {t.pid: i for i, t in enumerate(tasks)}
        todo = sorted((t for t in tasks if t.pid not in done),
                      key=lambda t: _run_order(t.resumes, t.cost_s, order[t.pid]))
        report.estimated_core_hours = sum(t.cost_s for t in todo) / 3600.0
        if todo:
            client, own_client = _client(scheduler)
            try:
                if client is not None:
                    n_workers = max(1, sum(client.nthreads().values()))
                with _Display(progress, campaign.name, todo, report.already_done,
                              report.total, n_workers if client is not None
                              else min(n_workers, len(todo))) as display:
                    collector = _Collector(st, report, display)
                    try:
                        with _sigterm_as_interrupt():
                            gpu = [t for t in todo if t.pid in on_gpu]
                            cpu = [t for t in todo if t.pid not in on_gpu]
                            if gpu:
                                _run_gpu(gpu, st, settings.replace(backend="cuda"),
                                         collector)
                            if cpu and client is not None:
                                _run_dask(client, cpu, st, engine_fn, collector)
                            elif cpu:
                                _run_local(cpu, st, engine_fn, collector,
                                           min(n_workers, len(cpu)))
                    except KeyboardInterrupt:
                        report.wall_s = time.monotonic() - t_start
                        st.rebuild_summary()
                        raise Interrupted(
                            f"sweep of {campaign.name} interrupted: "
                            f"{report.already_done + len(report.completed)} of {report.total} "
                            f"points done; rerun to continue"
                        ) from None
            finally:
                if own_client and client is not None:
                    with contextlib.suppress(Exception):
                        client.close()
        st.rebuild_summary()
    finally:
        if opened_here:
            st.close()
    report.wall_s = time.monotonic() - t_start
    return report


def _gpu_points(configs: Sequence[RunConfig], settings: EngineSettings, hooked: bool
                ) -> set[str]:
    """The ids of the points that run in GPU batches, the backend chosen per point
    (``md.backend.choose_backend``). An explicit "cuda" must run every point, here and
    without a scheduler or engine hook (``hooked``): else ConfigError before any work,
    naming the point and the parameter. With "auto" a hook sends every point to the CPU."""
    from shearjam.md.backend import choose_backend

    name = settings.backend
    if name == "cpu" or (name == "auto" and hooked):
        return set()
    if name == "cuda" and hooked:
        raise ConfigError("the cuda backend runs the points on this machine's GPU; it "
                          "takes neither a scheduler nor an engine hook")
    chosen = set()
    for config in configs:
        try:
            if choose_backend(name, config) == "cuda":
                chosen.add(point_id(config))
        except ConfigError as exc:
            raise ConfigError(f"point {point_label(config)}: {exc}") from None
    return chosen


def _run_gpu(todo: list[_Task], store: Store, settings: EngineSettings,
             collector: _Collector) -> None:
    """The points in batches on the GPU (``campaign.gpu_sweep``); each finished one is stored as
    it completes, as a worker's result would be."""
    from shearjam.campaign.gpu_sweep import run_batches

    def stored(k: int, outcome: Any, wall_s: float) -> None:
        task = todo[k]
        info = {"host": socket.gethostname(), "worker_pid": os.getpid(), "wall_s": wall_s,
                "checkpointed": True, "backend": "cuda"}
        if isinstance(outcome, Exception):
            collector.handle(task, PointFailure(task.pid, f"{type(outcome).__name__}: "
                                                f"{outcome}", info=info))
            return
        with tempfile.TemporaryDirectory(prefix=f"shearjam-{task.pid}-") as tmp:
            outcome.save(Path(tmp))
            files = {path.relative_to(tmp).as_posix(): path.read_bytes()
                     for path in sorted(Path(tmp).rglob("*")) if path.is_file()}
        collector.handle(task, PointOutput(task.pid, _jsonable(dict(outcome.summary)), files,
                                           info))

    dirs = []
    for task in todo:
        path = store.checkpoint_dir(task.pid)
        path.mkdir(parents=True, exist_ok=True)
        dirs.append(path)
    run_batches([t.config for t in todo], settings, dirs, stored)


def _client(scheduler: Any) -> tuple[Any, bool]:
    if scheduler is None:
        return None, False
    if isinstance(scheduler, str):
        try:
            from distributed import Client
        except ImportError:
            raise ShearjamError(f"a Dask scheduler ({scheduler}) needs dask's distributed, "
                                "which local sweeps do without: install the cluster extra, "
                                'pip install ".[cluster]" from a checkout of shearjam') from None
        try:
            return Client(scheduler, timeout="30s"), True
        except (OSError, TimeoutError) as exc:
            raise ShearjamError(f"cannot reach the Dask scheduler {scheduler}: {exc}") from None
    if hasattr(scheduler, "submit") and hasattr(scheduler, "nthreads"):
        return scheduler, False
    raise ConfigError(f"scheduler must be an address or a distributed.Client, "
                      f"got {type(scheduler).__name__}")


def _checkpoint_arg(store: Store, pid: str) -> str:
    return str(store.checkpoint_dir(pid))


_DIED = ("the worker process died abruptly while this point ran {how} (killed by a signal, "
         "out of memory, or a crash); rerun to retry")


@dataclass
class _Local:
    """What the local pools share: start method, start notices, stop flag, size."""

    ctx: Any
    queue: Any
    stop: Any
    workers: int

    def new_pool(self, workers: int) -> cf.ProcessPoolExecutor:
        return cf.ProcessPoolExecutor(max_workers=workers, mp_context=self.ctx,
                                      initializer=_init_worker,
                                      initargs=(self.queue, self.stop, INTERRUPT_GRACE_S))

    def drain(self, started: dict[str, int]) -> None:
        while not self.queue.empty():
            pid, wpid = self.queue.get()
            started[pid] = wpid


def _run_local(todo: list[_Task], store: Store, engine: EngineFn, collector: _Collector,
               workers: int) -> None:
    """One shared pool; if a worker dies, the points that were running are rerun each in a
    pool of its own (a dying worker breaks its whole pool), so only the culprit fails."""
    ctx = worker_context()
    # SimpleQueue: a synchronous put, so a worker that crashes cannot lose its start notice
    local = _Local(ctx, ctx.SimpleQueue(), ctx.Event(), workers)
    pending = list(todo)
    suspects: list[_Task] = []
    try:
        while pending:
            pending, running = _run_pool(local, pending, store, engine, collector)
            suspects.extend(running)
        _run_isolated(local, suspects, store, engine, collector)
    finally:
        with contextlib.suppress(Exception):
            local.queue.close()


def _outcome(fut: cf.Future, task: _Task) -> PointOutput | PointFailure | None:
    """The worker's answer; None when the pool broke under it."""
    try:
        return fut.result()
    except cf.process.BrokenProcessPool:
        return None
    except Exception as exc:  # e.g. a result that cannot be pickled
        return PointFailure(task.pid, f"{type(exc).__name__}: {exc}", tb.format_exc())


def _run_pool(local: _Local, tasks: list[_Task], store: Store, engine: EngineFn,
              collector: _Collector) -> tuple[list[_Task], list[_Task]]:
    """Run tasks in one pool, in order; return (not started, running when the pool broke)."""
    started: dict[str, int] = {}
    handled: set[str] = set()
    broken: list[_Task] = []
    ex = local.new_pool(min(local.workers, len(tasks)))
    futures: dict[cf.Future, _Task] = {}
    try:
        for task in tasks:
            futures[ex.submit(execute_point, task.config, _checkpoint_arg(store, task.pid),
                              engine)] = task
        index = {fut: i for i, fut in enumerate(futures)}
        not_done = set(futures)
        while not_done:
            done, not_done = cf.wait(not_done, timeout=0.5, return_when=cf.FIRST_COMPLETED)
            local.drain(started)
            for fut in sorted(done, key=index.__getitem__):
                task = futures[fut]
                out = _outcome(fut, task)
                if out is None:
                    broken.append(task)
                    continue
                handled.add(task.pid)
                collector.handle(task, out)
            collector.display.set_running(len(set(started) - handled))
        ex.shutdown(wait=True)
    except BaseException:
        local.drain(started)
        running = {wpid for pid, wpid in started.items() if pid not in handled}
        _stop_pools(local, [(ex, list(futures))], running)
        raise
    local.drain(started)
    return ([t for t in broken if t.pid not in started],
            [t for t in broken if t.pid in started])


def _run_isolated(local: _Local, tasks: list[_Task], store: Store, engine: EngineFn,
                  collector: _Collector) -> None:
    """Run each task in a one-worker pool of its own, up to ``workers`` at a time."""
    waiting = list(tasks)
    active: dict[cf.Future, tuple[_Task, cf.ProcessPoolExecutor]] = {}
    try:
        while waiting or active:
            while waiting and len(active) < local.workers:
                task = waiting.pop(0)
                ex = local.new_pool(1)
                fut = ex.submit(execute_point, task.config, _checkpoint_arg(store, task.pid),
                                engine)
                active[fut] = (task, ex)
            done, _ = cf.wait(set(active), timeout=0.5, return_when=cf.FIRST_COMPLETED)
            local.drain({})
            for fut in done:
                task, ex = active.pop(fut)
                out = _outcome(fut, task)
                ex.shutdown(wait=True)
                if out is None:
                    out = PointFailure(task.pid, _DIED.format(how="alone in its own process"))
                collector.handle(task, out)
            collector.display.set_running(len(active))
    except BaseException:
        _stop_pools(local, [(ex, [fut]) for fut, (_t, ex) in active.items()])
        raise


def _stop_pools(local: _Local, pools: list[tuple[cf.ProcessPoolExecutor, list[cf.Future]]],
                running: set[int] | None = None) -> None:
    """Stop the workers: no new point starts, the ones running a point (``running`` pids;
    None: all) get SIGTERM so that the engine writes a checkpoint and returns, idle ones get
    the executor's exit sentinel, and whatever is alive after the grace time is killed."""
    local.stop.set()
    procs = []
    for ex, futures in pools:
        for fut in futures:
            fut.cancel()
        procs.extend((getattr(ex, "_processes", None) or {}).values())
        with contextlib.suppress(Exception):
            ex.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        with contextlib.suppress(Exception):
            if p.is_alive() and (running is None or p.pid in running):
                p.terminate()
    deadline = time.monotonic() + INTERRUPT_GRACE_S
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(timeout=max(0.0, deadline - time.monotonic()))
    for p in procs:
        with contextlib.suppress(Exception):
            if p.is_alive():
                p.kill()
                p.join(timeout=5)
    for ex, _futures in pools:
        with contextlib.suppress(Exception):
            ex.shutdown(wait=True)


def _run_dask(client: Any, todo: list[_Task], store: Store, engine: EngineFn,
              collector: _Collector) -> None:
    from distributed import as_completed

    futures: dict[Any, _Task] = {}
    try:
        for rank, task in enumerate(todo):
            fut = client.submit(execute_point, task.config, _checkpoint_arg(store, task.pid),
                                engine, pure=False, priority=len(todo) - rank,
                                key=f"shearjam-{task.pid}-{uuid.uuid4().hex[:8]}")
            futures[fut] = task
        threads = max(1, sum(client.nthreads().values()))
        remaining = len(futures)
        collector.display.set_running(min(threads, remaining))
        for fut in as_completed(list(futures)):
            task = futures[fut]
            try:
                out = fut.result()
            except Exception as exc:  # KilledWorker, cancelled, lost connection ...
                out = PointFailure(task.pid, f"{type(exc).__name__}: {exc}", tb.format_exc())
            collector.handle(task, out)
            remaining -= 1
            collector.display.set_running(min(threads, remaining))
    except BaseException:
        with contextlib.suppress(Exception):
            client.cancel(list(futures))
        raise
