"""The device functions and kernels of one step on the GPU, for many systems side by side.

The particles of all systems of a batch lie in one set of arrays ([N_total, D], float64
throughout); ``sys_of[i]`` names the system of particle i, and each system has a row of
integer parameters ``sysi[s, S_*]``, float parameters ``sysf[s, G_*]`` and the CPU engine's
bookkeeping ``istate[s, I_*]``, ``fstate[s, F_*]`` (``md.integrator``'s layout, so that a
checkpoint is the same on either backend). Every kernel skips the particles of a system that
is not active (finished its chunk, blew up, or waits for larger lists), so one launch
advances every active system by one step whatever their step counts.

One step is this sequence of launches (``batch.Batch._step``), with no copy to the host:

1. ``drift``: per particle, half kick with F(t), predicted velocity, exact drift, and the
   squared displacement |s_i|^2 since the short-list build (``sllod``'s formulas); with
   rotations the spins' half kick and prediction (``friction.kick_spin``);
2. ``chunk_max`` / ``decide``: per chunk of particles, then per system: the largest
   displacement and the neighbour-list rule of ``neighbors.needs_rebuild`` (the same two
   lists as the CPU: a Verlet list with ``skin`` and a short list with ``near_skin``);
   the image table of the step;
3. ``save_verlet``, ``lists.bin_particles`` / ``lists.build_verlet``, ``carry_history``,
   ``lists.build_near``: only for the systems whose flags say so (``lists``; the history
   of a law that keeps one follows its pairs into the new Verlet rows);
4. ``forces``: one thread per particle gathers the forces of its own row (the short list;
   the Verlet list for a law with history, whose entries own it). Each pair is computed by
   both of its threads, exactly antisymmetric, no atomics: the result does not depend on
   scheduling. Then the second half kick, and the per-particle parts of the measurements;
5. ``chunk_sum`` / ``finish``: the parts summed per chunk, then per system in a fixed order,
   into the open record exactly as ``integrator.advance`` does; records, blow-up checks, the
   step count.

Reductions go through chunks of about sqrt(N) consecutive particles of one system (one
thread each, ``chunk_width``) and then one thread per system: a fixed order, no
shared-memory barriers (which numba's simulator, the tests' device, runs very slowly).
"""

from __future__ import annotations

import math

from numba import float64

from shearjam.md import geometry, neighbors, sllod
from shearjam.md import integrator as itg
from shearjam.md.contact.frictional import FrictionalParams
from shearjam.md.contact.hertz_mindlin import HertzMindlinParams
from shearjam.md.cuda import cuda_module, simulated
from shearjam.md.cuda.laws import (
    LAW_FRICTIONAL,
    LAW_POWER,
    add_torque,
    frictional_energy,
    frictional_pair,
    frictional_release,
    hertz_mindlin_pair,
    hertz_mindlin_release,
    kick_spin,
    lever_arms,
    normal_cross,
    power_law_energy,
    power_law_force,
    surface_velocity,
)
from shearjam.md.cuda.primitives import fmax, on_device

cuda = cuda_module()

# the single-source formulas this module's kernels loop over (``md.target``)
start_step = on_device(sllod.start_step)
drift_particle = on_device(sllod.drift_particle)
kick_xy = on_device(sllod.kick_xy)
kick_axis = on_device(sllod.kick_axis)
square = on_device(sllod.square)
overdamped_velocity = on_device(sllod.overdamped_velocity)
offset_at = on_device(itg.offset_at)
list_offset = on_device(itg.list_offset)
needs_rebuild = on_device(neighbors.needs_rebuild)
image_shift = on_device(geometry.image_shift)
add_every_step = on_device(itg.add_every_step)
add_measurement = on_device(itg.add_measurement)
blow_up_status = on_device(itg.blow_up_status)
write_record = on_device(itg.write_record)
shear_power = on_device(itg.shear_power)
add_friction_measurement = on_device(itg.add_friction_measurement)

# integer parameters of a system: sysi[s, S_*]
S_START = 0  # its first particle
S_N = 1  # its particles
S_NCELL = 2  # cells per axis (< 3: brute-force list build)
S_CELL_BASE = 3  # its first cell
S_CHUNK_BASE = 4  # its first chunk
S_NCHUNK = 5  # its chunks
S_SAMPLE_EVERY = 6
S_PER_RECORD = 7
S_DYNAMICS = 8  # integrator.DYN_*
S_TANGENTIAL = 9  # the contact law's tangential damping
S_CLAMP = 10  # the contact law's clamp
S_TARGET = 11  # step at which the current advance ends for this system
S_STATUS = 12  # integrator.STATUS_* of the last step
S_ACTIVE = 13  # 1 while it has steps to go and no error
S_REDO = 14  # 1: the next step starts after its drift (the lists overflowed and grew)
S_NEAR = 15  # 1: the short list is rebuilt in this step
S_VERLET = 16  # 1: the Verlet list is rebuilt (positions wrapped) in this step
S_MEASURE = 17  # 1: this step is a measurement
S_OVERFLOW = 18  # set by the list builds: the arrays were too small in this step
S_NEED_CAP = 19  # largest Verlet row length seen (atomic max)
S_NEED_CELL = 20  # largest cell occupancy seen (atomic max)
S_NOBS = 21  # columns of its records (integrator.n_observables)
S_NREC = 22  # rows of its records
S_KINETIC_SLOT = 23  # column of the kinetic part of the pressure tensor (-1: none)
S_LAW = 24  # laws.LAW_* (a law with history: rotations, the forces over the Verlet row)
S_SAVE = 25  # 1: the Verlet list and its history are saved before this step's rebuild
S_SLIDE_DASHPOT = 26  # the law's slide_rule is "spring_dashpot"
N_SYSI = 27

# float parameters of a system: sysf[s, G_*]
G_BOX = 0
G_DT = 1
G_RATE = 2
G_MASS = 3
G_ZETA = 4
G_K = 5
G_ETA = 6
G_EXPO = 7
G_SKIN = 8
G_NEAR_SKIN = 9
G_DMAX = 10
G_TMAX = 11  # temperature of a blow-up (blowup.temperature_bound)
G_VOLUME = 12
G_WRAP = 13  # Lees-Edwards offset at the step of the Verlet build (wrap and search)
G_KICK = 14  # sllod.kick_factors of dt/2: 3 values
G_DRAG = 17  # sllod.drag_factors of dt/2: 4 values
G_DRIFT = 21  # sllod.drift_factors of dt: 4 values
G_STRAIN0 = 25  # strain at step 0 (EngineState.strain0)
G_KT = 26  # the tangential law's kt, eta_t, mu
G_ETA_T = 27
G_MU = 28
N_SYSF = 29

# per-particle parts of the measurements: part[i, P_*] (pairs counted at their lower index)
P_DIS = 0  # dissipated power of its pairs
P_VXY = 1  # sum x_ij F_ij,y of its pairs
P_KXY = 2  # u_x u_y after the kick
P_BATH = 3  # DRAG: |u|^2 after the kick; OVERDAMPED: u(t).(u(t) + u(t+dt))
P_VYX = 4  # sum y_ij F_ij,x of its pairs (the shear's power with rotations)
P_CONTACTS = 5
P_EPOT = 6
P_MAXOV = 7  # largest overlap / contact distance (a maximum, not a sum)
P_SLIDING = 8  # sliding contacts of its pairs
P_WZ = 9  # its angular velocity about z after the kick
P_VIR = 10  # virial [D, D] of its pairs at P_VIR + a D + b, then the kinetic u_a u_b
N_EVERY_STEP = 5  # parts summed at every step; the rest on measurements only

#: least particles per chunk of the reductions
CHUNK = 64
#: threads per block of the kernels (the simulator runs a Python thread for each: fewer)
BLOCK = 8 if simulated() else 128


def n_parts(dim: int) -> int:
    """Columns of the per-particle parts: the scalars, the virial and the kinetic tensor."""
    return P_VIR + 2 * dim * dim


#: per-particle parts in D = 4, the largest (the size of the reductions' local arrays)
MAX_PARTS = n_parts(4)


def chunk_width(n: int) -> int:
    """Particles per chunk for a system of n: about sqrt(n), so that the two sequential
    levels of a reduction (a chunk, then the chunks of a system) are equally long."""
    return max(CHUNK, math.isqrt(max(n - 1, 0)) + 1)


def launch(kernel, n: int):
    """``kernel`` configured for n threads (one per particle, chunk or system)."""
    return kernel[max(1, (n + BLOCK - 1) // BLOCK), BLOCK]


@cuda.jit(device=True)
def imin(a, b):
    """The smaller of two integers (as ``primitives.fmax`` for floats)."""
    return a if a <= b else b


@cuda.jit(device=True)
def kick_factors(sysf, s):
    """The factors of a half kick (``sllod.kick_factors`` of dt/2, kept in sysf)."""
    return sysf[s, G_KICK], sysf[s, G_KICK + 1], sysf[s, G_KICK + 2]


@cuda.jit(device=True)
def drag_factors(sysf, s):
    """The factors of a half kick with the drag (``sllod.drag_factors`` of dt/2)."""
    return sysf[s, G_DRAG], sysf[s, G_DRAG + 1], sysf[s, G_DRAG + 2], sysf[s, G_DRAG + 3]


@cuda.jit(device=True)
def drift_factors(sysf, s):
    """The factors of a drift (``sllod.drift_factors`` of dt)."""
    return sysf[s, G_DRIFT], sysf[s, G_DRIFT + 1], sysf[s, G_DRIFT + 2], sysf[s, G_DRIFT + 3]


@cuda.jit
def drift(x, u, f, upred, x_ref, d2, sys_of, sysi, sysf, istate, omega, omega_pred, torque,
          inertia, u_half, omega_half):
    """Step 1 for every particle of an active system: x, u, upred [N, D] in place (with
    rotations also the half kick of omega and the predicted omega_pred [N, R], and copies
    of the half-step u and omega for ``forces``), d2[i] = |s_i|^2 [length^2] (0 for the
    other particles)."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    d2[i] = 0.0
    s = sys_of[i]
    if sysi[s, S_ACTIVE] == 0 or sysi[s, S_REDO] != 0:
        return
    dim = x.shape[1]
    dynamics = sysi[s, S_DYNAMICS]
    dt = sysf[s, G_DT]
    since_near = (istate[s, itg.I_STEP] + 1 - istate[s, itg.I_NEAR_BUILD]) * dt
    sheared = sysf[s, G_RATE] * since_near
    drift_f = drift_factors(sysf, s)
    if dynamics == sllod.DYN_OVERDAMPED:
        d2[i] = drift_particle(x, u, i, u[i, 0], u[i, 1], drift_f, x_ref, sheared, dim)
    else:
        d2[i] = start_step(x, u, f, upred, i, u[i, 0], u[i, 1], f[i, 0], f[i, 1], 1,
                           kick_factors(sysf, s), drag_factors(sysf, s), drift_f, x_ref,
                           sheared, dynamics, dim)
        if sysi[s, S_LAW] != LAW_POWER:
            kick_spin(omega, torque, inertia, i, 0.5 * dt, omega_pred, True)
            # (``forces`` kicks u and omega again while other threads still read them)
            for a in range(dim):
                u_half[i, a] = u[i, a]
            for a in range(omega.shape[1]):
                omega_half[i, a] = omega[i, a]


@cuda.jit
def chunk_max(d2, chunk_lo, chunk_hi, out):
    """out[c] = the largest d2 of chunk c (particles chunk_lo[c] to chunk_hi[c] - 1)."""
    c = cuda.grid(1)
    if c >= out.shape[0]:
        return
    m = 0.0
    for i in range(chunk_lo[c], chunk_hi[c]):
        m = fmax(m, d2[i])
    out[c] = m


@cuda.jit
def decide(sysi, sysf, istate, fstate, chunk_d2, shifts, cell_count):
    """Step 2 per system: the list rule of ``integrator.advance`` (flags S_NEAR, S_VERLET,
    S_MEASURE; istate/fstate bookkeeping as ``integrator.rebuild_lists``), the image table
    shifts[s, code, :] of the step, and empty cells where the Verlet list is rebuilt."""
    s = cuda.grid(1)
    if s >= sysi.shape[0] or sysi[s, S_ACTIVE] == 0:
        return
    dim = shifts.shape[2]
    step = istate[s, itg.I_STEP]
    dt = sysf[s, G_DT]
    rate = sysf[s, G_RATE]
    box = sysf[s, G_BOX]
    sysi[s, S_OVERFLOW] = 0
    if sysi[s, S_REDO] == 0:  # (a redo keeps the decisions of its first attempt)
        top = 0.0
        base = sysi[s, S_CHUNK_BASE]
        for c in range(base, base + sysi[s, S_NCHUNK]):
            top = fmax(top, chunk_d2[c])
        moved = math.sqrt(top)
        since_near = (step + 1 - istate[s, itg.I_NEAR_BUILD]) * dt
        near = 0
        verlet = 0
        if needs_rebuild(moved, rate, since_near, sysf[s, G_DMAX], sysf[s, G_NEAR_SKIN], 0.0):
            moved += fstate[s, itg.F_MOVED]
            fstate[s, itg.F_MOVED] = moved
            near = 1
            if needs_rebuild(moved, rate, (step + 1 - istate[s, itg.I_BUILD]) * dt,
                             sysf[s, G_DMAX], sysf[s, G_SKIN], sysf[s, G_NEAR_SKIN]):
                verlet = 1
                istate[s, itg.I_BUILD] = step + 1
                fstate[s, itg.F_MOVED] = 0.0
                sysf[s, G_WRAP] = offset_at(step + 1, dt, rate, box, sysf[s, G_STRAIN0])
        if near:
            istate[s, itg.I_NEAR_BUILD] = step + 1
        sysi[s, S_NEAR] = near
        sysi[s, S_VERLET] = verlet
        sysi[s, S_SAVE] = verlet if sysi[s, S_LAW] != LAW_POWER else 0
        sysi[s, S_MEASURE] = 1 if (step + 1) % sysi[s, S_SAMPLE_EVERY] == 0 else 0
    else:
        sysi[s, S_SAVE] = 0  # (saved holds the list before the first attempt's build)
    sysi[s, S_REDO] = 0
    offset = list_offset(step + 1, istate[s, itg.I_BUILD], dt, rate, box, sysf[s, G_STRAIN0])
    for code in range(shifts.shape[1]):
        image_shift(code, box, offset, shifts[s, code], dim)
    if sysi[s, S_VERLET] != 0 and sysi[s, S_NCELL] >= 3:
        first = sysi[s, S_CELL_BASE]
        ncell = sysi[s, S_NCELL]
        total = ncell
        for _ in range(1, dim):
            total *= ncell
        for c in range(first, first + total):
            cell_count[c] = 0


@cuda.jit
def save_verlet(sys_of, sysi, nbr, count, hist, saved_nbr, saved_count, saved_hist, width):
    """Before a Verlet rebuild of a system with history (S_SAVE): row i of the list and its
    history (flat, ``width`` values per entry) into the saved arrays (``carry_history``)."""
    i = cuda.grid(1)
    if i >= nbr.shape[0]:
        return
    s = sys_of[i]
    if sysi[s, S_ACTIVE] == 0 or sysi[s, S_SAVE] == 0:
        return
    cap = nbr.shape[1]
    c = imin(count[i], cap)
    saved_count[i] = c
    for m in range(c):
        saved_nbr[i, m] = nbr[i, m]
        base = (i * cap + m) * width
        for a in range(width):
            saved_hist[base + a] = hist[base + a]


@cuda.jit
def carry_history(sys_of, sysi, nbr, count, hist, saved_nbr, saved_count, saved_hist, width):
    """After a Verlet rebuild of a system with history: each entry (i, nbr[i, m]) of the new
    row takes the history of the same pair in the saved row, zero for a new pair (as
    ``friction.carry_history``)."""
    i = cuda.grid(1)
    if i >= nbr.shape[0]:
        return
    s = sys_of[i]
    if (sysi[s, S_ACTIVE] == 0 or sysi[s, S_VERLET] == 0 or sysi[s, S_OVERFLOW] != 0
            or sysi[s, S_LAW] == LAW_POWER):
        return
    cap = nbr.shape[1]
    for m in range(count[i]):
        j = nbr[i, m]
        base = (i * cap + m) * width
        for a in range(width):
            hist[base + a] = 0.0
        for q in range(saved_count[i]):
            if saved_nbr[i, q] == j:
                old = (i * cap + q) * width
                for a in range(width):
                    hist[base + a] = saved_hist[old + a]
                break


@cuda.jit
def forces(x, u, f, upred, diam, sys_of, sysi, sysf, shifts, near_nbr, near_image,
           near_count, verlet_nbr, verlet_image, verlet_count, omega, omega_pred, torque,
           inertia, u_half, omega_half, hist, width, part):
    """Steps 4-5 per particle: f_i [N, D] from its short-list row (a law with history: from
    its Verlet row, whose entries own the history ``hist``, flat, ``width`` values each, and
    the torque [N, R] too; the springs advance with the half-step u_half, omega_half), the
    contact law's formulas (``laws``); then u_i (and omega_i):
    the second half kick, or u = F/zeta (OVERDAMPED); the parts of the measurements into
    part[i, P_*]."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    s = sys_of[i]
    if sysi[s, S_ACTIVE] == 0 or sysi[s, S_OVERFLOW] != 0:
        return
    dim = x.shape[1]
    measure = sysi[s, S_MEASURE] != 0
    rate = sysf[s, G_RATE]
    dt = sysf[s, G_DT]
    k = sysf[s, G_K]
    eta = sysf[s, G_ETA]
    expo = sysf[s, G_EXPO]
    clamp = sysi[s, S_CLAMP] != 0
    tangential = sysi[s, S_TANGENTIAL] != 0
    dynamics = sysi[s, S_DYNAMICS]
    law = sysi[s, S_LAW]
    rotating = law != LAW_POWER
    slide_dashpot = sysi[s, S_SLIDE_DASHPOT] != 0
    fpar = FrictionalParams(k, eta, expo, clamp, sysf[s, G_KT], sysf[s, G_ETA_T],
                            sysf[s, G_MU], slide_dashpot)
    hpar = HertzMindlinParams(k, eta, expo, clamp, sysf[s, G_KT], sysf[s, G_ETA_T],
                              sysf[s, G_MU], slide_dashpot)
    dr = cuda.local.array(4, dtype=float64)
    g = cuda.local.array(4, dtype=float64)
    gp = cuda.local.array(4, dtype=float64)
    nvec = cuda.local.array(4, dtype=float64)
    vt = cuda.local.array(4, dtype=float64)
    ft = cuda.local.array(4, dtype=float64)
    fij = cuda.local.array(4, dtype=float64)
    fi = cuda.local.array(4, dtype=float64)
    vir = cuda.local.array(16, dtype=float64)
    for a in range(dim):
        fi[a] = 0.0
    for q in range(dim * dim):
        vir[q] = 0.0
    if rotating:
        nbr, image, count = verlet_nbr, verlet_image, verlet_count
        for a in range(omega.shape[1]):
            torque[i, a] = 0.0
    else:
        nbr, image, count = near_nbr, near_image, near_count
    cap = nbr.shape[1]
    dissipation = 0.0
    virial_xy = 0.0
    virial_yx = 0.0
    contacts = 0.0
    sliding_contacts = 0.0
    epot = 0.0
    max_ratio = 0.0
    di = diam[i]
    for m in range(count[i]):
        j = nbr[i, m]
        code = image[i, m]
        base = (i * cap + m) * width
        sig = 0.5 * (di + diam[j])
        r2 = 0.0
        for a in range(dim):
            dr[a] = x[i, a] - x[j, a] + shifts[s, code, a]
            r2 += dr[a] * dr[a]
        if r2 >= sig * sig:
            if rotating:  # an open contact forgets its history; its energy is lost
                if law == LAW_FRICTIONAL:
                    released = frictional_release(fpar, hist, base, dim)
                else:
                    released = hertz_mindlin_release(hpar, hist, base, dim)
                if j > i:
                    dissipation += released / dt
            continue
        r = math.sqrt(r2)
        overlap = sig - r
        sliding = False
        if rotating:
            inv_r = 1.0 / r
            for a in range(dim):
                nvec[a] = dr[a] * inv_r
            ai, aj = lever_arms(di, diam[j], overlap)
            surface_velocity(g, u_half, omega_half, i, j, rate, dr, nvec, ai, aj, dim)
            surface_velocity(gp, upred, omega_pred, i, j, rate, dr, nvec, ai, aj, dim)
            if law == LAW_FRICTIONAL:
                f_el, lost, sliding, u_t = frictional_pair(fpar, nvec, overlap, g, gp, hist,
                                                           base, vt, ft, fij, dt, dim)
            else:
                f_el, lost, sliding, u_t = hertz_mindlin_pair(hpar, nvec, overlap, g, gp,
                                                              hist, base, vt, ft, fij, dt,
                                                              dim)
            c0, c1, c2 = normal_cross(nvec, ft, dim)
            add_torque(torque, i, ai, c0, c1, c2, dim)
        else:
            for a in range(dim):
                g[a] = upred[i, a] - upred[j, a]
            g[0] += rate * dr[1]  # the shear flow's velocity difference
            f_el, lost = power_law_force(k, eta, expo, clamp, tangential, dr, 1.0 / r,
                                         overlap, g, fij, dim)
        for a in range(dim):
            fi[a] += fij[a]
        if j > i:  # the measurements count each pair once
            dissipation += lost
            virial_xy += dr[0] * fij[1]
            virial_yx += dr[1] * fij[0]
            if measure:
                for a in range(dim):
                    for b in range(dim):
                        vir[a * dim + b] += dr[a] * fij[b]
                contacts += 1.0
                if rotating:
                    epot += frictional_energy(fpar, overlap, f_el) + u_t
                    sliding_contacts += 1.0 if sliding else 0.0
                else:
                    epot += power_law_energy(expo, overlap, f_el)
                max_ratio = fmax(max_ratio, overlap / sig)
    for a in range(dim):
        f[i, a] = fi[a]
    part[i, P_DIS] = dissipation
    part[i, P_VXY] = virial_xy
    part[i, P_VYX] = virial_yx
    if dynamics == sllod.DYN_OVERDAMPED:
        part[i, P_KXY] = 0.0
        part[i, P_BATH] = overdamped_velocity(u, f, i, sysf[s, G_ZETA], dim)
    else:
        kick_f = kick_factors(sysf, s)
        drag_f = drag_factors(sysf, s)
        ux, uy = kick_xy(u[i, 0], u[i, 1], fi[0], fi[1], kick_f, drag_f, dynamics)
        u[i, 0] = ux
        u[i, 1] = uy
        for a in range(2, dim):
            u[i, a] = kick_axis(u[i, a], fi[a], kick_f, drag_f, dynamics)
        part[i, P_KXY] = ux * uy
        part[i, P_BATH] = square(u, i, dim)
        if rotating:
            kick_spin(omega, torque, inertia, i, 0.5 * dt, omega_pred, False)
    if measure:
        part[i, P_CONTACTS] = contacts
        part[i, P_EPOT] = epot
        part[i, P_MAXOV] = max_ratio
        part[i, P_SLIDING] = sliding_contacts
        part[i, P_WZ] = omega[i, omega.shape[1] - 1] if rotating else 0.0
        kin = P_VIR + dim * dim
        for a in range(dim):
            for b in range(dim):
                part[i, P_VIR + a * dim + b] = vir[a * dim + b]
                part[i, kin + a * dim + b] = u[i, a] * u[i, b]


@cuda.jit
def chunk_sum(part, chunk_lo, chunk_hi, chunk_sys, sysi, out):
    """out[c, :] = the parts of chunk c summed in particle order (P_MAXOV: the maximum);
    the columns past N_EVERY_STEP on measurements only."""
    c = cuda.grid(1)
    if c >= out.shape[0]:
        return
    s = chunk_sys[c]
    if sysi[s, S_ACTIVE] == 0 or sysi[s, S_OVERFLOW] != 0:
        return
    ncol = part.shape[1] if sysi[s, S_MEASURE] != 0 else N_EVERY_STEP
    for q in range(ncol):
        v = 0.0
        for i in range(chunk_lo[c], chunk_hi[c]):
            v = fmax(v, part[i, q]) if q == P_MAXOV else v + part[i, q]
        out[c, q] = v


@cuda.jit
def finish(sysi, sysf, istate, acc, records, record_steps, chunk_part, dim):
    """Step 5 per system: the sums of its chunks into the open record acc[s, :], as
    ``integrator.advance`` does; a record when it is full, the blow-up checks (S_STATUS),
    the step count; inactive once it reaches its target or fails. ``dim`` = D. A system whose lists
    overflowed stays at its step, inactive, with S_STATUS = STATUS_OVERFLOW."""
    s = cuda.grid(1)
    if s >= sysi.shape[0] or sysi[s, S_ACTIVE] == 0:
        return
    if sysi[s, S_OVERFLOW] != 0:
        sysi[s, S_STATUS] = itg.STATUS_OVERFLOW
        sysi[s, S_ACTIVE] = 0
        return
    npart = chunk_part.shape[1]
    measure = sysi[s, S_MEASURE] != 0
    ncol = npart if measure else N_EVERY_STEP
    sums = cuda.local.array(MAX_PARTS, dtype=float64)
    for q in range(ncol):
        sums[q] = 0.0
    base = sysi[s, S_CHUNK_BASE]
    for c in range(base, base + sysi[s, S_NCHUNK]):
        for q in range(ncol):
            v = chunk_part[c, q]
            sums[q] = fmax(sums[q], v) if q == P_MAXOV else sums[q] + v
    dynamics = sysi[s, S_DYNAMICS]
    mass = sysf[s, G_MASS]
    zeta = sysf[s, G_ZETA]
    volume = sysf[s, G_VOLUME]
    inertia = dynamics != sllod.DYN_OVERDAMPED
    rotating = sysi[s, S_LAW] != LAW_POWER
    record = acc[s]
    if rotating:  # the column integrated at every step: the shear's power
        bath_slot = itg.OBS_P + dim * dim + itg.FR_POWER
        extra = shear_power(sysf[s, G_RATE], mass, sums[P_KXY], sums[P_VYX])
    else:  # the bath's dissipation
        bath_slot = -1 if dynamics == sllod.DYN_INERTIAL else itg.OBS_P + dim * dim
        extra = zeta * sums[P_BATH]
        if not inertia:
            extra *= 0.5  # (the trapezoidal rule, as ``integrator._overdamped_velocities``)
    add_every_step(record, sums[P_DIS], sums[P_KXY], sums[P_VXY], mass, volume, inertia,
                   bath_slot, extra)
    step = istate[s, itg.I_STEP] + 1
    istate[s, itg.I_STEP] = step
    if measure:
        temp = add_measurement(record, sums, P_VIR + dim * dim, sums, P_VIR,
                               sums[P_CONTACTS], sums[P_EPOT], sums[P_MAXOV], mass, volume,
                               sysi[s, S_N], inertia, sysi[s, S_KINETIC_SLOT], dim)
        if rotating:
            add_friction_measurement(record, itg.OBS_P + dim * dim, sums[P_SLIDING],
                                     sums[P_CONTACTS], sums[P_WZ], sysi[s, S_N])
        record[itg.OBS_ZNR] = math.nan  # (the rattler-free Z is a CPU-only option)
        istate[s, itg.I_ACC] += 1
        status = blow_up_status(temp, sums[P_DIS], sums[P_MAXOV], sysf[s, G_TMAX])
        if status != itg.STATUS_OK:
            sysi[s, S_STATUS] = status
            sysi[s, S_ACTIVE] = 0
            return
        per_record = sysi[s, S_PER_RECORD]
        if istate[s, itg.I_ACC] == per_record:
            r = istate[s, itg.I_RECORD]
            if r < sysi[s, S_NREC]:  # past the schedule the state goes on, unrecorded
                write_record(record, records[s, r], sysi[s, S_NOBS], per_record,
                             sysi[s, S_SAMPLE_EVERY], bath_slot)
                record_steps[s, r] = step
                istate[s, itg.I_RECORD] = r + 1
            for q in range(acc.shape[1]):
                acc[s, q] = 0.0
            istate[s, itg.I_ACC] = 0
    if step >= sysi[s, S_TARGET]:
        sysi[s, S_ACTIVE] = 0

