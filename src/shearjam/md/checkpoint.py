"""Checkpoints: the whole ``EngineState`` in one .npz, written atomically.

The file is written to a temporary name, flushed and fsynced, then renamed over the previous
checkpoint, so the directory always holds one complete checkpoint (the last good one).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from shearjam._version import __version__
from shearjam.config import EngineSettings, RunConfig, split_settings
from shearjam.errors import ShearjamError

if TYPE_CHECKING:
    from shearjam.md.engine import EngineState

FILENAME = "checkpoint.npz"


def write(state: EngineState, directory: str | Path) -> Path:
    """Write the checkpoint of ``state`` into ``directory``; returns its path."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    final = out / FILENAME
    tmp = out / f".{FILENAME}.{os.getpid()}.tmp"
    meta = {
        "config": state.config.to_dict(), "settings": state.settings.to_dict(),
        "version": __version__, "box": state.box,
        "schedule": vars(state.schedule), "fire_iterations": state.fire_iterations,
        "wall_s": state.wall_s, "timed_steps": state.timed_steps,
    }
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), **state.arrays())
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            tmp.unlink()
    return final


def load(directory: str | Path | None, config: RunConfig,
         settings: EngineSettings | None = None) -> EngineState | None:
    """The state saved in ``directory``, or None where there is no checkpoint yet.

    A checkpoint of another configuration is an error: resuming it would mix two runs. The
    run goes on with the saved skins and record grouping; ``settings`` gives its threads.
    """
    from shearjam.md.engine import EngineState, Schedule, _ensure_scratch

    if directory is None:
        return None
    path = Path(directory) / FILENAME
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {name: data[name].copy() for name in data.files if name != "meta"}
    except (OSError, ValueError, KeyError) as exc:
        raise ShearjamError(f"checkpoint {path} is unreadable ({exc}); remove it to start over")\
            from exc
    from shearjam.md.engine import _ARRAYS

    if set(arrays) != set(_ARRAYS):
        raise ShearjamError(
            f"checkpoint {path} was written by shearjam {meta.get('version', '?')}, whose "
            f"engine state differs from this version's ({__version__}); it cannot be resumed: "
            "remove it to start the run over")
    saved, saved_settings = _configs(meta)
    if saved != config:
        raise ShearjamError(
            f"checkpoint {path} belongs to another configuration; remove it or use a new "
            "directory"
        )
    if settings is not None:
        saved_settings = saved_settings.replace(threads=settings.threads)
    state = EngineState(config=saved, settings=saved_settings,
                        schedule=Schedule(**meta["schedule"]), box=meta["box"],
                        fire_iterations=meta["fire_iterations"], wall_s=meta["wall_s"],
                        timed_steps=meta["timed_steps"],
                        **arrays)
    _ensure_scratch(state, saved_settings.threads)
    return state


def load_config(directory: str | Path) -> RunConfig:
    """The configuration stored in a checkpoint (for ``shearjam run --resume DIR``)."""
    path = Path(directory) / FILENAME
    if not path.exists():
        raise ShearjamError(f"no checkpoint in {directory} (looked for {path})")
    with np.load(path, allow_pickle=False) as data:
        return _configs(json.loads(str(data["meta"])))[0]


def _configs(meta: dict) -> tuple[RunConfig, EngineSettings]:
    """(physics, engine settings) of a checkpoint; 0.1 kept both in one ``config``."""
    physics, engine = split_settings(meta["config"])
    return RunConfig.from_dict(physics), EngineSettings.from_dict(meta.get("settings", engine))
