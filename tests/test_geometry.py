"""Lees-Edwards geometry, neighbour lists and pair forces against brute-force image sums."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import power_law_forces
from hypothesis import given, settings
from hypothesis import strategies as st

from shearjam.md.contact.power_law import PowerLawParams
from shearjam.md.forces import N_PAIR_MEASURES, PairOutput, Pairs
from shearjam.md.geometry import separation, shift_table, wrap_positions
from shearjam.md.pairs import neighbor_list, neighbor_pairs


def images(dim: int, box: float, offset: float):
    """Translation vectors of the Lees-Edwards images: y-layers shifted by +-offset in x."""
    for ny in (-1, 0, 1):
        for rest in itertools.product((-1, 0, 1), repeat=dim - 2):
            for nx in (-2, -1, 0, 1, 2):
                shift = np.zeros(dim)
                shift[0] = nx * box + ny * offset
                shift[1] = ny * box
                shift[2:] = np.array(rest) * box
                yield ny, shift


def brute_pair(xi, xj, ui, uj, box, offset, rate):
    """Nearest image of j seen from i, and the lab-frame relative velocity v_i - v_j(image)."""
    dim = len(xi)
    best = None
    for ny, shift in images(dim, box, offset):
        r = xi - (xj + shift)
        if best is None or r @ r < best[0] @ best[0]:
            best = (r, ny)
    r, ny = best
    vi = ui.copy()
    vi[0] += rate * (xi[1] - box / 2)
    vj = uj.copy()
    vj[0] += rate * (xj[1] + ny * box - box / 2)  # the image layer streams at +-rate L
    return r, vi - vj


configs = st.tuples(
    st.integers(2, 4),                    # dim
    st.floats(3.0, 8.0),                  # box side
    st.floats(0.0, 0.999999),             # offset / L
    st.integers(0, 2**32 - 1),            # seed
)


@settings(max_examples=60, deadline=None)
@given(configs)
def test_separation_is_nearest_lees_edwards_image(args):
    dim, box, frac, seed = args
    rng = np.random.default_rng(seed)
    offset = frac * box
    x = rng.uniform(0, box, (12, dim))
    dr = np.empty(dim)
    for i, j in itertools.combinations(range(12), 2):
        r2 = separation(x, i, j, box, offset, dr, dim)
        ref, _ = brute_pair(x[i], x[j], np.zeros(dim), np.zeros(dim), box, offset, 0.0)
        if ref @ ref >= (box / 2) ** 2:
            continue  # only pairs closer than L/2 can interact; there the image is unique
        np.testing.assert_allclose(dr, ref, atol=1e-12)
        assert abs(r2 - ref @ ref) < 1e-10


@settings(max_examples=40, deadline=None)
@given(configs, st.floats(-3.0, 3.0))
def test_wrap_keeps_the_same_physical_point(args, shift):
    dim, box, frac, seed = args
    rng = np.random.default_rng(seed)
    offset = frac * box
    x0 = rng.uniform(0, box, (20, dim))
    x = x0.copy()
    x[:, 1] += shift * box * rng.uniform(0, 1, 20)  # push some through the y boundary
    x[:, 0] += shift * rng.uniform(-box, box, 20)
    moved = x.copy()
    wrap_positions(x, box, offset, dim)
    assert np.all((x >= 0) & (x < box))
    # moved - wrapped must be a Lees-Edwards lattice vector: ny (offset, L, 0..) + L (nx, 0, m..)
    ny = np.round((moved[:, 1] - x[:, 1]) / box)
    rest = moved - x
    rest[:, 0] -= ny * offset
    rest[:, 1] -= ny * box
    np.testing.assert_allclose(rest / box, np.round(rest / box), atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(configs)
def test_neighbour_list_finds_every_close_pair(args):
    dim, box, frac, seed = args
    rng = np.random.default_rng(seed)
    box = max(box, 2.5 * 1.2)
    offset = frac * box
    n = 60
    x = rng.uniform(0, box, (n, dim))
    diam = rng.choice([0.7, 0.8, 0.9, 1.0], n)
    skin = 0.2
    nbr, _, count = neighbor_list(x, diam, box, offset, skin)
    listed = {(i, int(j)) for i in range(n) for j in nbr[i, : count[i]]}
    expected = set()
    for i, j in itertools.combinations(range(n), 2):
        r, _ = brute_pair(x[i], x[j], np.zeros(dim), np.zeros(dim), box, offset, 0.0)
        if np.linalg.norm(r) < 0.5 * (diam[i] + diam[j]) + skin:
            expected.add((i, j))
    assert listed == expected


@settings(max_examples=30, deadline=None)
@given(configs, st.floats(1e-4, 1e-1), st.sampled_from([1.0, 1.5, 2.2]),
       st.booleans(), st.booleans())
def test_pair_forces_match_model(args, rate, delta, clamp, tangential):
    """Forces, virial and dissipation from the formulas of docs/model.md with brute-force images."""
    dim, box, frac, seed = args
    rng = np.random.default_rng(seed)
    box = max(box, 3.0)
    offset = frac * box
    n = 40
    k, eta = 1.3, 0.7
    x = rng.uniform(0, box, (n, dim))
    u = rng.normal(0, 0.05, (n, dim))
    diam = rng.choice([0.7, 0.8, 0.9, 1.0], n) * 1.5  # dense enough for many contacts
    pairs = neighbor_pairs(x, diam, box, offset, 0.1)
    f, (virial, meas, contacts) = power_law_forces(
        x, u, diam, pairs, shift_table(box, offset, dim), rate,
        PowerLawParams(k, eta, delta, clamp), tangential)

    f_ref = np.zeros((n, dim))
    w_ref = np.zeros((dim, dim))
    dis_ref = 0.0
    n_contacts = 0
    for i, j in itertools.combinations(range(n), 2):
        r, g = brute_pair(x[i], x[j], u[i], u[j], box, offset, rate)
        dist = np.linalg.norm(r)
        overlap = 0.5 * (diam[i] + diam[j]) - dist
        if overlap <= 0:
            continue
        n_contacts += 1
        nhat = r / dist
        f_el = k * overlap**delta
        fn = f_el - eta * (g @ nhat)
        if clamp:
            fn = max(fn, 0.0)
        fij = fn * nhat
        if tangential:
            fij = fij - eta * (g - (g @ nhat) * nhat)
        f_ref[i] += fij
        f_ref[j] -= fij
        w_ref += np.outer(r, fij)
        dis_ref += (f_el * nhat - fij) @ g
    np.testing.assert_allclose(f, f_ref, atol=1e-12)
    np.testing.assert_allclose(virial, w_ref, atol=1e-12)
    assert abs(meas[0] - dis_ref) < 1e-12
    assert meas[1] == n_contacts
    assert contacts.sum() == 2 * n_contacts
    np.testing.assert_allclose(f.sum(axis=0), 0.0, atol=1e-12)  # Newton's third law
    if not clamp:
        # default model: the dashpot dissipates eta (g.n)^2 (+ eta |g_t|^2), never less than 0
        assert meas[0] >= -1e-15


@pytest.mark.parametrize("threads", [2, 3])
def test_threaded_forces_equal_serial(threads):
    """The short list laid out for T threads (each thread's own pairs, then those across the
    ranges) holds the same pairs, and the threaded kernel gives the serial forces and
    measurements to rounding."""
    from shearjam.config import RunConfig
    from shearjam.md.cpu import ensure_scratch
    from shearjam.md.engine import initial_state
    from shearjam.md.kernels import compiled

    cfg = RunConfig(dim=3, n=256, phi=0.66, rate=1e-3)
    st = initial_state(cfg)
    rng = np.random.default_rng(0)
    u = rng.normal(0, 1e-3, st.u.shape)
    n, d = cfg.n, cfg.dim
    serial_pairs = {(int(i), int(j), int(c)) for i, j, c in zip(*st.pairs(), strict=True)}
    out = []
    for threaded in (False, True):
        if threaded:
            ensure_scratch(st, threads)  # rebuilds the short list in the threads' layout
            segments = st.scratch["segments"]
            pairs = st.pairs()
            assert {(int(i), int(j), int(c)) for i, j, c in zip(*pairs, strict=True)} \
                == serial_pairs
            assert segments[0] == 0 and segments[-1] == len(pairs[0])
            for t in range(threads):  # a thread's pairs lie in its own range of particles
                ids = np.concatenate([a[segments[t]:segments[t + 1]] for a in pairs[:2]])
                assert np.all((ids >= n * t // threads) & (ids < n * (t + 1) // threads))
        f = np.empty((n, d))
        meas = PairOutput(np.empty((d, d)), np.empty(N_PAIR_MEASURES), np.empty(n, np.int64))
        par = PowerLawParams(1.0, 1.0, 1.0, False)
        kernels = compiled(d)
        if threaded:
            bufs = (np.empty((threads + 1, d, d)), np.empty((threads + 1, N_PAIR_MEASURES)))
            kernels.thread_forces(st.x, u, st.diam, Pairs(*st.pairs()), segments,
                                  st.image_shifts(), cfg.rate, par, f, True, meas, *bufs)
        else:
            kernels.pair_forces(st.x, u, st.diam, Pairs(*st.pairs()), st.image_shifts(),
                                cfg.rate, par, f, True, meas)
        out.append((f, meas.virial, meas.measures.copy(), meas.contacts))
    for a, b in zip(*out, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)


def test_rattlers_are_removed_iteratively():
    from shearjam.md.kernels import compiled

    def contacts_of(x, box):
        n = len(x)
        pairs = neighbor_pairs(x, np.ones(n), box, 0.0, 0.1)
        shifts = shift_table(box, 0.0, 2)
        _, out = power_law_forces(x, np.zeros((n, 2)), np.ones(n), pairs, shifts, 0.0,
                                  PowerLawParams(1.0, 1.0, 1.0, False))
        kept = compiled(2).rattler_free_contacts(x, np.ones(n), Pairs(*pairs), shifts,
                                                 out.contacts)
        return kept, out.contacts

    # a compressed periodic square lattice: 4 contacts each (2D needs D + 1 = 3), none removed
    a = 0.95
    lattice = np.array([(i * a + 0.5, j * a + 0.5) for i in range(8) for j in range(8)])
    (kept_contacts, kept), contacts = contacts_of(lattice, 8 * a)
    assert np.all(contacts == 4) and (kept_contacts, kept) == (128, 64)

    # a centre touching three leaves: the leaves go first (1 contact), then the centre, left
    # with none; one pass alone would have kept the centre with its 3 contacts
    angles = np.array([0.0, 2.0, 4.0]) * np.pi / 3
    star = np.vstack([[5.0, 5.0], 5.0 + 0.95 * np.c_[np.cos(angles), np.sin(angles)]])
    (kept_contacts, kept), contacts = contacts_of(star, 10.0)
    assert list(contacts) == [3, 1, 1, 1] and (kept_contacts, kept) == (0, 0)
