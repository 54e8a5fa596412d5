"""Dynamics with a background drag (issue 10): the exact drag kick, the overdamped limit,
their energy identity, the refusals of the configuration and the point ids."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest

from shearjam.campaign.spec import ADDED_FIELDS, ID_SCHEMA, canonical_json, point_id
from shearjam.config import RunConfig, max_overdamped_time_step
from shearjam.errors import ConfigError
from shearjam.md.cpu import step_chunk
from shearjam.md.engine import Schedule, initial_state, simulate
from shearjam.md.initial import Packing


# -- identities and refusals ------------------------------------------------------------------
def test_default_dynamics_keeps_every_old_id():
    """The ids of schema 2 from before the fields existed: hashed without them."""
    for cfg in (RunConfig(), RunConfig(dim=3, n=512, phi=0.64, rate=1e-5, delta=1.5)):
        # a config of before has none of the fields added since (dynamics, zeta, friction)
        old = {k: v for k, v in cfg.to_dict().items() if k not in ADDED_FIELDS}
        old["id_schema"] = ID_SCHEMA
        text = json.dumps(old, sort_keys=True, separators=(",", ":"), allow_nan=True)
        assert canonical_json(cfg) == text
        assert point_id(cfg) == hashlib.sha256(text.encode()).hexdigest()[:12]
        # a stored config of before (no such keys) is the same point
        assert point_id({k: v for k, v in cfg.to_dict().items()
                         if k not in ADDED_FIELDS}) == point_id(cfg)
    base = RunConfig()
    ids = {point_id(base), point_id(base.replace(dynamics="drag")),
           point_id(base.replace(dynamics="drag", zeta=0.5)),
           point_id(base.replace(dynamics="overdamped", eta=0.0))}
    assert len(ids) == 4


@pytest.mark.parametrize("fields, words", [
    ({"dynamics": "brownian"}, ["dynamics", "inertial, drag, overdamped"]),
    ({"dynamics": "drag", "zeta": 0.0}, ["zeta", "(0.0, inf)"]),
    ({"dynamics": "drag", "zeta": -1.0}, ["zeta"]),
    ({"zeta": 2.0}, ["zeta", "inertial"]),
    ({"dynamics": "overdamped"}, ["overdamped", "eta = 1.0"]),
    ({"dynamics": "overdamped", "eta": 0.0, "mass": 2.0}, ["overdamped", "mass = 2.0"]),
    ({"dynamics": "overdamped", "eta": 0.0, "clamp": True}, ["clamp = True"]),
    ({"dynamics": "overdamped", "eta": 0.0, "dt": 0.07}, ["dt = 0.07", "0.0625"]),
    ({"dim": 3, "dynamics": "overdamped", "eta": 0.0}, ["dt = 0.05", "0.0416667"]),
])
def test_bad_combinations_are_refused_naming_them(fields, words):
    with pytest.raises(ConfigError) as info:
        RunConfig(**{"n": 64, **fields})
    for word in words:
        assert word in str(info.value)


def test_overdamped_time_step_bound():
    # zeta / (8 D k max(Delta, 1))
    assert max_overdamped_time_step(1.0, 1.0, 1.0, 2) == pytest.approx(1 / 16)
    assert max_overdamped_time_step(2.0, 3.0, 1.5, 3) == pytest.approx(3.0 / (8 * 3 * 2 * 1.5))
    RunConfig(n=64, dynamics="overdamped", eta=0.0, dt=1 / 16)  # at the bound: accepted


# -- analytic checks --------------------------------------------------------------------------
def _two_particles(cfg: RunConfig, pos: np.ndarray, vel: np.ndarray, steps: int):
    packing = Packing(pos, np.ones(2), cfg.box_length, 0, 0.0)
    return initial_state(cfg, packing=packing, velocities=vel,
                         schedule=Schedule(1, 1, 0, steps))


@pytest.mark.parametrize("eta", [1.0, 0.0])
def test_a_free_particle_relaxes_exactly_to_the_affine_flow(dim, eta):
    """No contact: m du/dt = -m gammadot u_y e_x - zeta u, so u_y = u_y0 e^(-ct),
    u_x = (u_x0 - gammadot t u_y0) e^(-ct), u_a = u_a0 e^(-ct), c = zeta/m: the lab velocity
    approaches the affine gammadot (y - L/2) e_x. The drag kick is exact: to rounding."""
    rate, zeta, mass = 0.05, 0.3, 2.0
    cfg = RunConfig(dim=dim, n=2, phi=0.005, rate=rate, diameters=(1.0,), fractions=(1.0,),
                    eta=eta, mass=mass, dynamics="drag", zeta=zeta, dt=0.05, sample_every=1)
    box = cfg.box_length
    pos = np.full((2, dim), 0.5 * box)
    pos[0, 1], pos[1, 1] = 0.25 * box, 0.75 * box  # half a box apart in y: never in contact
    u0 = np.array([[0.3, -0.2, 0.1, 0.05][:dim], [-0.1, 0.25, -0.3, 0.2][:dim]])
    state = _two_particles(cfg, pos, u0, 400)
    c = zeta / mass
    for _ in range(4):
        step_chunk(state, 100)
        t = state.step * cfg.dt
        expect = u0 * math.exp(-c * t)
        expect[:, 0] -= rate * t * u0[:, 1] * math.exp(-c * t)
        np.testing.assert_allclose(state.u, expect, rtol=0, atol=1e-14)
    assert np.abs(state.f).max() == 0.0


def test_overdamped_pair_separates_exponentially(dim):
    """Two overlapping particles, linear springs, eta = 0, no shear: each moves at F/zeta, so
    d delta/dt = -2 k delta/zeta and delta = delta0 exp(-2 k t/zeta) while in contact. The
    Euler step gives delta0 (1 - 2 k dt/zeta)^n: first order in dt."""
    zeta, k, delta0, t_end = 2.0, 1.0, 0.1, 2.0
    errors = []
    for dt in (0.01, 0.005):
        cfg = RunConfig(dim=dim, n=2, phi=0.005, rate=0.0, diameters=(1.0,), fractions=(1.0,),
                        eta=0.0, k=k, dynamics="overdamped", zeta=zeta, dt=dt, sample_every=1)
        box = cfg.box_length
        pos = np.full((2, dim), 0.5 * box)
        pos[0, 0] -= 0.5 * (1 - delta0)
        pos[1, 0] += 0.5 * (1 - delta0)
        steps = round(t_end / dt)
        state = _two_particles(cfg, pos, np.zeros((2, dim)), steps)
        np.testing.assert_allclose(state.u[:, 0], [-k * delta0 / zeta, k * delta0 / zeta])
        step_chunk(state, steps)
        overlap = 1.0 - (state.x[1, 0] - state.x[0, 0])
        euler = delta0 * (1 - 2 * k * dt / zeta) ** steps
        assert overlap == pytest.approx(euler, rel=1e-10)
        exact = delta0 * math.exp(-2 * k * t_end / zeta)
        errors.append(overlap - exact)
        np.testing.assert_allclose(state.u[:, 1:], 0.0, atol=1e-15)
    # first order: halving dt halves the error
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.02)
    assert abs(errors[1]) < 2e-3 * delta0


# -- steady shear -----------------------------------------------------------------------------
def _steady(**kw):
    return simulate(RunConfig(n=256, rate=1e-3, equil_strain=1.0, **kw)).summary


@pytest.mark.parametrize("dim, phi", [(2, 0.82), (3, 0.62)])
def test_energy_identity_with_drag(dim, phi):
    """Power in = pair dissipation + bath dissipation zeta sum |u|^2."""
    s = _steady(dim=dim, phi=phi, dynamics="drag", zeta=0.5, strain=4.0)
    assert s["bath_dissipation"] > 0 and s["dissipation"] > 0
    assert abs(s["energy_balance"]) < 0.02
    volume = s["box"] ** dim
    assert 1e-3 * s["S"] * volume > 1.05 * s["dissipation"]  # the pair part alone misses it


@pytest.mark.parametrize("dim, phi", [(2, 0.82), (3, 0.62)])
def test_energy_identity_and_constant_omega_overdamped(dim, phi):
    """Overdamped, eta = 0: gammadot S V = zeta D N T on average, so omega = D zeta (m = 1)."""
    zeta = 0.7
    s = _steady(dim=dim, phi=phi, dynamics="overdamped", eta=0.0, zeta=zeta, dt=0.02,
                strain=3.0)
    assert s["dissipation"] == 0.0
    assert abs(s["energy_balance"]) < 0.02
    assert s["omega"] == pytest.approx(dim * zeta, rel=0.02)


def test_newtonian_regime_overdamped():
    """Far below jamming the overdamped shear stress is Newtonian: S / gammadot the same at
    two rates a factor 4 apart (Bagnold's S ~ gammadot^2 would give a ratio of 4). The same
    seed at both rates: the scatter between packings (about 10 % at this size and strain)
    is common to both."""
    mu = []
    for rate, strain in ((1e-3, 2.0), (2.5e-4, 2.0)):
        s = simulate(RunConfig(dim=2, n=256, phi=0.70, rate=rate, dynamics="overdamped",
                               eta=0.0, equil_strain=0.5, strain=strain)).summary
        mu.append((s["viscosity"], s["viscosity_err"]))
    (m1, e1), (m2, e2) = mu
    assert abs(m1 - m2) < 3 * math.hypot(e1, e2) + 0.03 * m2
    assert m1 / m2 == pytest.approx(1.0, abs=0.1)  # Bagnold would give 4


# -- theory -----------------------------------------------------------------------------------
@pytest.mark.parametrize("delta, beta", [(1.0, 2.7), (1.5, 2.0), (0.7, 4.0)])
def test_overdamped_exponents_satisfy_their_relations(delta, beta):
    from shearjam.analysis.theory import (
        derived_exponents,
        exponents,
        overdamped_relations,
        scaling_limits,
    )

    e = exponents(delta, "overdamped", beta)
    v = np.array([e.x_phi, e.x_gamma, e.y_phi, e.y_gamma, e.z_phi, e.z_gamma])
    assert np.max(np.abs(overdamped_relations(v, delta, beta))) < 1e-12
    assert (e.y_phi, e.z_phi, e.z_gamma) == (delta, 0.0, 0.0)
    assert e.y_gamma == pytest.approx(delta / (delta + beta))
    assert e.x_gamma == pytest.approx(1 + e.y_gamma)
    assert e.x_phi == pytest.approx(2 * delta + beta)
    # one relaxation time: x_phi/x_gamma = y_phi/y_gamma = Delta + beta
    assert e.alpha == pytest.approx(delta + beta)
    assert e.y_phi / e.y_gamma == pytest.approx(delta + beta)
    d = derived_exponents(e, "overdamped")
    assert d["newtonian_viscosity"] == pytest.approx(-beta)
    # Newtonian limits below jamming; T/gammadot^2 ~ |Phi|^-beta as well
    lim = scaling_limits(e, "overdamped")
    assert (lim["S"]["-"], lim["T"]["-"], lim["omega"]["-"]) == (1.0, 2.0, 0.0)
    assert e.x_phi * (1 - 2 / e.x_gamma) == pytest.approx(-beta)
    assert exponents(delta, "drag", beta) == e  # drag -> overdamped as gammadot -> 0


def test_overdamped_theory_needs_beta_and_says_why():
    from shearjam.analysis.theory import exponents

    with pytest.raises(ConfigError, match="does not close"):
        exponents(1.0, "overdamped")
    with pytest.raises(ConfigError, match="beta"):
        exponents(1.0, "overdamped", -1.0)
    with pytest.raises(ConfigError, match="inertial"):
        exponents(1.0, beta=2.0)
    with pytest.raises(ConfigError, match="dynamics"):
        exponents(1.0, "brownian", 2.0)


def test_exponents_cli_overdamped(capsys):
    from shearjam.cli import main

    assert main(["exponents", "--dynamics", "overdamped", "--beta", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["x_phi"] == pytest.approx(5.0) and out["y_gamma"] == pytest.approx(0.25)
    assert out["derived"]["newtonian_viscosity"] == pytest.approx(-3.0)
    assert main(["exponents", "--dynamics", "overdamped"]) == 2
    assert "does not close" in capsys.readouterr().err


def test_analysis_uses_the_exponents_of_the_dynamics():
    """An overdamped table gets the overdamped theory, with beta fitted from S/gammadot."""
    from shearjam.analysis.theory import (
        exponents,
        scale,
        synthetic_table,
        table_exponents,
    )

    beta = 2.5
    e = exponents(1.0, "overdamped", beta)
    df = synthetic_table(exps=e, noise=0.0, rates=[1e-11, 1e-10], dynamics="overdamped")
    got = table_exponents(df)
    assert got.y_gamma == pytest.approx(e.y_gamma, rel=0.05)
    scaled = scale(df)
    assert scaled["x_w"].isna().all()  # omega is a constant: no scaling variable
    assert np.isfinite(scaled["x_S"]).all()
