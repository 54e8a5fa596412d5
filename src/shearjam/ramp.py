"""Rate ramps: a flow curve at fixed phi in which every stage starts from the last one's state.

A ``Ramp`` is a sequence of shear rates at one state point (``base``: everything but the
rate). Stage 0 starts from a fresh packing, or from the end state of another run
(``Ramp.origin``, e.g. one stage of another ramp held longer or sent elsewhere); stage k > 0
continues the final state of stage k - 1 at its own rate (``engine.continue_state``:
positions, peculiar velocities, spins, contact springs and the Lees-Edwards offset carried
over). Down and back up again, the two branches of the flow curve S(gammadot) coincide
within errors for a continuous rheology, and part for a discontinuous one (hysteresis):
this is what the frictional runs of Otsuki & Hayakawa, PRE 83, 051301 (2011), ask for, and
what independent state points (a sweep) cannot show.

Layout of the directory ``DIR`` of a ramp::

    DIR/ramp.json       the protocol: base configuration, rates, engine settings, version
    DIR/lock            fcntl.flock'ed by the process that runs the ramp
    DIR/stage-KK/       checkpoint.npz: the stage's state (mid-stage, then its end state,
                        which stage KK + 1 starts from); timeseries.h5, final_state.npz,
                        final_state.gsd and, last, summary.json once the stage is finished
    DIR/flowcurve.csv   one row per finished stage (``flow_table``), rewritten from the
                        stages after each one and whenever ``run_ramp`` returns
    DIR/straintrace.csv block means along the accumulated strain (``strain_trace``), written
                        with the figures by ``shearjam ramp``

A stage is finished exactly when its summary.json exists. Running the same ramp again
skips the finished stages and resumes the one in progress from its checkpoint, so a kill
loses at most the work since that stage's last checkpoint.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from shearjam import _locks, _signals
from shearjam._files import atomic_write, storage_error
from shearjam._version import __version__
from shearjam.config import EngineSettings, RunConfig, check_memory
from shearjam.errors import ConfigError, DamagedFileError, Interrupted, RunDirError
from shearjam.rundir import is_tmp, probe_writable, write_json_atomic

MARKER = "ramp.json"
TABLE = "flowcurve.csv"
TRACE = "straintrace.csv"
#: the block-averaged records of ``strain_trace``
TRACE_QUANTITIES = ("S", "T", "P", "Z")
FORMAT = 1
#: the columns of ``flow_table`` after stage, branch and rate
QUANTITIES = ("T", "S", "P", "Z", "omega")


@dataclass(frozen=True)
class Ramp:
    """A rate ramp at one state point: ``base`` fixes everything but the rate (its own rate
    is ignored), ``rates`` [1/time] are the stages in order. The strains of each stage are
    those of ``base`` (None: RunConfig's defaults at the stage's rate)."""

    base: RunConfig
    rates: tuple[float, ...]
    #: a directory holding the end state (checkpoint.npz) of a finished run, such as a
    #: ramp's stage-KK/, that stage 0 continues in place of a fresh packing (absolute path);
    #: ``base`` may then differ from its configuration only in ``engine.CONTINUABLE_FIELDS``
    origin: str | Path | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.base, RunConfig):
            raise TypeError(f"base must be a RunConfig, got {type(self.base).__name__}")
        if self.origin is not None:
            if not isinstance(self.origin, str | Path):
                raise ConfigError(f"origin must be a directory path, got {self.origin!r}")
            object.__setattr__(self, "origin", str(Path(self.origin).resolve()))
        rates = tuple(self.rates)
        if not rates:
            raise ConfigError("rates must hold at least one shear rate")
        for k, rate in enumerate(rates):
            if isinstance(rate, bool) or not isinstance(rate, int | float):
                raise ConfigError(f"rates[{k}] must be a number, got {rate!r}")
        object.__setattr__(self, "rates", tuple(float(r) for r in rates))
        for k in range(len(rates)):
            try:
                self.stage_config(k).require_shear()
            except ConfigError as exc:
                raise ConfigError(f"rates[{k}] = {rates[k]!r}: {exc}") from None
        # the base is the first stage, so that equal ramps compare equal whatever rate it had
        object.__setattr__(self, "base", self.stage_config(0))

    @classmethod
    def there_and_back(cls, base: RunConfig, rates: Sequence[float],
                       origin: str | Path | None = None) -> Ramp:
        """``rates`` in the order given, then back through them to the first one."""
        rates = tuple(rates)
        return cls(base, rates + rates[-2::-1], origin)

    @classmethod
    def from_origin(cls, origin: str | Path, rates: Sequence[float], and_back: bool = False,
                    **changes: Any) -> Ramp:
        """A ramp that continues the end state saved in ``origin`` (``origin_state``), with
        its configuration; ``changes`` may set the other ``engine.CONTINUABLE_FIELDS``
        (equil_strain, strain, sample_every) for the stages."""
        from shearjam.md import checkpoint as ckpt

        base = ckpt.load_config(origin).replace(**changes)
        make = cls.there_and_back if and_back else cls
        return make(base, tuple(rates), origin)

    def stage_config(self, k: int) -> RunConfig:
        return self.base.replace(rate=self.rates[k])

    def branch(self, k: int) -> str:
        """'start' for stage 0, then 'down' or 'up' by the rate against the stage before."""
        if k == 0:
            return "start"
        return "down" if self.rates[k] < self.rates[k - 1] else "up"

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"base": self.base.to_dict(), "rates": list(self.rates)}
        if self.origin is not None:
            out["origin"] = self.origin
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Ramp:
        return cls(RunConfig.from_dict(data["base"]), tuple(data["rates"]), data.get("origin"))


def origin_state(ramp: Ramp, settings: EngineSettings | None = None) -> Any:
    """The saved end state that stage 0 of ``ramp`` continues (``Ramp.origin``), checked: a
    checkpoint whose run had finished, of a configuration the first stage may continue."""
    from shearjam.md import checkpoint as ckpt
    from shearjam.md.engine import check_continuable

    if ramp.origin is None:
        raise ConfigError("this ramp starts from a fresh packing: it has no origin")
    origin = Path(ramp.origin)
    if not (origin / "checkpoint.npz").is_file():
        raise RunDirError(f"the origin {origin} holds no checkpoint.npz: give a directory with "
                          "the end state of a finished run (a ramp's stage-KK/)")
    saved = ckpt.load_config(origin)
    check_continuable(saved, ramp.stage_config(0))
    state = ckpt.load(origin, saved, settings)  # not None: the file is there
    if state.step < state.schedule.total_steps:
        raise RunDirError(f"the origin {origin} holds a run stopped at step {state.step} of "
                          f"{state.schedule.total_steps}, not its end state: finish that run "
                          "first")
    return state


def stage_dir(directory: Path, k: int) -> Path:
    return Path(directory) / f"stage-{k:02d}"


def stage_done(directory: Path, k: int) -> bool:
    return (stage_dir(directory, k) / "summary.json").is_file()


def plan(ramp: Ramp, directory: str | Path | None = None) -> pd.DataFrame:
    """The stages of ``ramp`` with their steps, estimated single-core hours
    (``campaign.sweep.point_cost_s``, the speeds of a dry-run sweep) and, for a ``directory``
    that holds this ramp, their status: done, started (a checkpoint) or todo."""
    from shearjam.campaign.sweep import point_cost_s

    if directory is not None and (Path(directory) / MARKER).is_file():
        _check_same_ramp(Path(directory), ramp)
    rows = []
    for k, rate in enumerate(ramp.rates):
        cfg = ramp.stage_config(k)
        status = "todo"
        if directory is not None:
            if stage_done(Path(directory), k):
                status = "done"
            elif (stage_dir(Path(directory), k) / "checkpoint.npz").is_file():
                status = "started"
        rows.append({"stage": k, "branch": ramp.branch(k), "rate": rate,
                     "steps": cfg.total_steps, "core_h": point_cost_s(cfg) / 3600.0,
                     "status": status})
    return pd.DataFrame(rows)


def run_ramp(ramp: Ramp, directory: str | Path, settings: EngineSettings | None = None, *,
             progress: bool = False, checkpoint_interval: float = 300.0,
             on_stage: Callable[[int, dict[str, Any]], None] | None = None) -> pd.DataFrame:
    """Run (or finish) every stage of ``ramp`` in ``directory``; returns ``flow_table``.

    ``on_stage(k, summary)`` is called after each stage this call finishes. A directory that
    holds another ramp is refused; SIGINT/SIGTERM raise ``Interrupted`` after a checkpoint
    of the stage in progress (the same call continues it).
    """
    from shearjam.md import checkpoint as ckpt
    from shearjam.md.engine import continue_state, initial_state, run_state
    from shearjam.md.result import summarize

    settings = EngineSettings() if settings is None else settings
    for k in range(len(ramp.rates)):
        cfg = ramp.stage_config(k)
        settings.check_for(cfg)
        check_memory(cfg, settings)
    out = Path(directory)
    # a ramp about to start from its origin loads (and so checks) it before anything is
    # written, and stage 0 then continues that state
    start = (origin_state(ramp, settings) if ramp.origin is not None
             and not (stage_done(out, 0) or (stage_dir(out, 0) / "checkpoint.npz").is_file())
             else None)
    fd = _open(out, ramp, settings)
    try:
        for k in range(len(ramp.rates)):
            if stage_done(out, k):
                continue
            t0 = time.perf_counter()
            cfg = ramp.stage_config(k)
            sdir = stage_dir(out, k)
            state = ckpt.load(sdir, cfg, settings)
            if state is None:
                if k == 0 and ramp.origin is not None:
                    origin = start if start is not None else origin_state(ramp, settings)
                    state = continue_state(origin, cfg, settings)
                elif k == 0:
                    state = initial_state(cfg, settings)
                else:
                    previous = ckpt.load(stage_dir(out, k - 1), ramp.stage_config(k - 1),
                                         settings)
                    if previous is None or previous.step < previous.schedule.total_steps:
                        raise RunDirError(
                            f"{stage_dir(out, k - 1)} is finished but holds no checkpoint of "
                            f"its end state, which stage {k} starts from; remove its "
                            "summary.json to run that stage again")
                    state = continue_state(previous, cfg, settings)
            # a signal after the stage's last step waits until the stage is finished
            with _signals.Deferred() as late:
                run_state(state, progress=progress, checkpoint_dir=sdir,
                          checkpoint_interval=checkpoint_interval)
                state.backend.sync(state)
                ckpt.write(state, sdir)  # the end state, for the next stage
                with np.errstate(invalid="ignore", divide="ignore"):  # a gas: omega NaN
                    result = summarize(state, wall_total=time.perf_counter() - t0)
                result.summary.update(_stage_fields(ramp, k, state, result.timeseries))
                try:
                    result.save(sdir)  # summary.json last: the stage is finished
                except OSError as exc:  # a full disk: the end state is in the checkpoint
                    _remove_tmp(sdir)
                    raise storage_error(exc, sdir, "the stage's end state is kept in its "
                                        "checkpoint, from which its results are written "
                                        "again") from None
                write_table(flow_table(out), out / TABLE)
            if on_stage is not None:
                on_stage(k, result.summary)
            if late.caught is not None:
                raise Interrupted(f"stopped by signal {late.caught} after stage {k} was "
                                  f"finished ({sdir})", checkpoint=str(sdir / ckpt.FILENAME))
        # rebuilt from the stages every time: a kill between a stage's summary.json and the
        # table leaves a stale one, which a rerun with nothing left to run must not trust
        table = flow_table(out)
        write_table(table, out / TABLE)
        return table
    finally:
        _locks.release(fd)


def _remove_tmp(directory: Path) -> None:
    """The temporary files of failed writes, which would hold the space a rerun needs."""
    for entry in directory.iterdir():
        if is_tmp(entry.name) and entry.is_file():
            entry.unlink(missing_ok=True)


def _stage_fields(ramp: Ramp, k: int, state: Any, ts: dict[str, np.ndarray]) -> dict[str, Any]:
    """What a stage's summary adds: its place in the ramp, where its shear started, and the
    spread of its record-by-record stress (an intermittent flow spans decades)."""
    steady = ~ts["transient"]
    s = ts["S"][steady]
    q05, q50, q95 = (np.quantile(s, q) for q in (0.05, 0.5, 0.95)) if s.size else (np.nan,) * 3
    return {"stage": k, "branch": ramp.branch(k), "ramp_rates": list(ramp.rates),
            "previous_rate": ramp.rates[k - 1] if k else None, "strain0": state.strain0,
            "origin": ramp.origin if k == 0 else None,
            "S_q05": float(q05), "S_q50": float(q50), "S_q95": float(q95)}


def flow_table(directory: str | Path) -> pd.DataFrame:
    """One row per finished stage of the ramp in ``directory``: stage, branch, rate, the
    averages with errors, the stress quantiles and the bookkeeping (the origin stage 0
    continued, if any; version, configuration)."""
    rows = []
    out = Path(directory)
    k = 0
    while stage_dir(out, k).is_dir():
        path = stage_dir(out, k) / "summary.json"
        if path.is_file():
            s = _read_summary(path)
            row = {"stage": k, "branch": s["branch"], "rate": s["rate"], "phi": s["phi"],
                   "dim": s["dim"], "n": s["n"]}
            for key in QUANTITIES:
                row[key], row[f"{key}_err"] = s[key], s[f"{key}_err"]
            row["bagnold"] = s["S"] / s["rate"] ** 2
            row["S_halves_z"] = (s.get("halves_z") or {}).get("S")
            for key in ("S_q05", "S_q50", "S_q95", "sliding_fraction", "energy_balance",
                        "errors_converged", "strain0", "origin", "steps", "wall_s", "version"):
                row[key] = s.get(key)
            row["config"] = json.dumps(s["config"], sort_keys=True)
            rows.append(row)
        k += 1
    return pd.DataFrame(rows)


def strain_trace(directory: str | Path, block_strain: float = 0.1) -> pd.DataFrame:
    """The records of every finished stage of the ramp in ``directory``, averaged over blocks
    of ``block_strain`` along the strain accumulated since the ramp began: a slow approach
    to a steady state (a transient) and a switch between two states look different here,
    though a stage's mean cannot tell them apart.

    Columns: stage, branch, rate, strain (accumulated, at the block's end; dimensionless),
    stage_strain (within the stage), transient (every record of the block was discarded
    equilibration; a block that straddles its end is split in two), records, and the block
    means of S, T, P, Z.
    """
    import h5py

    if not (math.isfinite(block_strain) and block_strain > 0):
        raise ConfigError(f"block_strain must be a strain > 0, got {block_strain!r}")
    out = Path(directory)
    frames, offset, k = [], 0.0, 0
    while stage_done(out, k):
        path = stage_dir(out, k) / "timeseries.h5"
        try:
            with h5py.File(path, "r") as h5:
                series = {key: h5[key][()] for key in ("strain", "transient",
                                                       *TRACE_QUANTITIES)}
        except (OSError, KeyError, ValueError) as exc:  # h5py raises OSError for garbage
            raise _damaged_stage(path, str(exc)) from None
        summary = _read_summary(stage_dir(out, k) / "summary.json")
        block = np.ceil(series["strain"] / block_strain - 1e-9).astype(int)
        # a block that straddles the end of the equilibration is split in two
        g = pd.DataFrame({"block": block, **series}).groupby(["block", "transient"])
        frame = g[list(TRACE_QUANTITIES)].mean()
        frame.insert(0, "records", g.size())
        frame.insert(0, "transient", frame.index.get_level_values("transient"))
        frame.insert(0, "stage_strain", g["strain"].max())
        frame.insert(0, "strain", offset + frame["stage_strain"])
        frame.insert(0, "rate", summary["rate"])
        frame.insert(0, "branch", summary["branch"])
        frame.insert(0, "stage", k)
        frames.append(frame.reset_index(drop=True))
        offset += float(series["strain"][-1]) if len(series["strain"]) else 0.0
        k += 1
    if not frames:
        return pd.DataFrame(columns=["stage", "branch", "rate", "strain", "stage_strain",
                                     "transient", "records", *TRACE_QUANTITIES])
    return pd.concat(frames, ignore_index=True)


def _read_summary(path: Path) -> dict[str, Any]:
    """A stage's summary.json, checked for the fields the ramp's tables read."""
    try:
        s = json.loads(path.read_text(encoding="utf-8"))
        missing = [key for key in ("branch", "rate", "phi", "dim", "n", "config", *QUANTITIES,
                                   *(f"{q}_err" for q in QUANTITIES)) if key not in s]
        if missing:
            raise ValueError(f"no {', '.join(missing)}")
    except (OSError, ValueError, TypeError) as exc:
        raise _damaged_stage(path, str(exc)) from None
    return s


def _damaged_stage(path: Path, why: str) -> DamagedFileError:
    """A damaged result file of a finished stage: removing the summary.json that marks the
    stage finished makes the next run write its results again from the stage's checkpoint
    (its end state), to the same numbers."""
    summary = path.with_name("summary.json")
    return DamagedFileError(
        f"{path} is damaged ({why}); rm {summary} and run the same command again: the "
        "stage's results are written again from its checkpoint", str(path))


def write_table(table: pd.DataFrame, path: Path) -> None:
    """``table`` as CSV at ``path``, replaced in one step (a reader never sees half)."""
    atomic_write(path, lambda tmp: table.to_csv(tmp, index=False),
                 kept="it is rebuilt from the files it is read from whenever the command "
                      "finishes")


def _check_same_ramp(out: Path, ramp: Ramp) -> None:
    """Refuse a directory whose ramp.json holds another ramp (or cannot be read)."""
    marker = out / MARKER
    try:
        stored = Ramp.from_dict(json.loads(marker.read_text())["ramp"])
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RunDirError(f"{marker} is unreadable ({exc}); move the directory aside and "
                          "start again") from None
    if stored != ramp:
        raise RunDirError(f"{out} holds another ramp (its {MARKER}: rates "
                          f"{list(stored.rates)}); choose another directory")


def _open(out: Path, ramp: Ramp, settings: EngineSettings) -> int:
    """Create or check ``out``, lock it and record the ramp; the lock's descriptor."""
    if out.exists() and not out.is_dir():
        raise RunDirError(f"the ramp directory {out} is a file; give a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunDirError(f"cannot create the ramp directory {out}: {exc.strerror or exc}") \
            from None
    probe_writable(out, "the ramp directory")
    marker = out / MARKER
    if marker.is_file():
        _check_same_ramp(out, ramp)
    elif any(p.name != "lock" for p in out.iterdir()):
        raise RunDirError(f"{out} is a non-empty directory without a {MARKER}; choose a new "
                          "or empty directory")
    try:
        fd = _locks.acquire(out / "lock")
    except _locks.LockHeld as held:
        raise RunDirError(f"{out} is in use by pid {held.holder}; wait for that ramp to "
                          "finish or choose another directory") from None
    except OSError as exc:
        raise storage_error(exc, out / "lock", "nothing was written") from None
    if not marker.is_file():
        try:
            write_json_atomic(marker, {"format": FORMAT, "ramp": ramp.to_dict(),
                                       "settings": settings.to_dict(),
                                       "version": __version__, "created": time.time()})
        except BaseException:  # a full disk: unlocked again, for the rerun
            _locks.release(fd)
            raise
    return fd


def branches(table: pd.DataFrame) -> pd.Series:
    """The branch ('down' or 'up') of each row of a ``flow_table``: the first stage, from a
    fresh packing, belongs to the branch the ramp sets out on."""
    second = table.loc[table["stage"] == 1, "branch"]
    return table["branch"].replace("start", second.iloc[0] if len(second) else "down")


def hysteresis(table: pd.DataFrame, quantity: str = "S") -> pd.DataFrame:
    """For every rate the ramp visited on the way down and again on the way up: the two
    values of ``quantity`` and their difference in combined standard errors. |z| of a few
    or more at the low rates is the mark of a discontinuous (hysteretic) flow curve.
    ``converged``: both stages' blocking errors reached a plateau; where they did not, the
    errors are too small (an intermittent flow switches more slowly than the blocks resolve)
    and |z| overstates the difference."""
    columns = ["rate", "down", "down_err", "up", "up_err", "ratio", "z", "converged",
               "down_stage", "up_stage"]
    if table.empty:
        return pd.DataFrame(columns=columns)
    rows = []
    for rate, group in table.assign(branch=branches(table)).groupby("rate"):
        down = group[group["branch"] == "down"]
        up = group[group["branch"] == "up"]
        if down.empty or up.empty:
            continue
        d, u = down.iloc[-1], up.iloc[-1]
        err = math.hypot(d[f"{quantity}_err"], u[f"{quantity}_err"])
        rows.append({"rate": rate, "down": d[quantity], "down_err": d[f"{quantity}_err"],
                     "up": u[quantity], "up_err": u[f"{quantity}_err"],
                     "ratio": u[quantity] / d[quantity],
                     "z": (u[quantity] - d[quantity]) / err if err > 0 else math.nan,
                     "converged": bool(d.get("errors_converged", True))
                     and bool(u.get("errors_converged", True)),
                     "down_stage": int(d["stage"]), "up_stage": int(u["stage"])})
    return pd.DataFrame(rows).sort_values("rate", ignore_index=True) if rows else \
        pd.DataFrame(columns=columns)


def pooled_hysteresis(tables: Sequence[pd.DataFrame], quantity: str = "S") -> pd.DataFrame:
    """``hysteresis`` over several ramps of one protocol (independent seeds): per rate, the
    mean of each branch, and the paired difference up - down with its error from the
    scatter between the ramps (``diff_err``: standard error of the mean over the seeds), so
    that z does not rest on blocking errors. With few seeds that scatter can come out far
    too small by chance, so ``diff_err`` is never below the error of the mean that the
    blocking errors give (``blocking_err``; they can be low themselves). Rates visited
    on both branches by fewer than two ramps are left out."""
    loops = [hysteresis(t, quantity).assign(ramp=i) for i, t in enumerate(tables)]
    loops = [loop for loop in loops if not loop.empty]
    columns = ["rate", "ramps", "down", "up", "diff", "diff_err", "blocking_err", "z"]
    if not loops:
        return pd.DataFrame(columns=columns)
    rows = []
    for rate, g in pd.concat(loops, ignore_index=True).groupby("rate"):
        if len(g) < 2:
            continue
        diff = (g["up"] - g["down"]).to_numpy(float)
        blocking = float(np.sqrt(np.sum(g["down_err"] ** 2 + g["up_err"] ** 2)) / len(diff))
        err = max(float(np.std(diff, ddof=1) / math.sqrt(len(diff))), blocking)
        rows.append({"rate": rate, "ramps": len(g), "down": float(g["down"].mean()),
                     "up": float(g["up"].mean()), "diff": float(diff.mean()),
                     "diff_err": err, "blocking_err": blocking,
                     "z": float(diff.mean() / err) if err > 0 else math.nan})
    return pd.DataFrame(rows, columns=columns)
