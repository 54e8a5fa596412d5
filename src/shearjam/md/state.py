"""The state of a run in progress: every array the kernels advance, and its schedule.

``EngineState`` is the host copy of a run (numpy arrays; a backend may hold its own copy
elsewhere and syncs into this one), what checkpoints save and restore and what the results
are computed from. The driver (``engine``), the backends and ``checkpoint`` share it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from shearjam import model
from shearjam.config import EngineSettings, RunConfig
from shearjam.md import friction as fr
from shearjam.md import integrator as itg
from shearjam.md.geometry import shift_table, wrap_positions
from shearjam.md.integrator import list_offset, offset_at
from shearjam.units import AXES

if TYPE_CHECKING:
    from shearjam.md.backend import Backend

def record_width(cfg: RunConfig) -> int:
    """Columns of the records of a run of ``cfg`` in this version's layout: the inertial
    one, with a bath its column, with rotations the friction columns, and last the kinetic
    part of the pressure tensor (``integrator.kinetic_slot``)."""
    if model.has_rotations(cfg.contact_law):
        return itg.n_observables(cfg.dim, rotations=True)
    return itg.n_observables(cfg.dim, bath=cfg.dynamics != "inertial")


def record_columns(cfg: RunConfig, kinetic: bool = True) -> list[str]:
    """The names of the record columns of a run of ``cfg``, placed by the column offsets
    themselves (``integrator.OBS_*``, ``obs_bath``, ``integrator.FR_*``, ``kinetic_slot``), so
    that they cannot disagree with the layout (checkpoints record them); without
    ``kinetic``, the layout of a run resumed from before the kinetic part."""
    d = cfg.dim
    width = record_width(cfg)
    names = [""] * (width if kinetic else width - d * d)
    tensor = [f"{a}{b}" for a in AXES[:d] for b in AXES[:d]]
    for slot, name in ((itg.OBS_T, "T"), (itg.OBS_DIS, "dissipation"), (itg.OBS_Z, "Z"),
                       (itg.OBS_EPOT, "epot"), (itg.OBS_ZNR, "Z_nr"),
                       (itg.OBS_MAX_OVERLAP, "max_overlap"), (itg.OBS_S, "S")):
        names[slot] = name
    for q, ab in enumerate(tensor):
        names[itg.OBS_P + q] = f"pressure_tensor_{ab}"
    if model.has_rotations(cfg.contact_law):
        col = itg.obs_friction(d)
        for slot, name in ((itg.FR_SLIDING, "sliding_fraction"), (itg.FR_OMEGA, "omega_z"),
                           (itg.FR_POWER, "power")):
            names[col + slot] = name
    elif cfg.dynamics != "inertial":
        names[itg.obs_bath(d)] = "bath_dissipation"
    if kinetic:
        slot = itg.kinetic_slot(width, width, d)
        for q, ab in enumerate(tensor):
            names[slot + q] = f"pressure_tensor_kinetic_{ab}"
    assert all(names), f"record columns without a name: {names}"
    return names


#: the arrays of an EngineState, as checkpoints save them
STATE_ARRAYS = ("x", "u", "f", "upred", "x_ref", "diam", "outer_nbr", "outer_image", "outer_count",
           "pair_i", "pair_j", "pair_image", "istate", "fstate", "acc", "records",
           "record_steps")


@dataclass
class Schedule:
    """Step counts of a run: both phases are whole numbers of records."""

    sample_every: int
    per_record: int
    equil_steps: int
    measure_steps: int

    @classmethod
    def for_config(cls, cfg: RunConfig, max_records: int) -> Schedule:
        se = cfg.sample_every
        n_meas = math.ceil(cfg.measure_steps / se)
        per_record = max(1, math.ceil(n_meas / max_records))
        block = se * per_record
        return cls(se, per_record, math.ceil(cfg.equil_steps / block) * block,
                   math.ceil(cfg.measure_steps / block) * block)

    @property
    def total_steps(self) -> int:
        return self.equil_steps + self.measure_steps

    @property
    def n_records(self) -> int:
        return self.total_steps // (self.sample_every * self.per_record)


@dataclass
class EngineState:
    """Everything that defines a run in progress (arrays named in ``STATE_ARRAYS``)."""

    config: RunConfig
    settings: EngineSettings
    schedule: Schedule
    box: float
    x: np.ndarray  # positions [N, D], in [0, L) at the list build, unwrapped since
    u: np.ndarray  # peculiar velocities [N, D]
    f: np.ndarray  # forces of the last step [N, D]
    upred: np.ndarray  # predicted velocities used by the dashpot [N, D]
    x_ref: np.ndarray  # positions at the short-list build [N, D]
    diam: np.ndarray  # diameters [N]
    outer_nbr: np.ndarray  # Verlet list (half) [N, capacity] uint32
    outer_image: np.ndarray  # image code of each pair of it [N, capacity] uint8
    outer_count: np.ndarray  # its pairs per particle [N] int32
    pair_i: np.ndarray  # short list the forces use, flat: first of each pair [room] uint32
    pair_j: np.ndarray  # second of each pair (> pair_i) [room] uint32
    pair_image: np.ndarray  # image codes [room] uint8; istate[I_NPAIRS] of them current
    istate: np.ndarray  # integer state, integrator.I_*
    fstate: np.ndarray  # float state, integrator.F_*
    acc: np.ndarray  # open record accumulator [n_observables]
    records: np.ndarray  # [n_records, n_observables]
    record_steps: np.ndarray  # step at the end of each record [n_records]
    # frictional runs only (``md.friction``; None otherwise): angular velocities, predicted
    # ones and torques [N, R] (R = 1 in D = 2, 3 in D = 3), the tangential spring of each
    # Verlet entry [N, capacity, D]
    omega: np.ndarray | None = None
    omega_pred: np.ndarray | None = None
    torque: np.ndarray | None = None
    history: np.ndarray | None = None
    fire_iterations: int = 0
    # strain at step 0, in [0, 1): 0 for a run from a fresh packing, the final strain (mod 1)
    # of the run it continues otherwise (``engine.continue_state``)
    strain0: float = 0.0
    wall_s: float = 0.0  # timed stepping wall time so far, all sessions of the run
    timed_steps: int = 0  # steps in wall_s (the first chunk of a session compiles: not timed)
    # the step this session began at: 0 for a run from its start, the checkpoint's step for a
    # resumed one (set by ``checkpoint.load``, not saved)
    resumed_from_step: int = 0
    scratch: dict[str, np.ndarray] = field(default_factory=dict)
    backend: Backend | None = field(default=None, repr=False)  # set by start_backend

    @property
    def step(self) -> int:
        return int(self.istate[itg.I_STEP])

    @property
    def frictional(self) -> bool:
        """Whether the run has rotations and contact history (``md.friction``)."""
        return model.has_rotations(self.config.contact_law)

    @property
    def kinetic_slot(self) -> int:
        """Column of the records' kinetic part of the pressure tensor; -1 in a run resumed
        from a checkpoint written without it (``integrator.kinetic_slot``)."""
        return itg.kinetic_slot(self.acc.shape[0], record_width(self.config), self.config.dim)

    def array_names(self) -> tuple[str, ...]:
        """The names of the arrays that make up this state (checkpoints save them)."""
        return STATE_ARRAYS + (fr.FRICTION_ARRAYS if self.frictional else ())

    def arrays(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in self.array_names()}

    def inertia(self) -> np.ndarray:
        """Moments of inertia I_i = c m d_i^2 [N] (c: ``config.moment_of_inertia_factor``)."""
        from shearjam.config import moment_of_inertia_factor

        return moment_of_inertia_factor(self.config.dim) * self.config.mass * self.diam**2

    def lists(self) -> tuple[np.ndarray, ...]:
        """The Verlet list, the room for the short list and the bounds of its parts for the
        threads (``integrator.advance``), as the kernels take them."""
        segments = self.scratch.get("segments")
        if segments is None:  # one thread
            segments = np.zeros(3, np.int64)
        return (self.outer_nbr, self.outer_image, self.outer_count, self.pair_i, self.pair_j,
                self.pair_image, segments)

    def pairs(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The current short list: (pair_i, pair_j, pair_image) views."""
        n = int(self.istate[itg.I_NPAIRS])
        return self.pair_i[:n], self.pair_j[:n], self.pair_image[:n]

    def offset(self) -> float:
        """Lees-Edwards offset at the current step, in [0, L)."""
        cfg = self.config
        return float(offset_at(self.step, cfg.dt, cfg.rate, self.box, self.strain0))

    def wrapped_positions(self) -> np.ndarray:
        """A copy of the positions mapped into [0, L)^D through the Lees-Edwards boundaries."""
        x = self.x.copy()
        wrap_positions(x, self.box, self.offset(), self.config.dim)
        return x

    def image_shifts(self) -> np.ndarray:
        """The image-code shift table of the current lists at the current step."""
        cfg = self.config
        return shift_table(self.box, list_offset(self.step, int(self.istate[itg.I_BUILD]),
                                                 cfg.dt, cfg.rate, self.box, self.strain0),
                           cfg.dim)

    def flow(self) -> itg.StepParams:
        """Time step, shear and box as the kernels take them (``integrator.StepParams``)."""
        cfg = self.config
        return itg.StepParams(cfg.dt, cfg.rate, cfg.mass, self.box, cfg.zeta, self.strain0)
