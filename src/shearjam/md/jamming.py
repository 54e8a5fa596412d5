"""The isotropic jamming point of one packing: the protocol of O'Hern, Silbert, Liu & Nagel
(PRE 68, 011306 (2003)), dimension-generic.

From uniformly random positions at ``phi_start`` (an infinitely fast quench, relaxed by FIRE),
the packing is compressed or decompressed by ``step`` in volume fraction, affinely (the box
side and every coordinate scaled together), and its elastic energy
sum k delta^(Delta+1) / (Delta+1) minimised by FIRE (``fire.fire``) after each change. A
minimum whose energy per particle exceeds ``energy_tol`` is jammed: the next change
decompresses; otherwise it compresses. Each reversal halves the step. The protocol stops when
the step is below ``tolerance`` with a jammed and an unjammed packing on either side of the
last reversal; phi_J is the midpoint of that bracket, which is at most ``2 * tolerance`` wide.
Every minimisation starts from the previous minimum, so the packing is followed, not redrawn.

Units: lengths in sigma0 (diameters as given), energies in k sigma0^(Delta+1); phi_J does not
depend on k, since only the sign of the energy matters.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from shearjam.config import RunConfig, check_real
from shearjam.errors import ConfigError
from shearjam.md.contact import power_law
from shearjam.md.forces import M_EPOT, N_PAIR_MEASURES, PairOutput, Pairs
from shearjam.md.geometry import shift_table
from shearjam.md.initial import PACKING_SKIN, random_packing
from shearjam.md.kernels import compiled
from shearjam.md.neighbors import empty_lists, grow_lists, neighbor_capacity
from shearjam.md.pairs import neighbor_pairs

#: default starting volume fraction per dimension: below the jamming point of any common
#: mixture, so the first minimum is unjammed and the protocol begins by compressing
PHI_START = {2: 0.80, 3: 0.60, 4: 0.40}


@dataclass(frozen=True)
class JamProtocol:
    """The protocol's parameters (dimensionless unless stated).

    phi_start: volume fraction of the random start (None: ``PHI_START[D]``), in (0, 1).
    step: first change of phi, in (0, 0.1].
    tolerance: the step below which the protocol stops, in [1e-9, step); phi_J is then known
        to within the bracket, at most 2 tolerance wide.
    energy_tol: energy per particle above which a minimum is jammed (units of k sigma0^(Delta+1)),
        in (0, 1e-6].
    force_tol: FIRE's absolute convergence: largest force on a particle (units of k sigma0^Delta),
        in (0, 1e-8].
    force_rel: FIRE's convergence relative to the mean contact force of the packing, in
        (0, 1e-2]: a jammed minimum is converged when no particle feels more than this
        fraction of it (and an unjammed one as soon as its energy is below energy_tol).
    max_fire: FIRE iterations allowed per minimisation, >= 1000.
    """

    phi_start: float | None = None
    step: float = 1e-2
    tolerance: float = 1e-6
    energy_tol: float = 1e-16
    force_tol: float = 1e-13
    force_rel: float = 1e-6
    max_fire: int = 1_000_000

    def __post_init__(self) -> None:
        if self.phi_start is not None:
            check_real("phi_start", self.phi_start, 0.0, 1.0, lo_open=True, hi_open=True)
        check_real("step", self.step, 0.0, 0.1, lo_open=True)
        check_real("tolerance", self.tolerance, 1e-9, None)
        if self.tolerance >= self.step:
            raise ConfigError(f"tolerance must be below step = {self.step!r}, "
                              f"got {self.tolerance!r}")
        check_real("energy_tol", self.energy_tol, 0.0, 1e-6, lo_open=True)
        check_real("force_tol", self.force_tol, 0.0, 1e-8, lo_open=True)
        check_real("force_rel", self.force_rel, 0.0, 1e-2, lo_open=True)
        if not isinstance(self.max_fire, int) or isinstance(self.max_fire, bool) \
                or self.max_fire < 1000:
            raise ConfigError(f"max_fire must be an integer >= 1000, got {self.max_fire!r}")

    def start_for(self, dim: int) -> float:
        return PHI_START[dim] if self.phi_start is None else float(self.phi_start)

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Minimum:
    """An energy minimum at one phi: energy per particle (units of k sigma0^(Delta+1)),
    pressure (the contact virial over D V; units of k sigma0^(Delta - D + 1)), mean contacts
    per particle Z, the
    rattler-free Z_nr (particles with fewer than D + 1 contacts removed, repeatedly) and the
    number of rattlers, FIRE iterations, and whether FIRE converged (else it hit max_fire)."""

    phi: float
    energy: float
    pressure: float
    z: float
    z_nr: float
    rattlers: int
    contacts_nr: int
    iterations: int
    converged: bool


@dataclass
class JammedPacking:
    """The result of the protocol for one packing.

    phi_j: midpoint of the final bracket; phi_unjammed, phi_jammed: its ends (the last
    unjammed and the last jammed minimum, on either side of the last reversal). jammed: the
    minimum at phi_jammed (isostatic: its rattler-free contacts are D (N_nr - 1) + 1).
    minimisations, fire_iterations: the work done (unconverged: minimisations that hit
    max_fire).
    positions [N, D], diameters [N], box: the jammed packing at phi_jammed.
    """

    phi_j: float
    phi_unjammed: float
    phi_jammed: float
    jammed: Minimum
    minimisations: int
    unconverged: int
    fire_iterations: int
    wall_s: float
    positions: np.ndarray
    diameters: np.ndarray
    box: float

    def row(self) -> dict:
        """The scalar results, flat (one row of a packing table)."""
        return {"phi_j": self.phi_j, "phi_unjammed": self.phi_unjammed,
                "phi_jammed": self.phi_jammed, "bracket": self.phi_jammed - self.phi_unjammed,
                "energy_jammed": self.jammed.energy, "pressure_jammed": self.jammed.pressure,
                "z_jammed": self.jammed.z, "z_nr_jammed": self.jammed.z_nr,
                "rattlers": self.jammed.rattlers, "contacts_nr": self.jammed.contacts_nr,
                "minimisations": self.minimisations, "unconverged": self.unconverged,
                "fire_iterations": self.fire_iterations, "wall_s": self.wall_s}


class _Relaxer:
    """FIRE minimisations of one packing at changing box sizes, reusing its lists."""

    def __init__(self, x: np.ndarray, diam: np.ndarray, box: float, par: power_law.PowerLawParams,
                 protocol: JamProtocol):
        self.x, self.diam, self.box, self.par, self.protocol = x, diam, box, par, protocol
        self.dim = x.shape[1]
        self.kernels = compiled(self.dim)
        self.solid = float(np.sum(_ball(self.dim) * (diam / 2.0) ** self.dim))
        capacity = neighbor_capacity(self.dim, 1.2 * x.shape[0] / box**self.dim,
                                     float(diam.max()), PACKING_SKIN)
        self.lists = empty_lists(x.shape[0], capacity, x.shape[0] * capacity)

    @property
    def phi(self) -> float:
        return self.solid / self.box**self.dim

    def rescale(self, phi: float) -> None:
        """Affine change to volume fraction phi: box and coordinates scaled together."""
        new_box = (self.solid / phi) ** (1.0 / self.dim)
        self.x *= new_box / self.box
        self.box = new_box

    def minimise(self) -> Minimum:
        prot = self.protocol
        while True:
            iters, _fmax, status = self.kernels.fire(
                self.x, self.diam, self.box, PACKING_SKIN, self.lists, self.par, 1.0,
                prot.max_fire, prot.force_tol, 0.1 * float(self.diam.min()), prot.energy_tol,
                prot.force_rel)
            if status != 1:
                break
            self.lists = grow_lists(self.lists)  # FIRE continues from where it stopped
        return self._measure(self.phi, int(iters), int(iters) < prot.max_fire)

    def _measure(self, phi: float, iterations: int, converged: bool) -> Minimum:
        n, d = self.x.shape
        pair_i, pair_j, pair_image = neighbor_pairs(self.x, self.diam, self.box, 0.0, 0.0)
        pairs = Pairs(pair_i, pair_j, pair_image)
        shifts = shift_table(self.box, 0.0, d)
        out = PairOutput(np.zeros((d, d)), np.zeros(N_PAIR_MEASURES), np.zeros(n, np.int64))
        f = np.zeros((n, d))
        self.kernels.pair_forces(self.x, np.zeros((n, d)), self.diam, pairs, shifts, 0.0,
                                 self.par, f, True, out)
        contacts_nr, kept = self.kernels.rattler_free_contacts(self.x, self.diam, pairs, shifts,
                                                               out.contacts)
        volume = self.box**d
        return Minimum(phi=phi, energy=float(out.measures[M_EPOT]) / n,
                       pressure=float(np.trace(out.virial)) / (d * volume),
                       z=float(out.contacts.sum()) / n,
                       z_nr=2.0 * contacts_nr / kept if kept else 0.0,
                       rattlers=int(n - kept), contacts_nr=int(contacts_nr),
                       iterations=iterations, converged=converged)


def _ball(dim: int) -> float:
    """Volume of the unit ball in D dimensions."""
    return math.pi ** (dim / 2) / math.gamma(dim / 2 + 1)


def jam_packing(cfg: RunConfig, protocol: JamProtocol | None = None) -> JammedPacking:
    """phi_J of the packing that ``cfg`` draws (its D, N, mixture, Delta, k and seed; its
    phi, rate and protocol fields are not used) by the compress-decompress protocol, from
    uniformly random positions at the protocol's ``phi_start``."""
    protocol = protocol or JamProtocol()
    start = time.perf_counter()
    packing = random_packing(cfg.replace(phi=protocol.start_for(cfg.dim)))
    result = jam_from(packing.positions, packing.diameters, packing.box, protocol,
                      delta=float(cfg.delta), k=float(cfg.k))
    result.wall_s = time.perf_counter() - start
    return result


def jam_from(positions: np.ndarray, diameters: np.ndarray, box: float,
             protocol: JamProtocol | None = None, delta: float = 1.0, k: float = 1.0
             ) -> JammedPacking:
    """The protocol from a given configuration: positions [N, D] in a periodic cube of side
    ``box`` (length), diameters [N] (length); ``protocol.phi_start`` is not used (the start
    is this configuration's phi). The arrays are copied, not changed."""
    protocol = protocol or JamProtocol()
    start = time.perf_counter()
    x = np.array(positions, dtype=np.float64, order="C")
    diam = np.array(diameters, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] not in PHI_START or diam.shape != (x.shape[0],):
        raise ConfigError(f"positions must be [N, D] with D in 2..4 and diameters [N], got "
                          f"{x.shape} and {diam.shape}")
    check_real("box", box, 0.0, None, lo_open=True)
    par = power_law.PowerLawParams(float(k), 0.0, float(delta), False)
    relax = _Relaxer(x, diam, float(box), par, protocol)
    step = protocol.step
    last_jammed: tuple[Minimum, np.ndarray, float] | None = None
    last_unjammed: Minimum | None = None
    minimisations = unconverged = fire_iterations = 0
    direction = 0
    while True:
        minimum = relax.minimise()
        minimisations += 1
        unconverged += not minimum.converged
        fire_iterations += minimum.iterations
        jammed = minimum.energy > protocol.energy_tol
        if jammed:
            last_jammed = (minimum, relax.x.copy(), relax.box)
        else:
            last_unjammed = minimum
        new_direction = -1 if jammed else 1
        if direction and new_direction != direction:
            step *= 0.5
        direction = new_direction
        if step < protocol.tolerance and last_jammed and last_unjammed:
            break
        phi = relax.phi + direction * step
        if not 0.0 < phi < 1.0:
            raise ConfigError(f"the protocol left the range 0 < phi < 1 (phi = {phi:.6g}): "
                              "choose another phi_start or a smaller step")
        relax.rescale(phi)
    jam_min, x_jammed, box_jammed = last_jammed
    lo, hi = last_unjammed.phi, jam_min.phi
    return JammedPacking(phi_j=0.5 * (lo + hi), phi_unjammed=lo, phi_jammed=hi, jammed=jam_min,
                         minimisations=minimisations, unconverged=unconverged,
                         fire_iterations=fire_iterations, wall_s=time.perf_counter() - start,
                         positions=x_jammed, diameters=diam, box=box_jammed)
