"""Checkpoints: the whole ``EngineState`` in one .npz, written atomically.

The file is written to a temporary name, flushed and fsynced, then renamed over the previous
checkpoint, so the directory always holds one complete checkpoint (the last good one).

Each file records its schema (``SCHEMA``) and the layout of the state's index tables
(``layout()``: the meaning of every slot of ``istate``, ``fstate`` and the records). A file is
read only when both match this version's; anything else is refused with a message, never
reinterpreted. Files of shearjam 0.1 carry no schema (schema 1): they are read when this
version's layout is still the one 0.1 had (``LAYOUT_0_1``), their single configuration split
into physics and engine settings.

A frictional run (``md.friction``) adds its arrays (``friction.FRICTION_ARRAYS``: angular
velocities, torques, the tangential spring of each Verlet entry) and the layout of its record
columns (``friction_layout``); frictionless checkpoints are as before, so those of earlier
versions still load. A frictional checkpoint whose friction layout differs is refused.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from shearjam import model
from shearjam._files import atomic_write
from shearjam._version import __version__
from shearjam.config import EngineSettings, RunConfig, split_settings
from shearjam.errors import DamagedFileError, ShearjamError
from shearjam.md import friction as fr
from shearjam.md import integrator as itg
from shearjam.md.state import STATE_ARRAYS, EngineState, Schedule, record_columns, record_width

FILENAME = "checkpoint.npz"
#: 2: configuration and engine settings apart, layout recorded; 1 (no key): shearjam 0.1
SCHEMA = 2
_TABLE_PREFIXES = ("I_", "F_", "OBS_", "N_ISTATE", "N_FSTATE")
#: the index tables of shearjam 0.1 (frozen), for reading its checkpoints
LAYOUT_0_1: dict[str, int] = {
    "F_MOVED": 0, "I_ACC": 3, "I_BUILD": 1, "I_MAXCOUNT": 4, "I_NEAR_BUILD": 5, "I_NPAIRS": 6,
    "I_RECORD": 2, "I_STEP": 0, "N_FSTATE": 1, "N_ISTATE": 7, "OBS_DIS": 1, "OBS_EPOT": 3,
    "OBS_MAX_OVERLAP": 5, "OBS_P": 7, "OBS_S": 6, "OBS_T": 0, "OBS_Z": 2, "OBS_ZNR": 4,
}


def layout() -> dict[str, int]:
    """This version's index tables: every I_*, F_*, OBS_* slot of ``md.integrator``."""
    from shearjam.md import integrator

    return {name: int(getattr(integrator, name)) for name in sorted(dir(integrator))
            if name.startswith(_TABLE_PREFIXES) and isinstance(getattr(integrator, name), int)}


def write(state: EngineState, directory: str | Path, trajectory: str | None = None) -> Path:
    """Write the checkpoint of ``state`` into ``directory``; returns its path.
    ``trajectory``: the digest of the run's trajectory frames so far
    (``trajectory.chain_digest``), which a resumed run checks the file against."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    final = out / FILENAME
    meta = {
        "schema": SCHEMA, "layout": layout(),
        "config": state.config.to_dict(), "settings": state.settings.to_dict(),
        "version": __version__, "box": state.box,
        "schedule": vars(state.schedule), "fire_iterations": state.fire_iterations,
        "wall_s": state.wall_s, "timed_steps": state.timed_steps, "strain0": state.strain0,
        "record_columns": record_columns(state.config, state.kinetic_slot >= 0),
    }
    if state.frictional:
        meta["friction_layout"] = itg.friction_layout()
    if trajectory is not None:
        meta["trajectory_chain"] = trajectory
    # a full disk: the checkpoint before this one is still there
    atomic_write(final, lambda tmp: np.savez(tmp, meta=np.array(json.dumps(meta)),
                                             **state.arrays()),
                 kept="the checkpoint before this one, if any, is kept")
    return final


def load(directory: str | Path | None, config: RunConfig,
         settings: EngineSettings | None = None) -> EngineState | None:
    """The state saved in ``directory``, or None where there is no checkpoint yet.

    A checkpoint of another configuration is an error: resuming it would mix two runs. The
    run goes on with the saved skins and record grouping; ``settings`` gives its threads.
    """

    if directory is None:
        return None
    path = Path(directory) / FILENAME
    if not path.exists():
        return None
    meta, arrays = _read(path)
    _check_schema(path, meta)
    saved, saved_settings = _configs(meta, path)
    frictional = model.has_rotations(saved.contact_law)
    if frictional:
        names = STATE_ARRAYS + fr.FRICTION_ARRAYS
        if meta.get("friction_layout") != itg.friction_layout():
            raise ShearjamError(
                f"checkpoint {path} was written by shearjam {meta.get('version', '?')}, whose "
                f"frictional records are laid out differently from this version's "
                f"({__version__}); it cannot be resumed: remove it to start the run over")
    else:
        names = STATE_ARRAYS
    if set(arrays) != set(names):
        raise ShearjamError(
            f"checkpoint {path} was written by shearjam {meta.get('version', '?')}, whose "
            f"engine state differs from this version's ({__version__}); it cannot be resumed: "
            "remove it to start the run over")
    _check_arrays(path, meta, saved, arrays)
    if saved != config:
        raise ShearjamError(
            f"checkpoint {path} belongs to another configuration; remove it or use a new "
            "directory"
        )
    if settings is not None:
        saved_settings = saved_settings.replace(threads=settings.threads,
                                                backend=settings.backend)
    try:
        state = EngineState(config=saved, settings=saved_settings,
                            schedule=Schedule(**meta["schedule"]), box=float(meta["box"]),
                            fire_iterations=int(meta["fire_iterations"]),
                            wall_s=float(meta["wall_s"]), timed_steps=int(meta["timed_steps"]),
                            strain0=float(meta.get("strain0", 0.0)),  # absent before 0.2
                            **arrays)
    except (KeyError, TypeError, ValueError) as exc:
        raise _damaged(path, f"its metadata is incomplete: {exc}") from None
    state.resumed_from_step = state.step
    return state


def load_config(directory: str | Path) -> RunConfig:
    """The configuration stored in a checkpoint (for ``shearjam run --resume DIR``)."""
    path = Path(directory) / FILENAME
    if not path.exists():
        raise ShearjamError(f"no checkpoint in {directory} (looked for {path})")
    meta, _arrays = _read(path, arrays=False)
    return _configs(meta, path)[0]


def trajectory_chain(directory: str | Path) -> str | None:
    """The digest of the trajectory frames recorded with the checkpoint in ``directory``
    (``write``); None where it recorded none (no trajectory, or an older version)."""
    meta, _arrays = _read(Path(directory) / FILENAME, arrays=False)
    chain = meta.get("trajectory_chain")
    return chain if isinstance(chain, str) else None


def progress(directory: str | Path) -> float | None:
    """The share of its run's steps (transient and measured) that the checkpoint in
    ``directory`` has done, in [0, 1]; None where there is none or it cannot be read (the
    run that loads it reports that). Reads the metadata and the step counter only."""
    path = Path(directory) / FILENAME
    if not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            step = int(data["istate"][meta.get("layout", LAYOUT_0_1)["I_STEP"]])
        total = int(meta["schedule"]["equil_steps"]) + int(meta["schedule"]["measure_steps"])
    except Exception:  # damaged or foreign: no estimate, not an error here
        return None
    return min(max(step / total, 0.0), 1.0) if total > 0 else None


def _damaged(path: Path, why: str) -> DamagedFileError:
    return DamagedFileError(
        f"checkpoint {path} is damaged ({why}); keep a copy aside and start the run over: "
        f"mv {path} {path}.damaged, then run the same command again", str(path))


def _read(path: Path, arrays: bool = True) -> tuple[dict, dict[str, np.ndarray]]:
    """(meta, arrays) of a checkpoint file; DamagedFileError for anything unreadable
    (truncated, empty, flipped bytes: the zip CRC-32 of each array is checked)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            out = {name: data[name].copy() for name in data.files
                   if name != "meta"} if arrays else {}
    except MemoryError:
        raise
    except Exception as exc:  # BadZipFile, EOFError, ValueError, KeyError, OSError, ...
        why = f"{type(exc).__name__}: {exc}"
        if "allow_pickle" in why:  # numpy's advice would be to run code from the file
            why = "not an array file written by shearjam"
        raise _damaged(path, why) from None
    if not isinstance(meta, dict) or not isinstance(meta.get("config"), dict):
        raise _damaged(path, "its metadata is not a checkpoint's")
    return meta, out


def _check_arrays(path: Path, meta: dict, cfg: RunConfig, arrays: dict[str, np.ndarray]) -> None:
    """Shapes and types of the state arrays agree with the configuration and schedule."""
    n, d = cfg.n, cfg.dim
    try:
        sched = meta["schedule"]
        block = int(sched["sample_every"]) * int(sched["per_record"])
        total = int(sched["equil_steps"]) + int(sched["measure_steps"])
        n_records = total // block
    except (KeyError, TypeError, ValueError, ZeroDivisionError) as exc:
        raise _damaged(path, f"its schedule is unreadable: {exc}") from None
    frictional = model.has_rotations(cfg.contact_law)
    nobs = record_width(cfg)
    kinetic = arrays["acc"].shape != (nobs - d * d,)
    if not kinetic:
        # written before the records ended with the kinetic part of the pressure tensor:
        # resumed in that layout, whose records lack it (integrator.kinetic_slot)
        nobs -= d * d
    names = meta.get("record_columns")  # (absent before this version)
    if names is not None and names != record_columns(cfg, kinetic):
        raise ShearjamError(
            f"checkpoint {path} was written by shearjam {meta.get('version', '?')}, whose "
            f"record columns ({', '.join(names)}) differ from this version's ({__version__}); "
            "it cannot be resumed: remove it to start the run over")
    want = {"x": (n, d), "u": (n, d), "f": (n, d), "upred": (n, d), "x_ref": (n, d),
            "diam": (n,), "outer_count": (n,), "istate": (itg.N_ISTATE,),
            "fstate": (itg.N_FSTATE,), "acc": (nobs,), "records": (n_records, nobs),
            "record_steps": (n_records,)}
    for name, shape in want.items():
        if arrays[name].shape != shape:
            raise _damaged(path, f"{name} has shape {arrays[name].shape}, not {shape}")
    nbr = arrays["outer_nbr"]
    if nbr.ndim != 2 or nbr.shape[0] != n or arrays["outer_image"].shape != nbr.shape:
        raise _damaged(path, "its neighbour list does not fit the configuration")
    if frictional:
        r = fr.rotation_components(d)
        for name, shape in (("omega", (n, r)), ("omega_pred", (n, r)), ("torque", (n, r)),
                            ("history", fr.history_shape(cfg, nbr.shape[1]))):
            if arrays[name].shape != shape:
                raise _damaged(path, f"{name} has shape {arrays[name].shape}, not {shape}")
    if not (arrays["pair_i"].shape == arrays["pair_j"].shape == arrays["pair_image"].shape) \
            or arrays["pair_i"].ndim != 1:
        raise _damaged(path, "its pair list is inconsistent")
    step = int(arrays["istate"][itg.I_STEP])
    if not 0 <= step <= total or not np.isfinite(arrays["x"]).all() \
            or not np.isfinite(arrays["u"]).all():
        raise _damaged(path, f"its state is out of range (step {step} of {total})")


def _check_schema(path: Path, meta: dict) -> None:
    """Refuse a checkpoint whose schema or index tables differ from this version's."""
    schema = meta.get("schema", 1)
    written = f"written by shearjam {meta.get('version', '?')} (checkpoint schema {schema})"
    if not isinstance(schema, int) or schema > SCHEMA or schema < 1:
        raise ShearjamError(
            f"checkpoint {path} was {written}; this version ({__version__}) reads schemas 1 "
            f"to {SCHEMA}: resume it with the version that wrote it, or remove it to start "
            "the run over")
    saved = meta.get("layout", LAYOUT_0_1) if schema == 1 else meta.get("layout")
    if saved != layout():
        raise ShearjamError(
            f"checkpoint {path} was {written}, whose engine state is laid out differently "
            f"from this version's ({__version__}); it cannot be resumed: resume it with the "
            "version that wrote it, or remove it to start the run over")


def _configs(meta: dict, path: Path | None = None) -> tuple[RunConfig, EngineSettings]:
    """(physics, engine settings) of a checkpoint; 0.1 kept both in one ``config``."""
    try:
        physics, engine = split_settings(meta["config"])
        return (RunConfig.from_dict(physics),
                EngineSettings.from_dict(meta.get("settings", engine)))
    except (KeyError, TypeError, ValueError, AttributeError) as exc:  # ConfigError included
        raise _damaged(Path(path or "?"), f"its configuration is unreadable: {exc}") from None
