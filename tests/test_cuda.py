"""The cuda backend (``md.cuda``) against the numpy references and the CPU backend.

These run on every machine: conftest.py sets NUMBA_ENABLE_CUDASIM=1 unless it is set, so
numba's CUDA simulator executes the kernels (pure Python threads: tiny systems, N <= 64, and
a few hundred steps). On a GPU machine, ``NUMBA_ENABLE_CUDASIM=0 pytest tests/test_cuda.py``
runs the same tests on the device (benchmarks/device_check.sh). The references are the CPU
backend and the contact law's numpy ``reference``, never the cuda path itself.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from shearjam import model
from shearjam.config import EngineSettings, RunConfig, max_overdamped_time_step
from shearjam.errors import ConfigError
from shearjam.md import checkpoint
from shearjam.md import integrator as itg
from shearjam.md.backend import BACKENDS, available_backends, get_backend
from shearjam.md.contact import power_law, reference_totals
from shearjam.md.engine import continue_state, initial_state, run_state, start_backend
from shearjam.md.geometry import minimum_image, shift_table, wrap_positions
from shearjam.md.initial import Packing

cuda_pkg = pytest.importorskip("shearjam.md.cuda")
pytestmark = pytest.mark.skipif(not BACKENDS["cuda"].usable(),
                                reason="no GPU and NUMBA_ENABLE_CUDASIM is off")

CPU = EngineSettings(backend="cpu")
CUDA = EngineSettings(backend="cuda")


def _on(state, settings: EngineSettings):
    """A deep copy of ``state`` handed to the backend of ``settings``."""
    out = copy.deepcopy(state)
    out.settings = settings
    start_backend(out)
    return out


def _assert_same_run(a, b, *, atol: float = 1e-11) -> None:
    """Two runs agree to rounding: same bookkeeping (list builds, records), same wrapped
    positions, velocities, forces and records to ``atol``."""
    for st in (a, b):
        st.backend.sync(st)
    np.testing.assert_array_equal(a.istate[[itg.I_STEP, itg.I_BUILD, itg.I_RECORD,
                                            itg.I_NEAR_BUILD]],
                                  b.istate[[itg.I_STEP, itg.I_BUILD, itg.I_RECORD,
                                            itg.I_NEAR_BUILD]])
    dx = a.wrapped_positions() - b.wrapped_positions()
    dx -= a.box * np.round(dx / a.box)  # (a coordinate at 0 on one side and L on the other)
    assert np.abs(dx).max() < atol
    np.testing.assert_allclose(a.u, b.u, rtol=0, atol=atol)
    np.testing.assert_allclose(a.f, b.f, rtol=0, atol=1e3 * atol)
    r = int(a.istate[itg.I_RECORD])
    np.testing.assert_allclose(a.records[:r], b.records[:r], rtol=1e-8, atol=1e-14)
    np.testing.assert_array_equal(a.record_steps, b.record_steps)
    if a.frictional:
        for key in ("omega", "omega_pred", "torque"):
            np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=0,
                                       atol=1e3 * atol, err_msg=key)
        springs_a, springs_b = _springs(a), _springs(b)
        assert springs_a.keys() == springs_b.keys()
        for pair, value in springs_a.items():
            np.testing.assert_allclose(springs_b[pair], value, rtol=0, atol=atol,
                                       err_msg=str(pair))


def _springs(state) -> dict[tuple[int, int], np.ndarray]:
    """The contact history of each pair (i, j) of the Verlet list (rows may be ordered
    differently by the two backends)."""
    return {(i, int(state.outer_nbr[i, m])): state.history[i, m]
            for i in range(state.config.n) for m in range(state.outer_count[i])}


# -- the kernels against the numpy reference ---------------------------------------------------
def _overlapping_state(dim: int, n: int, phi: float, rate: float, **law) -> object:
    """Random positions (overlapping, no FIRE) in a box with a Lees-Edwards offset, random
    velocities: many contacts, some across every boundary."""
    cfg = RunConfig(dim=dim, n=n, phi=phi, rate=rate, sample_every=1, **law)
    rng = np.random.default_rng(7 + dim)
    box = cfg.box_length
    diam = np.repeat(np.array(cfg.diameters), n // len(cfg.diameters))
    packing = Packing(rng.uniform(0, box, (n, dim)), diam, box, 0, 0.0)
    state = initial_state(cfg, CPU, packing=packing, velocities=rng.normal(0, 0.1, (n, dim)))
    state.upred[:] = state.u
    return state


def _device_forces(state, offset: float):
    """Run the list builds and the force kernel of ``md.cuda`` once on the wrapped positions
    of ``state`` at Lees-Edwards offset ``offset``: (forces [N, D], per-particle parts,
    Verlet rows (nbr, image, count), short rows)."""
    from shearjam.md.cuda import kernels as K
    from shearjam.md.cuda import lists as L
    from shearjam.md.cuda.batch import Batch

    b = Batch([state])
    sysi = b.sysi.copy_to_host()
    sysi[0, [K.S_ACTIVE, K.S_NEAR, K.S_VERLET, K.S_MEASURE]] = 1
    b.sysi.copy_to_device(sysi)
    sysf = b.sysf.copy_to_host()
    sysf[0, K.G_WRAP] = offset
    b.sysf.copy_to_device(sysf)
    b.shifts.copy_to_device(shift_table(state.box, offset, state.config.dim)[None])
    vnbr, vimg, vcount = b._lists["verlet"]
    nnbr, nimg, ncount = b._lists["near"]
    n = b.n_total
    K.launch(L.bin_particles, n)(b.x, b.sys_of, b.sysi, b.sysf, b.cell_count, b.cell_members)
    K.launch(L.build_verlet, n)(b.x, b.diam, b.sys_of, b.sysi, b.sysf, b.cell_count,
                                b.cell_members, vnbr, vimg, vcount)
    K.launch(L.build_near, n)(b.x, b.x_ref, b.diam, b.sys_of, b.sysi, b.sysf, b.shifts, vnbr,
                              vimg, vcount, nnbr, nimg, ncount)
    K.launch(K.forces, n)(b.x, b.u, b.f, b.upred, b.diam, b.sys_of, b.sysi, b.sysf, b.shifts,
                          nnbr, nimg, ncount, vnbr, vimg, vcount, b.omega, b.omega_pred,
                          b.torque, b.inertia, b.u_half, b.omega_half, b.hist, b.width, b.part)
    assert b.sysi.copy_to_host()[0, K.S_OVERFLOW] == 0
    host = [a.copy_to_host() for a in (vnbr, vimg, vcount, nnbr, nimg, ncount)]
    return b.f.copy_to_host(), b.part.copy_to_host(), host[:3], host[3:]


@pytest.mark.parametrize("dim, law", [
    (2, {}),
    (3, {"delta": 1.5, "clamp": True, "tangential_damping": True}),
    (4, {"delta": 2.5}),  # a box of 2 cells per axis: the brute-force build
], ids=["D2-linear", "D3-hertz-clamp-tangential", "D4-power-brute"])
def test_forces_virial_and_lists_match_the_numpy_reference(dim: int, law: dict) -> None:
    from shearjam.md.cuda import kernels as K

    n = 64
    state = _overlapping_state(dim, n, {2: 0.9, 3: 0.7, 4: 0.3}[dim], 0.3, **law)
    cfg, box = state.config, state.box
    offset = 0.37 * box
    x = state.x.copy()
    wrap_positions(x, box, offset, dim)
    state.x[:] = x
    f, part, verlet, near = _device_forces(state, offset)

    # lists: every pair closer than sigma + skin, each with the minimum image
    i, j = np.triu_indices(n, 1)
    rij = minimum_image(x, i, j, box, offset)
    sigma = 0.5 * (state.diam[i] + state.diam[j])
    within = np.einsum("ma,ma->m", rij, rij) < (sigma + state.settings.skin) ** 2
    expect = {(a, b) for a, b in zip(i[within], j[within], strict=True)}
    expect |= {(b, a) for a, b in expect}
    nbr, image, count = verlet
    table = shift_table(box, offset, dim)
    got = set()
    for a in range(n):
        row = nbr[a, :count[a]]
        assert np.all(np.diff(row) > 0), "rows are sorted by neighbour"
        for m, b in enumerate(row):
            got.add((a, int(b)))
            np.testing.assert_allclose(x[a] - x[b] + table[image[a, m]],
                                       minimum_image(x, np.array([a]), np.array([b]), box,
                                                     offset)[0], atol=1e-12)
    assert got == expect and len(expect) > n
    near_nbr, _, near_count = near
    close = np.einsum("ma,ma->m", rij, rij) < (sigma + state.settings.near_skin) ** 2
    assert sum(int(c) for c in near_count) == 2 * int(close.sum())
    assert all(set(near_nbr[a, :near_count[a]]) <= set(nbr[a, :count[a]]) for a in range(n))

    par = power_law.params(cfg)
    ref = reference_totals(power_law, par, cfg.tangential_damping, state.upred, state.diam,
                           i, j, rij, cfg.rate)
    assert ref.contacts > n // 2
    scale = np.abs(ref.forces).max()
    np.testing.assert_allclose(f, ref.forces, rtol=0, atol=1e-12 * scale)
    virial = part[:, K.P_VIR:K.P_VIR + dim * dim].sum(axis=0).reshape(dim, dim)
    np.testing.assert_allclose(virial, ref.virial, rtol=1e-12, atol=1e-14)
    assert part[:, K.P_CONTACTS].sum() == ref.contacts
    np.testing.assert_allclose(part[:, K.P_DIS].sum(), ref.dissipation, rtol=1e-12)
    np.testing.assert_allclose(part[:, K.P_EPOT].sum(), ref.energy, rtol=1e-12)
    np.testing.assert_allclose(part[:, K.P_VXY].sum(), ref.virial[0, 1], rtol=1e-12)
    np.testing.assert_allclose(f.sum(axis=0), 0.0, atol=1e-13 * scale * n)


# -- trajectories against the CPU backend ------------------------------------------------------
#: a small, fast-sheared state per D (D = 4 needs more particles for a box of two cells)
_SMALL = {2: dict(n=32, phi=0.86), 3: dict(n=32, phi=0.66), 4: dict(n=112, phi=0.45)}


def _registry_matrix() -> list:
    """Every contact law x dynamics x D that the configuration allows, generated from the
    registries (``model.LAWS``, ``model.DYNAMICS``), each as a small fast-shear RunConfig;
    a combination RunConfig refuses is left out (it cannot be run on any backend)."""
    cases = []
    for law in model.LAWS.values():
        for dynamics in model.DYNAMICS:
            for dim in law.dims:
                fields = dict(_SMALL[dim], dim=dim, rate=0.08, equil_strain=0.1, strain=1.0,
                              sample_every=5, contact_law=law.name, dynamics=dynamics)
                if dynamics == "overdamped":  # the largest step it allows, at most 0.05
                    fields["dt"] = min(0.05, 0.95 * max_overdamped_time_step(
                        1.0, 1.0, law.delta or 1.0, dim))
                if law.delta is not None:
                    fields["delta"] = law.delta
                fields.update({"drag": {"zeta": 0.5}, "overdamped": {"eta": 0.0}}.get(
                    dynamics, {}))
                try:
                    cfg = RunConfig(**fields)
                except ConfigError:
                    continue
                cases.append(pytest.param(cfg, id=f"{law.name}-{dynamics}-D{dim}"))
    return cases


MATRIX = _registry_matrix()


def test_the_matrix_covers_every_law_and_dynamics() -> None:
    assert {p.values[0].contact_law for p in MATRIX} == set(model.LAWS)
    assert {p.values[0].dynamics for p in MATRIX} == set(model.DYNAMICS)
    assert {p.values[0].dim for p in MATRIX} == {2, 3, 4}


@pytest.mark.parametrize("cfg", MATRIX)
def test_every_allowed_combination_matches_the_cpu_backend(cfg) -> None:
    """Every combination runs on the cuda backend and matches the CPU backend to rounding
    over 60 steps (D = 4: 20) at a high rate, through list rebuilds in D = 2, 3: positions,
    velocities, forces, records, and with rotations the spins, torques and the history of
    every listed pair (the springs carried through the GPU's rebuilds)."""
    assert BACKENDS["cuda"].supports(cfg) is None
    start = initial_state(cfg, CPU)
    cpu, gpu = _on(start, CPU), _on(start, CUDA)
    assert gpu.backend.name == "cuda"
    steps = 20 if cfg.dim == 4 else 60
    for st in (cpu, gpu):
        run_state(st, stop_after_steps=steps)
    _assert_same_run(cpu, gpu)
    assert cpu.istate[itg.I_RECORD] >= 2
    if cfg.dim < 4:
        assert cpu.istate[itg.I_BUILD] > 0


@pytest.mark.parametrize("law", ["power_law", "frictional"])
def test_a_checkpoint_resumes_on_either_backend(tmp_path, law: str) -> None:
    """cuda -> checkpoint -> cpu, and cpu -> checkpoint -> cuda, end where a CPU run of the
    same steps ends (to rounding); cuda -> checkpoint -> cuda ends bit for bit where the
    uninterrupted cuda run does. With friction the springs go through the checkpoint's half
    list (each pair once) and back into the GPU's full rows."""
    cfg = RunConfig(dim=2, n=32, phi=0.85, rate=0.08, equil_strain=0.1, strain=1.0,
                    sample_every=6, contact_law=law)
    start = initial_state(cfg, CPU)
    whole_cpu, whole_gpu = _on(start, CPU), _on(start, CUDA)
    for st in (whole_cpu, whole_gpu):
        run_state(st, stop_after_steps=90)
    for first, second, name in ((CUDA, CPU, "g2c"), (CPU, CUDA, "c2g"), (CUDA, CUDA, "g2g")):
        st = _on(start, first)
        run_state(st, stop_after_steps=50)
        st.backend.sync(st)
        checkpoint.write(st, tmp_path / name)
        resumed = checkpoint.load(tmp_path / name, cfg, second)
        start_backend(resumed)
        assert resumed.backend.name == second.backend
        run_state(resumed, stop_after_steps=40)
        _assert_same_run(resumed, whole_cpu)
        if name == "g2g":
            resumed.backend.sync(resumed)
            whole_gpu.backend.sync(whole_gpu)
            for key in ("x", "u", "f", "acc", "records", "istate",
                        *(("omega", "torque", "history") if resumed.frictional else ())):
                np.testing.assert_array_equal(getattr(resumed, key), getattr(whole_gpu, key),
                                              err_msg=key)



def test_a_continued_run_with_a_lees_edwards_offset_matches_the_cpu_backend() -> None:
    """A run continued from another one's final state starts at strain0 != 0 (an offset
    already there): the device kernels read it as the CPU does."""
    cfg = RunConfig(dim=2, n=32, phi=0.85, rate=0.08, equil_strain=0.1, strain=1.0,
                    sample_every=6)
    first = initial_state(cfg, CPU)
    run_state(first, stop_after_steps=37)
    start = continue_state(first, cfg.replace(rate=0.05), CPU)
    assert 0.1 < start.strain0 < 0.2
    cpu, gpu = _on(start, CPU), _on(start, CUDA)
    for st in (cpu, gpu):
        run_state(st, stop_after_steps=80)
    _assert_same_run(cpu, gpu)
    assert cpu.istate[itg.I_BUILD] > 0

# -- batches ----------------------------------------------------------------------------------
def test_a_batch_of_mixed_systems_equals_the_systems_run_one_by_one() -> None:
    """Different N, phi, rate, seed, dynamics and step counts in one batch; the shortest
    leaves the batch early and the others go on; each ends bit for bit as when alone."""
    from shearjam.md.cuda.batch import Batch

    cfgs = [RunConfig(dim=2, n=32, phi=0.86, rate=0.05, equil_strain=0.1, strain=1.0,
                      sample_every=7),
            RunConfig(dim=2, n=48, phi=0.80, rate=0.03, seed=3, equil_strain=0.1, strain=1.0,
                      sample_every=5, dynamics="drag"),
            RunConfig(dim=2, n=16, phi=0.84, rate=0.08, seed=5, equil_strain=0.1, strain=1.0,
                      sample_every=4, dynamics="overdamped", eta=0.0),
            RunConfig(dim=2, n=24, phi=0.85, rate=0.06, seed=9, equil_strain=0.1, strain=1.0,
                      sample_every=3, contact_law="hertz_mindlin", delta=1.5),
            RunConfig(dim=2, n=32, phi=0.83, rate=0.07, seed=11, equil_strain=0.1,
                      strain=1.0, sample_every=5, contact_law="frictional", mu=0.3)]
    steps = [50, 20, 60, 45, 30]
    starts = [initial_state(c, CPU) for c in cfgs]
    together = [copy.deepcopy(s) for s in starts]
    batch = Batch(together)
    assert list(batch.advance(steps)) == [itg.STATUS_OK] * len(cfgs)
    _assert_mirrored_histories(batch)
    batch.sync()
    for start, alone_steps, mixed in zip(starts, steps, together, strict=True):
        alone = _on(start, CUDA)
        run_state(alone, stop_after_steps=alone_steps)
        alone.backend.sync(alone)
        assert mixed.step == alone.step == alone_steps
        for key in ("x", "u", "f", "acc", "records", "record_steps", "istate", "outer_count",
                    *(("omega", "torque", "history") if mixed.frictional else ())):
            np.testing.assert_array_equal(getattr(mixed, key), getattr(alone, key),
                                          err_msg=key)


def _assert_mirrored_histories(batch) -> None:
    """In the device's full rows the history of (j, i) is that of (i, j) times the law's
    ``history_parity``, exactly, for every pair of every system with history (the two
    threads of a pair never exchange it; only the copy of the lower index is counted)."""
    from shearjam.md.cuda.laws import history_parity

    nbr, _, count = (a.copy_to_host() for a in batch._lists["verlet"])
    hist = batch.hist.copy_to_host().reshape(batch.n_total, batch.capacity, batch.width)
    checked = 0
    for st, start in zip(batch.states, batch.starts, strict=True):
        if not st.frictional:
            continue
        parity = history_parity(st.config.contact_law, st.config.dim)
        w = parity.size
        rows = {(i, int(nbr[i, m])): hist[i, m, :w]
                for i in range(start, start + st.config.n) for m in range(count[i])}
        for (i, j), value in rows.items():
            np.testing.assert_array_equal(rows[j, i], parity * value)
            checked += np.count_nonzero(value)
    assert checked > 0  # (springs were stretched)


@pytest.mark.parametrize("law", ["power_law", "frictional"])
def test_full_cells_grow_and_the_build_is_redone(law: str) -> None:
    """With room for one particle per cell the first Verlet build overflows: the cells grow,
    the system redoes its build, and the run still matches the CPU. With friction the rows
    overflow too (cut to the longest at the start): the rows, the history and its saved
    copy grow, the redone build carries the springs saved before the first attempt."""
    from shearjam.md.cuda.batch import Batch

    size = dict(n=64, phi=0.86) if law == "power_law" else dict(n=96, phi=0.82)
    cfg = RunConfig(dim=2, rate=0.1, equil_strain=0.1, strain=1.0, contact_law=law, **size)
    start = initial_state(cfg, CPU)
    cpu, gpu = _on(start, CPU), copy.deepcopy(start)
    batch = Batch([gpu])
    batch.cell_members = batch.cuda.device_array((batch.cell_members.shape[0], 1), np.int32)
    if gpu.frictional:  # rows as long as the longest: a rebuild with a longer one overflows
        small = int(batch._lists["verlet"][2].copy_to_host().max())
        batch._grow_rows(small)
    batch._plan()  # (the launches take the new arrays)
    steps = 45 if law == "power_law" else 30
    assert batch.advance([steps])[0] == itg.STATUS_OK
    assert batch.cell_members.shape[1] > 1
    if gpu.frictional:
        assert batch.capacity > small
    batch.sync()
    run_state(cpu, stop_after_steps=steps)
    assert gpu.istate[itg.I_BUILD] > 0
    _assert_same_run(cpu, gpu)


# -- refusals ---------------------------------------------------------------------------------
def test_the_simulator_is_never_auto_and_unsupported_options_are_refused() -> None:
    assert "cuda" not in available_backends() or not cuda_pkg.simulated()
    if cuda_pkg.simulated():
        assert get_backend("auto").name == "cpu"
    with pytest.raises(ConfigError, match="exclude_rattlers"):
        initial_state(RunConfig(dim=2, n=32, phi=0.8, exclude_rattlers=True), CUDA)
    from shearjam.md.cuda.laws import CUDA_LAWS

    assert BACKENDS["cuda"].LAWS == CUDA_LAWS  # (the backend's copy, read without numba.cuda)


def test_without_gpu_or_simulator_cuda_fails_at_once_with_a_clear_message(monkeypatch) -> None:
    monkeypatch.setenv("NUMBA_ENABLE_CUDASIM", "0")
    if cuda_pkg.gpu_present():
        pytest.skip("a GPU is present")
    with pytest.raises(ConfigError, match="backend 'cuda' is not available: no CUDA GPU"):
        initial_state(RunConfig(dim=2, n=32, phi=0.8), CUDA)


# -- the sweep --------------------------------------------------------------------------------
def test_a_cuda_sweep_stores_every_point_as_the_cpu_engine_computes_it(tmp_path) -> None:
    """``run_campaign(backend="cuda")``: two points in one batch, each stored with the
    averages a CPU run of the same point gives (to rounding)."""
    import json

    pytest.importorskip("gsd")  # (stored results hold a final_state.gsd)

    from shearjam.campaign.spec import campaign_from_dict
    from shearjam.campaign.store import Store
    from shearjam.campaign.sweep import run_campaign
    from shearjam.md.engine import simulate

    campaign = campaign_from_dict({
        "name": "tiny", "grid": {"dims": [2], "phi": [0.84, 0.88], "rates": [0.05]},
        "n": {"default": 32},
        "strain": {"equil": 0.05, "equil_min_time": 0.0, "measure": 0.15, "min_time": 0.0}})
    report = run_campaign(campaign, tmp_path / "store", progress=False, backend="cuda")
    assert report.ok and len(report.completed) == 2
    table = Store(tmp_path / "store").table().set_index("phi")
    for path in (tmp_path / "store" / "points").glob("*/summary.json"):
        assert json.loads(path.read_text())["engine"]["backend"] == "cuda"
    for cfg in campaign.points():
        ref = simulate(cfg, CPU).summary
        row = table.loc[cfg.phi]
        for key in ("T", "S", "P", "Z", "dissipation", "epot"):
            np.testing.assert_allclose(row[key], ref[key], rtol=1e-8, err_msg=key)


def test_shearjam_run_backend_cuda_runs_or_refuses_at_once(tmp_path) -> None:
    """``shearjam run --backend cuda``: a run (simulator or GPU) that ends; with neither GPU
    nor simulator, exit status 2 and the reason, before any work."""
    import json
    import os
    import subprocess
    import sys

    args = [sys.executable, "-m", "shearjam.cli", "run", "--backend", "cuda", "--n", "32",
            "--phi", "0.85", "--rate", "0.05", "--equil-strain", "0.05", "--strain", "0.1",
            "--json"]
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    if cuda_pkg.simulated() or cuda_pkg.gpu_present():
        done = subprocess.run(args, capture_output=True, text=True, timeout=300, env=env)
        assert done.returncode == 0, done.stderr
        assert json.loads(done.stdout)["steps"] > 0
    if not cuda_pkg.gpu_present():
        env["NUMBA_ENABLE_CUDASIM"] = "0"
        refused = subprocess.run(args, capture_output=True, text=True, timeout=300, env=env)
        assert refused.returncode == 2
        assert "backend 'cuda' is not available: no CUDA GPU was found" in refused.stderr
