"""GSD output of configurations (readable by OVITO, freud and HOOMD-blue), D = 2 and 3.

GSD holds at most three dimensions: D = 4 has no GSD output (a trajectory is refused, and a
run's final state is in final_state.npz only). Each species is its own particle type, named
by its diameter (``species_types``).

Positions are shifted to [-L/2, L/2) as GSD expects; the Lees-Edwards offset is written as the
box tilt xy = offset / L (mapped to [-1/2, 1/2)), which is how a triclinic box expresses the
shifted images, and also as the log quantity ``lees_edwards/offset``.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np

from shearjam._files import storage_error
from shearjam.errors import ConfigError, DamagedFileError

#: why a D = 4 run writes no trajectory, and where its configurations are
D4_TRAJECTORY = ("trajectories are GSD files, which hold at most three dimensions: D = 4 "
                 "writes none (its final state is in final_state.npz, float64, positions "
                 "[N, 4]); run without a trajectory")


def _frame(positions: np.ndarray, velocities: np.ndarray, diameters: np.ndarray, box: float,
           offset: float, step: int):
    import gsd.hoomd

    n, d = positions.shape
    if d not in (2, 3):
        raise ConfigError(f"GSD frames need dim 2 or 3, got dim = {d}")
    pos = np.zeros((n, 3), np.float32)
    vel = np.zeros((n, 3), np.float32)
    pos[:, :d] = positions - 0.5 * box
    vel[:, :d] = velocities
    tilt = (offset / box + 0.5) % 1.0 - 0.5
    frame = gsd.hoomd.Frame()
    frame.configuration.step = int(step)
    frame.configuration.dimensions = d
    frame.configuration.box = [box, box, box if d == 3 else 0.0, tilt, 0.0, 0.0]
    frame.particles.N = n
    frame.particles.position = pos
    frame.particles.velocity = vel
    frame.particles.diameter = diameters.astype(np.float32)
    frame.particles.types, frame.particles.typeid = species_types(diameters)
    frame.log["lees_edwards/offset"] = np.array([offset], np.float64)
    return frame


def species_types(diameters: np.ndarray) -> tuple[list[str], np.ndarray]:
    """GSD particle types, one per species: named by the diameter ("d0.7", "d1"), in
    increasing size, and each particle's type id."""
    values, typeid = np.unique(np.asarray(diameters, np.float64), return_inverse=True)
    # the shortest decimal that reads back as the diameter: distinct species, distinct names
    return ([f"d{np.format_float_positional(v, trim='-')}" for v in values],
            typeid.astype(np.uint32))


def write_frame_file(path: str | Path, positions: np.ndarray, velocities: np.ndarray,
                     diameters: np.ndarray, box: float, offset: float, step: int = 0) -> None:
    """Write one frame to a new GSD file (nothing for D = 4, which GSD cannot hold: callers
    keep the state in final_state.npz)."""
    import gsd.hoomd

    if positions.shape[1] not in (2, 3):
        return
    with gsd.hoomd.open(str(path), "w") as traj:
        traj.append(_frame(positions, velocities, diameters, box, offset, step))


def chain_digest(chain: str, frame: Any) -> str:
    """The digest of a trajectory after ``frame``, given the digest ``chain`` of the frames
    before it ("" for none): sha256 over the step, box, positions, velocities and diameters
    as GSD stores them (float32). GSD keeps no checksums, so a checkpoint records this
    chain and a resumed run checks the frames on disk against it."""
    digest = hashlib.sha256(chain.encode())
    digest.update(np.int64(frame.configuration.step).tobytes())
    for values in (frame.configuration.box, frame.particles.position,
                   frame.particles.velocity, frame.particles.diameter):
        digest.update(np.ascontiguousarray(values, np.float32).tobytes())
    return digest.hexdigest()


class TrajectoryWriter:
    """Appends frames to one GSD file; use as a context manager. ``chain`` is the digest of
    the frames already in the file (``chain_digest``), carried on by every frame appended."""

    def __init__(self, path: str | Path, dim: int, chain: str = ""):
        if dim not in (2, 3):
            raise ConfigError(D4_TRAJECTORY)
        self.path = Path(path)
        self.chain = chain
        self._file = None

    def __enter__(self) -> TrajectoryWriter:
        import gsd.hoomd

        self._file = gsd.hoomd.open(str(self.path), "a" if self.path.exists() else "w")
        return self

    def flush(self) -> None:
        """Write the buffered frames to the file and fsync it (before each checkpoint)."""
        if self._file is not None:
            try:
                self._file.flush()
                with open(self.path, "rb") as fh:
                    os.fsync(fh.fileno())
            except OSError as exc:  # the checkpoint that would count these frames is not written
                raise storage_error(exc, self.path, "the frames up to the last checkpoint "
                                    "are kept") from None

    def append(self, positions: np.ndarray, velocities: np.ndarray, diameters: np.ndarray,
               box: float, offset: float, step: int) -> None:
        frame = _frame(positions, velocities, diameters, box, offset, step)
        self._file.append(frame)
        self.chain = chain_digest(self.chain, frame)

    def __exit__(self, *exc: object) -> None:
        if self._file is not None:
            self._file.close()


def truncate_after(path: str | Path, step: int) -> int:
    """Drop the frames of a GSD file written after ``step`` (a run resumed from a checkpoint
    would write them again); returns the number of frames kept. A file that cannot be read is
    a ``DamagedFileError`` (nothing is changed)."""
    return resume_frames(path, step)[0]


def resume_frames(path: str | Path, step: int, expected: str | None = None) -> tuple[int, str]:
    """``truncate_after``, and the digest (``chain_digest``) of the frames kept: (frames
    kept, digest). With ``expected`` (the digest a checkpoint recorded at ``step``), frames
    that differ from those written are a ``DamagedFileError`` naming the file."""
    import gsd.hoomd

    path = Path(path)
    if not path.exists():
        return 0, ""
    try:
        with gsd.hoomd.open(str(path), "r") as traj:
            frames = list(traj)
        kept = [f for f in frames if int(f.configuration.step) <= step]
        chain = ""
        for frame in kept:
            chain = chain_digest(chain, frame)
    except (RuntimeError, OSError, ValueError, KeyError) as exc:
        raise _damaged(path, str(exc)) from None
    if expected is not None and chain != expected:
        raise _damaged(path, f"its {len(kept)} frames up to step {step} are not the ones "
                       "written (checksum of the checkpoint)")
    if len(kept) == len(frames):
        return len(kept), chain
    tmp = path.with_name(f".{path.name}.tmp")
    with gsd.hoomd.open(str(tmp), "w") as out:
        for frame in kept:
            out.append(frame)
    with open(tmp, "rb") as fh:
        os.fsync(fh.fileno())
    tmp.replace(path)
    return len(kept), chain


def _damaged(path: Path, why: str) -> DamagedFileError:
    return DamagedFileError(
        f"trajectory {path} is damaged ({why}); move it aside (mv {path} {path}.damaged) "
        "and run again: the frames from the checkpoint on are written to a new file",
        str(path))
