"""The LAMMPS cross-check (``crosscheck.lammps``, docs/crosscheck.md).

The deck writer is checked without LAMMPS: the data file holds shearjam's initial state
exactly, the deck the right model. With the optional extra installed (``shearjam[lammps]``),
LAMMPS itself is checked: forces of the initial state equal shearjam's, a head-on collision
has the analytic restitution and contact time, and a small sheared system has the same
T, S, P, Z within errors.
"""

from __future__ import annotations

import contextlib
import math
import os
import re

import numpy as np
import pytest
from conftest import power_law_forces

from shearjam.cli import main
from shearjam.config import RunConfig
from shearjam.crosscheck import lammps as L
from shearjam.errors import ConfigError
from shearjam.md.contact import law_for
from shearjam.md.engine import initial_state

#: set (CI does) to make the LAMMPS tests fail, not skip, where LAMMPS cannot be loaded
REQUIRE_ENV = "SHEARJAM_REQUIRE_LAMMPS"


def _has_lammps() -> bool:
    try:
        L.import_lammps()
    except L.LammpsUnavailable:
        return bool(os.environ.get(REQUIRE_ENV))  # required: run, and fail on the import
    return True


needs_lammps = pytest.mark.skipif(not _has_lammps(), reason="the optional extra "
                                  f"shearjam[lammps] is not installed (set {REQUIRE_ENV}=1 "
                                  "to fail instead)")


@pytest.mark.parametrize("cfg", [
    RunConfig(dim=2, n=64, phi=0.86, rate=1e-2, seed=3),
    RunConfig(dim=3, n=64, phi=0.66, rate=1e-2, seed=1, diameters=(1.0, 1.4),
              fractions=(0.5, 0.5), dt=0.02),
], ids=["D2", "D3-bidisperse"])
def test_data_file_is_shearjams_initial_state(tmp_path, cfg):
    inputs = L.write_inputs(cfg, tmp_path)
    data = L.read_data(inputs.data)
    state = initial_state(cfg)
    d = cfg.dim
    assert data["box"] == state.box
    np.testing.assert_array_equal(data["positions"][:, :d], state.x)
    np.testing.assert_array_equal(data["diameters"], state.diam)
    # one atom type per species, in the order of cfg.diameters
    np.testing.assert_array_equal(np.asarray(cfg.diameters)[data["types"] - 1], state.diam)
    # lab velocities on the streaming profile (zero at y = 0): peculiar velocities zero
    expected_v = np.zeros((cfg.n, 3))
    expected_v[:, 0] = cfg.rate * state.x[:, 1]
    np.testing.assert_array_equal(data["velocities"], expected_v)
    if d == 2:
        assert np.all(data["positions"][:, 2] == 0.0)


def _coeffs(cfg: RunConfig) -> dict[tuple[int, int], tuple[str, float, float, str]]:
    out = {}
    for line in L.pair_coeff_lines(cfg):
        words = line.split()
        out[int(words[1]), int(words[2])] = (words[3], float(words[4]), float(words[5]),
                                             " ".join(words[6:]))
    return out


def test_pair_coefficients_linear():
    cfg = RunConfig(dim=2, n=64, phi=0.8, k=2.5, eta=0.7)
    coeffs = _coeffs(cfg)
    assert set(coeffs) == {(i, j) for i in range(1, 5) for j in range(i, 5)}
    for model, kn, eta, rest in coeffs.values():
        assert (model, kn, eta) == ("hooke", 2.5, 0.7)
        assert rest == "tangential linear_nohistory 0.0 0.0 damping velocity"
    for _, _, _, rest in _coeffs(cfg.replace(tangential_damping=True)).values():
        assert rest == "tangential linear_nohistory 1.0 1e+20 damping velocity"


def test_pair_coefficients_clamp():
    cfg = RunConfig(dim=2, n=64, phi=0.8, clamp=True)
    assert all(line.endswith("damping velocity limit_damping")
               for line in L.pair_coeff_lines(cfg))
    assert not any("limit_damping" in line for line in L.pair_coeff_lines(cfg.replace(
        clamp=False)))


def test_pair_coefficients_hertz():
    # LAMMPS: F = k_N sqrt(R_eff) delta^1.5, so k_N sqrt(R_eff) must be shearjam's k
    cfg = RunConfig(dim=2, n=64, phi=0.8, delta=1.5, k=3.0, eta=0.5)
    radii = 0.5 * np.asarray(cfg.diameters)
    for (i, j), (model, kn, eta, rest) in _coeffs(cfg).items():
        r_eff = radii[i - 1] * radii[j - 1] / (radii[i - 1] + radii[j - 1])
        assert model == "hertz" and eta == 0.5 and "damping velocity" in rest
        assert kn * math.sqrt(r_eff) == pytest.approx(3.0, rel=1e-15)


def test_deck_maps_shear_observables_and_schedule(tmp_path):
    cfg = RunConfig(dim=2, n=64, phi=0.8, rate=2e-3, equil_strain=0.5, strain=1.0)
    inputs = L.write_inputs(cfg, tmp_path)
    deck = inputs.deck.read_text().splitlines()
    for command in ("dimension 2", "atom_style sphere", "comm_modify vel yes",
                    "set group all mass 1.0", "fix shear all deform 1 xy erate 0.002 remap v "
                    "flip yes", "fix integrate all nve", "fix plane all enforce2d",
                    "compute tpec all temp/deform", "compute_modify tpec extra/dof 0",
                    "compute ppec all pressure tpec", "variable S equal -c_ppec[4]",
                    "variable Z equal c_ncontacts/64", "timestep 0.05"):
        assert command in deck, command
    runs = [int(line.split()[1]) for line in deck if line.startswith("run ")]
    measure = math.ceil(cfg.measure_steps / 10) * 10
    assert runs == [cfg.equil_steps + measure]
    series = next(line for line in deck if line.startswith("fix series"))
    assert series.startswith("fix series all ave/time 10 1 10 c_tpec v_S c_ppec v_Z "
                             f"start {cfg.equil_steps + 1} ")
    # a smaller LAMMPS step keeps the strains and the time between measurements
    fine = L.write_inputs(cfg, tmp_path / "fine", dt=0.025)
    assert (fine.equil_steps, fine.measure_steps) == (2 * inputs.equil_steps,
                                                     2 * inputs.measure_steps)
    assert "fix series all ave/time 20 1 20" in fine.deck.read_text()
    d3 = L.write_inputs(cfg.replace(dim=3, phi=0.6), tmp_path / "d3").deck.read_text()
    assert "enforce2d" not in d3 and "dimension 3" in d3


def test_frictional_deck_records_the_mean_spin(tmp_path):
    cfg = RunConfig(dim=2, n=64, phi=0.8, rate=1e-2, contact_law="frictional",
                    slide_rule="spring_dashpot")
    assert L.observables(cfg) == ("T", "S", "P", "Z", "omega_z")
    assert L.observables(RunConfig()) == L.OBSERVABLES
    deck = L.write_inputs(cfg, tmp_path).deck.read_text()
    assert "fix integrate all nve/sphere disc" in deck
    assert "compute meanspin all reduce ave c_spin" in deck
    series = next(line for line in deck.splitlines() if line.startswith("fix series"))
    assert " v_Z c_meanspin start " in series
    (tmp_path / "series.txt").write_text("# step T S P Z spin\n10 1 2 3 4 -0.5\n20 1 2 3 4 -0.7\n")
    ts = L.read_series(tmp_path / "series.txt")
    assert list(ts) == ["step", *L.observables(cfg)]
    np.testing.assert_array_equal(ts["omega_z"], [-0.5, -0.7])


@pytest.mark.parametrize(("change", "named"), [
    ({"dim": 4, "phi": 0.4}, "dim = 4"), ({"delta": 2.0}, "delta = 2.0"),
    ({"tangential_damping": True, "clamp": True}, "clamp = true with tangential_damping"),
    ({"dynamics": "drag", "zeta": 0.5}, "dynamics = 'drag'"),
    ({"exclude_rattlers": True}, "exclude_rattlers"), ({"rate": 0.0}, "rate = 0"),
    # a frictional point with a tangential dashpot maps only with LAMMPS's sliding rule
    ({"contact_law": "frictional", "mu": 1.0},
     "eta_t = 0.5 with contact_law = 'frictional' and slide_rule = 'spring'"),
])
def test_unmappable_options_are_refused_by_name(tmp_path, change, named):
    cfg = RunConfig(dim=2, n=64, phi=0.8, rate=1e-2).replace(**change)
    with pytest.raises(ConfigError, match=re.escape(named)):
        L.write_inputs(cfg, tmp_path)
    with pytest.raises(ConfigError, match=re.escape(named)):
        L.check_mappable(cfg)
    assert not any(tmp_path.iterdir())


def test_lammps_dt_must_not_exceed_shearjams(tmp_path):
    cfg = RunConfig(dim=2, n=64, phi=0.8, rate=1e-2)
    with pytest.raises(ConfigError, match="LAMMPS time step"):
        L.write_inputs(cfg, tmp_path, dt=0.1)


def test_cli_write_only_and_refusal(tmp_path, capsys):
    out = tmp_path / "deck"
    assert main(["crosscheck", "lammps", "--n", "64", "--phi", "0.8", "--rate", "1e-2",
                 "--write-only", str(out)]) == 0
    assert (out / L.DATA_FILE).is_file() and (out / L.DECK_FILE).is_file()
    assert "lmp -in in.shearjam" in capsys.readouterr().out
    assert main(["crosscheck", "lammps", "--dim", "4", "--n", "64", "--phi", "0.4",
                 "--write-only", str(tmp_path / "d4")]) == 2
    err = capsys.readouterr().err
    assert "cannot map dim = 4" in err and "Traceback" not in err


# -- with LAMMPS ---------------------------------------------------------------------------
def _lammps(directory, commands: list[str]):
    """A LAMMPS instance that has run ``commands`` in ``directory`` (closed by the caller)."""
    lammps = L.import_lammps()
    with contextlib.chdir(directory):
        lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        lmp.commands_list(commands)
    return lmp


def _atoms(lmp, name: str, dim: int) -> np.ndarray:
    """Per-atom array ``name`` in atom-ID order, first ``dim`` columns."""
    n = lmp.extract_global("nlocal")  # the arrays may go on with ghost atoms
    ids = np.array(lmp.numpy.extract_atom("id"))[:n].copy()
    values = np.array(lmp.numpy.extract_atom(name))[:n, :dim].copy()
    return values[np.argsort(ids)]


@needs_lammps
@pytest.mark.parametrize(("dim", "phi", "delta", "option"), [
    (2, 0.90, 1.0, None), (2, 0.90, 1.5, None), (3, 0.72, 1.0, None), (2, 0.90, 1.0, "clamp"),
    (3, 0.72, 1.5, "clamp"), (2, 0.90, 1.0, "tangential_damping"),
    (3, 0.72, 1.5, "tangential_damping")])
def test_initial_forces_equal_shearjams(tmp_path, dim, phi, delta, option):
    # a jammed packing sheared at t = 0: spring and dashpot (with the streaming velocity,
    # also across the Lees-Edwards boundary) of every contact, exactly the same law. The
    # forces are LAMMPS's of step 0 of a 'run 1' (dumped in its setup): at 'run 0' fix
    # deform sets no rate, and ghost atoms across y then lack the velocity jump rate L
    cfg = RunConfig(dim=dim, n=64, phi=phi, rate=0.05, delta=delta, k=2.0, eta=0.5, dt=0.02,
                    **({option: True} if option else {}))
    inputs = L.write_inputs(cfg, tmp_path)
    state = initial_state(cfg)
    if option:  # the option changes some contact forces here: the check covers it
        plain = initial_state(cfg.replace(**{option: False})).f
        assert np.abs(state.f - plain).max() > 1e-3 * np.abs(plain).max()
    lmp = _lammps(tmp_path, [*L.setup_commands(cfg, inputs.dt), "run 0"])
    try:
        z_lammps = lmp.extract_variable("Z")
        with contextlib.chdir(tmp_path):
            lmp.commands_list(["dump f all custom 1 forces.txt id fx fy fz",
                               "dump_modify f format float %.17g sort id",
                               "fix p0 all ave/time 1 1 1 c_ppec[*] file pressure.txt "
                               "format ' %.17g'", "run 1"])
    finally:
        lmp.close()
    lines = (tmp_path / "forces.txt").read_text().splitlines()
    first = lines.index("ITEM: ATOMS id fx fy fz") + 1
    frame = np.array([line.split() for line in lines[first:first + cfg.n]], float)
    np.testing.assert_array_equal(frame[:, 0], np.arange(1, cfg.n + 1))
    scale = np.abs(state.f).max()
    assert scale > 1e-3  # jammed: the check is not trivial
    np.testing.assert_allclose(frame[:, 1:1 + dim], state.f, rtol=0, atol=1e-10 * scale)
    # pressure tensor at t = 0 (u = 0: contact part only) against shearjam's virial
    # sum_{i<j} r_ij,a F_ij,b / V: the sign of S = -P_xy, and with tangential damping the
    # component sum r_x F_y of the asymmetric tensor
    _, (virial, _, _) = power_law_forces(state.x, state.u, state.diam, state.pairs(),
                                         state.image_shifts(), cfg.rate,
                                         law_for(cfg).params(cfg), cfg.tangential_damping)
    p0 = np.loadtxt(tmp_path / "pressure.txt", ndmin=2)[0]
    assert p0[0] == 0  # the step
    lammps_p = {(0, 0): p0[1], (1, 1): p0[2], (0, 1): p0[4]}  # pxx pyy pzz pxy pxz pyz
    for (a, b), value in lammps_p.items():
        assert value * state.box**dim == pytest.approx(virial[a, b], rel=1e-10, abs=1e-14)
    if option == "tangential_damping":
        assert abs(virial[0, 1] - virial[1, 0]) > 1e-3 * abs(virial[0, 1])  # not symmetric
    # Z: pairs with delta > 0, counted directly (no tilt at t = 0: plain minimum image)
    sep = state.x[:, None, :] - state.x[None, :, :]
    sep -= state.box * np.round(sep / state.box)
    overlap = 0.5 * (state.diam[:, None] + state.diam[None, :]) - np.linalg.norm(sep, axis=2)
    np.fill_diagonal(overlap, -1.0)
    assert z_lammps == (overlap > 0).sum() / cfg.n > dim  # jammed: more than D contacts each


def _two_body_commands(tmp_path, cfg: RunConfig, gap: float, speed: float) -> list[str]:
    """Two spheres (types 1 and 2) approaching head-on along x, no shear."""
    box = cfg.box_length
    pos = np.full((2, cfg.dim), 0.5 * box)
    diam = np.asarray(cfg.diameters)
    contact = 0.5 * diam.sum()
    pos[0, 0] -= 0.5 * (contact + gap)
    pos[1, 0] += 0.5 * (contact + gap)
    vel = np.zeros((2, cfg.dim))
    vel[0, 0], vel[1, 0] = speed / 2, -speed / 2
    L.write_data(tmp_path / L.DATA_FILE, cfg, pos, diam, box, vel)
    return L.setup_commands(cfg, cfg.dt)


@needs_lammps
def test_head_on_collision_restitution(tmp_path):
    # m = k = eta = 1: delta(t) = delta0' e^-t sin t, restitution e^-pi (docs/model.md 3.4);
    # the dashpot sees the half-step velocity in LAMMPS: an O(dt) error, 1e-3 at dt = 2.5e-4,
    # 1e-4 at dt = 1e-4 (docs/crosscheck.md)
    cfg = RunConfig(dim=2, n=2, phi=0.005, rate=0.0, diameters=(1.0, 1.0),
                    fractions=(0.5, 0.5), dt=1e-4)
    commands = _two_body_commands(tmp_path, cfg, gap=0.01, speed=0.1)
    lmp = _lammps(tmp_path, [*commands, f"run {int(5.0 / cfg.dt)}"])
    try:
        v = _atoms(lmp, "v", 2)
    finally:
        lmp.close()
    e = (v[1, 0] - v[0, 0]) / 0.1
    assert e == pytest.approx(math.exp(-math.pi), rel=1e-3)
    assert v[0, 0] + v[1, 0] == pytest.approx(0.0, abs=1e-15)


@needs_lammps
def test_clamped_collision_restitution(tmp_path):
    # clamp (limit_damping): the force vanishes at t = pi/2 and stays zero, e = e^(-pi/2)
    cfg = RunConfig(dim=2, n=2, phi=0.005, rate=0.0, diameters=(1.0, 1.0),
                    fractions=(0.5, 0.5), dt=1e-4, clamp=True)
    commands = _two_body_commands(tmp_path, cfg, gap=0.01, speed=0.1)
    lmp = _lammps(tmp_path, [*commands, f"run {int(5.0 / cfg.dt)}"])
    try:
        v = _atoms(lmp, "v", 2)
    finally:
        lmp.close()
    assert (v[1, 0] - v[0, 0]) / 0.1 == pytest.approx(math.exp(-math.pi / 2), rel=1e-3)


@needs_lammps
def test_hertz_contact_time_unequal_spheres(tmp_path):
    # eta = 0, Delta = 3/2, diameters 0.7 and 1.0: the contact time of mu delta'' = -k delta^1.5
    # is that of shearjam's law only if k_N = k / sqrt(R_eff) is right for this pair
    v, mu, k, delta = 0.2, 0.5, 1.0, 1.5
    p = 1.0 / (delta + 1.0)
    dmax = ((delta + 1.0) * mu * v * v / (2 * k)) ** p
    t_c = 2 * dmax / v * math.sqrt(math.pi) * math.gamma(1 + p) / math.gamma(0.5 + p)
    cfg = RunConfig(dim=2, n=2, phi=0.005, rate=0.0, diameters=(0.7, 1.0),
                    fractions=(0.5, 0.5), delta=delta, eta=0.0, dt=1e-3)
    gap = 0.02
    commands = _two_body_commands(tmp_path, cfg, gap=gap, speed=v)
    lmp = _lammps(tmp_path, [*commands, "compute c all contact/atom",
                             "compute nc all reduce sum c_c", "variable touching equal c_nc",
                             "run 0"])
    try:
        steps, touching = 0, []
        while steps * cfg.dt < gap / v + 1.5 * t_c:
            lmp.command("run 10 pre no post no")
            steps += 10
            touching.append(lmp.extract_variable("touching") > 0)
        vel = _atoms(lmp, "v", 2)
    finally:
        lmp.close()
    touching = np.array(touching)
    duration = touching.sum() * 10 * cfg.dt
    assert duration == pytest.approx(t_c, abs=2 * 10 * cfg.dt)
    assert (vel[1, 0] - vel[0, 0]) / v == pytest.approx(1.0, abs=1e-4)  # elastic


@needs_lammps
def test_small_sheared_system_agrees(tmp_path):
    cfg = RunConfig(dim=2, n=128, phi=0.82, rate=1e-2, equil_strain=2.0, strain=20.0)
    comparison = L.compare(cfg, tmp_path)
    z = comparison.z_scores()
    assert comparison.shearjam["S"].mean > 0 and comparison.lammps["S"].mean > 0
    for key in L.OBSERVABLES:
        assert abs(z[key]) < 3.5, (key, comparison.table())
        # the comparison has resolving power: errors of a few per cent at most
        assert comparison.lammps[key].err < 0.05 * abs(comparison.lammps[key].mean), key


# -- frictional contacts (issue 36) --------------------------------------------------------
def _dump_frame(path, n: int, columns: str) -> np.ndarray:
    """The first frame of a ``dump custom`` file, rows in atom-ID order."""
    lines = path.read_text().splitlines()
    first = lines.index(f"ITEM: ATOMS {columns}") + 1
    frame = np.array([line.split() for line in lines[first:first + n]], float)
    np.testing.assert_array_equal(frame[:, 0], np.arange(1, n + 1))
    return frame


@needs_lammps
@pytest.mark.parametrize(("dim", "law", "clamp"), [
    (2, "frictional", False), (3, "frictional", True), (2, "hertz_mindlin", True),
    (3, "hertz_mindlin", False)])
def test_initial_frictional_forces_and_torques_equal_shearjams(tmp_path, dim, law, clamp):
    # a jammed, sheared packing with random peculiar velocities: the normal spring-dashpot
    # and the tangential dashpot -eta_t v_t (x_t = eta_t / eta) of every contact, and the
    # torques -(a - delta/2) n x F_t, against LAMMPS's step-0 forces (its springs are zero
    # there: LAMMPS does not advance the history in the setup, so shearjam's kernel runs
    # with dt = 0). The spins are zero: LAMMPS's surface velocity takes the lever arm a, not
    # a - delta/2 (docs/crosscheck.md). mu is large: LAMMPS zeroes, not caps, the force of
    # a contact that would slide with a zero spring
    from shearjam.md import friction as fr
    from shearjam.md.forces import PairOutput
    from shearjam.md.kernels import for_config

    cfg = RunConfig(dim=dim, n=64, phi=0.90 if dim == 2 else 0.72, rate=0.05, k=2.0, eta=0.5,
                    dt=0.02, contact_law=law, mu=1e6, kt=0.7, eta_t=0.3, clamp=clamp,
                    slide_rule="spring_dashpot", **({"delta": 1.5} if law == "hertz_mindlin"
                                                    else {}))
    state = initial_state(cfg)
    u = np.random.default_rng(1).normal(scale=0.05, size=state.u.shape)
    spins = np.zeros((cfg.n, fr.rotation_components(dim)))
    rot = fr.Rotation(spins, spins.copy(), np.zeros_like(spins), state.inertia(),
                      np.zeros_like(state.history))
    f = np.zeros_like(u)
    s = state.scratch
    for_config(cfg).frictional_forces(
        state.x, u, u, rot, state.diam, state.outer_nbr, state.outer_image, state.outer_count,
        state.image_shifts(), cfg.rate, 0.0, law_for(cfg).params(cfg), f, False,
        PairOutput(s["virial"], s["pair_measures"], s["contacts"]), s["fmeas"])
    x = state.wrapped_positions()
    lab = u.copy()
    lab[:, 0] += cfg.rate * x[:, 1]  # LAMMPS's streaming profile, zero at ylo = 0
    L.write_data(tmp_path / L.DATA_FILE, cfg, x, state.diam, state.box, lab, spins)
    columns = "id fx fy fz tqx tqy tqz"
    lmp = _lammps(tmp_path, [*L.setup_commands(cfg, cfg.dt), f"dump f all custom 1 forces.txt "
                             f"{columns}", "dump_modify f format float %.17g sort id", "run 1"])
    lmp.close()
    frame = _dump_frame(tmp_path / "forces.txt", cfg.n, columns)
    torque = frame[:, 6:7] if dim == 2 else frame[:, 4:7]
    tangential = np.abs(rot.torque).max()
    assert tangential > 1e-2 * np.abs(f).max()  # the tangential forces are not negligible
    np.testing.assert_allclose(frame[:, 1:1 + dim], f, rtol=0, atol=1e-12 * np.abs(f).max())
    np.testing.assert_allclose(torque, rot.torque, rtol=0, atol=1e-12 * tangential)


def _oblique_collision(tmp_path, dim: int, law: str, mu: float, rule: str):
    """Spheres of diameters 1 and 0.8 meeting at impact parameter 0.3 with relative speed
    0.01 (and a z drift in 3D): (velocities, spins) after the collision in shearjam and in
    LAMMPS."""
    from shearjam.md.cpu import step_chunk
    from shearjam.md.initial import Packing
    from shearjam.md.state import Schedule

    tmp_path.mkdir(exist_ok=True)
    dt = 2.5e-4
    cfg = RunConfig(dim=dim, n=2, phi=0.005, rate=0.0, diameters=(1.0, 0.8),
                    fractions=(0.5, 0.5), dt=dt, eta=0.3, contact_law=law, mu=mu, kt=0.6,
                    eta_t=0.2, slide_rule=rule, sample_every=1,
                    **({"delta": 1.5} if law == "hertz_mindlin" else {}))
    box, diam, speed = cfg.box_length, np.array([1.0, 0.8]), 0.01
    pos = np.full((2, dim), 0.5 * box)
    pos[:, 0] += np.array([-0.5, 0.5]) * (0.9 + 0.01)
    pos[:, 1] += np.array([0.15, -0.15])
    vel = np.zeros((2, dim))
    vel[:, 0] = np.array([0.5, -0.5]) * speed
    if dim == 3:
        vel[0, 2] = 0.001
    steps = round(12.0 / dt)  # the contact lasts ~pi; the pair separates before 12
    # a measurement (and the blow-up checks) every 100 steps: 480 records, not 48000
    state = initial_state(cfg, packing=Packing(pos.copy(), diam, box, 0, 0.0),
                          velocities=vel.copy(), schedule=Schedule(100, 1, 0, steps))
    step_chunk(state, steps)
    L.write_data(tmp_path / L.DATA_FILE, cfg, pos, diam, box, vel)
    lmp = _lammps(tmp_path, [*L.setup_commands(cfg, dt), f"run {steps}"])
    try:
        v, w = _atoms(lmp, "v", dim), _atoms(lmp, "omega", 3)
    finally:
        lmp.close()
    return (state.u.copy(), state.omega.copy()), (v, w[:, 2:] if dim == 2 else w), speed


@needs_lammps
@pytest.mark.parametrize(("dim", "law", "mu"), [
    (2, "frictional", 0.3), (3, "frictional", 0.3), (2, "hertz_mindlin", 0.3),
    (3, "hertz_mindlin", 0.3), (2, "frictional", 10.0)])
def test_oblique_collision_agrees_with_lammps(tmp_path, dim, law, mu):
    # stick, slip and back (mu = 0.3), or sticking throughout (mu = 10): the velocities and
    # spins after the collision agree to 1e-3 of the speed and of the spins. What is left
    # is the O(dt) of the two integrators and LAMMPS's lever arm a (not a - delta/2) in the
    # surface velocity, O(delta / d) ~ 1e-3 here (docs/crosscheck.md)
    (u, w), (v, w_lammps), speed = _oblique_collision(tmp_path, dim, law, mu,
                                                      "spring_dashpot")
    spin = np.abs(w).max()
    assert spin > 0.1 * speed  # the collision spun them up
    assert np.abs(v - u).max() < 1e-3 * speed
    assert np.abs(w_lammps - w).max() < 1e-2 * spin
    if mu == 0.3 and law == "frictional" and dim == 2:
        # the other sliding rule is another model: ten times further from LAMMPS's
        (u, _), (v, _), _ = _oblique_collision(tmp_path / "spring", dim, law, mu, "spring")
        assert np.abs(v - u).max() > 2e-3 * speed


@needs_lammps
@pytest.mark.parametrize("fields", [
    dict(dim=2, phi=0.82, contact_law="frictional", mu=0.5),
    dict(dim=2, phi=0.82, contact_law="hertz_mindlin", mu=0.3, delta=1.5),
    dict(dim=3, phi=0.60, contact_law="frictional", mu=1.0)],
    ids=["D2-frictional", "D2-hertz-mindlin", "D3-frictional"])
def test_small_sheared_frictional_system_agrees(tmp_path, fields):
    # the statistical cross-check of benchmarks/crosscheck_friction.py, at its size: T, S,
    # P, Z and the mean spin of both codes agree within 3.5 combined errors
    cfg = RunConfig(n=128, rate=1e-2, equil_strain=2.0, strain=20.0,
                    slide_rule="spring_dashpot", **fields)
    comparison = L.compare(cfg, tmp_path)
    z = comparison.z_scores()
    assert set(z) == {*L.OBSERVABLES, "omega_z"}
    assert comparison.lammps["omega_z"].mean < 0  # the grains turn with the vorticity
    for key, value in z.items():
        assert abs(value) < 3.5, (key, comparison.table())
        assert comparison.lammps[key].err < 0.05 * abs(comparison.lammps[key].mean), key
