"""A run's initial state given by the user: a GSD frame, an ``.npz`` or arrays.

``simulate(config, initial=...)`` starts from such a state instead of the random packing of
``config.seed``: the positions are used as they are (no FIRE relaxation), the peculiar
velocities as given (zero without them; ``overdamped`` runs derive them from the forces),
and a Lees-Edwards offset carries over as the strain the shear starts from. Frictional runs
start with zero spins and no tangential springs.

The configuration stays the description of the physics, so the state must fit it: N
particles in D dimensions, the diameters of its mixture (to a relative 1e-6, the precision
of GSD's float32; they are then taken as the configuration's exact values) in its counts,
and a box of the configuration's volume fraction. The box and the diameters fix phi, so
``config.phi`` must state it (to a relative 1e-6; the box is then the configuration's
exact ``box_length``); a state of another phi is refused with the phi it has, to put in the
configuration (``config.replace(phi=...)``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from shearjam._files import atomic_write_text
from shearjam.config import RunConfig
from shearjam.errors import ConfigError, DamagedFileError
from shearjam.md.geometry import wrap_positions

#: relative tolerance of the diameters and of phi against the configuration (float32 of a
#: GSD frame is good to 6e-8)
TOLERANCE = 1e-6

#: the file that records, next to a checkpoint, which initial state its run started from
RECORD_NAME = "initial.json"


@dataclass(frozen=True)
class InitialState:
    """Positions [N, D] (any image: they are wrapped into the box), diameters [N], the box
    side L, optionally peculiar velocities [N, D] and the Lees-Edwards offset [length];
    ``source`` says where it came from (recorded in the run's summary as ``initial``)."""

    positions: np.ndarray
    diameters: np.ndarray
    box: float
    velocities: np.ndarray | None = None
    offset: float = 0.0
    source: dict[str, Any] = field(default_factory=lambda: {"format": "arrays"})

    @classmethod
    def from_gsd(cls, path: str | Path, frame: int = -1) -> InitialState:
        """Frame ``frame`` (default: the last) of a GSD file, e.g. a run's final_state.gsd or
        trajectory.gsd: positions, velocities, diameters, the cubic box, and the offset from
        the log quantity ``lees_edwards/offset`` that shearjam writes (else from the tilt
        xy of the box, offset = xy L)."""
        import gsd.hoomd

        path = Path(path)
        try:
            with gsd.hoomd.open(str(path), "r") as traj:
                count = len(traj)
                snap = traj[frame] if -count <= frame < count else None
        except (RuntimeError, OSError, ValueError, KeyError) as exc:
            raise DamagedFileError(f"cannot read the GSD file {path}: {exc}", str(path)) \
                from None
        if snap is None:
            raise ConfigError(f"{path} has {count} frame(s); frame {frame} is not one")
        index = frame % count
        d = int(snap.configuration.dimensions)
        lx, ly, lz, xy, xz, yz = (float(v) for v in snap.configuration.box)
        sides = [lx, ly, lz][:d]
        if max(sides) - min(sides) > TOLERANCE * max(sides) or xz or yz:
            raise ConfigError(f"frame {index} of {path} has the box {list(snap.configuration.box)}"
                              "; shearjam's box is a cube, sheared in xy only")
        log = snap.log.get("lees_edwards/offset")
        offset = float(log[0]) if log is not None else xy * lx
        n = int(snap.particles.N)
        positions = np.asarray(snap.particles.position, float)[:n, :d] + 0.5 * lx
        velocities = np.asarray(snap.particles.velocity, float)[:n, :d]
        return cls(positions, np.asarray(snap.particles.diameter, float)[:n], lx, velocities,
                   offset, {"format": "gsd", "path": str(path.resolve()), "frame": index})

    @classmethod
    def from_npz(cls, path: str | Path) -> InitialState:
        """An ``.npz`` with the arrays ``positions``, ``diameters``, ``box`` and optionally
        ``velocities`` and ``offset``, as a run's final_state.npz (float64, any D)."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except (OSError, ValueError, EOFError) as exc:
            raise DamagedFileError(f"cannot read {path}: {exc}", str(path)) from None
        missing = [k for k in ("positions", "diameters", "box") if k not in arrays]
        if missing:
            raise ConfigError(f"{path} has no {', '.join(missing)} (it holds "
                              f"{', '.join(sorted(arrays)) or 'nothing'})")
        return cls(arrays["positions"], arrays["diameters"], float(arrays["box"]),
                   arrays.get("velocities"), float(arrays.get("offset", 0.0)),
                   {"format": "npz", "path": str(path.resolve())})

    @classmethod
    def read(cls, path: str | Path, frame: int = -1) -> InitialState:
        """A ``.gsd`` (frame ``frame``) or an ``.npz`` file, told apart by the suffix."""
        suffix = Path(path).suffix.lower()
        if suffix == ".gsd":
            return cls.from_gsd(path, frame)
        if suffix == ".npz":
            return cls.from_npz(path)
        raise ConfigError(f"an initial state is a .gsd or an .npz file, got {path}")

    def for_config(self, cfg: RunConfig) -> InitialState:
        """This state checked against ``cfg`` (module docstring) and put in its terms:
        float64 arrays, positions wrapped into [0, L), the configuration's exact diameters
        and box side. A ConfigError names what does not fit."""
        n, d = cfg.n, cfg.dim
        x = _real_array("positions", self.positions, (n, d), cfg)
        diam = _real_array("diameters", self.diameters, (n,), cfg)
        u = (np.zeros((n, d)) if self.velocities is None
             else _real_array("velocities", self.velocities, (n, d), cfg))
        if not np.all(diam > 0):
            raise ConfigError("the initial diameters must all be > 0")
        diam = _snap_diameters(diam, cfg)
        box = float(self.box)
        if not np.isfinite(box) or box <= 0:
            raise ConfigError(f"the initial box side must be > 0, got {self.box!r}")
        phi = cfg.solid_volume / box**d  # the diameters are the configuration's mixture now
        if abs(phi - cfg.phi) > TOLERANCE * cfg.phi:
            raise ConfigError(
                f"the initial box L = {box:.9g} holds the diameters at phi = {phi:.9g}, "
                f"but the configuration has phi = {cfg.phi!r} (L = {cfg.box_length:.9g}); "
                f"the box and the diameters fix phi: set phi = {phi:.9g} "
                "(config.replace(phi=...))")
        box = cfg.box_length
        offset = float(self.offset)
        if not np.isfinite(offset):
            raise ConfigError(f"the initial Lees-Edwards offset must be finite, got {offset!r}")
        offset %= box
        x = np.ascontiguousarray(x)
        wrap_positions(x, box, offset, d)
        return dataclasses.replace(self, positions=x, diameters=diam, box=box,
                                   velocities=np.ascontiguousarray(u), offset=offset)

    @property
    def strain0(self) -> float:
        """The strain, in [0, 1), that the shear starts from: offset / L."""
        return (self.offset / self.box) % 1.0

    def digest(self) -> str:
        """sha256 of the state's arrays and numbers (as checked by ``for_config``)."""
        h = hashlib.sha256()
        for arr in (self.positions, self.diameters, self.velocities,
                    np.array([self.box, self.offset])):
            if arr is not None:
                h.update(np.ascontiguousarray(arr, np.float64).tobytes())
        return h.hexdigest()

    def record(self) -> dict[str, Any]:
        """What the run's summary records as ``initial``: the source and the digest."""
        return {**self.source, "offset": self.offset, "sha256": self.digest()}


def as_initial(value: Any) -> InitialState:
    """An ``InitialState`` from what ``simulate(initial=...)`` takes: one already, the path
    of a .gsd (its last frame) or .npz file, or a mapping with ``positions``, ``diameters``,
    ``box`` and optionally ``velocities`` and ``offset``."""
    if isinstance(value, InitialState):
        return value
    if isinstance(value, str | Path):
        return InitialState.read(value)
    if isinstance(value, Mapping):
        known = {"positions", "diameters", "box", "velocities", "offset"}
        unknown = sorted(set(value) - known)
        missing = sorted({"positions", "diameters", "box"} - set(value))
        if unknown or missing:
            raise ConfigError("an initial state mapping has the keys positions, diameters, "
                              "box and optionally velocities, offset; "
                              + "; ".join(filter(None, [
                                  f"missing {', '.join(missing)}" if missing else "",
                                  f"unknown {', '.join(unknown)}" if unknown else ""])))
        return InitialState(value["positions"], value["diameters"], value["box"],
                            value.get("velocities"), value.get("offset", 0.0))
    raise ConfigError(f"initial must be an InitialState, the path of a .gsd or .npz file, or "
                      f"a mapping of arrays; got {type(value).__name__}")


def note_start(directory: Path, start: InitialState | None) -> None:
    """Note next to a new run's checkpoints which initial state it starts from (None: the
    random packing, which leaves no note: one of an earlier run there is removed)."""
    path = directory / RECORD_NAME
    if start is None:
        path.unlink(missing_ok=True)
        return
    directory.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(start.record()))


def resumed_record(directory: Path, start: InitialState | None) -> dict[str, Any] | None:
    """The initial state of the run whose checkpoint in ``directory`` is being resumed (None:
    the random packing); an ``initial`` given for the resumed run must be that one."""
    path = directory / RECORD_NAME
    saved = json.loads(path.read_text()) if path.is_file() else None
    if start is not None and (saved is None or saved.get("sha256") != start.digest()):
        raise ConfigError(f"the checkpoint in {directory} belongs to a run started from "
                          f"{'another initial state' if saved else 'the random packing'}; "
                          "resume it without initial=, or use another checkpoint directory")
    return saved


def _real_array(name: str, value: Any, shape: tuple[int, ...], cfg: RunConfig) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"the initial {name} must be an array of numbers") from None
    if arr.shape != shape:
        raise ConfigError(f"the initial {name} have the shape {arr.shape}; the configuration "
                          f"(n = {cfg.n}, dim = {cfg.dim}) needs {shape}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"the initial {name} must be finite")
    return arr


def _snap_diameters(diam: np.ndarray, cfg: RunConfig) -> np.ndarray:
    """Each diameter replaced by the configuration's species it matches; a ConfigError,
    with the mixture the state has, if they are not the configuration's mixture."""
    species = np.asarray(cfg.diameters, float)
    nearest = np.abs(diam[:, None] - species[None, :]).argmin(axis=1)
    close = np.abs(diam - species[nearest]) <= TOLERANCE * species[nearest]
    counts = np.bincount(nearest, minlength=species.size)
    if not close.all() or tuple(int(c) for c in counts) != cfg.counts:
        values, have = np.unique(diam.astype(np.float32), return_counts=True)
        raise ConfigError(
            f"the initial diameters {_mixture(values, have)} are not the configuration's "
            f"mixture {_mixture(species, np.asarray(cfg.counts))}"
            + ("" if values.size > 8 else
               f"; set diameters = {tuple(float(f'{v:.7g}') for v in values)} and "
               f"fractions = {tuple(float(f'{c / diam.size:.7g}') for c in have)}"))
    return species[nearest]


def _mixture(values: np.ndarray, counts: np.ndarray) -> str:
    if values.size > 8:
        return f"({values.size} different values)"
    return ", ".join(f"{int(c)} x {float(v):.7g}" for v, c in zip(values, counts, strict=True))
