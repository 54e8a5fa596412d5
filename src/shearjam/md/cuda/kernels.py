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
   squared displacement |s_i|^2 since the short-list build (``sllod``'s formulas);
2. ``chunk_max`` / ``decide``: per chunk of particles, then per system: the largest
   displacement and the neighbour-list rule of ``neighbors.needs_rebuild`` (the same two
   lists as the CPU: a Verlet list with ``skin`` and a short list with ``near_skin``);
   the image table of the step;
3. ``lists.bin_particles`` / ``lists.build_verlet`` / ``lists.build_near``: only for the
   systems whose flags say so (``lists``);
4. ``forces``: one thread per particle gathers the forces of its own short-list row (each
   pair is computed by both of its threads, exactly antisymmetric, no atomics: the result
   does not depend on scheduling), then the second half kick, and the per-particle parts of
   the measurements;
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

from shearjam.md import integrator as itg
from shearjam.md.cuda import cuda_module, simulated
from shearjam.md.cuda.laws import power_law_pair

cuda = cuda_module()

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
N_SYSI = 23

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
G_TMAX = 11  # temperature of a blow-up (engine._temperature_bound)
G_VOLUME = 12
G_WRAP = 13  # Lees-Edwards offset at the step of the Verlet build (wrap and search)
G_KICK = 14  # sllod.kick_factors of dt/2: 3 values
G_DRAG = 17  # sllod.drag_factors of dt/2: 4 values
G_DRIFT = 21  # sllod.drift_factors of dt: 4 values
G_STRAIN0 = 25  # strain at step 0 (EngineState.strain0)
N_SYSF = 26

# per-particle parts of the measurements: part[i, P_*] (pairs counted at their lower index)
P_DIS = 0  # dissipated power of its pairs
P_VXY = 1  # sum x_ij F_ij,y of its pairs
P_KXY = 2  # u_x u_y after the kick
P_BATH = 3  # DRAG: |u|^2 after the kick; OVERDAMPED: u(t).(u(t) + u(t+dt))
P_CONTACTS = 4
P_EPOT = 5
P_MAXOV = 6  # largest overlap / contact distance (a maximum, not a sum)
P_VIR = 7  # virial [D, D] of its pairs at P_VIR + a D + b, then the kinetic u_a u_b
N_EVERY_STEP = 4  # parts summed at every step; the rest on measurements only

#: least particles per chunk of the reductions
CHUNK = 64
#: threads per block of the kernels (the simulator runs a Python thread for each: fewer)
BLOCK = 8 if simulated() else 128


def n_parts(dim: int) -> int:
    """Columns of the per-particle parts: the scalars, the virial and the kinetic tensor."""
    return P_VIR + 2 * dim * dim


def chunk_width(n: int) -> int:
    """Particles per chunk for a system of n: about sqrt(n), so that the two sequential
    levels of a reduction (a chunk, then the chunks of a system) are equally long."""
    return max(CHUNK, math.isqrt(max(n - 1, 0)) + 1)


def launch(kernel, n: int):
    """``kernel`` configured for n threads (one per particle, chunk or system)."""
    return kernel[max(1, (n + BLOCK - 1) // BLOCK), BLOCK]


@cuda.jit(device=True)
def fmax(a, b):
    """The larger of two floats (spelled out: the builtin max of numba's CUDA target
    does not compile everywhere)."""
    return a if a >= b else b


@cuda.jit(device=True)
def imin(a, b):
    """The smaller of two integers (as ``fmax``)."""
    return a if a <= b else b


@cuda.jit(device=True)
def kick_xy(ux, uy, fx, fy, sysf, s, dynamics):
    """(u_x, u_y) after a half kick (``sllod.kick``, with DRAG ``sllod.kick_drag``)."""
    if dynamics == itg.DYN_DRAG:
        b = sysf[s, G_DRAG]
        e1 = sysf[s, G_DRAG + 1]
        e2 = sysf[s, G_DRAG + 2]
        a = sysf[s, G_DRAG + 3]
        return (cuda.fma(e2, fy, cuda.fma(e1, uy, cuda.fma(b, fx, a * ux))),
                cuda.fma(b, fy, a * uy))
    h_m = sysf[s, G_KICK]
    return (cuda.fma(sysf[s, G_KICK + 2], fy, cuda.fma(sysf[s, G_KICK + 1], uy,
                                                       cuda.fma(h_m, fx, ux))),
            cuda.fma(h_m, fy, uy))


@cuda.jit(device=True)
def kick_axis(ua, fa, sysf, s, dynamics):
    """A neutral component after a half kick (``sllod``)."""
    if dynamics == itg.DYN_DRAG:
        return cuda.fma(sysf[s, G_DRAG], fa, sysf[s, G_DRAG + 3] * ua)
    return cuda.fma(sysf[s, G_KICK], fa, ua)


@cuda.jit(device=True)
def offset_at(step, dt, rate, box, strain0):
    """``integrator.offset_at``: the Lees-Edwards offset after ``step`` steps."""
    v = cuda.fma(rate * dt, step, strain0) * box
    return v - box * math.floor(v / box)


@cuda.jit(device=True)
def needs_rebuild(max_disp, rate, time_since_build, dmax, skin, margin):
    """``neighbors.needs_rebuild``."""
    return 2.0 * max_disp + rate * time_since_build * (dmax + skin) >= skin - margin


@cuda.jit
def drift(x, u, f, upred, x_ref, d2, sys_of, sysi, sysf, istate):
    """Step 1 for every particle of an active system: x, u, upred [N, D] in place,
    d2[i] = |s_i|^2 [length^2] (0 for the other particles)."""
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
    rate_dt = sysf[s, G_DRIFT + 1]
    shear_dt = sysf[s, G_DRIFT + 2]
    half_box = sysf[s, G_DRIFT + 3]
    ux = u[i, 0]
    uy = u[i, 1]
    if dynamics != itg.DYN_OVERDAMPED:
        ux, uy = kick_xy(ux, uy, f[i, 0], f[i, 1], sysf, s, dynamics)
        u[i, 0] = ux
        u[i, 1] = uy
        px, py = kick_xy(ux, uy, f[i, 0], f[i, 1], sysf, s, dynamics)
        upred[i, 0] = px
        upred[i, 1] = py
    y = x[i, 1]
    x0 = cuda.fma(shear_dt, uy, cuda.fma(rate_dt, y - half_box, cuda.fma(dt, ux, x[i, 0])))
    y = cuda.fma(dt, uy, y)
    x[i, 0] = x0
    x[i, 1] = y
    s0 = cuda.fma(-sheared, x_ref[i, 1] - half_box, x0 - x_ref[i, 0])
    s1 = y - x_ref[i, 1]
    q = cuda.fma(s1, s1, s0 * s0)
    for a in range(2, dim):
        ua = u[i, a]
        if dynamics != itg.DYN_OVERDAMPED:
            ua = kick_axis(ua, f[i, a], sysf, s, dynamics)
            u[i, a] = ua
            upred[i, a] = kick_axis(ua, f[i, a], sysf, s, dynamics)
        xa = cuda.fma(dt, ua, x[i, a])
        x[i, a] = xa
        sa = xa - x_ref[i, a]
        q = cuda.fma(sa, sa, q)
    d2[i] = q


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
        sysi[s, S_MEASURE] = 1 if (step + 1) % sysi[s, S_SAMPLE_EVERY] == 0 else 0
    sysi[s, S_REDO] = 0
    build = istate[s, itg.I_BUILD]
    offset = (offset_at(build, dt, rate, box, sysf[s, G_STRAIN0])
              + rate * dt * box * (step + 1 - build))
    for code in range(shifts.shape[1]):  # geometry.image_shifts
        nx = code % 5 - 2
        rest = code // 5
        ny = rest % 3 - 1
        rest //= 3
        shifts[s, code, 0] = nx * box + ny * offset
        shifts[s, code, 1] = ny * box
        for a in range(2, dim):
            shifts[s, code, a] = (rest % 3 - 1) * box
            rest //= 3
    if sysi[s, S_VERLET] != 0 and sysi[s, S_NCELL] >= 3:
        first = sysi[s, S_CELL_BASE]
        ncell = sysi[s, S_NCELL]
        total = ncell
        for _ in range(1, dim):
            total *= ncell
        for c in range(first, first + total):
            cell_count[c] = 0


@cuda.jit
def forces(x, u, f, upred, diam, sys_of, sysi, sysf, shifts, near_nbr, near_image,
           near_count, part):
    """Steps 4-5 per particle: f_i [N, D] from its short-list row (the contact law's CUDA
    twin, ``laws``), then u_i: the second half kick, or u = F/zeta (OVERDAMPED); the parts
    of the measurements into part[i, P_*]."""
    i = cuda.grid(1)
    if i >= x.shape[0]:
        return
    s = sys_of[i]
    if sysi[s, S_ACTIVE] == 0 or sysi[s, S_OVERFLOW] != 0:
        return
    dim = x.shape[1]
    measure = sysi[s, S_MEASURE] != 0
    rate = sysf[s, G_RATE]
    k = sysf[s, G_K]
    eta = sysf[s, G_ETA]
    expo = sysf[s, G_EXPO]
    clamp = sysi[s, S_CLAMP] != 0
    tangential = sysi[s, S_TANGENTIAL] != 0
    dynamics = sysi[s, S_DYNAMICS]
    dr = cuda.local.array(4, dtype=float64)
    g = cuda.local.array(4, dtype=float64)
    fij = cuda.local.array(4, dtype=float64)
    fi = cuda.local.array(4, dtype=float64)
    vir = cuda.local.array(16, dtype=float64)
    for a in range(dim):
        fi[a] = 0.0
    for q in range(dim * dim):
        vir[q] = 0.0
    dissipation = 0.0
    virial_xy = 0.0
    contacts = 0.0
    epot = 0.0
    max_ratio = 0.0
    di = diam[i]
    for m in range(near_count[i]):
        j = near_nbr[i, m]
        code = near_image[i, m]
        sig = 0.5 * (di + diam[j])
        r2 = 0.0
        for a in range(dim):
            dr[a] = x[i, a] - x[j, a] + shifts[s, code, a]
            r2 += dr[a] * dr[a]
        if r2 >= sig * sig:
            continue
        r = math.sqrt(r2)
        overlap = sig - r
        for a in range(dim):
            g[a] = upred[i, a] - upred[j, a]
        g[0] += rate * dr[1]  # the shear flow's velocity difference
        f_el, lost = power_law_pair(k, eta, expo, clamp, tangential, dr, 1.0 / r, overlap, g,
                                    fij, dim)
        for a in range(dim):
            fi[a] += fij[a]
        if j > i:  # the measurements count each pair once
            dissipation += lost
            virial_xy += dr[0] * fij[1]
            if measure:
                for a in range(dim):
                    for b in range(dim):
                        vir[a * dim + b] += dr[a] * fij[b]
                contacts += 1.0
                epot += f_el * overlap / (expo + 1.0)
                max_ratio = fmax(max_ratio, overlap / sig)
    for a in range(dim):
        f[i, a] = fi[a]
    part[i, P_DIS] = dissipation
    part[i, P_VXY] = virial_xy
    if dynamics == itg.DYN_OVERDAMPED:
        zeta = sysf[s, G_ZETA]
        w = 0.0
        for a in range(dim):
            old = u[i, a]
            new = fi[a] / zeta
            w = cuda.fma(old, old + new, w)
            u[i, a] = new
        part[i, P_KXY] = 0.0
        part[i, P_BATH] = w
    else:
        ux, uy = kick_xy(u[i, 0], u[i, 1], fi[0], fi[1], sysf, s, dynamics)
        u[i, 0] = ux
        u[i, 1] = uy
        for a in range(2, dim):
            u[i, a] = kick_axis(u[i, a], fi[a], sysf, s, dynamics)
        part[i, P_KXY] = ux * uy
        sq = u[i, 0] * u[i, 0]
        for a in range(1, dim):
            sq = cuda.fma(u[i, a], u[i, a], sq)
        part[i, P_BATH] = sq
    if measure:
        part[i, P_CONTACTS] = contacts
        part[i, P_EPOT] = epot
        part[i, P_MAXOV] = max_ratio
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
    sums = cuda.local.array(39, dtype=float64)  # n_parts(4)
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
    n = sysi[s, S_N]
    bath = itg.OBS_P + dim * dim
    acc[s, itg.OBS_DIS] += sums[P_DIS]
    if dynamics == itg.DYN_OVERDAMPED:
        acc[s, itg.OBS_S] -= sums[P_VXY] / volume
        acc[s, bath] += 0.5 * zeta * sums[P_BATH]
    else:
        acc[s, itg.OBS_S] -= (mass * sums[P_KXY] + sums[P_VXY]) / volume
        if dynamics == itg.DYN_DRAG:
            acc[s, bath] += zeta * sums[P_BATH]
    step = istate[s, itg.I_STEP] + 1
    istate[s, itg.I_STEP] = step
    if measure:
        kin = P_VIR + dim * dim
        ksum = 0.0
        for a in range(dim):
            ksum += mass * sums[kin + a * dim + a]
            for b in range(dim):
                if dynamics == itg.DYN_OVERDAMPED:
                    acc[s, itg.OBS_P + a * dim + b] += sums[P_VIR + a * dim + b] / volume
                else:
                    acc[s, itg.OBS_P + a * dim + b] += (mass * sums[kin + a * dim + b]
                                                        + sums[P_VIR + a * dim + b]) / volume
        temp = ksum / (dim * n)
        acc[s, itg.OBS_T] += temp
        acc[s, itg.OBS_Z] += 2.0 * sums[P_CONTACTS] / n
        acc[s, itg.OBS_EPOT] += sums[P_EPOT] / n
        acc[s, itg.OBS_MAX_OVERLAP] += sums[P_MAXOV]
        acc[s, itg.OBS_ZNR] = math.nan  # (the rattler-free Z is a CPU-only option)
        istate[s, itg.I_ACC] += 1
        status = itg.STATUS_OK
        if not (math.isfinite(temp) and math.isfinite(sums[P_DIS])):
            status = itg.STATUS_NONFINITE
        elif sums[P_MAXOV] > itg.MAX_OVERLAP_RATIO:
            status = itg.STATUS_OVERLAP
        elif temp > sysf[s, G_TMAX]:
            status = itg.STATUS_HOT
        if status != itg.STATUS_OK:
            sysi[s, S_STATUS] = status
            sysi[s, S_ACTIVE] = 0
            return
        per_record = sysi[s, S_PER_RECORD]
        if istate[s, itg.I_ACC] == per_record:
            r = istate[s, itg.I_RECORD]
            nobs = sysi[s, S_NOBS]
            if r < sysi[s, S_NREC]:  # past the schedule the state goes on, unrecorded
                every = sysi[s, S_SAMPLE_EVERY]
                for q in range(nobs):
                    every_step = q == itg.OBS_DIS or q == itg.OBS_S
                    if dynamics != itg.DYN_INERTIAL:
                        every_step = every_step or q == bath
                    records[s, r, q] = acc[s, q] / (per_record * (every if every_step else 1))
                record_steps[s, r] = step
                istate[s, itg.I_RECORD] = r + 1
            for q in range(acc.shape[1]):
                acc[s, q] = 0.0
            istate[s, itg.I_ACC] = 0
    if step >= sysi[s, S_TARGET]:
        sysi[s, S_ACTIVE] = 0

