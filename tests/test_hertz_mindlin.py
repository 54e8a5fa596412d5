"""The Hertz-Mindlin law (md.contact.hertz_mindlin): its compiled kernel against its numpy
reference, Mindlin's stiffness and Hertz's contact time against their analytic values, and
the configurations it refuses. Runs with rotations (conservation, the energy identity,
Coulomb impulses, history across rebuilds and checkpoints) are in tests/test_friction.py,
parametrised over both frictional laws."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shearjam import model
from shearjam.config import RunConfig
from shearjam.crosscheck.lammps import check_mappable
from shearjam.errors import ConfigError
from shearjam.md import contact
from shearjam.md.contact import hertz_mindlin as hm

PAR = hm.HertzMindlinParams(k=1.3, eta=0.4, expo=1.5, clamp=False, kt=0.7, eta_t=0.3,
                            mu=0.5, slide_dashpot=False)


def kernel_step(par, normal, overlap, g_half, g_pred, spring, stored, dt):
    """``pair_history`` contact by contact, as the force loop calls it."""
    m, dim = normal.shape
    out = {name: np.zeros((m, dim)) for name in ("force", "tangential", "spring")}
    stored_after, lost, sliding = np.zeros(m), np.zeros(m), np.zeros(m, bool)
    for c in range(m):
        hs = np.concatenate([spring[c], [stored[c]]])
        vt, ft, fij = np.zeros(dim), np.zeros(dim), np.zeros(dim)
        f_el, lost[c], sliding[c], u_t = hm.pair_history(
            par, normal[c].copy(), float(overlap[c]), g_half[c].copy(), g_pred[c].copy(), hs,
            0, vt, ft, fij, dt, dim)
        assert f_el == pytest.approx(par.k * overlap[c] ** 1.5, rel=1e-14)
        assert u_t == hs[dim]
        out["force"][c], out["tangential"][c], out["spring"][c] = fij, ft, hs[:dim]
        stored_after[c] = hs[dim]
    return out, stored_after, lost, sliding


def random_contacts(rng, m, dim):
    normal = rng.normal(size=(m, dim))
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    overlap = rng.uniform(1e-4, 0.05, m)
    spring = rng.normal(scale=0.01, size=(m, dim))
    stored = 0.5 * PAR.kt * np.sqrt(overlap) * np.einsum("ma,ma->m", spring, spring)
    g_half = rng.normal(scale=0.1, size=(m, dim))
    g_pred = g_half + rng.normal(scale=1e-3, size=(m, dim))
    return normal, overlap, g_half, g_pred, spring, stored


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dim=st.sampled_from([2, 3]),
       mu=st.sampled_from([0.0, 0.05, 0.5, 1e6]), clamp=st.booleans(),
       slide_dashpot=st.booleans())
def test_kernel_agrees_with_the_numpy_reference(seed, dim, mu, clamp, slide_dashpot):
    par = PAR._replace(mu=mu, clamp=clamp, slide_dashpot=slide_dashpot)
    args = random_contacts(np.random.default_rng(seed), 16, dim)
    dt = 1e-2
    ref = hm.reference_step(par, *args, dt)
    out, stored, lost, sliding = kernel_step(par, *args, dt)
    np.testing.assert_array_equal(sliding, ref.sliding)
    scale = np.abs(ref.force).max()
    np.testing.assert_allclose(out["force"], ref.force, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(out["tangential"], ref.tangential, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(out["spring"], ref.spring, rtol=1e-10, atol=1e-16)
    np.testing.assert_allclose(stored, ref.stored, rtol=1e-10, atol=1e-18)
    np.testing.assert_allclose(lost, ref.dissipation, rtol=0,
                               atol=1e-9 * np.abs(ref.dissipation).max())


@pytest.mark.parametrize("dim", [2, 3])
def test_sticking_spring_has_mindlin_stiffness(dim):
    # a contact held at overlap delta while its surfaces slide past each other at v (no
    # dashpot, no cap): after n steps xi = n dt v and F_t = -kt delta^(1/2) xi exactly, the
    # normal force is Hertz's k delta^(3/2), and the stored energy is kt delta^(1/2) xi^2 / 2
    par = PAR._replace(eta=0.0, eta_t=0.0, mu=1e9)
    delta, v, dt, steps = 0.02, 3e-3, 0.05, 40
    normal = np.zeros(dim)
    normal[0] = 1.0
    g = np.zeros(dim)
    g[1] = v
    hs = np.zeros(dim + 1)
    vt, ft, fij = np.zeros(dim), np.zeros(dim), np.zeros(dim)
    for _ in range(steps):
        hm.pair_history(par, normal, delta, g, g, hs, 0, vt, ft, fij, dt, dim)
    xi = steps * dt * v
    assert hs[1] == pytest.approx(xi, rel=1e-13)
    assert ft[1] == pytest.approx(-par.kt * math.sqrt(delta) * xi, rel=1e-13)
    assert fij[0] == pytest.approx(par.k * delta**1.5, rel=1e-14)
    assert hs[dim] == pytest.approx(0.5 * par.kt * math.sqrt(delta) * xi**2, rel=1e-13)
    # the stiffness follows the overlap: the same spring at 4 delta is twice as stiff
    hm.pair_history(par, normal, 4 * delta, g * 0, g * 0, hs, 0, vt, ft, fij, dt, dim)
    assert ft[1] == pytest.approx(-par.kt * 2 * math.sqrt(delta) * xi, rel=1e-13)


def test_release_returns_the_stored_energy():
    hs = np.array([0.1, -0.2, 0.0, 0.3, 7.0])
    assert hm.release(PAR, hs, 1, 2) == 0.3  # the pair at base 1 in D = 2: xi, then U_t
    np.testing.assert_array_equal(hs, [0.1, 0.0, 0.0, 0.0, 7.0])


def test_hertz_contact_time():
    # frictionless, undamped Hertz collision of two unit spheres (m_eff = 1/2) at speed v:
    # the deepest overlap d_max = (5 m_eff v^2 / (4 k))^(2/5) from the energy, and the
    # contact lasts t_c = 2.9432 d_max / v (Landau & Lifshitz, Theory of Elasticity, §9)
    from test_friction import collide, pair_state

    v, k = 1e-2, 1.0
    state = pair_state(2, normal=v, dt=1e-3, law="hertz_mindlin", mu=0.0, eta=0.0, k=k)
    t_in, t_out = collide(state)
    expected = 2.9432 * (5 * 0.5 * v * v / (4 * k)) ** 0.4 / v
    assert t_out - t_in == pytest.approx(expected, rel=2e-3)
    assert state.u[0, 0] == pytest.approx(-v / 2, rel=1e-6)  # elastic: the speed returns


def test_law_declarations_agree():
    law = model.LAWS["hertz_mindlin"]
    assert law.rotations and law.delta == hm.HERTZ
    assert contact.LAWS["hertz_mindlin"] is hm
    cfg = RunConfig(dim=3, n=64, phi=0.5, contact_law="hertz_mindlin", delta=1.5, mu=0.3)
    assert contact.law_for(cfg).history_width(3) == 4
    assert hm.params(cfg) == hm.HertzMindlinParams(1.0, 1.0, 1.5, False, 0.5, 0.5, 0.3,
                                                   False)
    assert type(hm.params(cfg)) is hm.RECORD
    assert hm.stiffness(hm.params(cfg)) == 1.5


@pytest.mark.parametrize(("fields", "words"), [
    ({"delta": 1.0}, ["delta = 1.0", "delta = 1.5"]),
    ({"dim": 4}, ["dim = 4"]),
    ({"dynamics": "drag", "zeta": 0.5}, ["dynamics = 'drag'"]),
    ({"tangential_damping": True}, ["tangential_damping"]),
])
def test_bad_combinations_are_refused(fields, words):
    with pytest.raises(ConfigError) as err:
        RunConfig(**{"contact_law": "hertz_mindlin", "delta": 1.5, **fields})
    for word in [*words, "hertz_mindlin"]:
        assert word in str(err.value)


@pytest.mark.parametrize("law", ["frictional", "hertz_mindlin"])
def test_lammps_mapping_of_the_frictional_laws(law):
    # the frictional laws map with eta_t = 0, or with LAMMPS's sliding rule (a sliding
    # spring reset to the cap less its dashpot) and x_t = eta_t / eta; Mindlin's stiffness
    # per pair of species as kt / sqrt(R_eff)
    from shearjam.crosscheck.lammps import pair_coeff_lines

    with pytest.raises(ConfigError, match=f"eta_t = 0.5 with contact_law = '{law}'"):
        check_mappable(RunConfig(contact_law=law, delta=1.5, mu=0.3))
    cfg = RunConfig(contact_law=law, delta=1.5, mu=0.3, kt=0.8, eta_t=0.0,
                    diameters=(1.0, 1.4), fractions=(0.5, 0.5))
    check_mappable(cfg)
    lines = pair_coeff_lines(cfg)
    assert len(lines) == 3
    r_eff = 0.5 * 0.7 / 1.2  # radii 0.5 and 0.7
    kt = 0.8 if law == "frictional" else 0.8 / math.sqrt(r_eff)
    model_name = {"frictional": "linear_history", "hertz_mindlin": "mindlin"}[law]
    assert f"tangential {model_name} {kt!r} 0.0 0.3 damping velocity" in lines[1]
    damped = cfg.replace(eta_t=0.2, eta=0.4, slide_rule="spring_dashpot")
    check_mappable(damped)
    assert f"tangential {model_name} {kt!r} 0.5 0.3 damping velocity" in pair_coeff_lines(
        damped)[1]
    with pytest.raises(ConfigError, match="eta_t = 0.2 with eta = 0"):
        check_mappable(damped.replace(eta=0.0))
