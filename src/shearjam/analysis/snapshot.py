"""Pictures of one configuration: particles as disks, coloured, with the contact-force network.

``load_configuration`` reads a run directory (its ``final_state.npz``), an ``.npz`` written by
``RunResult.save`` or the last frame of a ``.gsd`` file. ``draw_snapshot`` draws it in the
flow-gradient plane (x = axis 0 horizontal, y = axis 1 vertical); in D = 3 a slab around a plane
z = const is drawn (or y = const, the flow-vorticity plane, with ``slice_axis=1``), in D = 4 a
slab in axes 2 and 3 both, each sphere as its cross-section with the plane.

Conventions (docs/model.md): positions in [0, L)^D, the image above the box is shifted by +offset
along x. Contact forces are the run's contact law (``md.contact``, its numpy reference);
the particle pressure is p_i = sum_j r_ij . F_ij / (2 D v_i), half of each pair
virial to each partner, so that sum_i p_i v_i = V P_contact (the contact part of the pressure).

Figures use the object API on an Agg canvas (no pyplot, no global backend switch).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle

from shearjam._files import atomic_write
from shearjam.analysis.plots import unit_label
from shearjam.config import RunConfig, sphere_volume
from shearjam.errors import ConfigError, DamagedFileError, ShearjamError
from shearjam.md.geometry import minimum_image

#: Allowed values of ``color_by`` and the colour-bar label of each.
COLOR_LABELS = {
    "speed": unit_label(r"peculiar speed $|\mathbf{u}_i|$", "speed"),
    "pressure": unit_label(r"particle pressure $p_i$", "S"),
    "diameter": unit_label(r"diameter $d_i$", "length"),
    "none": "",
}
COLOR_CHOICES = tuple(COLOR_LABELS)
_CMAPS = {"speed": "viridis", "pressure": "magma", "diameter": "cividis"}
_AXIS_NAMES = tuple(unit_label(f"${axis}$ ({name})", "length") for axis, name in
                    (("x", "flow"), ("y", "gradient"), ("z", "vorticity"), ("w", "neutral")))
#: Artist labels, to find the pieces of a drawn snapshot.
LABEL_PARTICLES = "particles"
LABEL_PARTICLE_IMAGES = "particle images"
LABEL_CONTACTS = "contact forces"
LABEL_CONTACT_IMAGES = "contact forces (images)"
SUFFIXES = (".png", ".pdf")


@dataclass(frozen=True)
class Configuration:
    """One configuration: positions [N, D] in [0, L), peculiar velocities [N, D], diameters [N],
    box side L, Lees-Edwards offset in [0, L), the run's configuration (RunConfig.to_dict(), or
    None when unknown), the step number (None when unknown) and the file it came from."""

    positions: np.ndarray
    velocities: np.ndarray
    diameters: np.ndarray
    box: float
    offset: float
    config: dict[str, Any] | None = None
    step: int | None = None
    source: Path | None = None

    def __post_init__(self) -> None:
        x = np.ascontiguousarray(self.positions, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] not in (2, 3, 4) or x.shape[0] < 1:
            raise ConfigError(f"positions must have shape [N, D] with D in 2, 3, 4; "
                              f"got shape {np.shape(self.positions)}")
        u = np.ascontiguousarray(self.velocities, dtype=np.float64)
        if u.shape != x.shape:
            raise ConfigError(f"velocities must have the shape of positions {x.shape}, "
                              f"got {u.shape}")
        d = np.ascontiguousarray(self.diameters, dtype=np.float64)
        if d.shape != (x.shape[0],) or not np.all(d > 0):
            raise ConfigError(f"diameters must be {x.shape[0]} positive numbers")
        box = float(self.box)
        if not (math.isfinite(box) and box > 0):
            raise ConfigError(f"box must be a positive length, got {self.box!r}")
        object.__setattr__(self, "positions", x)
        object.__setattr__(self, "velocities", u)
        object.__setattr__(self, "diameters", d)
        object.__setattr__(self, "box", box)
        offset = float(np.mod(float(self.offset), box))
        object.__setattr__(self, "offset", 0.0 if offset >= box else offset)

    @property
    def dim(self) -> int:
        return int(self.positions.shape[1])

    @property
    def n(self) -> int:
        return int(self.positions.shape[0])

    @property
    def phi(self) -> float:
        """Volume fraction sum_i v_D(d_i) / L^D of the stored diameters and box."""
        return float(particle_volumes(self.dim, self.diameters).sum() / self.box**self.dim)

    @property
    def rate(self) -> float | None:
        """Shear rate gammadot of the run [1/time], None when the configuration is unknown."""
        return None if self.config is None else float(self.config["rate"])

    @property
    def strain(self) -> float | None:
        """Accumulated strain gammadot t (rate dt step), None when unknown."""
        if self.config is None or self.step is None:
            return None
        return float(self.config["rate"]) * float(self.config["dt"]) * self.step


def particle_volumes(dim: int, diameters: np.ndarray) -> np.ndarray:
    """v_D(d_i) for each diameter [length^D], shape [N]."""
    return sphere_volume(dim, 1.0) * np.asarray(diameters, dtype=np.float64) ** dim


# -- loading ---------------------------------------------------------------------------------
def load_configuration(path: str | Path) -> Configuration:
    """Read a run directory (final_state.npz, else final_state.gsd), an .npz or a .gsd file."""
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"path = {str(p)!r} does not exist; give a run directory, an .npz "
                          "or a .gsd file")
    if p.is_dir():
        for name in ("final_state.npz", "final_state.gsd"):
            if (p / name).is_file():
                return load_configuration(p / name)
        raise ConfigError(f"run directory {str(p)!r} holds neither final_state.npz nor "
                          "final_state.gsd")
    suffix = p.suffix.lower()
    if suffix not in (".npz", ".gsd"):
        raise ConfigError(f"path = {str(p)!r} must be a run directory, a .npz or a .gsd file")
    try:
        conf = _load_npz(p) if suffix == ".npz" else _load_gsd(p)
    except ConfigError:
        raise
    except MemoryError:
        # a garbled header can declare a chunk far larger than the file: a file that small
        # cannot need that much memory, so it is damage, not a machine out of memory
        if p.stat().st_size * 4 >= _physical_memory():
            raise
        raise DamagedFileError(
            f"{p} is damaged: reading its {p.stat().st_size} bytes asked for more memory than "
            "the machine has; draw another file, or the run's other final_state file",
            str(p)) from None
    except Exception as exc:  # truncated, garbled, not an npz/gsd at all
        raise DamagedFileError(
            f"{p} is damaged or not a shearjam configuration ({type(exc).__name__}: {exc}); "
            "draw another file, or the run's other final_state file", str(p)) from None
    n, d = conf.positions.shape if conf.positions.ndim == 2 else (0, 0)
    if d not in (2, 3, 4) or conf.velocities.shape != (n, d) or conf.diameters.shape != (n,) \
            or not np.isfinite(conf.positions).all() or not (conf.box > 0):
        raise DamagedFileError(f"{p} holds an inconsistent configuration (positions "
                               f"{conf.positions.shape}, velocities {conf.velocities.shape}, "
                               f"diameters {conf.diameters.shape}, box {conf.box})", str(p))
    return conf


def _physical_memory() -> float:
    """Bytes of physical memory (inf where the system does not say)."""
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (AttributeError, OSError, ValueError):
        return float("inf")


def _sibling_summary(p: Path) -> dict[str, Any] | None:
    summary = p.parent / "summary.json"
    if not summary.is_file():
        return None
    try:
        data = json.loads(summary.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _config_steps(config: dict[str, Any]) -> int | None:
    """Steps of a finished run of this configuration (equilibration plus measurement)."""
    try:
        return RunConfig.from_dict(dict(config)).total_steps
    except (ConfigError, TypeError, ValueError):
        return None


def _load_npz(p: Path) -> Configuration:
    need = ("positions", "velocities", "diameters", "box", "offset")
    with np.load(p, allow_pickle=False) as data:
        missing = [k for k in need if k not in data.files]
        if missing:
            raise ConfigError(f"{str(p)!r} lacks {', '.join(missing)}; a final-state .npz "
                              f"holds {', '.join(need)} and config")
        config = json.loads(str(data["config"])) if "config" in data.files else None
        arrays = {k: np.array(data[k]) for k in need}
    summary = _sibling_summary(p)
    step = None
    if summary is not None and summary.get("config") == config and "steps" in summary:
        step = int(summary["steps"])
    elif config is not None:
        step = _config_steps(config)
    return Configuration(arrays["positions"], arrays["velocities"], arrays["diameters"],
                         float(arrays["box"]), float(arrays["offset"]), config=config,
                         step=step, source=p)


def _load_gsd(p: Path) -> Configuration:
    import gsd.hoomd

    from shearjam.md.geometry import wrap_positions

    with gsd.hoomd.open(str(p), "r") as traj:
        if len(traj) == 0:
            raise ConfigError(f"GSD file {str(p)!r} holds no frame")
        frame = traj[len(traj) - 1]
    dim = int(frame.configuration.dimensions)
    box_dims = np.asarray(frame.configuration.box, dtype=np.float64)
    box = float(box_dims[0])
    if "lees_edwards/offset" in frame.log:
        offset = float(np.asarray(frame.log["lees_edwards/offset"]).ravel()[0])
    else:
        offset = float(box_dims[3]) * box
    offset = float(np.mod(offset, box))
    x = np.asarray(frame.particles.position, dtype=np.float64)[:, :dim] + 0.5 * box
    x = np.ascontiguousarray(x)
    wrap_positions(x, box, offset, dim)
    vel = frame.particles.velocity
    u = (np.zeros_like(x) if vel is None
         else np.asarray(vel, dtype=np.float64)[:, :dim].copy())
    diam = frame.particles.diameter
    diam = np.ones(len(x)) if diam is None else np.asarray(diam, dtype=np.float64)
    summary = _sibling_summary(p)
    config = summary.get("config") if summary is not None else None
    if config is not None and int(config.get("n", -1)) != len(x):
        config = None
    return Configuration(x, u, diam, box, offset, config=config,
                         step=int(frame.configuration.step), source=p)


def _as_configuration(conf: Configuration | str | Path) -> Configuration:
    return conf if isinstance(conf, Configuration) else load_configuration(conf)


# -- contacts and pressure -------------------------------------------------------------------
@dataclass(frozen=True)
class Contacts:
    """Every overlapping pair once (i < j). i, j [M]; rij = r_i - r_j minimum image [M, D];
    normal force fn [M] (positive = repulsive) [force]; force = F_ij on i from j [M, D]."""

    i: np.ndarray
    j: np.ndarray
    rij: np.ndarray
    fn: np.ndarray
    force: np.ndarray

    def __len__(self) -> int:
        return int(self.i.size)


def _run_config(conf: Configuration) -> RunConfig:
    if conf.config is None:
        raise ConfigError(
            "contact forces need the run's k, eta, delta and rate, which this configuration "
            f"({conf.source}) does not store; load the run directory or its final_state.npz")
    return RunConfig.from_dict(dict(conf.config))


def contact_forces(conf: Configuration) -> Contacts:
    """All contacts and their forces by the run's contact law (its numpy reference)."""
    from shearjam.md.contact import law_for
    from shearjam.md.pairs import neighbor_pairs

    cfg = _run_config(conf)
    law = law_for(cfg)
    if law.history_width(cfg.dim) > 0:
        raise ShearjamError(
            f"contact forces of contact_law = {cfg.contact_law!r} depend on the tangential "
            "springs and rotations of the run, which a configuration file does not store; "
            "only frictionless runs can be analysed contact by contact")
    x, diam, box = conf.positions, conf.diameters, conf.box
    pair_i, pair_j, _ = neighbor_pairs(x, diam, box, conf.offset, 0.05 * float(diam.min()))
    i, j = pair_i.astype(np.int64), pair_j.astype(np.int64)
    dr = minimum_image(x, i, j, box, conf.offset)
    sig = 0.5 * (diam[i] + diam[j])
    keep = np.einsum("ma,ma->m", dr, dr) < sig * sig
    i, j, dr, sig = i[keep], j[keep], dr[keep], sig[keep]
    g = conf.velocities[i] - conf.velocities[j]
    g[:, 0] += cfg.rate * dr[:, 1]
    terms = law.reference(law.params(cfg), dr, g, sig, cfg.tangential_damping)
    return Contacts(i, j, dr, terms.normal_force, terms.force)


def particle_pressure(conf: Configuration, contacts: Contacts | None = None) -> np.ndarray:
    """p_i = sum_j r_ij . F_ij / (2 D v_i) [force / length^(D-1)], shape [N]."""
    c = contact_forces(conf) if contacts is None else contacts
    w = 0.5 * np.einsum("ma,ma->m", c.rij, c.force)
    acc = np.bincount(c.i, w, conf.n) + np.bincount(c.j, w, conf.n)
    return acc / (conf.dim * particle_volumes(conf.dim, conf.diameters))


# -- slicing ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Slice:
    """What is drawn: particle indices [M], in-plane centres [M, 2] in [0, L), drawn diameters
    [M] (cross-sections), the in-plane axes, the sliced axes with their centres and the width."""

    index: np.ndarray
    centers: np.ndarray
    diameters: np.ndarray
    plane: tuple[int, int]
    normal: tuple[int, ...]
    center: tuple[float, ...]
    width: float | None


def slice_configuration(conf: Configuration, slice_axis: int = 2,
                        slice_center: float | Sequence[float] | None = None,
                        slice_width: float | None = None) -> Slice:
    """Particles whose sphere is cut by the plane through ``slice_center`` normal to the sliced
    axes (D = 3: ``slice_axis`` 2 or 1; D = 4: axes 2 and 3) and lies in the slab
    |z - center| < width/2 (default width: the largest diameter, i.e. every cut sphere).
    Each is drawn with its cross-section diameter sqrt(d^2 - 4 |dz|^2). D = 2: everything."""
    dim, box = conf.dim, conf.box
    if dim == 2:
        # a plane picture has nothing to slice: say so rather than ignore the request
        given = [name for name, value, default in (("slice_axis", slice_axis, 2),
                                                   ("slice_center", slice_center, None),
                                                   ("slice_width", slice_width, None))
                 if value != default]
        if given:
            verb = "slices" if len(given) == 1 else "slice"
            raise ConfigError(f"{', '.join(given)} {verb} a configuration of D = 3 or 4; this "
                              f"one is D = 2 and is drawn whole: leave {' and '.join(given)} "
                              f"out")
        return Slice(np.arange(conf.n), conf.positions.copy(), conf.diameters.copy(),
                     (0, 1), (), (), None)
    if dim == 3:
        if slice_axis not in (1, 2):
            raise ConfigError(f"slice_axis must be 2 (x-y plane) or 1 (x-z plane) in D = 3, "
                              f"got {slice_axis!r}")
        normal: tuple[int, ...] = (slice_axis,)
    else:
        if slice_axis != 2:
            raise ConfigError(f"slice_axis must be 2 in D = 4 (the slice is in axes 2 and 3), "
                              f"got {slice_axis!r}")
        normal = (2, 3)
    plane = tuple(a for a in range(dim) if a not in normal)
    if slice_center is None:
        centers_n = [0.5 * box] * len(normal)
    elif np.ndim(slice_center) == 0:
        centers_n = [float(slice_center)] * len(normal)  # type: ignore[arg-type]
    else:
        centers_n = [float(v) for v in slice_center]  # type: ignore[union-attr]
        if len(centers_n) != len(normal):
            raise ConfigError(f"slice_center must be one number or {len(normal)} numbers "
                              f"(one per sliced axis), got {slice_center!r}")
    if not all(math.isfinite(c) for c in centers_n):
        raise ConfigError(f"slice_center must be finite, got {slice_center!r}")
    width = float(conf.diameters.max()) if slice_width is None else slice_width
    if not (isinstance(width, int | float) and math.isfinite(width) and width > 0):
        raise ConfigError(f"slice_width must be a positive length, got {slice_width!r}")
    width = float(width)
    x = conf.positions
    xshift = np.zeros(conf.n)
    dz2 = np.zeros(conf.n)
    inside = np.ones(conf.n, bool)
    for a, c in zip(normal, centers_n, strict=True):
        dz = x[:, a] - c
        wraps = np.floor(dz / box + 0.5)
        dz -= wraps * box
        if a == 1:  # the image at y - wraps L sits at x - wraps offset
            xshift -= wraps * conf.offset
        inside &= np.abs(dz) < 0.5 * width
        dz2 += dz * dz
    cut = 0.25 * conf.diameters**2 - dz2
    keep = np.flatnonzero(inside & (cut > 0))
    centers = x[keep][:, list(plane)]
    centers[:, 0] = np.mod(centers[:, 0] + xshift[keep], box)
    centers[centers[:, 0] >= box, 0] = 0.0
    return Slice(keep, centers, 2.0 * np.sqrt(cut[keep]), plane, normal,  # type: ignore[arg-type]
                 tuple(float(np.mod(c, box)) for c in centers_n), width)


def _periodic_images(centers: np.ndarray, radii: np.ndarray, box: float,
                     offset: float) -> tuple[np.ndarray, np.ndarray]:
    """Images (source index [K], centres [K, 2]) of disks that reach into the box [0, L]^2
    from outside; the vertical shift by L moves x by the offset (0 outside the x-y plane)."""
    src, pos = [], []
    for sy in (-1, 0, 1):
        xs = np.mod(centers[:, 0] + sy * offset, box)
        ys = centers[:, 1] + sy * box
        for sx in (-1, 0, 1):
            if sy == 0 and sx == 0:
                continue
            xx = xs + sx * box
            ok = ((xx > -radii) & (xx < box + radii) & (ys > -radii) & (ys < box + radii))
            idx = np.flatnonzero(ok)
            src.append(idx)
            pos.append(np.column_stack([xx[idx], ys[idx]]))
    return np.concatenate(src), np.concatenate(pos).reshape(-1, 2)


# -- drawing ---------------------------------------------------------------------------------
def _title(conf: Configuration, sl: Slice) -> str:
    parts = [f"D = {conf.dim}", f"N = {conf.n}", rf"$\phi$ = {conf.phi:.4f}"]
    if conf.rate is not None:
        parts.append(rf"$\dot\gamma$ = {conf.rate:.3g}")
    strain = conf.strain
    if strain is not None:
        parts.append(rf"strain $\gamma$ = {strain:.4g}")
    parts.append(f"LE offset = {conf.offset:.4g}")
    title = ", ".join(parts)
    if sl.normal:
        names = ", ".join(f"{'xyzw'[a]} = {c:.3g}" for a, c in zip(sl.normal, sl.center,
                                                                       strict=True))
        title += (f"\nslice {names} (width {sl.width:.3g}): {sl.index.size} particles cut by "
                  "the plane")
    return title


def _norm(values: np.ndarray) -> Normalize:
    if values.size == 0:
        return Normalize(0.0, 1.0)
    lo, hi = float(values.min()), float(values.max())
    if hi <= lo:
        pad = abs(lo) * 1e-3 or 1.0
        lo, hi = lo - pad, hi + pad
    return Normalize(lo, hi)


def draw_snapshot(conf: Configuration | str | Path, color_by: str = "speed",
                  forces: bool = False, slice_axis: int = 2,
                  slice_center: float | Sequence[float] | None = None,
                  slice_width: float | None = None, ax: Axes | None = None, *,
                  images: bool = True, force_width: float = 3.0) -> Figure:
    """Draw a configuration as disks of their true (or cross-section) diameters, in data units.

    color_by: "speed" (|u|, peculiar), "pressure" (p_i, see module docstring), "diameter" or
        "none"; a colour bar names the quantity.
    forces: also draw the contact-force network, a segment from each centre towards its
        partner's minimum image (and from the partner's side where it leaves the box), of width
        force_width * |F_n| / max |F_n| points.
    slice_axis, slice_center, slice_width: the slab drawn in D = 3, 4 (``slice_configuration``).
    images: also draw the periodic (Lees-Edwards shifted) images of disks that cross the box
        edge, and clip everything to the box.
    ax: Axes to draw into (a new Agg Figure when None). Returns the Figure.
    """
    conf = _as_configuration(conf)
    if color_by not in COLOR_LABELS:
        raise ConfigError(f"color_by must be one of {', '.join(COLOR_CHOICES)}; "
                          f"got {color_by!r}")
    if not (isinstance(force_width, int | float) and force_width > 0):
        raise ConfigError(f"force_width must be a positive line width in points, "
                          f"got {force_width!r}")
    sl = slice_configuration(conf, slice_axis, slice_center, slice_width)
    contacts = contact_forces(conf) if (forces or color_by == "pressure") else None
    if ax is None:
        fig = Figure(figsize=(6.4 if color_by == "none" else 7.4, 6.4), layout="constrained")
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
    else:
        fig = ax.figure  # type: ignore[assignment]
    box = conf.box
    plane_offset = conf.offset if sl.plane == (0, 1) else 0.0
    outline = Rectangle((0.0, 0.0), box, box, fill=False, edgecolor="black", linewidth=1.0,
                        zorder=4)
    ax.add_patch(outline)

    values: np.ndarray | None
    if color_by == "speed":
        values = np.linalg.norm(conf.velocities, axis=1)[sl.index]
    elif color_by == "pressure":
        values = particle_pressure(conf, contacts)[sl.index]
    elif color_by == "diameter":
        values = conf.diameters[sl.index]
    else:
        values = None
    alpha = 0.75 if forces else 1.0
    style: dict[str, Any] = {"edgecolor": "black", "linewidth": 0.3, "alpha": alpha,
                             "zorder": 1}
    if values is None:
        style["facecolor"] = "lightgray"
    else:
        style.update(cmap=colormaps[_CMAPS[color_by]], norm=_norm(values))
    radii = 0.5 * sl.diameters
    disks = PatchCollection([Circle((cx, cy), r) for (cx, cy), r in zip(sl.centers, radii,
                                                                         strict=True)],
                            label=LABEL_PARTICLES, **style)
    if values is not None:
        disks.set_array(values)
    ax.add_collection(disks)
    clipped = [disks]
    if images:
        src, pos = _periodic_images(sl.centers, radii, box, plane_offset)
        ghosts = PatchCollection([Circle((cx, cy), r) for (cx, cy), r in zip(pos, radii[src],
                                                                             strict=True)],
                                 label=LABEL_PARTICLE_IMAGES, **style)
        if values is not None:
            ghosts.set_array(values[src])
        ax.add_collection(ghosts)
        clipped.append(ghosts)

    if forces and contacts is not None:
        clipped += _draw_contacts(ax, conf, sl, contacts, force_width)
    if images:
        for artist in clipped:
            artist.set_clip_path(outline)
    if values is not None:
        fig.colorbar(disks, ax=ax, label=COLOR_LABELS[color_by], shrink=0.85)

    pad = 0.02 * box if images else 0.5 * float(conf.diameters.max()) + 0.02 * box
    ax.set_xlim(-pad, box + pad)
    ax.set_ylim(-pad, box + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(_AXIS_NAMES[sl.plane[0]])
    ax.set_ylabel(_AXIS_NAMES[sl.plane[1]])
    ax.set_title(_title(conf, sl), fontsize="medium")
    return fig


def _draw_contacts(ax: Axes, conf: Configuration, sl: Slice, contacts: Contacts,
                   force_width: float) -> list[LineCollection]:
    """Add the contact network among the drawn particles; returns its two LineCollections."""
    where = np.full(conf.n, -1)
    where[sl.index] = np.arange(sl.index.size)
    both = (where[contacts.i] >= 0) & (where[contacts.j] >= 0)
    a, b = where[contacts.i[both]], where[contacts.j[both]]
    vec = contacts.rij[both][:, list(sl.plane)]
    mag = np.abs(contacts.fn[both])
    top = float(mag.max()) if mag.size else 0.0
    widths = force_width * mag / top if top > 0 else np.full(mag.size, 0.5)
    start = sl.centers[a]
    end = start - vec
    segments = np.stack([start, end], axis=1)
    box = conf.box
    out = np.any((end < 0.0) | (end >= box), axis=1)
    mirror = np.stack([sl.centers[b[out]], sl.centers[b[out]] + vec[out]], axis=1)
    style = {"colors": "tab:red", "capstyle": "round", "zorder": 3}
    lines = LineCollection(list(segments), linewidths=widths, label=LABEL_CONTACTS, **style)
    ghosts = LineCollection(list(mirror), linewidths=widths[out], label=LABEL_CONTACT_IMAGES,
                            **style)
    ax.add_collection(lines)
    ax.add_collection(ghosts)
    return [lines, ghosts]


#: resolutions of a written snapshot, dots per inch (1200 dpi makes a 9000 x 7700 pixel PNG)
DPI_RANGE = (10, 1200)


def save_snapshot(conf: Configuration | str | Path, out_path: str | Path, *, dpi: int = 150,
                  **kw: Any) -> Path:
    """Draw (``draw_snapshot`` keywords) and write a .png or .pdf chosen by the suffix."""
    lo, hi = DPI_RANGE
    if isinstance(dpi, bool) or not isinstance(dpi, int | np.integer) or not lo <= dpi <= hi:
        raise ConfigError(f"dpi must be an integer in [{lo}, {hi}], got {dpi!r}")
    out = Path(out_path)
    if out.suffix.lower() not in SUFFIXES:
        raise ConfigError(f"out_path must end in {' or '.join(SUFFIXES)}, got {str(out)!r}")
    if kw.get("ax") is not None:
        raise ConfigError("save_snapshot draws its own figure; ax must not be given")
    fig = draw_snapshot(conf, **kw)
    out.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(out, lambda tmp: fig.savefig(tmp, dpi=dpi,
                                                     format=out.suffix.lower()[1:]))
