"""The isotropic jamming protocol (md.jamming), its store (campaign.jam), the finite-size fits
(analysis.jamming) and ``shearjam jam``: checked against exact lattice jamming densities,
isostaticity, and synthetic finite-size data with known parameters."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pandas as pd
import pytest

from shearjam.analysis.jamming import analyze_jamming, fit_finite_size, size_statistics
from shearjam.campaign.jam import JamStore, JamStudy, run_study
from shearjam.cli import main
from shearjam.config import RunConfig
from shearjam.errors import ConfigError, StoreError
from shearjam.md.jamming import JamProtocol, jam_from, jam_packing


def _ball(dim: int) -> float:
    return math.pi ** (dim / 2) / math.gamma(dim / 2 + 1)


def test_hypercubic_crystal_jams_at_its_close_packing(dim):
    """Equal spheres on the simple (hyper)cubic lattice of spacing a touch at d = a: the
    protocol, started from d = 0.9 a, must bracket phi = v_D(a) / a^D exactly (pi/4, pi/6,
    pi^2/32), within its stated bracket, with every sphere at its 2D lattice contacts."""
    m = {2: 6, 3: 4, 4: 3}[dim]
    x = np.array(list(itertools.product(range(m), repeat=dim)), float) + 0.5
    result = jam_from(x, np.full(len(x), 0.9), float(m))
    exact = _ball(dim) * 0.5**dim
    assert result.phi_unjammed <= exact + 1e-12
    assert result.phi_jammed >= exact - 1e-12
    assert result.phi_jammed - result.phi_unjammed < 2 * JamProtocol().tolerance
    assert result.jammed.z == pytest.approx(2 * dim)
    assert result.unconverged == 0


@pytest.mark.parametrize("dim,n", [(2, 64), (3, 64)])
def test_random_packings_jam_isostatic(dim, n):
    """At the jamming onset of a frictionless packing the rattler-free contact network is
    isostatic: N_c = D (N_nr - 1) + 1 in a periodic box (O'Hern et al. 2003), and the
    overlaps are tiny (energy just above the threshold). Several seeds."""
    for seed in range(3):
        cfg = RunConfig(dim=dim, n=n, phi=0.5, rate=0.0, seed=seed)
        result = jam_packing(cfg)
        kept = n - result.jammed.rattlers
        assert result.jammed.contacts_nr == dim * (kept - 1) + 1, seed
        assert result.jammed.energy > JamProtocol().energy_tol
        assert result.jammed.energy < 1e-10
        assert 0.5 < result.phi_j < 0.9 if dim == 2 else 0.5 < result.phi_j < 0.7


def test_protocol_is_reproducible_from_the_seed():
    cfg = RunConfig(dim=2, n=32, phi=0.5, rate=0.0, seed=4)
    a, b = jam_packing(cfg), jam_packing(cfg)
    assert a.phi_j == b.phi_j
    np.testing.assert_array_equal(a.positions, b.positions)


@pytest.mark.parametrize("kwargs,name", [
    ({"step": 0.5}, "step"), ({"tolerance": 0.1, "step": 0.01}, "tolerance"),
    ({"energy_tol": 0.0}, "energy_tol"), ({"phi_start": 1.2}, "phi_start"),
    ({"max_fire": 10}, "max_fire"), ({"force_tol": 1.0}, "force_tol")])
def test_bad_protocol_names_the_parameter(kwargs, name):
    with pytest.raises(ConfigError, match=name):
        JamProtocol(**kwargs)


def test_study_refuses_sizes_that_the_mixture_cannot_split():
    with pytest.raises(ConfigError, match="multiple of 4"):
        JamStudy(sizes=(64, 66))
    with pytest.raises(ConfigError, match="dim must be 2, 3 or 4"):
        JamStudy(dim=5)


def test_store_resumes_and_keeps_every_packing(tmp_path):
    """A second run computes only what is missing; the tables are rebuilt from packings/."""
    store = tmp_path / "j.store"
    small = JamStudy(sizes=(16,), packings=2)
    first = run_study(small, store)
    assert (first.done_now, first.done_before) == (2, 0)
    more = JamStudy(sizes=(16, 32), packings=3)
    assert run_study(more, store, dry_run=True).todo == 4
    second = run_study(more, store)
    assert (second.done_now, second.done_before) == (4, 2)
    table = pd.read_csv(store / "packings.csv")
    assert sorted(table["n"]) == [16] * 3 + [32] * 3
    assert set(table["seed"]) == {0, 1, 2}
    record = json.loads(next((store / "packings").glob("*.json")).read_text())
    npz = np.load(store / "packings" / f"{record['id']}.npz")
    assert npz["positions"].shape == (record["config"]["n"], 2)


def test_store_names_a_damaged_packing_and_refuses_other_kinds(tmp_path):
    store = tmp_path / "j.store"
    run_study(JamStudy(sizes=(16,), packings=1), store)
    path = next((store / "packings").glob("*.json"))
    path.write_text("{ truncated")
    with pytest.raises(StoreError, match=path.name):
        JamStore(store).table()
    other = tmp_path / "campaign.store"
    other.mkdir()
    (other / "store.json").write_text(json.dumps({"format": 2}))
    with pytest.raises(StoreError, match="not a jam store"):
        JamStore(other).open()


def _synthetic(phi_inf: float, a: float, w0: float, nu: float, dim: int, sizes, packings: int,
               seed: int = 1) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for n in sizes:
        scale = n ** (-1.0 / (nu * dim))
        for s in range(packings):
            rows.append({"n": n, "seed": s, "dim": dim, "mixture": "m", "delta": 1.0,
                         "protocol": "p", "phi_j": phi_inf - a * scale + w0 * scale *
                         rng.standard_normal(), "z_nr_jammed": 2.0 * dim, "rattlers": 0})
    return pd.DataFrame(rows)


def test_finite_size_fit_recovers_known_parameters():
    """phi_J(N) = 0.842 - 0.2 N^(-1/(0.7 D)) with a width 0.15 N^(-1/(0.7 D)): the fits must
    find phi_J(inf) and nu (from the mean and, independently, from the width) within three
    of their bootstrap errors, and those errors must be small enough to mean something."""
    df = _synthetic(0.842, 0.2, 0.15, 0.7, 2, [64, 128, 256, 512, 1024, 4096], 40)
    mean = fit_finite_size(df, 2, "mean", n_bootstrap=100)
    width = fit_finite_size(df, 2, "width", n_bootstrap=100)
    assert mean.determined and width.determined
    assert abs(mean.value - 0.842) < 3 * mean.value_err
    assert mean.value_err < 0.005
    assert abs(mean.nu - 0.7) < 3 * mean.nu_err
    assert abs(width.nu - 0.7) < 3 * width.nu_err
    assert width.nu_err < 0.2


def test_finite_size_fit_with_too_few_sizes_is_not_determined():
    df = _synthetic(0.842, 0.2, 0.15, 0.7, 2, [64, 256, 1024], 20)
    fit = fit_finite_size(df, 2, "mean", n_bootstrap=50)
    assert not fit.determined
    assert "sizes" in fit.reason and math.isnan(fit.value)
    assert "not determined" in fit.text()


def test_finite_size_fit_without_a_size_trend_is_not_determined():
    """No shift with N (a = 0): the exponent of the shift is undefined and must not be
    printed as a value."""
    df = _synthetic(0.842, 0.0, 0.01, 0.7, 2, [64, 128, 256, 512, 1024], 20)
    fit = fit_finite_size(df, 2, "mean", n_bootstrap=50)
    assert not fit.determined
    assert "omega" in fit.reason


def test_size_statistics_and_few_packings():
    df = _synthetic(0.84, 0.1, 0.1, 0.7, 2, [64, 128], 4)
    stats = size_statistics(df)
    assert list(stats["packings"]) == [4, 4]
    assert stats["phi_j_sem"].iloc[0] == pytest.approx(stats["width"].iloc[0] / 2)
    single = size_statistics(df.groupby("n").head(1))
    assert single["width"].isna().all()
    (analysis,) = analyze_jamming(df, n_bootstrap=20)
    assert "n/a" not in analysis.text().splitlines()[2]


def test_cli_jam_runs_reruns_and_refuses_bad_input(tmp_path, capsys):
    store = tmp_path / "cli.store"
    args = ["jam", "--sizes", "16,32", "--packings", "3", "--workers", "1", "--store",
            str(store), "--bootstrap", "20", "--no-figures"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "6 packings computed now" in out and "not determined" in out
    assert main(args + ["--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["done_now"] == 0 and data["done_before"] == 6
    assert data["analyses"][0]["mean_fit"]["value"] is None
    assert (store / "analysis" / "jamming-D2-sizes.csv").exists()
    assert main(["jam", "--sizes", "18", "--store", str(tmp_path / "x.store")]) == 2
    assert "multiple of 4" in capsys.readouterr().err
    assert main(["jam", "--tolerance", "0.5", "--store", str(tmp_path / "y.store")]) == 2
    assert "tolerance" in capsys.readouterr().err
