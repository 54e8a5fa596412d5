"""Many systems side by side on one GPU: one launch advances all of them by a step.

A ``Batch`` takes host ``EngineState``s of one dimension (any N, phi, rate, seed, dynamics,
schedule), packs their particles one after the other into device arrays, and keeps each
system's parameters and bookkeeping in its own rows (``kernels``: sysi, sysf, istate,
fstate, acc, records). ``advance`` gives each system its own number of steps; a system that
reaches its target (or blows up) goes inactive and the others go on. ``sync`` writes one
system's arrays back into its EngineState in the CPU engine's layout (half lists, and the
contact history of each pair once, included), so that checkpoints, results and the CPU
backend read it as their own.

No array travels to the host during the steps of an ``advance``: the host only enqueues the
launches; it reads the small per-system table at the end, to see which systems finished,
blew up or need larger lists (then the arrays grow and those systems redo the list build of
their step, ``kernels.S_REDO``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shearjam.config import EngineSettings, RunConfig
from shearjam.errors import ConfigError
from shearjam.md import integrator as itg
from shearjam.md.cuda import cuda_module, lists
from shearjam.md.cuda.laws import CUDA_LAWS, LAW_POWER, history_parity, law_code
from shearjam.md.geometry import n_image_codes
from shearjam.md.sllod import drag_factors, drift_factors, kick_factors
from shearjam.md.state import EngineState


def check_supported(cfg: RunConfig) -> None:
    """Refuse, naming the option, what the cuda backend does not implement."""
    from shearjam.md.contact import DEFAULT_LAW

    name = getattr(cfg, "contact_law", DEFAULT_LAW)
    if name not in CUDA_LAWS:
        raise ConfigError(f"contact_law = {name!r} is not implemented by the cuda backend "
                          f"(it has: {', '.join(CUDA_LAWS)}); use --backend cpu")
    if cfg.exclude_rattlers:
        raise ConfigError("exclude_rattlers = true is not implemented by the cuda backend "
                          "(the rattler-free Z is computed on the CPU only); use "
                          "--backend cpu or exclude_rattlers = false")


def n_cells(cfg: RunConfig, settings: EngineSettings, box: float) -> int:
    """Cells per axis of the cell list, as ``neighbors.build_neighbors`` picks them."""
    return int(box // (max(cfg.diameters) + settings.skin))


def bytes_per_system(cfg: RunConfig, settings: EngineSettings, records: int) -> int:
    """Device memory of one system in a batch (an estimate with the initial list sizes)."""
    from shearjam.md.contact import law_for
    from shearjam.md.cuda.kernels import n_parts
    from shearjam.md.neighbors import neighbor_capacity

    d, n = cfg.dim, cfg.n
    row = 2 * neighbor_capacity(d, cfg.number_density, max(cfg.diameters), settings.skin) + 8
    per_particle = 8 * (5 * d + 2 + n_parts(d)) + 4 + 2 * row * 5 + 8
    width = law_for(cfg).history_width(d)
    if width:  # spins (4 arrays), inertia, half-step u; the history, its saved copy and rows
        per_particle += 8 * (4 * 3 + 1 + d) + row * (2 * 8 * width + 4) + 4
    box = cfg.box_length
    ncell = max(1, n_cells(cfg, settings, box)) ** d
    cells = ncell * 4 * (1 + _cell_capacity(n, ncell))
    obs = max(itg.n_observables(d, bath=True), itg.n_observables(d, rotations=d in (2, 3)))
    return n * per_particle + cells + 8 * records * (obs + 1) + 4096


def _cell_capacity(n: int, cells: int) -> int:
    """Room per cell: generous for the density fluctuations of a packing (it grows when a
    build finds a fuller cell)."""
    return int(3 * n / max(cells, 1)) + 8


class Batch:
    """Systems advanced together on the GPU (see the module docstring).

    states: host states of one dimension, each at any step of its schedule (new, or loaded
    from a checkpoint of either backend). They are copied to the device here; they are only
    written again by ``sync``.
    """

    def __init__(self, states: Sequence[EngineState]):
        from shearjam.md.blowup import temperature_bound
        from shearjam.md.contact import DEFAULT_LAW, law_for
        from shearjam.md.cuda import kernels as K

        if not states:
            raise ConfigError("a batch needs at least one system")
        dims = {st.config.dim for st in states}
        if len(dims) != 1:
            raise ConfigError(f"the systems of a batch must share one dimension, got "
                              f"dims {sorted(dims)}")
        for st in states:
            check_supported(st.config)
        self.cuda = cuda_module()
        self.states = list(states)
        self.dim = d = dims.pop()
        nsys = len(states)
        sizes = np.array([st.config.n for st in states], np.int64)
        self.starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        self.n_total = int(sizes.sum())
        # room for every system's columns
        self.nobs = max(itg.n_observables(d, bath=True), *(st.acc.shape[0] for st in states))
        names = [getattr(st.config, "contact_law", DEFAULT_LAW) for st in states]
        # history values per Verlet entry: the widest law's (0: no law keeps any)
        self.width = max(law_for(st.config).history_width(d) for st in states)
        spins = 3 if d == 3 else 1  # angular velocity components (D = 2: about z)

        sysi = np.zeros((nsys, K.N_SYSI), np.int64)
        sysf = np.zeros((nsys, K.N_SYSF))
        chunk_lo, chunk_hi, chunk_sys = [], [], []
        cell_base = 0
        cell_room = 1
        nrec = max(st.records.shape[0] for st in states)
        records = np.full((nsys, max(nrec, 1), self.nobs), np.nan)
        record_steps = np.zeros((nsys, max(nrec, 1)), np.int64)
        acc = np.zeros((nsys, self.nobs))
        rows, cols, codes, near_rows, near_cols, near_codes = [], [], [], [], [], []
        histories = []
        omega = np.zeros((self.n_total, spins))
        omega_pred = np.zeros((self.n_total, spins))
        torque = np.zeros((self.n_total, spins))
        inertia = np.ones(self.n_total)
        for s, st in enumerate(states):
            cfg, eng = st.config, st.settings
            n, start = cfg.n, int(self.starts[s])
            ncell = n_cells(cfg, eng, st.box)
            ncells = ncell**d if ncell >= 3 else 0
            par = law_for(cfg).params(cfg)
            sysi[s, [K.S_START, K.S_N, K.S_NCELL, K.S_CELL_BASE]] = start, n, ncell, cell_base
            sysi[s, K.S_CHUNK_BASE] = len(chunk_lo)
            sysi[s, [K.S_SAMPLE_EVERY, K.S_PER_RECORD]] = (st.schedule.sample_every,
                                                          st.schedule.per_record)
            sysi[s, K.S_DYNAMICS] = itg.DYNAMICS_CODES[cfg.dynamics]
            sysi[s, K.S_TANGENTIAL] = bool(cfg.tangential_damping)
            sysi[s, K.S_CLAMP] = bool(par.clamp)
            sysi[s, K.S_NOBS] = st.acc.shape[0]
            sysi[s, K.S_NREC] = st.records.shape[0]
            sysi[s, K.S_KINETIC_SLOT] = st.kinetic_slot
            sysi[s, K.S_LAW] = law_code(names[s])
            rotating = sysi[s, K.S_LAW] != LAW_POWER
            if rotating:
                sysi[s, K.S_SLIDE_DASHPOT] = bool(par.slide_dashpot)
                sysf[s, [K.G_KT, K.G_ETA_T, K.G_MU]] = par.kt, par.eta_t, par.mu
                own = slice(start, start + n)
                omega[own], omega_pred[own], torque[own] = st.omega, st.omega_pred, st.torque
                inertia[own] = st.inertia()
            volume = 1.0
            for _ in range(d):  # box**D as the CPU kernel multiplies it
                volume *= st.box
            sysf[s, :K.G_WRAP] = (st.box, cfg.dt, cfg.rate, cfg.mass, cfg.zeta, par.k,
                                  par.eta, par.expo, eng.skin, eng.near_skin,
                                  float(st.diam.max()), temperature_bound(cfg), volume)
            sysf[s, K.G_KICK:K.G_KICK + 3] = kick_factors(0.5 * cfg.dt, cfg.rate, 1.0 / cfg.mass)
            sysf[s, K.G_DRAG:K.G_DRAG + 4] = drag_factors(0.5 * cfg.dt, cfg.rate,
                                                          1.0 / cfg.mass, cfg.zeta)
            sysf[s, K.G_DRIFT:K.G_DRIFT + 4] = drift_factors(cfg.dt, cfg.rate, st.box)
            sysf[s, K.G_STRAIN0] = st.strain0
            width = K.chunk_width(n)
            sysi[s, K.S_NCHUNK] = math.ceil(n / width)
            for lo in range(0, n, width):
                chunk_lo.append(start + lo)
                chunk_hi.append(start + min(n, lo + width))
                chunk_sys.append(s)
            cell_base += ncells
            if ncells:
                cell_room = max(cell_room, _cell_capacity(n, ncells))
            records[s, :st.records.shape[0], :st.acc.shape[0]] = st.records
            record_steps[s, :st.records.shape[0]] = st.record_steps
            acc[s, :st.acc.shape[0]] = st.acc
            listed = np.arange(st.outer_nbr.shape[1])[None, :] < st.outer_count[:, None]
            i = np.repeat(np.arange(n), st.outer_count)  # (row-major: the same order)
            j, img = st.outer_nbr[listed], st.outer_image[listed]
            kept = np.zeros((i.size, self.width))
            parity = np.ones(self.width)
            if rotating:
                w = st.history.shape[2]
                kept[:, :w] = st.history[listed]
                parity[:w] = history_parity(names[s], d)
            r, c, k, h = lists.to_full(i, j, img, d, kept, parity)
            rows.append(r + start)
            cols.append(c + start)
            codes.append(k)
            histories.append(h)
            r, c, k, _ = lists.to_full(*(np.asarray(a) for a in st.pairs()), d)
            near_rows.append(r + start)
            near_cols.append(c + start)
            near_codes.append(k)
        full_rows = np.concatenate(rows)
        capacity = int(np.bincount(full_rows, minlength=self.n_total).max(initial=0) * 1.5) + 8
        self.capacity = capacity
        cuda = self.cuda
        self.x = cuda.to_device(np.concatenate([st.x for st in states]))
        self.u = cuda.to_device(np.concatenate([st.u for st in states]))
        self.f = cuda.to_device(np.concatenate([st.f for st in states]))
        self.upred = cuda.to_device(np.concatenate([st.upred for st in states]))
        self.x_ref = cuda.to_device(np.concatenate([st.x_ref for st in states]))
        self.diam = cuda.to_device(np.concatenate([st.diam for st in states]))
        self.sys_of = cuda.to_device(np.repeat(np.arange(nsys, dtype=np.int32), sizes))
        self.d2 = cuda.device_array(self.n_total)
        self.part = cuda.device_array((self.n_total, K.n_parts(d)))
        self.chunk_lo = cuda.to_device(np.array(chunk_lo, np.int64))
        self.chunk_hi = cuda.to_device(np.array(chunk_hi, np.int64))
        self.chunk_sys = cuda.to_device(np.array(chunk_sys, np.int32))
        self.chunk_d2 = cuda.device_array(len(chunk_lo))
        self.chunk_part = cuda.device_array((len(chunk_lo), K.n_parts(d)))
        self.sysi = cuda.to_device(sysi)
        self.sysf = cuda.to_device(sysf)
        self.istate = cuda.to_device(np.stack([st.istate for st in states]))
        self.fstate = cuda.to_device(np.stack([st.fstate for st in states]))
        self.acc = cuda.to_device(acc)
        self.records = cuda.to_device(records)
        self.record_steps = cuda.to_device(record_steps)
        self.shifts = cuda.device_array((nsys, n_image_codes(d), d))
        self.cell_count = cuda.to_device(np.zeros(max(cell_base, 1), np.int32))
        self.cell_members = cuda.device_array((max(cell_base, 1), cell_room), np.int32)
        if not self.width:  # no system rotates: one-element stand-ins the kernels skip
            omega = omega_pred = torque = np.zeros((1, 1))
            inertia = np.ones(1)
        self.omega = cuda.to_device(omega)
        self.omega_pred = cuda.to_device(omega_pred)
        self.torque = cuda.to_device(torque)
        self.inertia = cuda.to_device(inertia)
        self.u_half = cuda.device_array((self.n_total if self.width else 1, d))
        self.omega_half = cuda.device_array(omega.shape)
        self._lists = {}
        nbr, image, count, hist = lists.pack_rows(self.n_total, full_rows, np.concatenate(cols),
                                                  np.concatenate(codes), capacity,
                                                  np.concatenate(histories))
        self._lists["verlet"] = [cuda.to_device(nbr), cuda.to_device(image),
                                 cuda.to_device(count)]
        nbr, image, count, _ = lists.pack_rows(self.n_total, np.concatenate(near_rows),
                                               np.concatenate(near_cols),
                                               np.concatenate(near_codes), capacity)
        self._lists["near"] = [cuda.to_device(nbr), cuda.to_device(image),
                               cuda.to_device(count)]
        self._history_arrays(hist)
        self.nchunks = len(chunk_lo)
        self.nsys = nsys
        self._plan()

    def _history_arrays(self, hist: np.ndarray, saved: tuple | None = None) -> None:
        """The device history (flat: entry m of row i at (i capacity + m) width) from hist
        [N_total, capacity, width], and the saved rows and history of ``kernels.save_verlet``
        (``saved``: host nbr, count, history to keep, else empty); one-element stand-ins
        when no system keeps a history."""
        cuda = self.cuda
        if not self.width:
            self.hist = cuda.device_array(1)
            self.saved = [cuda.device_array((1, 1), np.int32), cuda.device_array(1, np.int32),
                          cuda.device_array(1)]
            return
        self.hist = cuda.to_device(hist.reshape(-1))
        if saved is None:
            saved = (np.zeros((self.n_total, self.capacity), np.int32),
                     np.zeros(self.n_total, np.int32), np.zeros(hist.shape))
        self.saved = [cuda.to_device(saved[0]), cuda.to_device(saved[1]),
                      cuda.to_device(saved[2].reshape(-1))]

    def _plan(self) -> None:
        """The launches of one step, configured once (again after the arrays grow)."""
        from shearjam.md.cuda import kernels as K

        n, c, s = self.n_total, self.nchunks, self.nsys
        vnbr, vimg, vcount = self._lists["verlet"]
        nnbr, nimg, ncount = self._lists["near"]
        spins = (self.omega, self.omega_pred, self.torque, self.inertia, self.u_half,
                 self.omega_half)
        history = (self.hist, *self.saved, self.width)
        self._launches = [
            (K.launch(K.drift, n), (self.x, self.u, self.f, self.upred, self.x_ref, self.d2,
                                    self.sys_of, self.sysi, self.sysf, self.istate, *spins)),
            (K.launch(K.chunk_max, c), (self.d2, self.chunk_lo, self.chunk_hi, self.chunk_d2)),
            (K.launch(K.decide, s), (self.sysi, self.sysf, self.istate, self.fstate,
                                     self.chunk_d2, self.shifts, self.cell_count)),
            (K.launch(K.save_verlet, n), (self.sys_of, self.sysi, vnbr, vcount, *history)),
            (K.launch(lists.bin_particles, n), (self.x, self.sys_of, self.sysi, self.sysf,
                                                self.cell_count, self.cell_members)),
            (K.launch(lists.build_verlet, n), (self.x, self.diam, self.sys_of, self.sysi,
                                               self.sysf, self.cell_count, self.cell_members,
                                               vnbr, vimg, vcount)),
            (K.launch(K.carry_history, n), (self.sys_of, self.sysi, vnbr, vcount, *history)),
            (K.launch(lists.build_near, n), (self.x, self.x_ref, self.diam, self.sys_of,
                                             self.sysi, self.sysf, self.shifts, vnbr, vimg,
                                             vcount, nnbr, nimg, ncount)),
            (K.launch(K.forces, n), (self.x, self.u, self.f, self.upred, self.diam,
                                     self.sys_of, self.sysi, self.sysf, self.shifts, nnbr,
                                     nimg, ncount, vnbr, vimg, vcount, *spins, self.hist,
                                     self.width, self.part)),
            (K.launch(K.chunk_sum, c), (self.part, self.chunk_lo, self.chunk_hi,
                                        self.chunk_sys, self.sysi, self.chunk_part)),
            (K.launch(K.finish, s), (self.sysi, self.sysf, self.istate, self.acc, self.records,
                                     self.record_steps, self.chunk_part, self.dim)),
        ]

    # -- stepping ---------------------------------------------------------------------------
    def _step(self) -> None:
        """Enqueue the launches of one step of every active system (``kernels``)."""
        for kernel, args in self._launches:
            kernel(*args)

    def advance(self, nsteps: Sequence[int]) -> np.ndarray:
        """Advance system s by nsteps[s] steps (0: leave it), all in the same launches; the
        host states' step counts (istate[I_STEP]) follow, the rest waits for ``sync``.
        Returns the STATUS_* of each system (a blown-up system stays at its failing step
        and is not advanced again)."""
        from shearjam.md.cuda import kernels as K

        if len(nsteps) != self.nsys:
            raise ValueError(f"nsteps must have one entry per system ({self.nsys}), got "
                             f"{len(nsteps)}")
        sysi = self.sysi.copy_to_host()
        steps = self.istate.copy_to_host()[:, itg.I_STEP]
        go = (np.asarray(nsteps, np.int64) > 0) & (sysi[:, K.S_STATUS] == itg.STATUS_OK)
        sysi[:, K.S_TARGET] = steps + np.asarray(nsteps, np.int64)
        sysi[:, K.S_ACTIVE] = go
        self.sysi.copy_to_device(sysi)
        while go.any():
            for _ in range(int((sysi[go, K.S_TARGET] - steps[go]).max())):
                self._step()
            sysi = self.sysi.copy_to_host()
            steps = self.istate.copy_to_host()[:, itg.I_STEP]
            go = sysi[:, K.S_STATUS] == itg.STATUS_OVERFLOW
            if go.any():
                self._grow(sysi, go)
        for st, step in zip(self.states, steps, strict=True):  # the driver loops on it
            st.istate[itg.I_STEP] = step
        return sysi[:, K.S_STATUS].copy()

    def _grow(self, sysi: np.ndarray, overflowed: np.ndarray) -> None:
        """Larger list rows and cells for the sizes the failed builds needed (contents kept),
        then those systems redo the list builds of their step."""
        from shearjam.md.cuda import kernels as K

        cuda = self.cuda
        need = int(sysi[overflowed, K.S_NEED_CAP].max())
        if need > self.capacity:
            self._grow_rows(int(need * 1.5) + 8)
        need_cell = int(sysi[overflowed, K.S_NEED_CELL].max())
        if need_cell > self.cell_members.shape[1]:
            self.cell_members = cuda.device_array((self.cell_members.shape[0],
                                                   int(need_cell * 1.5) + 4), np.int32)
        self._plan()
        sysi[overflowed, K.S_STATUS] = itg.STATUS_OK
        sysi[overflowed, K.S_ACTIVE] = 1
        sysi[overflowed, K.S_REDO] = 1
        sysi[overflowed, K.S_OVERFLOW] = 0
        self.sysi.copy_to_device(sysi)

    def _grow_rows(self, capacity: int) -> None:
        """List rows (and the history and its saved copy, entry by entry) of ``capacity``
        entries, their contents kept (the entries past it dropped: for tests)."""
        cuda = self.cuda

        def resized(host: np.ndarray) -> np.ndarray:
            """host [N_total, capacity now, ...] cut or padded to ``capacity``."""
            out = np.zeros((host.shape[0], capacity, *host.shape[2:]), host.dtype)
            keep = min(capacity, host.shape[1])
            out[:, :keep] = host[:, :keep]
            return out

        for key in ("verlet", "near"):
            rows = self._lists[key]
            for q in (0, 1):
                rows[q] = cuda.to_device(resized(rows[q].copy_to_host()))
        old = (self.n_total, self.capacity, self.width)
        self.capacity = capacity
        if self.width:
            self._history_arrays(resized(self.hist.copy_to_host().reshape(old)),
                                 (resized(self.saved[0].copy_to_host()),
                                  self.saved[1].copy_to_host(),
                                  resized(self.saved[2].copy_to_host().reshape(old))))

    # -- back to the host -------------------------------------------------------------------
    def sync(self, systems: Sequence[int] | None = None) -> None:
        """Write systems (default: all) back into their EngineStates, in the CPU layout."""
        host = {name: getattr(self, name).copy_to_host()
                for name in ("x", "u", "f", "upred", "x_ref", "istate", "fstate", "acc",
                             "records", "record_steps", "omega", "omega_pred", "torque",
                             "hist")}
        if self.width:
            host["hist"] = host["hist"].reshape(self.n_total, self.capacity, self.width)
        for key in ("verlet", "near"):
            for q, arr in enumerate(self._lists[key]):
                host[f"{key}{q}"] = arr.copy_to_host()
        for s in range(self.nsys) if systems is None else systems:
            self._fill(s, host)

    def _fill(self, s: int, host: dict[str, np.ndarray]) -> None:
        st = self.states[s]
        n, start = st.config.n, int(self.starts[s])
        part = slice(start, start + n)
        for name in ("x", "u", "f", "upred", "x_ref"):
            getattr(st, name)[:] = host[name][part]
        st.istate[:] = host["istate"][s]
        st.fstate[:] = host["fstate"][s]
        st.acc[:] = host["acc"][s, :st.acc.shape[0]]
        st.records[:] = host["records"][s, :st.records.shape[0], :st.acc.shape[0]]
        st.record_steps[:] = host["record_steps"][s, :st.records.shape[0]]
        rotating = st.frictional
        i, j, code, kept = lists.to_half(host["verlet0"][part], host["verlet1"][part],
                                         host["verlet2"][part], start,
                                         host["hist"][part] if rotating else None)
        count = np.bincount(i, minlength=n).astype(np.int32)
        width = max(st.outer_nbr.shape[1], int(count.max(initial=0)))
        if width > st.outer_nbr.shape[1]:
            st.outer_nbr = np.zeros((n, width), st.outer_nbr.dtype)
            st.outer_image = np.zeros((n, width), np.uint8)
        slot = np.arange(i.size) - np.concatenate([[0], np.cumsum(count)[:-1]])[i]
        st.outer_nbr[i, slot] = j
        st.outer_image[i, slot] = code
        st.outer_count[:] = count
        if rotating:
            for name in ("omega", "omega_pred", "torque"):
                getattr(st, name)[:] = host[name][part]
            w = st.history.shape[2]
            st.history = np.zeros((n, width, w))
            st.history[i, slot] = kept[:, :w]
        pi, pj, pcode, _ = lists.to_half(host["near0"][part], host["near1"][part],
                                         host["near2"][part], start)
        room = max(st.pair_i.size, i.size)  # the CPU's rebuilds need room for every pair
        if room > st.pair_i.size:
            st.pair_i = np.empty(room, st.pair_i.dtype)
            st.pair_j = np.empty(room, st.pair_j.dtype)
            st.pair_image = np.empty(room, np.uint8)
        st.pair_i[:pi.size] = pi
        st.pair_j[:pi.size] = pj
        st.pair_image[:pi.size] = pcode
        st.istate[itg.I_NPAIRS] = pi.size
        st.istate[itg.I_MAXCOUNT] = int(count.max(initial=0))
