"""The analysis pipeline and the ``exponents``, ``analyze`` and ``plot`` sub-commands."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from shearjam.analysis.fits import analyze_table, default_out_dir, load_table
from shearjam.analysis.theory import synthetic_table
from shearjam.cli import main
from shearjam.errors import ConfigError


@pytest.fixture(scope="module")
def small_table() -> pd.DataFrame:
    """D = 2: 5 phi on each side of phi_J, 5 rates over 3 decades."""
    offsets = np.array([0.002, 0.005, 0.01, 0.02, 0.04])
    phis = np.concatenate([0.84285 - offsets[::-1], 0.84285 + offsets])
    return synthetic_table(dim=2, phis=phis, rates=np.geomspace(5e-7, 5e-4, 5), seed=5)


@pytest.fixture
def store(tmp_path, small_table):
    path = tmp_path / "demo.store"
    path.mkdir()
    small_table.to_parquet(path / "summary.parquet", index=False)
    return path


def test_exponents_json(capsys):
    assert main(["exponents", "--delta", "1.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"delta", "x_phi", "x_gamma", "y_phi", "y_gamma", "z_phi", "z_gamma",
                        "alpha", "derived"}
    assert out["delta"] == 1.5
    assert out["x_phi"] == pytest.approx(3.5) and out["x_gamma"] == pytest.approx(14 / 11)
    assert out["y_gamma"] == pytest.approx(6 / 11) and out["z_gamma"] == pytest.approx(3 / 11)
    assert out["alpha"] == pytest.approx(2.75)
    assert out["derived"]["bagnold_viscosity"] == pytest.approx(-4)
    # printed to the solver's precision: the exact values where they are short
    assert (out["x_phi"], out["y_phi"], out["z_phi"], out["alpha"]) == (3.5, 1.5, 0.75, 2.75)
    assert out["derived"]["bagnold_viscosity"] == -4.0


def test_exponents_text_and_bad_delta(capsys):
    assert main(["exponents"]) == 0
    text = capsys.readouterr().out
    assert "Delta = 1" in text and "x_gamma" in text and "1.2" in text and "alpha" in text
    assert main(["exponents", "--delta", "0"]) == 2
    assert "delta" in capsys.readouterr().err


def test_analyze_store_writes_fits_and_figures(store, capsys):
    assert main(["analyze", str(store), "--bootstrap", "5", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    out = store / "analysis"
    fits = json.loads((out / "fits.json").read_text())
    assert printed == fits
    s_fit = fits["collapse"]["2"]["S"]
    assert s_fit["params"]["phi_J"] == pytest.approx(0.84285, abs=1e-3)
    assert s_fit["params"]["y_phi"] == pytest.approx(1.0, abs=0.1)
    assert s_fit["theory"]["y_gamma"] == pytest.approx(0.4)
    assert fits["viscosity"]["2"]["preferred"] in ("power", "power_beta4")
    assert "z_phi" in fits["omega_envelope"]["2"]["params"]
    assert fits["paper_collapse"]["2"]["S"]["quality"] < 5

    table = pd.read_csv(out / "fits.csv")
    assert list(table.columns) == ["dim", "analysis", "parameter", "value", "error", "theory",
                                   "quality", "note"]
    row = table[(table["analysis"] == "collapse_S") & (table["parameter"] == "phi_J")].iloc[0]
    assert row["value"] == pytest.approx(0.84285, abs=1e-3) and row["error"] > 0
    assert {"collapse_T", "collapse_omega", "collapse_joint", "viscosity_power",
            "viscosity_inverse", "omega_envelope"} <= set(table["analysis"])
    summary = (out / "summary.txt").read_text()
    assert "phi_J" in summary and "theory" in summary and "D = 2" in summary
    for stem in ("collapse_T", "collapse_S", "collapse_omega", "viscosity_a_D2",
                 "viscosity_b_D2", "omega_D2", "raw_D2"):
        assert (out / f"{stem}.png").stat().st_size > 1000
        assert (out / f"{stem}.pdf").stat().st_size > 1000
    assert (out / "scaled.csv").is_file()
    assert {str(out / "fits.csv"), str(out / "fits.json")} <= set(fits["files"])


def test_analyze_too_little_data_records_reasons(tmp_path, small_table, capsys):
    few = small_table[small_table["phi"] > 0.84285 + 0.003]  # 4 jammed phis, none below
    path = tmp_path / "few.csv"
    few.to_csv(path, index=False)
    assert main(["analyze", str(path), "--bootstrap", "0", "--no-figures"]) == 0
    assert "skipped" in capsys.readouterr().out
    fits = json.loads((tmp_path / "analysis" / "fits.json").read_text())
    assert "volume fractions below phi_J" in fits["viscosity"]["2"]["skipped"]
    assert "params" in fits["omega_envelope"]["2"]


def test_analyze_table_api_and_bad_tables(tmp_path, small_table):
    result = analyze_table(small_table, tmp_path / "a", n_bootstrap=0, figures=False,
                           joint=False)
    assert "joint" not in result["collapse"]["2"]
    assert result["theory"]["alpha"] == pytest.approx(2.5)
    with pytest.raises(ConfigError, match="empty"):
        analyze_table(small_table.iloc[:0], tmp_path / "b")
    with pytest.raises(ConfigError, match="rate"):
        analyze_table(small_table.drop(columns="rate"), tmp_path / "b")
    with pytest.raises(ConfigError, match="delta"):
        analyze_table(small_table.assign(delta=[1.0, 1.5] * (len(small_table) // 2)),
                      tmp_path / "b")


def test_load_table_forms(tmp_path, small_table, store):
    assert len(load_table(store)) == len(small_table)
    csv = tmp_path / "t.csv"
    small_table.to_csv(csv, index=False)
    pd.testing.assert_frame_equal(load_table(csv), small_table, check_dtype=False)
    assert default_out_dir(store) == store / "analysis"
    assert default_out_dir(csv) == tmp_path / "analysis"
    (tmp_path / "empty").mkdir()
    for bad, match in ((tmp_path / "empty", "without"), (tmp_path / "none.csv", "not exist")):
        with pytest.raises(ConfigError, match=match):
            load_table(bad)
    (tmp_path / "t.txt").write_text("x")
    with pytest.raises(ConfigError, match="parquet"):
        load_table(tmp_path / "t.txt")


def test_plot_command(store, capsys):
    assert main(["plot", str(store), "--which", "raw"]) == 0
    printed = capsys.readouterr().out.split()
    assert sorted(p.rsplit("/", 1)[-1] for p in printed) == ["raw_D2.pdf", "raw_D2.png"]
    assert (store / "figures" / "raw_D2.png").is_file()
    assert main(["plot", str(store), "--which", "raw,nonsense"]) == 2
    assert "nonsense" in capsys.readouterr().err


def test_sparse_grid_without_overlap_still_reports(tmp_path):
    # three far-apart phi at three rates (like examples/small.toml): curves need not overlap,
    # so some qualities are undefined; the report must say so instead of failing
    from shearjam.analysis.fits import analyze_table
    from shearjam.analysis.theory import synthetic_table

    df = synthetic_table(dim=2, phis=[0.80, 0.84, 0.88], rates=[1e-3, 3e-3, 1e-2], seed=1)
    result = analyze_table(df, tmp_path, n_bootstrap=3, figures=False)
    text = (tmp_path / "summary.txt").read_text()
    assert "D = 2" in text
    assert result["n_rows"] == len(df)
