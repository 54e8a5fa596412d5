"""Image codes, the two neighbour lists and the deferred half kick, against brute force."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shearjam.config import EngineSettings, RunConfig
from shearjam.errors import ShearjamError
from shearjam.md import checkpoint
from shearjam.md import integrator as itg
from shearjam.md.engine import initial_state, run_state
from shearjam.md.forces import M_CONTACTS
from shearjam.md.geometry import separation, shift_table, wrap_positions
from shearjam.md.kernels import compiled
from shearjam.md.pairs import neighbor_list, neighbor_pairs

configs = st.tuples(
    st.integers(2, 4),                    # dim
    st.floats(3.0, 8.0),                  # box side
    st.floats(0.0, 0.999999),             # offset / L at the build
    st.floats(0.0, 3.0),                  # offset added after the build / L (not wrapped)
    st.integers(0, 2**32 - 1),            # seed
)


def random_spheres(args, n):
    """A hypothesis case: (dim, box, build offset, extra offset, rng, x [n, D] in the box,
    diameters [n]), with a box of at least 3."""
    dim, box, frac, extra, seed = args
    rng = np.random.default_rng(seed)
    box = max(box, 3.0)
    x = rng.uniform(0, box, (n, dim))
    return dim, box, frac * box, extra * box, rng, x, rng.choice([0.7, 0.8, 0.9, 1.0], n)


def coded_separations(x, pair_i, pair_j, pair_image, shifts):
    """r_i - r_j + shifts[code] of every listed pair, as {(i, j): vector}."""
    return {(int(i), int(j)): x[i] - x[j] + shifts[code]
            for i, j, code in zip(pair_i, pair_j, pair_image, strict=True)}


@settings(max_examples=40, deadline=None)
@given(configs)
def test_image_codes_follow_unwrapped_motion(args):
    """After a build, unwrapped positions plus the shift table at the continued offset give
    the minimum-image separation of the wrapped positions at the wrapped offset."""
    n = 40
    dim, box, offset0, extra, rng, x, diam = random_spheres(args, n)
    pairs = neighbor_pairs(x, diam, box, offset0, 0.2)
    # move without wrapping (some particles leave the box) and shear on past L
    moved = x + rng.normal(0, 0.02, x.shape)
    moved[:, 0] += 0.3 * box * rng.uniform(-1, 1, n)  # streaming drift in x
    offset = offset0 + extra
    coded = coded_separations(moved, *pairs, shift_table(box, offset, dim))
    wrapped = moved.copy()
    wrap_positions(wrapped, box, offset % box, dim)
    dr = np.empty(dim)
    for (i, j), r in coded.items():
        ref2 = separation(wrapped, i, j, box, offset % box, dr, dim)
        # the x drift above moves pairs apart arbitrarily: compare where the image is unique
        if ref2 < (0.4 * box) ** 2 and r @ r < (0.4 * box) ** 2:
            np.testing.assert_allclose(r, dr, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(configs)
def test_short_list_is_every_pair_within_near_skin(args):
    n = 50
    dim, box, offset, _, rng, x, diam = random_spheres(args, n)
    outer, outer_image, outer_count = neighbor_list(x, diam, box, offset, 0.3)
    moved = x + rng.uniform(-0.04, 0.04, x.shape)  # within (0.3 - 0.1) / 2 of the build
    shifts = shift_table(box, offset, dim)
    room = int(outer_count.sum())
    pairs = np.empty(room, outer.dtype), np.empty(room, outer.dtype), np.empty(room, np.uint8)
    kept = compiled(dim).build_near(moved, diam, outer, outer_image, outer_count, shifts, 0.1,
                                    *pairs)
    listed = set(coded_separations(moved, *(a[:kept] for a in pairs), shifts))
    wrapped = moved.copy()
    wrap_positions(wrapped, box, offset, dim)
    dr = np.empty(dim)
    expected = {(i, j) for i, j in itertools.combinations(range(n), 2)
                if separation(wrapped, i, j, box, offset, dr, dim)
                < (0.5 * (diam[i] + diam[j]) + 0.1) ** 2}
    assert listed == expected


@settings(max_examples=30, deadline=None)
@given(st.integers(2, 4), st.floats(4.0, 9.0), st.floats(0.0, 0.999999),
       st.integers(0, 2**32 - 1))
def test_verlet_list_is_every_pair_within_skin_once(dim, box, frac, seed):
    """The half-stencil cell search (3 to 7 cells a side) lists every pair closer than
    (d_i + d_j)/2 + skin exactly once, as i < j, with the image code of its minimum image."""
    rng = np.random.default_rng(seed)
    n = 150
    x = rng.uniform(0, box, (n, dim))
    diam = rng.choice([0.7, 0.8, 0.9, 1.0], n)
    offset = frac * box
    nbr, image, count = neighbor_list(x, diam, box, offset, 0.25)
    listed = [(i, int(nbr[i, m]), int(image[i, m])) for i in range(n) for m in range(count[i])]
    assert all(i < j for i, j, _ in listed)
    assert len({(i, j) for i, j, _ in listed}) == len(listed)
    shifts = shift_table(box, offset, dim)
    dr = np.empty(dim)
    expected = {}
    for i, j in itertools.combinations(range(n), 2):
        if separation(x, i, j, box, offset, dr, dim) < (0.5 * (diam[i] + diam[j]) + 0.25) ** 2:
            expected[(i, j)] = dr.copy()
    assert {(i, j) for i, j, _ in listed} == set(expected)
    for i, j, code in listed:
        np.testing.assert_allclose(x[i] - x[j] + shifts[code], expected[(i, j)], atol=1e-12)


def brute_contacts(state) -> int:
    x = state.wrapped_positions()
    box, offset, dim = state.box, state.offset(), state.config.dim
    dr = np.empty(dim)
    return sum(separation(x, i, j, box, offset, dr, dim)
               < (0.5 * (state.diam[i] + state.diam[j])) ** 2
               for i, j in itertools.combinations(range(len(x)), 2))


@pytest.mark.parametrize("dim, phi", [(2, 0.86), (3, 0.66)])
def test_lists_never_miss_a_contact(dim, phi):
    """A fast, hot shear with small skins rebuilds both lists often; at every measurement
    the measured number of contacts equals a search over all pairs and their images."""
    cfg = RunConfig(dim=dim, n=64 if dim == 2 else 128, phi=phi, rate=2e-2, equil_strain=0.0,
                    strain=2.0, sample_every=25)
    state = initial_state(cfg, EngineSettings(skin=0.06, near_skin=0.01))
    outer_builds = near_builds = 0
    last = tuple(state.istate[[itg.I_BUILD, itg.I_NEAR_BUILD]])
    for _ in range(40):
        run_state(state, stop_after_steps=cfg.sample_every)
        built = tuple(state.istate[[itg.I_BUILD, itg.I_NEAR_BUILD]])
        outer_builds += built[0] != last[0]
        near_builds += built[1] != last[1]
        last = built
        measured = state.scratch["pair_measures"][M_CONTACTS]
        assert measured == brute_contacts(state)
    assert outer_builds >= 3 and near_builds > outer_builds  # the test exercised both


@pytest.mark.parametrize("dim, phi", [(2, 0.84), (3, 0.64), (4, 0.46)])
def test_chunking_does_not_change_the_run(dim, phi):
    """The second half kick is deferred into the next step's pass except at measurements and
    at the end of each call: runs cut into different chunks must agree bit for bit."""
    cfg = RunConfig(dim=dim, n=64 if dim == 2 else 128, phi=phi, rate=1e-3, equil_strain=0.0,
                    strain=0.08, sample_every=7)
    whole = initial_state(cfg)
    cut = initial_state(cfg)
    run_state(whole, stop_after_steps=1200)
    for steps in (1, 2, 13, 300, 1, 883):
        run_state(cut, stop_after_steps=steps)
    assert cut.step == whole.step == 1200
    for name in ("x", "u", "f", "acc"):
        np.testing.assert_array_equal(getattr(cut, name), getattr(whole, name), err_msg=name)
    np.testing.assert_array_equal(cut.records[:whole.istate[itg.I_RECORD]],
                                  whole.records[:whole.istate[itg.I_RECORD]])


def test_checkpoint_of_another_engine_state_is_refused(tmp_path):
    cfg = RunConfig(dim=2, n=64, phi=0.84, rate=1e-3, equil_strain=0.0, strain=0.1)
    state = initial_state(cfg)
    path = checkpoint.write(state, tmp_path)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k not in ("outer_nbr", "fstate")}
    np.savez(path, **arrays)
    with pytest.raises(ShearjamError, match="cannot be resumed"):
        checkpoint.load(tmp_path, cfg)


@pytest.mark.parametrize("dim, phi", [(2, 0.84), (3, 0.64)])
def test_threaded_run_follows_the_serial_one(dim, phi):
    """With 2 threads the force sums run in another order: the run must track the serial one
    to rounding over a few hundred steps, and repeat itself bit for bit however it is cut
    into calls (the forces of deferred steps stay in the per-thread buffers)."""
    import copy

    import numba

    from shearjam.md.cpu import ensure_scratch

    cfg = RunConfig(dim=dim, n=256, phi=phi, rate=1e-3, equil_strain=0.0, strain=0.05,
                    sample_every=10)
    start = initial_state(cfg)
    serial = copy.deepcopy(start)
    run_state(serial, stop_after_steps=400)
    threaded = []
    before = numba.get_num_threads()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    try:
        for chunks in ((400,), (1, 13, 7, 300, 79)):
            state = copy.deepcopy(start)
            ensure_scratch(state, 2)
            for steps in chunks:
                run_state(state, stop_after_steps=steps)
            threaded.append(state)
    finally:
        numba.set_num_threads(before)
    for name in ("x", "u", "f", "records"):
        np.testing.assert_array_equal(getattr(threaded[0], name), getattr(threaded[1], name))
    np.testing.assert_allclose(threaded[0].x, serial.x, rtol=0, atol=1e-9)
    np.testing.assert_allclose(threaded[0].u, serial.u, rtol=1e-6, atol=1e-12)
    recs = int(serial.istate[itg.I_RECORD])
    np.testing.assert_allclose(threaded[0].records[:recs], serial.records[:recs], rtol=1e-6)
