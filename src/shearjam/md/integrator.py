"""SLLOD integration with peculiar velocities and Lees-Edwards boundaries (docs/model.md).

    dr/dt = u + gammadot (y - L/2) e_x,      m du/dt = F - m gammadot u_y e_x

One step (velocity Verlet, each sub-step solved exactly for fixed forces):
  1. half kick  u <- u + h F/m  with  u_x -= gammadot (u_y h + F_y h^2 / 2m),  h = dt/2;
  2. drift      y += dt u_y,  x += dt (u_x + gammadot (y - L/2)) + gammadot dt^2 u_y / 2;
  3. when the short neighbour list may have gone stale, rebuild it from the Verlet list, and
     when that may have too, wrap through the Lees-Edwards boundaries and rebuild both
     (``neighbors``). Between Verlet builds positions are not wrapped: each pair keeps the
     image chosen at the build (geometry's image codes), with the offset counted on;
  4. forces, with the dashpot evaluated at the predicted velocity u(t+dt) ~ u + h F(t)/m
     (second order in dt, unlike the half-step velocity);
  5. half kick with the new forces; on steps without a measurement it is done in the same
     pass as steps 1-2 of the next step (``_kick_kick_drift``, same arithmetic).

Rotations (a compile-time constant, from the contact law: ``model.Law.rotations``; D = 2, 3,
inertial dynamics, one thread) add the angular velocities and the contact history of
``friction``: the spins are kicked beside u (``friction.kick_rotation``), the forces come from
``friction.frictional_forces`` over the Verlet list, whose springs follow it across rebuilds
(``friction.carry_history``), and the records carry the friction columns (FR_* below).

Dynamics (a compile-time constant, ``DYN_*``; docs/model.md "Dynamics"): INERTIAL is the
above. DRAG adds -zeta u to m du/dt, solved exactly in the kicks (``sllod.kick_drag``), and
accumulates the bath dissipation zeta sum |u|^2 at every step. OVERDAMPED is the massless
limit u = F/zeta: a step drifts with u = F(t)/zeta (an Euler step for the forces, exact for
the streaming), computes F(t+dt) and sets u = F(t+dt)/zeta; its bath dissipation is the work
of the bath force along the step by the trapezoidal rule, zeta u(t).(u(t) + u(t+dt))/2 summed
(= zeta sum |u|^2 up to O(dt), and balanced by the power to O(dt^2)), and its pressure tensor
has no kinetic part. With a bath the records carry one more column, the bath dissipation, at
``obs_bath(D)`` after the pressure tensor (the inertial layout is unchanged).

The dissipation rate and the shear stress enter the energy budget, so they are integrated at
every step (records hold their exact time averages, and <gammadot S V> = <Dis> holds up to the
integration error and the drift of the energy over the record). The other observables are
measured every ``sample_every`` steps; ``per_record`` measurements are averaged into one row
of ``records`` (layout OBS_* below).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba import njit
from numba.extending import overload

from shearjam.md._intrinsics import fma, stack_vector
from shearjam.md.contact import keeps_history
from shearjam.md.forces import (
    M_CONTACTS,
    M_DISSIPATION,
    M_EPOT,
    M_MAX_OVERLAP,
    M_VIRIAL_XY,
    PairOutput,
    Pairs,
    pair_forces,
    thread_forces,
)
from shearjam.md.forces import rattler_free_contacts as _rattler_free
from shearjam.md.friction import (
    FM_SLIDING,
    FM_VIRIAL_YX,
    carry_history,
    frictional_forces,
    kick_rotation,
    save_lists,
)
from shearjam.md.geometry import image_shifts, n_image_codes, wrap_positions
from shearjam.md.neighbors import build_near, build_near_owned, build_neighbors, needs_rebuild
from shearjam.md.sllod import (
    DYN_DRAG,
    DYN_INERTIAL,
    DYN_OVERDAMPED,
    drag_factors,
    drift_factors,
    drift_particle,
    kick_axis,
    kick_drag_axis,
    kick_factors,
    kick_xy,
    overdamped_velocity,
    square,
    start_step,
)
from shearjam.md.target import floor, formula

# measurement vector: scalars, then the pressure tensor P[a, b] at OBS_P + a * D + b
OBS_T = 0  # granular temperature, sum m u^2 / (D N)
OBS_DIS = 1  # dissipation rate sum eta (g.n)^2 [energy / time], time average of every step
OBS_Z = 2  # coordination number 2 N_contacts / N
OBS_EPOT = 3  # elastic energy per particle
OBS_ZNR = 4  # rattler-free coordination number (NaN unless requested)
OBS_MAX_OVERLAP = 5  # largest overlap / contact distance
OBS_S = 6  # shear stress -P_xy, time average of every step
OBS_P = 7
# with a bath (DRAG, OVERDAMPED) one more column follows the tensor: obs_bath(D); with
# rotations N_FR columns, from obs_friction(D):
FR_SLIDING = 0  # fraction of the contacts that slide (measured; 0 without contacts)
FR_OMEGA = 1  # mean angular velocity about z [1/time] (measured)
FR_POWER = 2  # power of the shear -gammadot V P_yx [energy / time], every step
N_FR = 3
# every layout ends with the kinetic part of the tensor (``kinetic_slot``)

#: RunConfig.dynamics (the DYN_* codes of ``sllod``) -> DYN_*
DYNAMICS_CODES = {"inertial": DYN_INERTIAL, "drag": DYN_DRAG, "overdamped": DYN_OVERDAMPED}

# integer state: istate[...]
I_STEP = 0  # steps done since the start of shear
I_BUILD = 1  # step at which the Verlet list was built (the image codes count from it)
I_RECORD = 2  # number of finished records
I_ACC = 3  # measurements in the open record
I_MAXCOUNT = 4  # largest neighbour count at the last Verlet build
I_NEAR_BUILD = 5  # step at which the short list was built
I_NPAIRS = 6  # pairs in the short list
N_ISTATE = 7

# float state: fstate[...]
F_MOVED = 0  # bound on the displacement (sllod.drift) from the Verlet to the short-list build
N_FSTATE = 1

STATUS_OK = 0
STATUS_OVERFLOW = 1  # list arrays too small: grow them and resume mid-step
STATUS_NONFINITE = 2
STATUS_OVERLAP = 3
STATUS_HOT = 4

#: blow-up bounds checked at every measurement
MAX_OVERLAP_RATIO = 0.5


def n_observables(dim: int, bath: bool = False, rotations: bool = False) -> int:
    """Columns of the records: the scalars, the pressure tensor, with ``bath`` the bath
    dissipation (``obs_bath``), with ``rotations`` the friction columns (``obs_friction``),
    and the kinetic part of the tensor (``kinetic_slot``)."""
    if bath and rotations:
        raise ValueError("rotations are integrated with inertial dynamics only (no bath)")
    extra = N_FR if rotations else (1 if bath else 0)
    return OBS_P + dim * dim + extra + dim * dim


def kinetic_slot(columns: int, full: int, dim: int) -> int:
    """First column of the kinetic part of the pressure tensor, m sum_i u_a u_b / V at
    [slot + a D + b], in records of ``columns`` columns whose layout in this version has
    ``full``: the last D^2 columns of every layout (``n_observables``). -1 where the records
    lack it: a run resumed from a checkpoint of a version without it (its records end D^2
    columns earlier)."""
    if columns == full:
        return full - dim * dim
    if columns == full - dim * dim:
        return -1
    raise ValueError(f"records of {columns} columns, expected {full} or {full - dim * dim}")


def obs_bath(dim: int) -> int:
    """Column of the bath dissipation zeta sum |u|^2 in runs with a bath."""
    return OBS_P + dim * dim


def obs_friction(dim: int) -> int:
    """First friction column (FR_*) of the records of a run with rotations."""
    return OBS_P + dim * dim


def friction_layout() -> dict[str, int]:
    """The friction column offsets (FR_*, N_FR), as checkpoints record them."""
    return {"FR_SLIDING": FR_SLIDING, "FR_OMEGA": FR_OMEGA, "FR_POWER": FR_POWER, "N_FR": N_FR}


class Particles(NamedTuple):
    """Per-particle arrays: positions x, peculiar velocities u, forces f of the last step,
    predicted velocities upred for the dashpot, positions x_ref at the short-list build
    (all [N, D], float64), diameters diam [N]."""

    x: np.ndarray
    u: np.ndarray
    f: np.ndarray
    upred: np.ndarray
    x_ref: np.ndarray
    diam: np.ndarray


class StepParams(NamedTuple):
    """Integration and shear: time step dt [time], shear rate [1/time], particle mass,
    box side L [length], drag coefficient zeta of the bath [mass/time] (used by the DRAG and
    OVERDAMPED dynamics only)."""

    dt: float
    rate: float
    mass: float
    box: float
    zeta: float = 1.0
    strain0: float = 0.0  # strain at step 0 (``offset_at``), in [0, 1)


class Skins(NamedTuple):
    """Skins of the Verlet list and of the short list [length]."""

    skin: float
    near_skin: float


class Sampling(NamedTuple):
    """The measurement schedule: a measurement every ``sample_every`` steps, ``per_record``
    of them per record, the rattler-free Z when ``exclude_rattlers``; the temperature above
    which the run has blown up, ``t_max`` [energy]; the records' column of the kinetic
    part of the pressure tensor (``kinetic_slot``; -1: none)."""

    sample_every: int
    per_record: int
    exclude_rattlers: bool
    t_max: float
    kinetic_slot: int


class Book(NamedTuple):
    """Bookkeeping: istate [N_ISTATE] int64 (I_*), fstate [N_FSTATE] (F_*), the open record
    acc [n_observables], records [n_records, n_observables], record_steps [n_records]."""

    istate: np.ndarray
    fstate: np.ndarray
    acc: np.ndarray
    records: np.ndarray
    record_steps: np.ndarray


class Scratch(NamedTuple):
    """Work arrays of the force kernels: their measurements ``out``, the per-thread
    buffers vbuf [T + 1, D, D], mbuf [T + 1, N_PAIR_MEASURES] of ``forces.thread_forces``,
    and the friction measures fmeas [friction.N_FM] of ``friction.frictional_forces``."""

    out: PairOutput
    vbuf: np.ndarray
    mbuf: np.ndarray
    fmeas: np.ndarray


@njit(cache=True, error_model="numpy")
def _kick(u, f, kick_f, drag_f, kinetic, measure, blocks, dynamics, d):
    """Kick u in place for a time h with fixed forces f (exact, shear term included;
    ``kick_f`` = ``sllod.kick_factors`` of h). The passes below are compiled without
    contraction and written with explicit fma, so that the same kick rounds the same in each
    (``_intrinsics``).

    Returns (sum_i u_x u_y after the kick (per unit mass), the kinetic part of P_xy V / m,
    and with DRAG sum_i |u_i|^2 after it, else 0), each summed over ``blocks`` equal ranges
    of particles and then over the ranges (as the threaded pass sums it). With ``measure``
    (literal) also sets kinetic[D, D] = sum_i u_a u_b after the kick.
    """
    numba.literally(measure)
    numba.literally(dynamics)
    n = u.shape[0]
    kxy = 0.0
    u2 = 0.0
    sums = stack_vector(16)  # kinetic[a, b] at a * D + b, in registers
    for q in range(d * d):
        sums[q] = 0.0
    for block in range(blocks):
        part = 0.0
        part2 = 0.0
        for i in range(n * block // blocks, n * (block + 1) // blocks):
            ux, uy = kick_xy(u[i, 0], u[i, 1], f[i, 0], f[i, 1], kick_f, drag_f, dynamics)
            u[i, 0] = ux
            u[i, 1] = uy
            part = fma(ux, uy, part)
            for a in range(2, d):
                u[i, a] = kick_axis(u[i, a], f[i, a], kick_f, drag_f, dynamics)
            if dynamics == DYN_DRAG:
                part2 += square(u, i, d)
            if measure:
                for a in range(d):
                    for b in range(d):
                        sums[a * d + b] += u[i, a] * u[i, b]
        kxy += part
        u2 += part2
    if measure:
        for a in range(d):
            for b in range(d):
                kinetic[a, b] = sums[a * d + b]
    return kxy, u2


@njit(cache=True, error_model="numpy")
def _kick_drift(x, u, f, upred, kick_f, drag_f, drift_f, x_ref, sheared, dynamics, d):
    """Steps 1-2 in one pass (``sllod.start_step``). Returns max |s_i|^2;
    ``sheared`` = gammadot t since the short-list build, at the end of the drift."""
    numba.literally(dynamics)
    max_d2 = 0.0
    for i in range(x.shape[0]):
        max_d2 = max(max_d2, start_step(x, u, f, upred, i, u[i, 0], u[i, 1], f[i, 0],
                                        f[i, 1], 1, kick_f, drag_f, drift_f, x_ref, sheared,
                                        dynamics, d))
    return max_d2


@njit(cache=True, error_model="numpy")
def _drift(x, u, drift_f, x_ref, sheared, d):
    """OVERDAMPED step 1: the exact drift at the velocities u = F(t)/zeta. Returns
    max |s_i|^2 as ``_kick_drift``."""
    max_d2 = 0.0
    for i in range(x.shape[0]):
        max_d2 = max(max_d2, drift_particle(x, u, i, u[i, 0], u[i, 1], drift_f, x_ref,
                                            sheared, d))
    return max_d2


@njit(cache=True, error_model="numpy")
def _overdamped_velocities(u, f, zeta, kinetic, measure, d):
    """OVERDAMPED step 3: u <- F(t+dt)/zeta. Returns the bath dissipation of the step,
    zeta sum_i u_i(t).(u_i(t) + u_i(t+dt))/2 (trapezoidal work of the bath force along the
    step, divided by dt). With ``measure`` (literal) also sets kinetic[D, D] = sum_i u_a u_b
    at the new velocities."""
    numba.literally(measure)
    work = 0.0
    sums = stack_vector(16)
    for q in range(d * d):
        sums[q] = 0.0
    for i in range(u.shape[0]):
        work += overdamped_velocity(u, f, i, zeta, d)
        if measure:
            for a in range(d):
                for b in range(d):
                    sums[a * d + b] += u[i, a] * u[i, b]
    if measure:
        for a in range(d):
            for b in range(d):
                kinetic[a, b] = sums[a * d + b]
    return 0.5 * zeta * work


@njit(cache=True, error_model="numpy")
def _kick_kick_drift(x, u, f, upred, kick_f, drag_f, drift_f, x_ref, sheared, dynamics, d):
    """The last half kick of a step and steps 1-2 of the next in one pass (same force f).
    Returns (kxy and u2 of the finished step as in ``_kick``, max_d2 as in ``_kick_drift``);
    the same arithmetic makes it agree bit for bit with the two separate passes."""
    numba.literally(dynamics)
    kxy = 0.0
    u2 = 0.0
    max_d2 = 0.0
    for i in range(x.shape[0]):
        fx = f[i, 0]
        fy = f[i, 1]
        ux, uy = kick_xy(u[i, 0], u[i, 1], fx, fy, kick_f, drag_f, dynamics)
        kxy = fma(ux, uy, kxy)
        if dynamics == DYN_DRAG:  # finish the neutral components here too, for |u_i|^2
            u[i, 0] = ux
            u[i, 1] = uy
            for a in range(2, d):
                u[i, a] = kick_drag_axis(u[i, a], f[i, a], drag_f)
            u2 += square(u, i, d)
            kicks = 1
        else:
            kicks = 2
        max_d2 = max(max_d2, start_step(x, u, f, upred, i, ux, uy, fx, fy, kicks, kick_f,
                                        drag_f, drift_f, x_ref, sheared, dynamics, d))
    return kxy, u2, max_d2


@njit(cache=True, error_model="numpy", parallel=True)
def _kick_kick_drift_threaded(x, u, f, upred, kick_f, drag_f, drift_f, x_ref, sheared,
                              threads, dynamics, d):
    """``_kick_kick_drift`` on each of ``threads`` ranges of particles in parallel (those of
    ``forces.thread_forces``; each range as array views, so that its loop runs from 0). kxy
    is summed per range, then over the ranges, as in ``_kick`` with as many blocks."""
    numba.literally(dynamics)
    n = x.shape[0]
    parts = np.zeros(threads)
    parts2 = np.zeros(threads)
    maxima = np.zeros(threads)
    for block in numba.prange(threads):
        first = n * block // threads
        last = n * (block + 1) // threads
        parts[block], parts2[block], maxima[block] = _kick_kick_drift(
            x[first:last], u[first:last], f[first:last], upred[first:last], kick_f, drag_f,
            drift_f, x_ref[first:last], sheared, dynamics, d)
    kxy = 0.0
    u2 = 0.0
    for block in range(threads):
        kxy += parts[block]
        u2 += parts2[block]
    return kxy, u2, maxima.max()


@formula
def add_every_step(acc, dissipation, kxy, virial_xy, mass, volume, inertia, extra_slot,
                   extra):
    """Add one step's energy-budget terms to the open record acc: the dissipation rate,
    S = -P_xy from the pairs' sum x_ij F_ij,y and, with ``inertia``, the kinetic sum
    u_x u_y (``kxy``, per unit mass), and ``extra`` to column ``extra_slot`` when that is
    >= 0 (the bath's dissipation, the frictional power balance)."""
    acc[OBS_DIS] += dissipation
    if inertia:
        acc[OBS_S] -= (mass * kxy + virial_xy) / volume
    else:
        acc[OBS_S] -= virial_xy / volume
    if extra_slot >= 0:
        acc[extra_slot] += extra


@formula
def add_measurement(acc, kinetic, k0, virial, v0, contacts, epot, max_ratio, mass, volume,
                    n, inertia, kinetic_slot, d):
    """Add one measurement to the open record acc: the pressure tensor from the kinetic
    sum_i u_a u_b (per unit mass, at kinetic[k0 + a D + b]; none without ``inertia``) and
    the virial sum_{i<j} r_a F_b (at virial[v0 + a D + b]), its kinetic part alone at
    column ``kinetic_slot`` (when >= 0; zero without ``inertia``), T, Z, the elastic energy
    per particle and the largest overlap ratio. Returns T [energy]."""
    kin = 0.0
    for a in range(d):
        kin += mass * kinetic[k0 + a * d + a]
        for b in range(d):
            if inertia:
                acc[OBS_P + a * d + b] += (mass * kinetic[k0 + a * d + b]
                                           + virial[v0 + a * d + b]) / volume
                if kinetic_slot >= 0:
                    acc[kinetic_slot + a * d + b] += mass * kinetic[k0 + a * d + b] / volume
            else:
                acc[OBS_P + a * d + b] += virial[v0 + a * d + b] / volume
    temp = kin / (d * n)
    acc[OBS_T] += temp
    acc[OBS_Z] += 2.0 * contacts / n
    acc[OBS_EPOT] += epot / n
    acc[OBS_MAX_OVERLAP] += max_ratio
    return temp


@formula
def shear_power(rate, mass, kxy, virial_yx):
    """The power of the shear, -gammadot V P_yx [energy / time], from the kinetic sum
    u_y u_x (per unit mass, ``kxy``: the tensor is symmetric in its kinetic part) and the
    pairs' sum y_ij F_ij,x (a frictional stress is not symmetric)."""
    return -rate * (mass * kxy + virial_yx)


@formula
def add_friction_measurement(acc, first, sliding, contacts, omega_z, n):
    """Add one measurement of the friction columns (FR_*, from column ``first``) to the open
    record acc: the fraction of the ``contacts`` that slide (0 without contacts) and the
    mean of the n angular velocities about z whose sum is ``omega_z``."""
    acc[first + FR_SLIDING] += sliding / contacts if contacts > 0 else 0.0
    acc[first + FR_OMEGA] += omega_z / n


@formula
def blow_up_status(temp, dissipation, max_ratio, t_max):
    """STATUS_OK, or the blow-up a measurement shows: a non-finite T or dissipation, an
    overlap beyond MAX_OVERLAP_RATIO of the contact distance, T above ``t_max``."""
    if not (math.isfinite(temp) and math.isfinite(dissipation)):
        return STATUS_NONFINITE
    if max_ratio > MAX_OVERLAP_RATIO:
        return STATUS_OVERLAP
    if temp > t_max:
        return STATUS_HOT
    return STATUS_OK


@formula
def write_record(acc, row, nobs, per_record, sample_every, extra_slot):
    """Close a record: row[q] = the mean of column q over the record, for q < nobs. The
    energy-budget columns (dissipation, S, and ``extra_slot`` when >= 0: the bath's
    dissipation or the frictional power) were added at every step, the others at each of
    the ``per_record`` measurements."""
    for q in range(nobs):
        every_step = q == OBS_DIS or q == OBS_S or q == extra_slot
        row[q] = acc[q] / (per_record * (sample_every if every_step else 1))


@formula(contract=True, inline=False)
def offset_at(step, dt, rate, box, strain0):
    """Lees-Edwards offset after ``step`` steps of a run whose shear started at strain
    ``strain0`` (0 for a fresh packing; a run continued from another one's final state starts
    where that one ended). The strain is rebuilt from the integer step."""
    s = (strain0 + rate * dt * step) * box
    return s - box * floor(s / box)


@formula(contract=True, inline=False)
def list_offset(step, build_step, dt, rate, box, strain0):
    """Offset seen by the image codes of a list built at ``build_step``: the offset at the
    build, then counted on without the modulo (positions are unwrapped since the build)."""
    return offset_at(build_step, dt, rate, box, strain0) + rate * dt * box * (step - build_step)


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def rebuild_lists(x, x_ref, diam, lists, flow, skins, step, verlet, istate, fstate, shifts,
                  dim):
    """Build the short list for the positions at ``step``; with ``verlet``, first wrap the
    positions into the box and build the Verlet list. Restarts the bookkeeping of the lists
    (x_ref, istate, fstate) and leaves the image table of ``step`` in shifts.

    Returns False when the Verlet arrays, or the room for the short list, are too small;
    then grow them (``neighbors.grow_lists``) and call again with ``verlet``. ``lists`` is a
    ``neighbors.Lists``, ``flow`` a ``StepParams``, ``skins`` a ``Skins``.
    """
    numba.literally(dim)
    outer_nbr, outer_image, outer_count, all_i, all_j, all_image, segments = lists
    skin, near_skin = skins
    dt, rate, box = flow.dt, flow.rate, flow.box
    if verlet:
        offset = offset_at(step, dt, rate, box, flow.strain0)
        wrap_positions(x, box, offset, dim)
        istate[I_BUILD] = step
        istate[I_MAXCOUNT] = build_neighbors(x, diam, box, offset, skin, outer_nbr,
                                             outer_image, outer_count, dim)
        fstate[F_MOVED] = 0.0
        if istate[I_MAXCOUNT] > outer_nbr.shape[1] or outer_count.sum() > all_i.shape[0]:
            return False
    x_ref[:, :] = x
    istate[I_NEAR_BUILD] = step
    image_shifts(box, list_offset(step, istate[I_BUILD], dt, rate, box, flow.strain0),
                 shifts, dim)
    if segments.shape[0] > 3:  # laid out for the threads of ``forces.thread_forces``
        istate[I_NPAIRS] = build_near_owned(x, diam, outer_nbr, outer_image, outer_count,
                                            shifts, near_skin, all_i, all_j, all_image,
                                            segments, dim)
    else:
        istate[I_NPAIRS] = build_near(x, diam, outer_nbr, outer_image, outer_count, shifts,
                                      near_skin, all_i, all_j, all_image, dim)
    return True


def contact_forces(par, x, u, upred, rot, diam, lists, pairs, shifts, rate, dt, f, measure,
                   scratch, threads, tangential, d):
    """Compiled only: overwrite f [N, D] (and with rotations rot.torque) with the contact
    forces of a step, by the loop the law needs, picked by the class of ``par``: for a law
    with history ``friction.frictional_forces`` over the Verlet list of ``lists`` (whose
    entries own the springs), else ``forces.pair_forces`` over the short list ``pairs``, or
    ``forces.thread_forces`` with ``threads`` > 1."""
    raise NotImplementedError("contact_forces runs inside compiled kernels only")


@overload(contact_forces)
def _contact_forces(par, x, u, upred, rot, diam, lists, pairs, shifts, rate, dt, f, measure,
                    scratch, threads, tangential, d):
    if keeps_history(par):
        def frictional(par, x, u, upred, rot, diam, lists, pairs, shifts, rate, dt, f,
                       measure, scratch, threads, tangential, d):
            out, _vbuf, _mbuf, fmeas = scratch
            if measure:
                frictional_forces(x, u, upred, rot, diam, lists.outer_nbr, lists.outer_image,
                                  lists.outer_count, shifts, rate, dt, par, f, True, out,
                                  fmeas, d)
            else:
                frictional_forces(x, u, upred, rot, diam, lists.outer_nbr, lists.outer_image,
                                  lists.outer_count, shifts, rate, dt, par, f, False, out,
                                  fmeas, d)

        return frictional

    def frictionless(par, x, u, upred, rot, diam, lists, pairs, shifts, rate, dt, f, measure,
                     scratch, threads, tangential, d):
        out, vbuf, mbuf, _fmeas = scratch
        if threads > 1:
            thread_forces(x, upred, diam, pairs, lists.segments, shifts, rate, par, f, measure,
                          out, vbuf, mbuf, tangential, d)
        else:
            pair_forces(x, upred, diam, pairs, shifts, rate, par, f, measure, out, tangential,
                        d)

    return frictionless


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def advance(particles, lists, rot, saved, par, flow, skins, sampling, nsteps, book, scratch,
            mid_step, tangential, dynamics, rotations, dim):
    """Advance by up to ``nsteps`` steps in place. Returns a STATUS_* code.

    Records: ``particles`` (``Particles``), ``lists`` (``neighbors.Lists``: the Verlet list
    and the room for the flat short list the forces use, of which the first istate[I_NPAIRS]
    are current), ``rot`` (``friction.Rotation``) and ``saved`` (``friction.Saved``, room for
    the Verlet list before a rebuild; both empty without rotations), ``par`` the contact
    law's parameters, ``flow`` (``StepParams``), ``skins`` (``Skins``), ``sampling``
    (``Sampling``), ``book`` (``Book``), ``scratch`` (``Scratch``). ``tangential``,
    ``dynamics`` (DYN_*), ``rotations`` and ``dim`` are compile-time constants (``kernels``).
    The threads are T = lists.segments.shape[0] - 2 (``neighbors.build_near_owned``); with
    T = 1 the single-threaded kernels run, with T > 1 the forces and the kick passes run over
    T ranges of particles in parallel (never with rotations).
    On STATUS_OVERFLOW the step is half done (drifted, Verlet list rebuilt into too small
    arrays; with rotations ``saved`` holds the list before): grow them, ``rebuild_lists`` at
    the next step (with rotations ``friction.carry_history`` from ``saved``), and call again
    with ``mid_step=True``. Blow-up codes leave the state at the failing step
    (istate[I_STEP]).
    """
    numba.literally(tangential)
    numba.literally(dynamics)
    numba.literally(rotations)
    numba.literally(dim)
    x, u, f, upred, x_ref, diam = particles
    omega, omega_pred, torque, inertia, hist = rot
    istate, fstate, acc, records, record_steps = book
    out, _vbuf, _mbuf, fmeas = scratch
    virial, pair_measures, contacts = out
    dt, rate, mass, box, zeta = flow.dt, flow.rate, flow.mass, flow.box, flow.zeta
    sample_every, per_record, exclude_rattlers, t_max, kinetic_slot = sampling
    n = x.shape[0]
    d = dim
    all_i, all_j, all_image = lists.pair_i, lists.pair_j, lists.pair_image
    skin, near_skin = skins
    h = 0.5 * dt
    kick_f = kick_factors(h, rate, 1.0 / mass)
    drag_f = drag_factors(h, rate, 1.0 / mass, zeta)
    # the column integrated at every step besides S and the dissipation (-1: none): the
    # shear's power with rotations (FR_POWER), else the bath's dissipation (``obs_bath``)
    if rotations:
        extra_slot = OBS_P + d * d + FR_POWER
    else:
        extra_slot = -1 if dynamics == DYN_INERTIAL else OBS_P + d * d
    drift_f = drift_factors(dt, rate, box)
    no_pred = np.empty((0, omega.shape[1]))
    dmax = diam.max()
    volume = box**d
    shifts = np.empty((n_image_codes(d), d))
    kinetic = np.empty((d, d))
    segments = lists.segments
    threads = segments.shape[0] - 2
    pending = False  # the last step still lacks its second half kick (done with the next)
    done = 0
    while done < nsteps:
        step = istate[I_STEP]
        rebuilt = False
        if not mid_step:
            since_near = (step + 1 - istate[I_NEAR_BUILD]) * dt
            sheared = rate * since_near
            if dynamics == DYN_OVERDAMPED:
                max_d2 = _drift(x, u, drift_f, x_ref, sheared, d)
            elif pending:
                if threads > 1:
                    kxy, u2, max_d2 = _kick_kick_drift_threaded(
                        x, u, f, upred, kick_f, drag_f, drift_f, x_ref, sheared, threads,
                        dynamics, d)
                else:
                    kxy, u2, max_d2 = _kick_kick_drift(x, u, f, upred, kick_f, drag_f,
                                                       drift_f, x_ref, sheared, dynamics, d)
                add_every_step(acc, pair_measures[M_DISSIPATION], kxy,
                               pair_measures[M_VIRIAL_XY], mass, volume, True, extra_slot,
                               zeta * u2)
                pending = False
            else:
                max_d2 = _kick_drift(x, u, f, upred, kick_f, drag_f, drift_f, x_ref, sheared,
                                     dynamics, d)
            if rotations:
                kick_rotation(omega, torque, inertia, h, omega_pred)
            moved = np.sqrt(max_d2)
            if needs_rebuild(moved, rate, since_near, dmax, near_skin, 0.0):
                # the Verlet list too, once the displacement since its build may reach
                # skin - near_skin (bounded by the sum of the short-list periods' maxima)
                moved += fstate[F_MOVED]
                fstate[F_MOVED] = moved
                verlet = needs_rebuild(moved, rate, (step + 1 - istate[I_BUILD]) * dt, dmax,
                                       skin, near_skin)
                if rotations:
                    if verlet:  # the springs follow their pairs into the new list
                        save_lists(lists.outer_nbr, lists.outer_count, hist, saved)
                if not rebuild_lists(x, x_ref, diam, lists, flow, skins, step + 1, verlet,
                                     istate, fstate, shifts, d):
                    return STATUS_OVERFLOW
                if rotations:
                    if verlet:
                        carry_history(saved.nbr, saved.count, saved.history, lists.outer_nbr,
                                      lists.outer_count, hist)
                rebuilt = True
        if not rebuilt:  # (a rebuild leaves this step's image table in shifts)
            image_shifts(box, list_offset(step + 1, istate[I_BUILD], dt, rate, box,
                                          flow.strain0), shifts, d)
        mid_step = False
        npairs = istate[I_NPAIRS]
        pairs = Pairs(all_i[:npairs], all_j[:npairs], all_image[:npairs])
        measure = (step + 1) % sample_every == 0
        # the second half kick goes with the next step (OVERDAMPED: no kicks)
        deferred = (dynamics != DYN_OVERDAMPED and not rotations and not measure
                    and done + 1 < nsteps)
        contact_forces(par, x, u, upred, rot, diam, lists, pairs, shifts, rate, dt, f, measure,
                       scratch, threads, tangential, d)
        istate[I_STEP] = step + 1
        done += 1
        if deferred:
            pending = True  # the state is whole at measurements and at the end of the call
            continue
        if dynamics == DYN_OVERDAMPED:
            # massless: u = F/zeta, no momentum flux (the tensor is the contact part only)
            if measure:
                bath = _overdamped_velocities(u, f, zeta, kinetic, True, d)
            else:
                bath = _overdamped_velocities(u, f, zeta, kinetic, False, d)
            add_every_step(acc, pair_measures[M_DISSIPATION], 0.0,
                           pair_measures[M_VIRIAL_XY], mass, volume, False, extra_slot, bath)
        else:
            if measure:
                kxy, u2 = _kick(u, f, kick_f, drag_f, kinetic, True, threads, dynamics, d)
            else:
                kxy, u2 = _kick(u, f, kick_f, drag_f, kinetic, False, threads, dynamics, d)
            if rotations:
                kick_rotation(omega, torque, inertia, h, no_pred)
                extra = shear_power(rate, mass, kxy, fmeas[FM_VIRIAL_YX])
            else:
                extra = zeta * u2
            add_every_step(acc, pair_measures[M_DISSIPATION], kxy,
                           pair_measures[M_VIRIAL_XY], mass, volume, True, extra_slot, extra)
        if measure:
            nc = pair_measures[M_CONTACTS]
            temp = add_measurement(acc, kinetic.reshape(d * d), 0, virial.reshape(d * d), 0,
                                   nc, pair_measures[M_EPOT], pair_measures[M_MAX_OVERLAP],
                                   mass, volume, n, dynamics != DYN_OVERDAMPED, kinetic_slot,
                                   d)
            if rotations:
                wz = 0.0
                for i in range(n):
                    wz += omega[i, omega.shape[1] - 1]
                add_friction_measurement(acc, OBS_P + d * d, fmeas[FM_SLIDING], nc, wz, n)
            if exclude_rattlers:  # the short list holds every contact
                c, kept = _rattler_free(x, diam, pairs, shifts, contacts, d)
                acc[OBS_ZNR] += 2.0 * c / kept if kept > 0 else 0.0
            else:
                acc[OBS_ZNR] = np.nan
            istate[I_ACC] += 1
            status = blow_up_status(temp, pair_measures[M_DISSIPATION],
                                    pair_measures[M_MAX_OVERLAP], t_max)
            if status != STATUS_OK:
                return status
            if istate[I_ACC] == per_record:
                r = istate[I_RECORD]
                if r < records.shape[0]:  # past the schedule the state goes on, unrecorded
                    write_record(acc, records[r], acc.shape[0], per_record, sample_every,
                                 extra_slot)
                    record_steps[r] = step + 1
                    istate[I_RECORD] = r + 1
                acc[:] = 0.0
                istate[I_ACC] = 0
    return STATUS_OK
