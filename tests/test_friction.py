"""Frictional contacts (docs/model.md, "Friction"): two-body collisions against their analytic
solutions, conservation laws, the energy identity, the contact history across list rebuilds
and checkpoints, mu = 0 against the frictionless law, and the refused combinations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shearjam.campaign.spec import point_id
from shearjam.config import EngineSettings, RunConfig
from shearjam.errors import ConfigError
from shearjam.md import checkpoint
from shearjam.md import friction as fr
from shearjam.md import integrator as itg
from shearjam.md.contact import law_for
from shearjam.md.cpu import build_growing, step_chunk
from shearjam.md.engine import initial_state, run_state, simulate
from shearjam.md.initial import Packing
from shearjam.md.state import Schedule

A = 0.5  # radius of the unit spheres of the two-body tests


#: the laws with rotations and contact history, each with the fields it needs
FRICTION_LAWS = {"frictional": {"contact_law": "frictional"},
                 "hertz_mindlin": {"contact_law": "hertz_mindlin", "delta": 1.5}}


def pair_state(dim: int, normal: float, spin: float = 0.0, tangential: float = 0.0,
               dt: float = 2.5e-4, law: str = "frictional", **fields) -> object:
    """Two unit spheres approaching along x at relative speed ``normal``, with relative
    tangential (y) speed ``tangential`` of the centres and each spinning at ``spin`` about z,
    no shear, in contact by ``law`` (a FRICTION_LAWS key)."""
    cfg = RunConfig(dim=dim, n=2, phi=0.005, rate=0.0, diameters=(1.0,), fractions=(1.0,),
                    dt=dt, sample_every=1, **FRICTION_LAWS[law], **fields)
    box = cfg.box_length
    pos = np.full((2, dim), 0.5 * box)
    pos[0, 0] -= 0.5 + 0.001
    pos[1, 0] += 0.5 + 0.001
    vel = np.zeros((2, dim))
    vel[0, 0], vel[1, 0] = normal / 2, -normal / 2
    vel[0, 1], vel[1, 1] = tangential / 2, -tangential / 2
    state = initial_state(cfg, packing=Packing(pos, np.ones(2), box, 0, 0.0), velocities=vel,
                          schedule=Schedule(1, 1, 0, 10**6))
    state.omega[:, -1] = spin  # about z in both D = 2 and 3
    return state


def collide(state) -> tuple[float, float]:
    """Step until the pair has touched and separated; returns the start and end of the
    overlap (linear interpolation between steps)."""
    prev = state.x[1, 0] - state.x[0, 0]
    t_in = t_out = None
    for _ in range(10**6):
        step_chunk(state, 1)
        r = float(np.linalg.norm(state.x[1] - state.x[0]))
        t = state.step * state.config.dt
        if t_in is None and r < 1.0:
            t_in = t - state.config.dt * (1.0 - r) / (prev - r)
        if t_in is not None and r >= 1.0:
            t_out = t - state.config.dt * (r - 1.0) / (r - prev)
            return t_in, t_out
        prev = r
    raise AssertionError("the pair never separated")


def surface_slip(state) -> float:
    """Tangential (y) velocity of the surface of 0 relative to that of 1 at the contact
    point, n = e_x from 1 to 0 pointing -x: g_c = g - (a0 w0 + a1 w1) x n."""
    n = state.x[0] - state.x[1]
    n /= np.linalg.norm(n)
    g = state.u[0] - state.u[1]
    w = A * (state.omega[0, -1] + state.omega[1, -1])
    return float(g[1] - w * n[0])


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("eta_t", [0.0, 0.2])
def test_sticking_collision_tangential_restitution(dim, eta_t):
    # mu huge: the contact point sticks; its slip v obeys m_t v' = -kt xi - eta_t v, xi' = v,
    # with m_t = m / (2 (1 + m a^2 / I)) = m/6 (disk), m/7 (sphere), over the contact time:
    # v(t_c)/v(0) = e^(-g t)(cos w t - g/w sin w t), g = eta_t / 2 m_t, w^2 = kt/m_t - g^2.
    # Slow speeds, v_t^2 << v_n << 1, keep the turn of the line of centres (and its effect
    # on the overlap) negligible; t_c = pi whatever the speed for the linear law.
    kt = 0.5
    state = pair_state(dim, normal=1e-4, tangential=1e-5, mu=1e8, kt=kt, eta_t=eta_t)
    v0 = surface_slip(state)
    t_in, t_out = collide(state)
    t_c = t_out - t_in
    assert t_c == pytest.approx(math.pi, rel=2e-3)
    m_t = 1.0 / (2.0 * (1.0 + 1.0 / (4.0 * {2: 1 / 8, 3: 1 / 10}[dim])))
    g = eta_t / (2 * m_t)
    w = math.sqrt(kt / m_t - g * g)
    expected = math.exp(-g * t_c) * (math.cos(w * t_c) - g / w * math.sin(w * t_c))
    assert surface_slip(state) / v0 == pytest.approx(expected, abs=3e-3)
    assert not state.history.any()  # the opened contact forgot its spring


@pytest.mark.parametrize("law", FRICTION_LAWS)
@pytest.mark.parametrize("dim", [2, 3])
def test_sliding_collision_coulomb_impulse(dim, law):
    # spinning spheres whose surfaces slide throughout: the tangential impulse on each is
    # mu times the normal one (clamped normal force, so |F_n| = F_n), and it changes the
    # spin by a J_t / I and the tangential momentum by J_t, whatever the springs' stiffness
    mu = 0.1
    state = pair_state(dim, normal=1e-3, spin=0.1, mu=mu, clamp=True, law=law)
    u0 = state.u.copy()
    w0 = state.omega[:, -1].copy()
    collide(state)
    inertia = state.inertia()[0]
    j_n = abs(state.u[0, 0] - u0[0, 0])  # m = 1
    if law == "frictional":
        # the normal law alone: (1 + e) times m v_n / 2, e = exp(-pi/2) with the clamp
        assert j_n == pytest.approx(0.5e-3 * (1 + math.exp(-math.pi / 2)), rel=2e-3)
    j_t = abs(state.u[0, 1] - u0[0, 1])
    assert j_t == pytest.approx(mu * j_n, rel=2e-3)
    # the lever arm is a - delta/2; the overlap is ~1e-4 here
    assert inertia * abs(state.omega[0, -1] - w0[0]) / A == pytest.approx(mu * j_n, rel=2e-3)


@pytest.mark.parametrize("rule", ["spring", "spring_dashpot"])
@pytest.mark.parametrize("law", FRICTION_LAWS)
@pytest.mark.parametrize("dim", [2, 3])
def test_sliding_spring_is_reset_by_the_slide_rule(dim, law, rule):
    # contacts whose trial force exceeds the cap: F_t has the cap's length, and the spring
    # is reset so that -kt xi = F_t (the spring alone) or -kt xi - eta_t v_t = F_t (spring
    # and dashpot, LAMMPS's rule), kt the law's stiffness now (Mindlin: kt delta^(1/2))
    cfg = RunConfig(dim=dim, n=64, phi=0.5, mu=0.01, kt=0.7, eta_t=0.4, slide_rule=rule,
                    **FRICTION_LAWS[law])
    module = law_for(cfg)
    par = module.params(cfg)
    rng = np.random.default_rng(7)
    width = module.history_width(dim)
    slid = 0
    for _ in range(20):
        nvec = rng.normal(size=dim)
        nvec /= np.linalg.norm(nvec)
        overlap = rng.uniform(1e-3, 0.05)
        g_half = rng.normal(scale=0.1, size=dim)
        g_pred = g_half + rng.normal(scale=1e-3, size=dim)
        hs = np.zeros(width)  # a spring along the slip: far above the cap
        slip = g_half - g_half @ nvec * nvec
        hs[:dim] = 0.05 * slip / np.linalg.norm(slip)
        vt, ft, fij = np.zeros(dim), np.zeros(dim), np.zeros(dim)
        f_el, _, sliding, _ = module.pair_history(par, nvec, overlap, g_half, g_pred, hs, 0,
                                                  vt, ft, fij, 1e-2, dim)
        assert sliding
        slid += 1
        fn = f_el - cfg.eta * (g_pred @ nvec)
        assert np.linalg.norm(ft) == pytest.approx(cfg.mu * abs(fn), rel=1e-12)
        kt = cfg.kt * (math.sqrt(overlap) if law == "hertz_mindlin" else 1.0)
        carried = -kt * hs[:dim] - (cfg.eta_t * vt if rule == "spring_dashpot" else 0.0)
        scale = np.abs(ft).max() + cfg.eta_t * np.abs(vt).max()
        np.testing.assert_allclose(carried, ft, rtol=0, atol=1e-13 * scale)
        assert np.abs(vt).max() > 1e-3  # the rules differ here
    assert slid == 20


@pytest.mark.parametrize("law", FRICTION_LAWS)
@pytest.mark.parametrize("dim", [2, 3])
def test_isolated_pair_conserves_angular_momentum(dim, law):
    # L = sum m r x u + I omega about z; contact forces act at lever arms summing to r
    state = pair_state(dim, normal=0.05, spin=0.3, tangential=0.04, dt=1e-3, mu=0.3, law=law)

    def lz(s):
        x, u = s.x, s.u
        return float(np.sum(x[:, 0] * u[:, 1] - x[:, 1] * u[:, 0])
                     + np.sum(s.inertia() * s.omega[:, -1]))

    before = lz(state)
    spins = state.omega[:, -1].copy()
    collide(state)
    assert not np.allclose(state.omega[:, -1], spins)  # torques did act
    assert lz(state) == pytest.approx(before, rel=1e-12, abs=1e-14)


def _energy(state) -> float:
    """Peculiar kinetic (translation and rotation) plus elastic (normal and tangential)
    energy, in numpy from the state."""
    cfg = state.config
    i, j, img = (a.astype(np.int64) for a in state.pairs())
    dr = state.x[i] - state.x[j] + state.image_shifts()[img]
    r = np.linalg.norm(dr, axis=1)
    overlap = np.clip(0.5 * (state.diam[i] + state.diam[j]) - r, 0.0, None)
    elastic = cfg.k * np.sum(overlap ** (cfg.delta + 1)) / (cfg.delta + 1)
    if cfg.contact_law == "hertz_mindlin":  # kt delta^(1/2) |xi|^2 / 2 per Verlet entry
        spring = 0.0
        shifts = state.image_shifts()
        for i in range(cfg.n):
            for m in range(state.outer_count[i]):
                j = state.outer_nbr[i, m]
                r = np.linalg.norm(state.x[i] - state.x[j] + shifts[state.outer_image[i, m]])
                depth = max(0.5 * (state.diam[i] + state.diam[j]) - r, 0.0)
                xi = state.history[i, m, :cfg.dim]
                spring += 0.5 * cfg.kt * math.sqrt(depth) * float(xi @ xi)
    else:
        spring = 0.5 * cfg.kt * np.sum(state.history**2)
    kinetic = 0.5 * cfg.mass * np.sum(state.u**2) + 0.5 * np.sum(
        state.inertia()[:, None] * state.omega**2)
    return float(kinetic + elastic + spring)


@pytest.mark.parametrize(("dim", "phi", "law", "rule"), [
    (2, 0.80, "frictional", "spring"), (3, 0.60, "frictional", "spring"),
    (2, 0.80, "hertz_mindlin", "spring"), (3, 0.60, "hertz_mindlin", "spring"),
    (2, 0.80, "frictional", "spring_dashpot"), (3, 0.60, "hertz_mindlin", "spring_dashpot")])
def test_energy_identity_in_steady_shear(dim, phi, law, rule):
    # dE/dt = -gammadot V P_yx - D: over a window the change of E equals the integrated
    # power less the integrated dissipation (normal and tangential dashpots, Coulomb
    # sliding, springs lost at opening, and with Mindlin's spring the energy its changing
    # stiffness gives or takes), each integrated at every step; E is computed here from the
    # positions, velocities and springs alone
    cfg = RunConfig(dim=dim, n=256, phi=phi, rate=2e-3, **FRICTION_LAWS[law], mu=0.5,
                    slide_rule=rule, sample_every=10)
    state = initial_state(cfg, schedule=Schedule(10, 1, 0, 10**5))
    run_state(state, stop_after_steps=20_000)  # to the steady state
    e0, r0 = _energy(state), int(state.istate[2])
    run_state(state, stop_after_steps=10_000)
    e1, r1 = _energy(state), int(state.istate[2])
    rec = state.records[r0:r1]
    col = itg.obs_friction(dim)
    power = rec[:, col + itg.FR_POWER].sum() * 10 * cfg.dt
    lost = rec[:, 1].sum() * 10 * cfg.dt
    assert 0.0 < rec[:, col + itg.FR_SLIDING].mean() < 1.0  # both kinds of contact
    assert e1 - e0 == pytest.approx(power - lost, abs=5e-3 * lost)
    result = simulate(cfg.replace(equil_strain=4.0, strain=8.0))
    assert abs(result.energy_balance) < 0.02 + 2 * result.energy_balance_err


def _springs(state) -> dict[tuple[int, int], np.ndarray]:
    out = {}
    for i in range(state.config.n):
        for m in range(state.outer_count[i]):
            xi = state.history[i, m]
            if xi.any():
                out[(i, int(state.outer_nbr[i, m]))] = xi.copy()
    return out


@pytest.mark.parametrize("law", FRICTION_LAWS)
@pytest.mark.parametrize("dim", [2, 3])
def test_history_survives_forced_rebuild_and_reordering(dim, law):
    cfg = RunConfig(dim=dim, n=256, phi=0.84 if dim == 2 else 0.65, rate=1e-3,
                    **FRICTION_LAWS[law], mu=0.5)
    state = initial_state(cfg)
    run_state(state, stop_after_steps=3000)
    before = _springs(state)
    assert len(before) > 100
    saved = fr.Saved(state.outer_nbr.copy(), state.outer_count.copy(), state.history.copy())
    rng = np.random.default_rng(1)
    for i in range(cfg.n):  # the old rows in another order
        perm = rng.permutation(saved.count[i])
        saved.nbr[i, :perm.size] = saved.nbr[i, perm]
        saved.history[i, :perm.size] = saved.history[i, perm]
    state.history[:] = np.nan  # nothing of the old array may survive but through the carry
    build_growing(state, state.step, saved)
    after = _springs(state)
    assert after.keys() == before.keys()
    for key, xi in before.items():
        np.testing.assert_array_equal(after[key], xi)


def test_rebuild_frequency_does_not_change_the_trajectory():
    # a wider skin means other rebuild times and list orders: the same trajectory to
    # rounding only if every spring follows its contact
    cfg = RunConfig(dim=2, n=256, phi=0.82, rate=2e-3, contact_law="frictional", mu=1.0)
    runs = []
    for skin in (0.05, 0.3):
        state = initial_state(cfg, EngineSettings(skin=skin))
        run_state(state, stop_after_steps=2000)
        runs.append(state)
    assert np.abs(runs[0].history).max() > 1e-4
    np.testing.assert_allclose(runs[0].u, runs[1].u, atol=1e-9 * np.abs(runs[0].u).max())
    np.testing.assert_allclose(runs[0].omega, runs[1].omega, atol=1e-9)


@pytest.mark.parametrize("law", FRICTION_LAWS)
def test_resumed_frictional_run_is_identical(tmp_path, law):
    cfg = RunConfig(dim=2, n=128, phi=0.80, rate=2e-3, **FRICTION_LAWS[law], mu=1.0,
                    equil_strain=0.5, strain=1.0)
    reference = simulate(cfg).summary
    state = initial_state(cfg)
    run_state(state, stop_after_steps=4_321)
    checkpoint.write(state, tmp_path)
    del state
    resumed = simulate(cfg, checkpoint_dir=tmp_path).summary
    for key in ("T", "S", "P", "Z", "sliding_fraction", "omega_z", "energy_balance", "steps"):
        assert resumed[key] == reference[key], key


def test_frictional_checkpoint_of_another_layout_is_refused(tmp_path):
    import json

    from shearjam.errors import ShearjamError

    cfg = RunConfig(dim=2, n=64, phi=0.6, rate=2e-3, contact_law="frictional",
                    equil_strain=0.1, strain=0.1)
    path = checkpoint.write(initial_state(cfg), tmp_path)
    with np.load(path) as data:
        saved = {k: data[k] for k in data.files}
    np.savez(path, **{k: v for k, v in saved.items() if k != "history"})
    with pytest.raises(ShearjamError, match="engine state differs"):
        checkpoint.load(tmp_path, cfg)
    meta = json.loads(str(saved["meta"]))
    meta["friction_layout"]["FR_POWER"] = 7
    np.savez(path, **{**saved, "meta": np.array(json.dumps(meta))})
    with pytest.raises(ShearjamError, match="laid out differently"):
        checkpoint.load(tmp_path, cfg)


@pytest.mark.parametrize("dim", [2, 3])
def test_mu_zero_is_the_frictionless_law(dim):
    base = RunConfig(dim=dim, n=128 if dim == 2 else 256, phi=0.84 if dim == 2 else 0.65,
                     rate=1e-3, equil_strain=0.2, strain=0.3)
    runs = []
    for cfg in (base, base.replace(contact_law="frictional", mu=0.0)):
        state = initial_state(cfg)
        run_state(state, stop_after_steps=3000)  # (later on, chaos amplifies the rounding)
        runs.append(state)
    a, b = runs
    done = int(a.istate[2])
    assert done > 10
    scale = np.abs(a.u).max()
    assert scale > 0 and not b.omega.any() and not b.history.any()
    np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-10)
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-9 * scale)
    for q in (0, 1, 2, 3, 6):  # T, dissipation, Z, elastic energy, S of every record
        np.testing.assert_allclose(b.records[:done, q], a.records[:done, q], rtol=1e-8,
                                   atol=1e-14)


def test_mean_spin_follows_the_vorticity():
    # frictional grains roll with the flow: <omega_z> -> -gammadot / 2
    cfg = RunConfig(dim=2, n=256, phi=0.78, rate=1e-3, contact_law="frictional", mu=1.0,
                    equil_strain=1.0, strain=3.0)
    res = simulate(cfg)
    assert res.omega_z == pytest.approx(-cfg.rate / 2, rel=0.1)
    assert 0.0 < res.sliding_fraction < 1.0


@pytest.mark.parametrize(("fields", "words"), [
    ({"dim": 4}, ["dim = 4"]),
    ({"dynamics": "overdamped", "eta": 0.0, "dt": 0.01}, ["dynamics = 'overdamped'"]),
    ({"dynamics": "drag", "zeta": 0.5}, ["dynamics = 'drag'"]),
    ({"tangential_damping": True}, ["tangential_damping"]),
    ({"mu": -0.1}, ["mu", "[0.0, inf)"]),
    ({"kt": 0.0}, ["kt", "(0.0, inf)"]),
    ({"eta_t": -1.0}, ["eta_t"]),
    ({"kt": 50.0}, ["dt"]),
    ({"contact_law": "sticky"}, ["contact_law", "frictional"]),
    ({"slide_rule": "dashpot"}, ["slide_rule", "'spring' or 'spring_dashpot'", "'dashpot'"]),
])
def test_bad_friction_combinations_are_refused(fields, words):
    with pytest.raises(ConfigError) as err:
        RunConfig(**{"contact_law": "frictional", **fields})
    for word in words:
        assert word in str(err.value)


def test_friction_parameters_need_the_frictional_law():
    with pytest.raises(ConfigError, match="mu = 1.0 has no effect"):
        RunConfig(mu=1.0)
    with pytest.raises(ConfigError, match="slide_rule = 'spring_dashpot' has no effect"):
        RunConfig(slide_rule="spring_dashpot")
    with pytest.raises(ConfigError, match="threads"):
        EngineSettings(threads=2).check_for(RunConfig(contact_law="frictional"))


def test_frictionless_ids_are_unchanged():
    # the fields of friction at their frozen values are left out of the hash
    assert point_id(RunConfig()) == point_id(
        {k: v for k, v in RunConfig().to_dict().items()
         if k not in ("contact_law", "mu", "kt", "eta_t", "slide_rule")})
    assert point_id(RunConfig(contact_law="frictional")) != point_id(RunConfig())
    # the rule before issue 36 keeps the ids of frictional points; the other is new physics
    old = RunConfig(contact_law="frictional")
    assert point_id(old) == point_id({k: v for k, v in old.to_dict().items()
                                      if k != "slide_rule"})
    assert point_id(old.replace(slide_rule="spring_dashpot")) != point_id(old)


def test_campaign_grid_over_mu():
    from shearjam.campaign.spec import loads_campaign

    text = """
name = "f"
[grid]
dims = [2]
mu = [0.0, 1.0]
phi = [0.78, 0.80]
rates = [1e-3]
[n]
default = 64
[engine]
kt = 1.0
"""
    camp = loads_campaign(text)
    assert len(camp) == 4 and len(set(camp.ids())) == 4
    assert {(c.contact_law, c.mu, c.kt) for c in camp.points()} == {
        ("frictional", 0.0, 1.0), ("frictional", 1.0, 1.0)}
    assert camp.label(camp.points()[-1]).endswith("-mu1")
    with pytest.raises(ConfigError, match="engine.mu"):
        loads_campaign(text.replace("kt = 1.0", "mu = 0.3"))
    with pytest.raises(ConfigError, match=r"grid.mu\[0\]"):
        loads_campaign(text.replace("mu = [0.0, 1.0]", "mu = [-1.0]"))
    # another law with friction, named in [engine]; a frictionless one is refused
    mindlin = loads_campaign(text.replace("kt = 1.0", 'kt = 1.0\ncontact_law = "hertz_mindlin"'
                                          "\ndelta = 1.5"))
    assert {(c.contact_law, c.mu) for c in mindlin.points()} == {
        ("hertz_mindlin", 0.0), ("hertz_mindlin", 1.0)}
    assert mindlin.label(mindlin.points()[-1]).endswith("-hertz_mindlin-mu1")
    assert not set(mindlin.ids()) & set(camp.ids())
    with pytest.raises(ConfigError, match="needs a law with friction"):
        loads_campaign(text.replace("kt = 1.0", 'contact_law = "power_law"'))


def test_cli_run_refuses_friction_in_4d(capsys):
    from shearjam.cli import main

    code = main(["run", "--dim", "4", "--n", "64", "--contact-law", "frictional"])
    assert code == 2
    assert "dim = 4" in capsys.readouterr().err


def test_flow_exponent_and_jamming_estimate():
    # synthetic flow curves S = rate^n(phi) with n falling linearly from 2 to 0 across
    # phi = 0.76 .. 0.84: the exponent is read back and crosses 0.4 at phi = 0.824
    import pandas as pd

    from shearjam.analysis.friction import flow_exponents, jamming_from_flow_exponent
    from shearjam.analysis.theory import table_friction

    phis = np.linspace(0.76, 0.84, 5)
    rows = [{"dim": 2, "phi": p, "rate": r, "S": r ** (2 - 25 * (p - 0.76)),
             "contact_law": "frictional", "mu": 1.0}
            for p in phis for r in (1e-4, 1e-3)]
    df = pd.DataFrame(rows)
    expo = flow_exponents(df, 2)
    np.testing.assert_allclose(expo["n"], 2 - 25 * (expo["phi"] - 0.76), atol=1e-12)
    est = jamming_from_flow_exponent(df, 2, crossing=0.4)
    assert est["phi_J"].iloc[0] == pytest.approx(0.76 + 1.6 / 25, abs=1e-12)
    assert est["resolution"].iloc[0] == pytest.approx(0.01)  # half the grid step 0.02
    assert table_friction(df) == 1.0
    mixed = pd.concat([df, df.assign(mu=0.1)])
    with pytest.raises(ConfigError, match="mixes contact laws"):
        flow_exponents(mixed, 2)


def test_laws_and_sliding_rules_are_separate_data_sets():
    # Hertz-Mindlin rows and rows of the other sliding rule are other models: a table that
    # mixes them with Cundall-Strack rows is refused, and the report keeps them apart
    import pandas as pd

    from shearjam.analysis.report import _law_keys
    from shearjam.analysis.theory import table_friction

    base = {"dim": 2, "phi": 0.8, "rate": 1e-3, "S": 1e-3, "mu": 0.5}
    rows = pd.DataFrame([{**base, "contact_law": "frictional", "slide_rule": "spring"},
                         {**base, "contact_law": "hertz_mindlin", "slide_rule": "spring"},
                         {**base, "contact_law": "frictional",
                          "slide_rule": "spring_dashpot"},
                         {**base, "contact_law": "power_law", "slide_rule": "spring"}])
    assert list(_law_keys(rows)) == ["mu0.5", "hertz_mindlin-mu0.5", "mu0.5-spring_dashpot",
                                     "frictionless"]
    assert table_friction(rows.iloc[[1]]) == 0.5
    for pair in ([0, 1], [0, 2]):
        with pytest.raises(ConfigError, match="mixes contact laws"):
            table_friction(rows.iloc[pair])
    # tables written before the sliding rule existed: the rule then, the spring alone
    assert list(_law_keys(rows.iloc[[0]].drop(columns="slide_rule"))) == ["mu0.5"]
