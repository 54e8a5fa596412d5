"""The same state point in LAMMPS: input deck, data file, run, and a side-by-side comparison.

For a ``RunConfig`` this module writes a LAMMPS data file holding shearjam's initial state
for that configuration and seed (the FIRE-relaxed packing of ``md.initial``: positions,
diameters, masses, box, and the linear streaming profile of the velocities) and an input
deck that shears it with the same model in the same units (docs/crosscheck.md has the
command mapping):

- contact force: ``pair_style granular`` with ``hooke k eta`` (Delta = 1) or
  ``hertz k/sqrt(R_eff) eta`` per pair of species (Delta = 3/2: LAMMPS's Hertz law is
  k_N sqrt(R_eff) delta^(3/2)), ``damping velocity`` (the constant dashpot eta), no
  tangential force (``tangential linear_nohistory 0 0``; with tangential damping
  ``linear_nohistory 1 1e20``), ``limit_damping`` for the clamp;
- Lees-Edwards boundaries and the SLLOD equations: a triclinic box tilted by ``fix deform
  xy erate rate remap v``, ``fix nve`` on the lab velocities, which start on the streaming
  profile. For planar shear the SLLOD equations written with the lab velocity
  v = u + rate y e_x are Newton's equations, m dv/dt = F (Evans & Morriss 1984), so this is
  the same dynamics without a thermostat;
- observables: ``compute temp/deform`` with ``extra/dof 0`` (T = sum m u^2 / (D N), the
  peculiar velocities), ``compute pressure`` with that temperature (S = -P_xy,
  P = tr P / D), ``compute contact/atom`` summed (Z = 2 N_c / N), and with a frictional law
  the mean spin about z, ``compute property/atom omegaz`` averaged (shearjam's omega_z).

With LAMMPS importable (``pip install ".[lammps]"`` from a checkout), ``run_lammps`` runs the deck
through the ``lammps`` Python module and ``compare`` runs both codes and takes the
steady-state means and errors of both with shearjam's own statistics (``md.stats``).

Units throughout: m = sigma0 = eta = 1 unless changed (``units lj`` in LAMMPS with the
same numbers); lengths in sigma0, time in m/eta, T in m sigma0^2/tau^2, stresses in
force/length^(D-1).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from shearjam import model
from shearjam._version import __version__
from shearjam.config import EngineSettings, RunConfig
from shearjam.errors import ConfigError, ShearjamError
from shearjam.md.stats import Estimate, block_estimate

#: file names inside a cross-check directory
DATA_FILE = "shearjam.data"
DECK_FILE = "in.shearjam"
SERIES_FILE = "lammps_series.txt"
LOG_FILE = "log.lammps"
#: the observables compared, in table order (``observables`` adds a frictional law's)
OBSERVABLES = ("T", "S", "P", "Z")
#: what a law with rotations adds: the mean angular velocity about z [1/time]
SPIN_OBSERVABLES = ("omega_z",)


def observables(cfg: RunConfig) -> tuple[str, ...]:
    """The observables compared at ``cfg``: OBSERVABLES, with rotations SPIN_OBSERVABLES."""
    return OBSERVABLES + (SPIN_OBSERVABLES if model.has_rotations(cfg.contact_law) else ())
#: Verlet skin of the LAMMPS neighbour list [sigma0]: speed only, as shearjam's skin
LAMMPS_SKIN = 0.2
#: contact exponents with an exact LAMMPS normal model: 1 (hooke) and 3/2 (hertz)
MAPPED_DELTAS = (1.0, 1.5)
#: friction coefficient of the tangential dashpot: a Coulomb cap mu |F_n| that never binds
TANGENTIAL_MU = 1e20
#: LAMMPS's tangential model of each mapped contact law: none (the frictionless law), the
#: linear spring with history (Cundall-Strack), Mindlin's (stiffness k_t a, a = sqrt(R_eff
#: delta) the radius of the Hertz contact)
TANGENTIAL_MODELS = {"power_law": "linear_nohistory", "frictional": "linear_history",
                     "hertz_mindlin": "mindlin"}
#: how to get the optional dependency
INSTALL_HINT = ('pip install ".[lammps]" from a checkout of shearjam, or the wheel with the '
                'extra (the PyPI packages lammps and mpich)')


class LammpsUnavailable(ShearjamError):
    """The ``lammps`` Python module (optional extra ``shearjam[lammps]``) cannot be loaded."""


class LammpsFailed(ShearjamError):
    """LAMMPS stopped with an error; the message holds it and the path of the log."""


def check_mappable(cfg: RunConfig) -> None:
    """Refuse, naming the option, a configuration LAMMPS cannot reproduce exactly."""
    refused = []
    if cfg.contact_law not in TANGENTIAL_MODELS:
        refused.append(f"contact_law = {cfg.contact_law!r} (the deck maps "
                       f"{', '.join(TANGENTIAL_MODELS)})")
    elif model.has_rotations(cfg.contact_law) and cfg.eta_t != 0.0:
        if cfg.slide_rule != "spring_dashpot":
            refused.append(
                f"eta_t = {cfg.eta_t!r} with contact_law = {cfg.contact_law!r} and slide_rule "
                f"= {cfg.slide_rule!r} (a sliding spring carries the whole Coulomb force by "
                "this rule, the force less its dashpot in LAMMPS: choose slide_rule = "
                "'spring_dashpot', LAMMPS's rule, or eta_t = 0)")
        if cfg.eta == 0.0:
            refused.append(f"eta_t = {cfg.eta_t!r} with eta = 0 (LAMMPS's tangential dashpot "
                           "is a multiple of the normal one)")
    if cfg.dim == 4:
        refused.append("dim = 4 (LAMMPS simulates D = 2 and 3 only)")
    if cfg.delta not in MAPPED_DELTAS:
        refused.append(f"delta = {cfg.delta!r} (LAMMPS's granular normal models give "
                       "Delta = 1, hooke, and Delta = 1.5, hertz, only)")
    if cfg.tangential_damping and cfg.clamp:
        refused.append("clamp = true with tangential_damping = true (LAMMPS caps the "
                       "tangential dashpot by mu |F_n|, which is zero where the clamp acts)")
    if cfg.dynamics != "inertial":
        refused.append(f"dynamics = {cfg.dynamics!r} (the bath drag of shearjam acts on the "
                       "peculiar velocity; fix viscous drags the lab velocity)")
    if cfg.exclude_rattlers:
        refused.append("exclude_rattlers = true (LAMMPS has no rattler-free coordination "
                       "number)")
    if cfg.rate <= 0.0:
        refused.append("rate = 0 (the cross-check compares sheared steady states; rate must "
                       "be in (0, 1])")
    if refused:
        raise ConfigError("the LAMMPS cross-check cannot map " + "; ".join(refused))


def species_of(cfg: RunConfig, diameters: np.ndarray) -> np.ndarray:
    """LAMMPS atom type (1-based species index of ``cfg.diameters``) of each particle."""
    index = {d: s for s, d in reversed(list(enumerate(cfg.diameters)))}
    return np.array([index[float(d)] + 1 for d in diameters], np.int64)


def pair_coeff_lines(cfg: RunConfig) -> list[str]:
    """``pair_coeff`` commands for every pair of species (types i <= j).

    Delta = 1: F_n = k delta - eta v_n exactly (``hooke``). Delta = 3/2: LAMMPS's ``hertz``
    force is k_N sqrt(R_eff) delta^(3/2) with R_eff = R_i R_j / (R_i + R_j) (radii), so
    k_N = k / sqrt(R_eff) per pair of species gives shearjam's k delta^(3/2). The clamp
    max(k delta^Delta - eta g_n, 0) is LAMMPS's ``limit_damping``. Tangential damping,
    -eta g_t, is ``linear_nohistory`` with damping multiplier 1 and a Coulomb cap mu |F_n|
    that never binds (mu = TANGENTIAL_MU); with ``fix nve`` the particles do not rotate, so
    the contact-point velocity is g_t.

    The frictional laws: ``frictional`` is ``linear_history kt x_t mu``, the spring-dashpot
    -kt xi - eta_t v_t capped at mu |F_n|, with the damping multiplier x_t = eta_t / eta
    (LAMMPS's tangential dashpot is x_t times the normal one, constant with ``damping
    velocity``); ``hertz_mindlin`` is ``mindlin kt/sqrt(R_eff) x_t mu``, whose stiffness
    k_t a with a = sqrt(R_eff delta) is shearjam's kt delta^(1/2). LAMMPS resets a sliding
    spring so that spring and dashpot carry the Coulomb force: shearjam's
    ``slide_rule = "spring_dashpot"`` (with eta_t = 0 both rules are one; ``check_mappable``).
    """
    law = TANGENTIAL_MODELS[cfg.contact_law]
    radii = [0.5 * d for d in cfg.diameters]
    lines = []
    for i, ri in enumerate(radii):
        for j in range(i, len(radii)):
            root_r = math.sqrt(ri * radii[j] / (ri + radii[j]))
            if cfg.delta == 1.0:
                normal, kn = "hooke", cfg.k
            else:
                normal, kn = "hertz", cfg.k / root_r
            if law == "linear_nohistory":
                tangential = f"1.0 {TANGENTIAL_MU!r}" if cfg.tangential_damping else "0.0 0.0"
            else:
                kt = cfg.kt if law == "linear_history" else cfg.kt / root_r
                xt = cfg.eta_t / cfg.eta if cfg.eta_t else 0.0
                tangential = f"{kt!r} {xt!r} {cfg.mu!r}"
            lines.append(f"pair_coeff {i + 1} {j + 1} {normal} {kn!r} {cfg.eta!r} "
                         f"tangential {law} {tangential} damping velocity"
                         + (" limit_damping" if cfg.clamp else ""))
    return lines


def write_data(path: Path, cfg: RunConfig, positions: np.ndarray, diameters: np.ndarray,
               box: float, velocities: np.ndarray, spins: np.ndarray | None = None) -> None:
    """A LAMMPS data file (``atom_style sphere``, triclinic box with zero tilt).

    Numbers are written as the shortest decimals that read back as the same float64
    (``repr``), so LAMMPS reads exactly the values of shearjam. The density column is a
    placeholder: the deck sets every mass to ``cfg.mass`` with ``set group all mass``
    (shearjam's masses do not depend on diameter). velocities are lab-frame [N, D], spins
    the angular velocities [N, R] of a frictional state (R = 1 in D = 2: about z; default
    zero).
    """
    n, d = positions.shape
    types = species_of(cfg, diameters)
    z_lo, z_hi = (-0.5, 0.5) if d == 2 else (0.0, box)  # 2D: a unit slab around z = 0
    lines = [
        f"LAMMPS data file written by shearjam {__version__}: D = {d}, N = {n}, "
        f"phi = {cfg.phi!r}, seed = {cfg.seed}",
        "",
        f"{n} atoms",
        f"{len(cfg.diameters)} atom types",
        "",
        f"0.0 {_num(box)} xlo xhi",
        f"0.0 {_num(box)} ylo yhi",
        f"{_num(z_lo)} {_num(z_hi)} zlo zhi",
        "0.0 0.0 0.0 xy xz yz",
        "",
        "Atoms # sphere",
        "",
    ]
    for i in range(n):
        z = positions[i, 2] if d == 3 else 0.0
        lines.append(f"{i + 1} {types[i]} {_num(diameters[i])} 1.0 "
                     f"{_num(positions[i, 0])} {_num(positions[i, 1])} {_num(z)}")
    lines += ["", "Velocities", ""]
    omega = np.zeros((n, 3))
    if spins is not None:  # D = 2: the z component only
        omega[:, 3 - spins.shape[1]:] = spins
    for i in range(n):
        vz = velocities[i, 2] if d == 3 else 0.0
        lines.append(f"{i + 1} {_num(velocities[i, 0])} {_num(velocities[i, 1])} {_num(vz)} "
                     + " ".join(_num(w) for w in omega[i]))
    path.write_text("\n".join(lines) + "\n")


def _num(x: float) -> str:
    """Shortest decimal that reads back as the same float64."""
    return repr(float(x))


def read_data(path: Path) -> dict[str, np.ndarray | float]:
    """Box side, atom types, diameters, positions [N, 3] and velocities [N, 3] of a data
    file written by ``write_data`` (rows in atom-ID order)."""
    text = Path(path).read_text().splitlines()
    box = float(next(line for line in text if line.endswith("xlo xhi")).split()[1])
    start = text.index("Atoms # sphere") + 2
    vstart = text.index("Velocities") + 2
    atoms = np.array([line.split() for line in text[start:vstart - 3]], float)
    vel = np.array([line.split() for line in text[vstart:] if line.strip()], float)
    atoms = atoms[np.argsort(atoms[:, 0])]
    vel = vel[np.argsort(vel[:, 0])]
    return {"box": box, "types": atoms[:, 1].astype(np.int64), "diameters": atoms[:, 2],
            "positions": atoms[:, 4:7], "velocities": vel[:, 1:4]}


def setup_commands(cfg: RunConfig, dt: float) -> list[str]:
    """The LAMMPS commands that read DATA_FILE and define the model, the shear, the
    integrator and the computes ``tpec`` (T), ``ppec`` (pressure tensor with the peculiar
    kinetic part) and the variables ``S`` and ``Z``; nothing is run yet."""
    d, n = cfg.dim, cfg.n
    plane = ["fix plane all enforce2d"] if d == 2 else []
    return [
        f"# shearjam {__version__} cross-check: D = {d}, N = {n}, phi = {cfg.phi!r}, "
        f"rate = {cfg.rate!r}, Delta = {cfg.delta!r}, k = {cfg.k!r}, eta = {cfg.eta!r}, "
        f"m = {cfg.mass!r}, seed = {cfg.seed}",
        "# the model and the command mapping: docs/crosscheck.md of shearjam",
        "units lj",
        f"dimension {d}",
        "boundary p p p",
        "atom_style sphere",
        "comm_modify vel yes",  # the dashpot needs the velocities of ghost atoms
        f"read_data {DATA_FILE}",
        f"set group all mass {cfg.mass!r}",
        "pair_style granular",
        *pair_coeff_lines(cfg),
        f"neighbor {LAMMPS_SKIN!r} bin",
        "neigh_modify delay 0 every 1 check yes",
        f"timestep {dt!r}",
        # Lees-Edwards: the image above moves at +rate L and is shifted by the tilt xy;
        # remap v adds -+ rate L to the x velocity of an atom crossing the y boundary
        f"fix shear all deform 1 xy erate {cfg.rate!r} remap v flip yes",
        # rotations with the frictional laws: the moment of inertia of a disk or a sphere
        ("fix integrate all nve" if not model.has_rotations(cfg.contact_law)
         else f"fix integrate all nve/sphere{' disc' if d == 2 else ''}"),
        *plane,
        # peculiar velocities u = v - rate (y - ylo) e_x; T = sum m u^2 / (D N)
        "compute tpec all temp/deform",
        "compute_modify tpec extra/dof 0",
        "compute ppec all pressure tpec",
        "compute contacts all contact/atom",
        "compute ncontacts all reduce sum c_contacts",
        "variable S equal -c_ppec[4]",
        f"variable Z equal c_ncontacts/{n}",
        *(["compute spin all property/atom omegaz", "compute meanspin all reduce ave c_spin"]
          if model.has_rotations(cfg.contact_law) else []),
        "thermo_style custom step c_tpec v_S c_ppec v_Z",
        "thermo_modify norm no",
    ]


def deck_text(cfg: RunConfig, dt: float, equil_steps: int, measure_steps: int,
              sample_every: int) -> str:
    """The LAMMPS input deck: ``setup_commands``, then one run of ``equil_steps`` +
    ``measure_steps`` steps of ``dt`` that writes T, S, P, Z every ``sample_every`` steps of
    the measured phase to SERIES_FILE (instantaneous values, as shearjam's measurements).

    One run command, not two: the setup of every run recomputes the forces, with the
    dashpot at the full-step velocities instead of those of the step (and with no shear
    rate at all for a 'run 0', see docs/crosscheck.md).
    """
    lines = [
        *setup_commands(cfg, dt),
        f"thermo {max(1, (equil_steps + measure_steps) // 20)}",
        f"fix series all ave/time {sample_every} 1 {sample_every} c_tpec v_S c_ppec v_Z"
        + (" c_meanspin" if model.has_rotations(cfg.contact_law) else "") + " "
        f"start {equil_steps + 1} file {SERIES_FILE} format ' %.17g'",
        f"run {equil_steps + measure_steps}",
    ]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class LammpsInputs:
    """The files of a cross-check: data file, deck, and the series file the deck writes."""

    directory: Path
    data: Path
    deck: Path
    series: Path
    dt: float
    equil_steps: int
    measure_steps: int


def lammps_schedule(cfg: RunConfig, dt: float) -> tuple[int, int, int]:
    """(transient steps, measured steps, steps between measurements) at LAMMPS's ``dt``:
    the strains of ``cfg``, and measurements at the same time interval as shearjam's
    (sample_every steps of cfg.dt)."""
    every = max(1, round(cfg.sample_every * cfg.dt / dt))
    equil = math.ceil(cfg.equil_strain / (cfg.rate * dt))
    measure = max(math.ceil(cfg.strain / (cfg.rate * dt)), every)
    return equil, math.ceil(measure / every) * every, every


def write_inputs(cfg: RunConfig, directory: str | Path, dt: float | None = None) -> LammpsInputs:
    """Write the data file and deck of ``cfg`` into ``directory`` (created if needed).

    The configuration is shearjam's initial state for ``cfg`` and its seed (the relaxed
    packing, ``md.initial.random_packing``), with peculiar velocities zero: lab velocities
    rate * y along x (LAMMPS's streaming profile is zero at ylo = 0, shearjam's at L/2; a
    uniform x velocity has no effect on the dynamics). dt: LAMMPS's time step [m/eta]
    (default cfg.dt).
    """
    from shearjam.md.initial import random_packing

    check_mappable(cfg)
    dt = cfg.dt if dt is None else _check_dt(cfg, dt)
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    packing = random_packing(cfg)
    velocities = np.zeros_like(packing.positions)
    velocities[:, 0] = cfg.rate * packing.positions[:, 1]
    write_data(out / DATA_FILE, cfg, packing.positions, packing.diameters, packing.box,
               velocities)
    equil, measure, every = lammps_schedule(cfg, dt)
    (out / DECK_FILE).write_text(deck_text(cfg, dt, equil, measure, every))
    return LammpsInputs(out, out / DATA_FILE, out / DECK_FILE, out / SERIES_FILE, dt, equil,
                        measure)


def _check_dt(cfg: RunConfig, dt: Any) -> float:
    """LAMMPS's time step: positive and at most shearjam's (a larger one is not tested)."""
    if isinstance(dt, bool) or not isinstance(dt, int | float) or not 0.0 < dt <= cfg.dt:
        raise ConfigError(f"the LAMMPS time step must be in (0, dt = {cfg.dt!r}], got {dt!r}")
    return float(dt)


def import_lammps() -> Any:
    """The ``lammps`` module, with the MPI library of the PyPI package ``mpich`` loaded first.

    The PyPI wheel of LAMMPS links libmpi.so.12 but does not find the copy that ``mpich``
    installs (its RPATH points into the lammps package only); loading it globally first
    resolves the symbol.
    """
    from importlib import metadata

    with contextlib.suppress(metadata.PackageNotFoundError, IndexError, OSError, TypeError):
        lib = next(f for f in metadata.files("mpich") or () if f.name == "libmpi.so.12")
        ctypes.CDLL(str(lib.locate()), mode=ctypes.RTLD_GLOBAL)
    try:
        import lammps
    except ImportError as exc:
        raise LammpsUnavailable(f"the lammps Python module is not installed ({exc}); "
                                f"{INSTALL_HINT}") from None
    try:
        probe = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
    except OSError as exc:
        raise LammpsUnavailable(f"the LAMMPS library cannot be loaded ({exc}); "
                                f"{INSTALL_HINT}") from None
    try:
        missing = [f"{kind} {style}" for kind, style in (
            ("pair", "granular"), ("fix", "deform"), ("compute", "temp/deform"),
            ("compute", "contact/atom")) if not probe.has_style(kind, style)]
    finally:
        probe.close()
    if missing:
        raise LammpsUnavailable(f"this LAMMPS build lacks {', '.join(missing)} (the GRANULAR "
                                f"package); {INSTALL_HINT}")
    return lammps


@dataclass
class LammpsRun:
    """A finished LAMMPS run: its time series (``step`` and ``observables``, the measured
    phase), their estimates, and the wall time of the run [s]."""

    timeseries: dict[str, np.ndarray]
    estimates: dict[str, Estimate]
    wall_s: float


def run_lammps(inputs: LammpsInputs) -> LammpsRun:
    """Run the deck of ``inputs`` in its directory with the ``lammps`` module (serial: one
    MPI rank, the plain styles without OpenMP) and read its series."""
    lammps = import_lammps()
    with contextlib.chdir(inputs.directory):
        inputs.series.unlink(missing_ok=True)
        t0 = time.perf_counter()
        lmp = lammps.lammps(cmdargs=["-log", LOG_FILE, "-screen", "none", "-nocite"])
        try:
            lmp.file(inputs.deck.name)
        except Exception as exc:  # the lammps module raises plain Exception
            raise LammpsFailed(f"LAMMPS stopped: {exc}; see {inputs.directory / LOG_FILE}")\
                from None
        finally:
            lmp.close()
        wall = time.perf_counter() - t0
    ts = read_series(inputs.series)
    return LammpsRun(ts, {key: block_estimate(ts[key]) for key in ts if key != "step"}, wall)


def read_series(path: Path) -> dict[str, np.ndarray]:
    """step, T, S, P, Z (and with a frictional law omega_z) of the series file written by
    the deck's ``fix ave/time``."""
    data = np.loadtxt(path, comments="#", ndmin=2)
    names = OBSERVABLES + (SPIN_OBSERVABLES if data.shape[1] > 1 + len(OBSERVABLES) else ())
    return {"step": data[:, 0].astype(np.int64)} | {
        key: data[:, 1 + q] for q, key in enumerate(names)}


@dataclass
class Comparison:
    """Both codes at one state point: estimates of ``observables`` and wall times [s]."""

    config: RunConfig
    shearjam: dict[str, Estimate]
    lammps: dict[str, Estimate]
    shearjam_wall_s: float
    lammps_wall_s: float
    lammps_dt: float
    directory: Path

    def z_scores(self) -> dict[str, float]:
        """(shearjam - LAMMPS) / combined standard error, per observable."""
        out = {}
        for key in self.shearjam:
            a, b = self.shearjam[key], self.lammps[key]
            err = math.hypot(a.err, b.err)
            out[key] = (a.mean - b.mean) / err if err > 0 else float("nan")
        return out

    def to_dict(self) -> dict[str, Any]:
        z = self.z_scores()
        rows = {key: {"shearjam": self.shearjam[key].mean,
                      "shearjam_err": self.shearjam[key].err,
                      "shearjam_converged": self.shearjam[key].converged,
                      "lammps": self.lammps[key].mean, "lammps_err": self.lammps[key].err,
                      "lammps_converged": self.lammps[key].converged,
                      "z": z[key]} for key in self.shearjam}
        return {"config": self.config.to_dict(), "observables": rows,
                "shearjam_wall_s": self.shearjam_wall_s, "lammps_wall_s": self.lammps_wall_s,
                "lammps_dt": self.lammps_dt, "directory": str(self.directory)}

    def table(self) -> str:
        """Side-by-side text table: mean +- error of each code and the z-score."""
        c = self.config
        z = self.z_scores()
        lines = [f"D = {c.dim}  N = {c.n}  phi = {c.phi}  rate = {c.rate:g}  "
                 f"Delta = {c.delta}  dt = {c.dt} (LAMMPS {self.lammps_dt})  seed = {c.seed}  "
                 f"strain {c.equil_strain:g} + {c.strain:g}",
                 f"  {'':3s} {'shearjam':>24s} {'LAMMPS':>24s} {'z':>7s}"]
        for key in self.shearjam:
            a, b = self.shearjam[key], self.lammps[key]
            lines.append(f"  {key:3s} {_pm(a):>24s} {_pm(b):>24s} {z[key]:+7.2f}")
        lines.append(f"  wall time: shearjam {self.shearjam_wall_s:.1f} s, "
                     f"LAMMPS {self.lammps_wall_s:.1f} s")
        if not all(e.converged for est in (self.shearjam, self.lammps) for e in est.values()):
            lines.append("  note: some blocking errors did not reach a plateau (extrapolated, "
                         "may be low); measure a longer strain")
        return "\n".join(lines)


def _pm(e: Estimate) -> str:
    return f"{e.mean:.6g} +- {e.err:.2g}"


def compare(cfg: RunConfig, directory: str | Path, *, lammps_dt: float | None = None,
            settings: EngineSettings | None = None, progress: bool = False) -> Comparison:
    """Run ``cfg`` in shearjam and in LAMMPS (files in ``directory``) and compare them.

    LAMMPS is checked first, so a missing installation fails before the shearjam run.
    """
    from shearjam.md.engine import simulate

    check_mappable(cfg)
    import_lammps()
    inputs = write_inputs(cfg, directory, lammps_dt)
    t0 = time.perf_counter()
    result = simulate(cfg, settings, progress=progress)
    sj_wall = time.perf_counter() - t0
    ts = result.timeseries
    steady = ~ts["transient"]
    # shearjam's summary: S averaged over every step, T, P, Z at the measurements
    sj = {key: block_estimate(ts[key][steady]) for key in observables(cfg)}
    lmp = run_lammps(inputs)
    return Comparison(cfg, sj, lmp.estimates, sj_wall, lmp.wall_s, inputs.dt, inputs.directory)
