"""A campaign's points in batches on one GPU (``shearjam sweep --backend cuda``).

``run_batches`` groups the points by dimension, packs each group greedily (longest first, as
the CPU sweep orders them) into batches that fit the GPU's free memory, and advances each
batch in chunks of steps. A point that finishes (or blows up) is handed to ``on_result`` at
once and leaves the batch; the others go on. Each system keeps its checkpoint directory
(resumed from where present, written every ``checkpoint_interval`` seconds and on an
interrupt), so a stopped sweep continues on either backend.

The wall time of a chunk is shared among its systems in proportion to their particles, which
is what their ``ns_per_particle_step`` reports.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path

from shearjam.config import EngineSettings, RunConfig
from shearjam.md import integrator as itg

#: steps per batch advance between the host's looks at the batch (finished points, signals)
CHUNK_STEPS = 2000
#: share of the GPU's free memory a batch may take
MEMORY_SHARE = 0.8
#: memory assumed free in numba's simulator (it has no device) [bytes]
SIMULATED_MEMORY = 1 << 30


def free_memory() -> int:
    """Free bytes on the current GPU (the simulator: ``SIMULATED_MEMORY``)."""
    from shearjam.md.cuda import cuda_module, simulated

    if simulated():
        return SIMULATED_MEMORY
    free, _total = cuda_module().current_context().get_memory_info()
    return int(free)


def pack(configs: Sequence[RunConfig], settings: EngineSettings, budget: int,
         ) -> list[list[int]]:
    """Indices of ``configs`` in batches: one dimension per batch, in the given order, each
    batch's ``batch.bytes_per_system`` summing to at most ``budget`` bytes (a point larger
    than the budget gets a batch of its own)."""
    from shearjam.md.cuda.batch import bytes_per_system
    from shearjam.md.state import Schedule

    batches: list[list[int]] = []
    for dim in dict.fromkeys(c.dim for c in configs):
        current: list[int] = []
        used = 0
        for k, cfg in enumerate(configs):
            if cfg.dim != dim:
                continue
            size = bytes_per_system(cfg, settings,
                                    Schedule.for_config(cfg, settings.max_records).n_records)
            if current and used + size > budget:
                batches.append(current)
                current, used = [], 0
            current.append(k)
            used += size
        if current:
            batches.append(current)
    return batches


def run_batches(configs: Sequence[RunConfig], settings: EngineSettings,
                checkpoint_dirs: Sequence[Path | None],
                on_result: Callable[[int, object, float], None], *,
                checkpoint_interval: float = 300.0) -> None:
    """Run every configuration to the end on the GPU; call on_result(k, outcome, wall_s)
    for each as soon as it is done: outcome is its ``RunResult``, or the exception it raised
    (a blow-up). KeyboardInterrupt: every unfinished system's checkpoint is written, then the
    interrupt goes on."""
    from shearjam.md.cuda.batch import Batch, check_supported

    for cfg in configs:
        check_supported(cfg)
    budget = int(MEMORY_SHARE * free_memory())
    for members in pack(configs, settings, budget):
        states = [_prepare(configs[k], settings, checkpoint_dirs[k]) for k in members]
        _run_batch(Batch(states), members, checkpoint_dirs, on_result, checkpoint_interval)


def _prepare(cfg: RunConfig, settings: EngineSettings, ckpt_dir: Path | None):
    """The host state of a point: its checkpoint where there is one, else a new packing
    (FIRE and the first lists on the CPU)."""
    from shearjam.md import checkpoint
    from shearjam.md.engine import initial_state

    cpu = settings.replace(backend="cpu", threads=1)
    state = checkpoint.load(ckpt_dir, cfg, cpu) if ckpt_dir is not None else None
    if state is None:
        state = initial_state(cfg, cpu)
    state.settings = state.settings.replace(backend=settings.backend)  # (a checkpoint's skins)
    state.backend = None
    return state


def _run_batch(batch, members: list[int], checkpoint_dirs: Sequence[Path | None],
               on_result: Callable[[int, object, float], None],
               checkpoint_interval: float) -> None:
    from shearjam.md import checkpoint
    from shearjam.md.blowup import blowup_error
    from shearjam.md.result import summarize

    states = batch.states
    sizes = [st.config.n for st in states]
    total_n = sum(sizes)
    live = [st.step < st.schedule.total_steps for st in states]
    started = [time.perf_counter()] * len(states)
    last_ckpt = time.perf_counter()

    def write_checkpoints() -> None:
        alive = [s for s in range(len(states)) if live[s]]
        batch.sync(alive)
        for s in alive:
            if checkpoint_dirs[members[s]] is not None:
                checkpoint.write(states[s], checkpoint_dirs[members[s]])

    first = True
    try:
        while any(live):
            chunk = [min(CHUNK_STEPS, st.schedule.total_steps - st.step) if live[s] else 0
                     for s, st in enumerate(states)]
            t0 = time.perf_counter()
            status = batch.advance(chunk)
            wall = time.perf_counter() - t0
            for s, st in enumerate(states):
                if chunk[s] and not first:  # (the first chunk compiles the kernels)
                    st.wall_s += wall * sizes[s] / total_n
                    st.timed_steps += chunk[s]
            first = False
            done = [s for s in range(len(states)) if live[s] and (
                status[s] != itg.STATUS_OK or states[s].step >= states[s].schedule.total_steps)]
            if done:
                batch.sync(done)
            for s in done:
                live[s] = False
                st = states[s]
                outcome = (summarize(st, time.perf_counter() - started[s])
                           if status[s] == itg.STATUS_OK
                           else blowup_error(st.config, int(status[s]), st.step))
                if checkpoint_dirs[members[s]] is not None and status[s] == itg.STATUS_OK:
                    checkpoint.write(st, checkpoint_dirs[members[s]])
                on_result(members[s], outcome, time.perf_counter() - started[s])
            if time.perf_counter() - last_ckpt >= checkpoint_interval:
                write_checkpoints()
                last_ckpt = time.perf_counter()
    except KeyboardInterrupt:
        write_checkpoints()
        raise
