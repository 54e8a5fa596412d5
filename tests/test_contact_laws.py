"""Each registered contact law: its compiled kernel, run through the real force loop, against
its numpy reference on random configurations, for every option combination."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from conftest import DIMS
from hypothesis import given, settings
from hypothesis import strategies as st

from shearjam.config import RunConfig
from shearjam.md import contact
from shearjam.md.forces import M_CONTACTS, M_DISSIPATION, M_EPOT, N_PAIR_MEASURES, PairOutput, Pairs
from shearjam.md.geometry import minimum_image, shift_table
from shearjam.md.kernels import compiled
from shearjam.md.pairs import neighbor_pairs

#: the laws without history (those with it run in md.friction's loop: tests/test_friction.py)
PLAIN = [name for name, law in contact.LAWS.items() if law.history_width(2) == 0]
OPTIONS = list(itertools.product(PLAIN, (False, True), (False, True), (1.0, 1.5, 2.5)))


def compiled_totals(par, tangential, x, u, diam, pairs, box, offset, rate):
    n, d = x.shape
    f = np.empty((n, d))
    out = PairOutput(np.empty((d, d)), np.empty(N_PAIR_MEASURES), np.empty(n, np.int64))
    compiled(d, tangential).pair_forces(x, u, diam, Pairs(*pairs), shift_table(box, offset, d),
                                        rate, par, f, True, out)
    return f, out


def close(a, b, scale):
    """Agreement to 1e-12 relative to the scale of the quantity."""
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * scale)


@settings(max_examples=8, deadline=None)
@given(st.sampled_from(DIMS), st.integers(0, 2**32 - 1), st.floats(0.0, 0.99),
       st.just(0.0) | st.floats(1e-6, 0.1))
@pytest.mark.parametrize(("name", "clamp", "tangential", "delta"), OPTIONS)
def test_kernel_matches_reference(name, clamp, tangential, delta, dim, seed, frac, rate):
    law = contact.LAWS[name]
    cfg = RunConfig(dim=dim, n=64, phi=0.5, rate=rate, delta=delta, k=1.3, eta=0.7,
                    clamp=clamp, tangential_damping=tangential)
    par = law.params(cfg)
    rng = np.random.default_rng(seed)
    box = 4.0
    offset = frac * box
    n = 48
    x = rng.uniform(0, box, (n, dim))
    u = rng.normal(0, 0.3, (n, dim))
    diam = rng.choice([0.7, 0.8, 0.9, 1.0], n) * 1.3  # many contacts, some deep
    pairs = neighbor_pairs(x, diam, box, offset, 0.1)
    f, out = compiled_totals(par, tangential, x, u, diam, pairs, box, offset, rate)
    i, j = pairs[0].astype(np.int64), pairs[1].astype(np.int64)
    ref = contact.reference_totals(law, par, tangential, u, diam, i, j,
                                   minimum_image(x, i, j, box, offset), rate)
    assert ref.contacts > 10 and out.measures[M_CONTACTS] == ref.contacts
    force_scale = np.abs(ref.forces).max()
    close(f, ref.forces, force_scale)
    close(out.virial, ref.virial, np.abs(ref.virial).max())
    close(out.measures[M_EPOT], ref.energy, ref.energy)
    close(out.measures[M_DISSIPATION], ref.dissipation, abs(ref.dissipation))
    assert ref.dissipation >= -1e-12 * abs(ref.dissipation)  # the dashpot only takes energy


@pytest.mark.parametrize("name", PLAIN)
def test_law_hooks(name):
    law = contact.LAWS[name]
    cfg = RunConfig(dim=2, n=64, phi=0.5, delta=1.5, k=2.0)
    par = law.params(cfg)
    assert contact.law_for(cfg) is law and isinstance(par, law.RECORD)
    assert law.history_width(2) == law.history_width(3) == 0
    assert law.stiffness(par) > 0
    # the elastic energy is the integral of the elastic force
    grid = np.linspace(0.0, 0.2, 2001)
    work = np.trapezoid(law.elastic_force(par, grid), grid)
    assert law.elastic_energy(par, 0.2) == pytest.approx(work, rel=1e-6)
    elastic = law.elastic_part(par)
    rij = np.array([[0.9, 0.0]])
    terms = law.reference(elastic, rij, np.array([[-1.0, 0.3]]), np.array([1.0]), True)
    assert terms.dissipation[0] == pytest.approx(0.0, abs=1e-15)  # conservative: no loss
