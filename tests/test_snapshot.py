"""Snapshots: loading run files, disks of the right sizes, contacts, pressure, slices, CLI."""

from __future__ import annotations

import json
import math

import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.figure import Figure

from shearjam.analysis import snapshot as snap
from shearjam.cli import main
from shearjam.config import RunConfig
from shearjam.errors import ConfigError
from shearjam.md.contact import law_for
from shearjam.md.engine import simulate
from shearjam.md.forces import N_PAIR_MEASURES, PairOutput, Pairs
from shearjam.md.geometry import shift_table
from shearjam.md.kernels import compiled
from shearjam.md.pairs import neighbor_pairs


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A short sheared 2D run saved to a directory: (directory, RunResult)."""
    cfg = RunConfig(dim=2, n=128, phi=0.85, rate=1e-2, equil_strain=0.2, strain=0.3)
    result = simulate(cfg)
    out = tmp_path_factory.mktemp("run2d")
    result.save(out)
    return out, result


@pytest.fixture(scope="module")
def conf(run):
    return snap.load_configuration(run[0])


def collection(fig, label, kind=PatchCollection):
    found = [c for c in fig.axes[0].collections if c.get_label() == label]
    assert len(found) == 1 and isinstance(found[0], kind)
    return found[0]


def disk_geometry(coll):
    """Centres [M, 2] and radii [M] of the circles of a PatchCollection (data units)."""
    paths = coll.get_paths()
    lo = np.array([p.vertices.min(axis=0) for p in paths]).reshape(-1, 2)
    hi = np.array([p.vertices.max(axis=0) for p in paths]).reshape(-1, 2)
    return 0.5 * (lo + hi), 0.25 * ((hi - lo)[:, 0] + (hi - lo)[:, 1])


def brute_force_contacts(conf):
    """Overlapping pairs i < j and their distances, minimising over explicit LE images."""
    x, d, box, off = conf.positions, conf.diameters, conf.box, conf.offset
    i, j = np.triu_indices(conf.n, 1)
    best = np.full(i.size, np.inf)
    for sy in (-1, 0, 1):
        for sx in (-2, -1, 0, 1, 2):
            dx = x[i, 0] - (x[j, 0] + sx * box + sy * off)
            dy = x[i, 1] - (x[j, 1] + sy * box)
            best = np.minimum(best, np.hypot(dx, dy))
    hit = best < 0.5 * (d[i] + d[j])
    return i[hit], j[hit], best[hit]


def hand_made(dim, n=300, box=6.0, offset=1.7, seed=3):
    rng = np.random.default_rng(seed)
    return snap.Configuration(rng.uniform(0, box, (n, dim)), rng.normal(size=(n, dim)),
                              rng.uniform(0.7, 1.0, n), box, offset)


def test_load_run_directory_and_npz(run, conf):
    out, result = run
    np.testing.assert_array_equal(conf.positions, result.final_positions)
    np.testing.assert_array_equal(conf.velocities, result.final_velocities)
    assert conf.box == result.box and conf.offset == pytest.approx(result.final_offset)
    assert conf.dim == 2 and conf.n == 128 and conf.phi == pytest.approx(0.85)
    assert conf.step == result.steps and conf.strain == pytest.approx(0.5)
    again = snap.load_configuration(out / "final_state.npz")
    np.testing.assert_array_equal(again.positions, conf.positions)
    with pytest.raises(ConfigError, match="does not exist"):
        snap.load_configuration(out / "missing.npz")
    with pytest.raises(ConfigError, match=r"\.npz or a \.gsd"):
        snap.load_configuration(out / "summary.json")


def test_gsd_loads_the_same_configuration(run, conf):
    g = snap.load_configuration(run[0] / "final_state.gsd")
    assert g.dim == 2 and g.n == conf.n and g.step == conf.step
    assert g.box == pytest.approx(conf.box, rel=1e-6)
    assert g.offset == pytest.approx(conf.offset, rel=1e-12)
    assert np.all((g.positions >= 0) & (g.positions < g.box))
    diff = g.positions - conf.positions
    diff -= conf.box * np.round(diff / conf.box)  # a float32 x ~ L may come back as ~0
    assert np.abs(diff).max() < 4 * np.finfo(np.float32).eps * conf.box
    np.testing.assert_allclose(g.diameters, conf.diameters, rtol=1e-6)
    np.testing.assert_allclose(g.velocities, conf.velocities, rtol=1e-6, atol=1e-9)
    assert g.config == conf.config  # from the summary.json beside it


def test_gsd_last_frame_and_offset_from_box_tilt(tmp_path):
    """A foreign GSD file: no log, offset only as the tilt xy; positions in [-L/2, L/2)."""
    import gsd.hoomd

    box, offset = 5.0, 3.5  # tilt 0.7 -> stored as -0.3
    rng = np.random.default_rng(1)
    with gsd.hoomd.open(str(tmp_path / "t.gsd"), "w") as traj:
        for step in (0, 7):
            frame = gsd.hoomd.Frame()
            frame.configuration.step = step
            frame.configuration.dimensions = 2
            frame.configuration.box = [box, box, 0.0, offset / box - 1.0, 0.0, 0.0]
            frame.particles.N = 10
            pos = np.zeros((10, 3), np.float32)
            pos[:, :2] = rng.uniform(-box / 2, box / 2, (10, 2))
            frame.particles.position = pos
            frame.particles.diameter = np.full(10, 0.5 + step, np.float32)
            traj.append(frame)
    g = snap.load_configuration(tmp_path / "t.gsd")
    assert g.step == 7 and g.config is None and g.strain is None
    assert g.offset == pytest.approx(offset, rel=1e-6)
    np.testing.assert_allclose(g.positions, pos[:, :2] + box / 2, rtol=1e-6)
    np.testing.assert_array_equal(g.diameters, 7.5)
    np.testing.assert_array_equal(g.velocities, 0.0)


def test_2d_disks_colorbar_and_title(conf):
    fig = snap.draw_snapshot(conf, color_by="speed")
    disks = collection(fig, snap.LABEL_PARTICLES)
    assert len(disks.get_paths()) == conf.n
    centres, radii = disk_geometry(disks)
    np.testing.assert_allclose(centres, conf.positions, atol=1e-9)
    np.testing.assert_allclose(radii, 0.5 * conf.diameters, rtol=1e-9)
    np.testing.assert_allclose(disks.get_array(), np.linalg.norm(conf.velocities, axis=1))
    assert fig.axes[1].get_ylabel() == snap.COLOR_LABELS["speed"]
    ax = fig.axes[0]
    assert ax.get_aspect() == 1.0
    title = ax.get_title()
    assert "D = 2" in title and "N = 128" in title and "0.8500" in title and "0.01" in title
    images = collection(fig, snap.LABEL_PARTICLE_IMAGES)
    assert len(images.get_paths()) > 0  # disks on the box edge
    assert not [c for c in ax.collections if isinstance(c, LineCollection)]
    for kind in ("pressure", "diameter"):
        f = snap.draw_snapshot(conf, color_by=kind, images=False)
        assert f.axes[1].get_ylabel() == snap.COLOR_LABELS[kind]
    plain = snap.draw_snapshot(conf, color_by="none")
    assert len(plain.axes) == 1
    with pytest.raises(ConfigError, match="color_by must be one of speed, pressure"):
        snap.draw_snapshot(conf, color_by="velocity")


def test_draws_into_given_axes(conf):
    fig = Figure()
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2)
    assert snap.draw_snapshot(conf, color_by="diameter", ax=right) is fig
    assert not left.collections and len(right.collections) == 2 and len(fig.axes) == 3


def test_contact_network_matches_brute_force(run, conf):
    bi, bj, bdist = brute_force_contacts(conf)
    contacts = snap.contact_forces(conf)
    assert sorted(zip(contacts.i.tolist(), contacts.j.tolist(), strict=True)) == \
        sorted(zip(bi.tolist(), bj.tolist(), strict=True))
    assert abs(2 * bi.size / conf.n - run[1].Z) < 1.0  # the run's mean Z, roughly
    fig = snap.draw_snapshot(conf, forces=True)
    lines = collection(fig, snap.LABEL_CONTACTS, LineCollection)
    segs = np.array(lines.get_segments())
    assert len(segs) == bi.size
    np.testing.assert_allclose(segs[:, 0], conf.positions[contacts.i])
    np.testing.assert_allclose(np.sort(np.linalg.norm(segs[:, 1] - segs[:, 0], axis=1)),
                               np.sort(bdist))
    widths = np.asarray(lines.get_linewidths())
    np.testing.assert_allclose(widths, 3.0 * np.abs(contacts.fn) / np.abs(contacts.fn).max())
    leaving = np.any((segs[:, 1] < 0) | (segs[:, 1] >= conf.box), axis=1)
    mirror = np.array(collection(fig, snap.LABEL_CONTACT_IMAGES, LineCollection).get_segments())
    assert 0 < len(mirror) == leaving.sum()
    np.testing.assert_allclose(mirror[:, 0], conf.positions[contacts.j[leaving]])


def test_pressure_matches_pair_forces_virial(conf):
    cfg = conf.config
    n, dim = conf.n, conf.dim
    pairs = neighbor_pairs(conf.positions, conf.diameters, conf.box, conf.offset, 0.1)
    run_cfg = RunConfig.from_dict(dict(cfg))
    f = np.empty((n, dim))
    out = PairOutput(np.empty((dim, dim)), np.empty(N_PAIR_MEASURES), np.empty(n, np.int64))
    compiled(dim, run_cfg.tangential_damping).pair_forces(
        conf.positions, conf.velocities, conf.diameters, Pairs(*pairs),
        shift_table(conf.box, conf.offset, dim), run_cfg.rate, law_for(run_cfg).params(run_cfg),
        f, True, out)
    virial, pm = out.virial, out.measures
    p = snap.particle_pressure(conf)
    vol = snap.particle_volumes(dim, conf.diameters)
    assert np.sum(p * vol) * dim == pytest.approx(np.trace(virial), rel=1e-10)
    assert np.trace(virial) > 0
    c = snap.contact_forces(conf)
    assert len(c) == int(pm[1])
    net = np.zeros((n, dim))
    np.add.at(net, c.i, c.force)
    np.add.at(net, c.j, -c.force)
    np.testing.assert_allclose(net, f, atol=1e-12)


def test_png_and_pdf_written(conf, tmp_path):
    png = snap.save_snapshot(conf, tmp_path / "a.png", color_by="pressure", forces=True)
    image = mpimg.imread(png)
    assert image.ndim == 3 and min(image.shape[:2]) > 100
    assert float(np.var(image[..., :3])) > 1e-3
    pdf = snap.save_snapshot(conf, tmp_path / "sub" / "a.pdf", color_by="none")
    assert pdf.read_bytes().startswith(b"%PDF")
    with pytest.raises(ConfigError, match="out_path"):
        snap.save_snapshot(conf, tmp_path / "a.jpg")


def test_3d_slice_draws_cut_spheres_as_cross_sections():
    c = hand_made(3)
    for centre in (2.0, 0.2):  # 0.2: spheres near z = L are cut through the boundary
        fig = snap.draw_snapshot(c, slice_center=centre, images=False)
        dz = c.positions[:, 2] - centre
        dz -= c.box * np.round(dz / c.box)
        cut = np.abs(dz) < 0.5 * c.diameters
        disks = collection(fig, snap.LABEL_PARTICLES)
        assert 0 < len(disks.get_paths()) == cut.sum() < c.n
        centres, radii = disk_geometry(disks)
        np.testing.assert_allclose(centres, c.positions[cut][:, :2], atol=1e-9)
        np.testing.assert_allclose(radii, np.sqrt(0.25 * c.diameters[cut] ** 2 - dz[cut] ** 2),
                                   rtol=1e-9)
        assert f"{cut.sum()} particles" in fig.axes[0].get_title()
    thin = snap.slice_configuration(c, slice_center=2.0, slice_width=0.2)
    dz = c.positions[:, 2] - 2.0
    np.testing.assert_array_equal(thin.index, np.flatnonzero(np.abs(dz) < 0.1))
    with pytest.raises(ConfigError, match="slice_axis"):
        snap.slice_configuration(c, slice_axis=0)
    with pytest.raises(ConfigError, match="slice_width"):
        snap.slice_configuration(c, slice_width=-1.0)


def test_3d_flow_vorticity_slice_shifts_images_across_y():
    box, offset = 5.0, 1.2
    x = np.array([[0.5, box - 0.1, 1.0], [2.0, 2.5, 3.0]])
    c = snap.Configuration(x, np.zeros_like(x), np.array([1.0, 1.0]), box, offset)
    sl = snap.slice_configuration(c, slice_axis=1, slice_center=0.1)
    # particle 0 is cut through the y boundary: the image at y - L sits at x - offset
    np.testing.assert_array_equal(sl.index, [0])
    np.testing.assert_allclose(sl.centers, [[np.mod(0.5 - offset, box), 1.0]])
    np.testing.assert_allclose(sl.diameters, [2 * math.sqrt(0.25 - 0.2**2)])
    assert sl.plane == (0, 2)


def test_4d_slice_in_two_axes():
    c = hand_made(4, n=600, box=4.0)
    fig = snap.draw_snapshot(c, color_by="diameter", slice_center=(1.0, 3.0))
    dz = c.positions[:, 2:] - np.array([1.0, 3.0])
    dz -= c.box * np.round(dz / c.box)
    dz2 = np.sum(dz**2, axis=1)
    cut = dz2 < 0.25 * c.diameters**2
    disks = collection(fig, snap.LABEL_PARTICLES)
    assert 0 < len(disks.get_paths()) == cut.sum()
    _, radii = disk_geometry(disks)
    np.testing.assert_allclose(radii, np.sqrt(0.25 * c.diameters[cut] ** 2 - dz2[cut]),
                               rtol=1e-9)
    np.testing.assert_allclose(disks.get_array(), c.diameters[cut])


def test_forces_need_the_run_parameters():
    with pytest.raises(ConfigError, match="k, eta, delta and rate"):
        snap.draw_snapshot(hand_made(2), color_by="pressure")


def test_cli_writes_default_output_and_rejects_bad_color(run, capsys, tmp_path):
    out = run[0]
    assert main(["snapshot", str(out), "--forces", "--color", "pressure"]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed == str(out / "snapshot.png") and (out / "snapshot.png").stat().st_size > 1000
    target = tmp_path / "s.pdf"
    assert main(["snapshot", str(out / "final_state.gsd"), "--color", "none", "--out",
                 str(target)]) == 0
    assert target.read_bytes().startswith(b"%PDF")
    capsys.readouterr()
    assert main(["snapshot", str(out), "--color", "rainbow"]) == 2
    err = capsys.readouterr().err
    assert "--color" in err and "speed, pressure, diameter, none" in err and "rainbow" in err
    assert main(["snapshot", str(tmp_path / "nothing")]) == 2
    assert "does not exist" in capsys.readouterr().err
    json.loads((out / "summary.json").read_text())  # untouched


@pytest.mark.parametrize("dpi", [9, 1201, 1_000_000, 150.0, True])
def test_resolution_out_of_range_is_refused_before_drawing(conf, tmp_path, dpi):
    with pytest.raises(ConfigError, match=r"dpi must be an integer in \[10, 1200\]"):
        snap.save_snapshot(conf, tmp_path / "a.png", dpi=dpi)
    assert not (tmp_path / "a.png").exists()


def test_cli_names_the_resolution_range(run, capsys):
    assert main(["snapshot", str(run[0]), "--dpi", "1000000"]) == 2
    err = capsys.readouterr().err
    assert "--dpi" in err and "[10, 1200]" in err and "memory" not in err


@pytest.mark.parametrize("options", [{"slice_width": -1.0}, {"slice_center": 3.0},
                                     {"slice_axis": 1, "slice_width": 1.0}])
def test_slice_options_on_a_plane_configuration_are_refused(conf, options):
    with pytest.raises(ConfigError, match="D = 2") as caught:
        snap.draw_snapshot(conf, **options)
    assert all(name in str(caught.value) for name in options)
