"""Rows outside the physical domain (phi = 7, a negative rate, negative S or T, infinite
values) are dropped from every table the analysis reads, counted by violation and reported;
the fits of the rows left are those of the clean table."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from shearjam.analysis.fits import DROPPED, analyze_table, clean_table, domain_check
from shearjam.analysis.theory import synthetic_table
from shearjam.cli import main
from shearjam.errors import ConfigError

#: one impossible value per row, with the violation it is counted under
IMPOSSIBLE = [
    ({"phi": 7.0}, "phi missing or outside (0, 1)"),
    ({"rate": -1e-4}, "rate missing, <= 0 or infinite"),
    ({"S": -0.01}, "S < 0 or infinite"),
    ({"T": -1e-5}, "T < 0 or infinite"),
    ({"omega": math.inf}, "omega < 0 or infinite"),
    ({"S_err": -1e-4}, "S_err < 0 or infinite"),
    ({"dim": 5}, "dim missing or not 2, 3 or 4"),
    ({"n": 0}, "n not a whole number >= 1"),
    ({"rate": math.nan}, "rate missing, <= 0 or infinite"),
]


@pytest.fixture(scope="module")
def clean() -> pd.DataFrame:
    offsets = np.array([0.002, 0.005, 0.01, 0.02, 0.04])
    phis = np.concatenate([0.84285 - offsets[::-1], 0.84285 + offsets])
    return synthetic_table(dim=2, phis=phis, rates=np.geomspace(5e-7, 5e-4, 5), seed=5)


@pytest.fixture(scope="module")
def spoilt(clean) -> pd.DataFrame:
    """The clean table and, at its end, one copy of its middle row per impossible value, and
    one whose omega is missing (NaN: not measured, so kept)."""
    row = clean.iloc[len(clean) // 2]
    bad = [{**row.to_dict(), **change} for change, _ in IMPOSSIBLE]
    missing = {**row.to_dict(), "omega": math.nan, "phi": 0.9}
    return pd.concat([clean, pd.DataFrame([*bad, missing])], ignore_index=True)


def expected_counts() -> dict[str, int]:
    counts: dict[str, int] = {}
    for _, what in IMPOSSIBLE:
        counts[what] = counts.get(what, 0) + 1
    return counts


def test_domain_check_names_each_violation(clean, spoilt):
    ok, counts = domain_check(spoilt)
    assert counts == expected_counts()
    assert ok.sum() == len(clean) + 1  # the row without omega stays
    assert domain_check(clean)[0].all() and domain_check(clean)[1] == {}


def test_clean_table_drops_counts_and_warns(spoilt):
    with pytest.warns(UserWarning) as record:
        out = clean_table(spoilt, source="t.csv")
    text = str(record[0].message)
    assert text.startswith(f"t.csv: left out {len(IMPOSSIBLE)} of {len(spoilt)} rows outside "
                           "the physical domain (")
    for what, k in expected_counts().items():
        assert f"{what}: {k}" in text
    assert out.attrs[DROPPED] == {**expected_counts(), "total": len(IMPOSSIBLE)}
    assert (out["phi"] < 1).all() and (out["rate"] > 0).all() and (out["S"] >= 0).all()
    # cleaning again drops nothing more and keeps the count
    again = clean_table(out)
    assert again.attrs[DROPPED] == out.attrs[DROPPED] and len(again) == len(out)


def test_analyze_reports_the_rows_it_left_out_and_fits_only_the_rest(tmp_path, clean, spoilt):
    kwargs = {"n_bootstrap": 0, "figures": False, "joint": False}
    inside = spoilt[domain_check(spoilt)[0]]
    reference = analyze_table(inside, tmp_path / "inside", **kwargs)
    with pytest.warns(UserWarning, match="outside the physical domain"):
        result = analyze_table(spoilt, tmp_path / "spoilt", **kwargs)
    assert result["rows_left_out"] == {**expected_counts(), "total": len(IMPOSSIBLE)}
    assert result["n_rows"] == len(clean) + 1
    for q in ("T", "S", "omega"):
        assert result["collapse"]["2"][q]["params"] == reference["collapse"]["2"][q]["params"]
    summary = (tmp_path / "spoilt" / "summary.txt").read_text()
    assert f"left out {len(IMPOSSIBLE)} of {len(spoilt)} rows outside the physical domain" \
        in summary and "phi missing or outside (0, 1): 1" in summary
    assert json.loads((tmp_path / "spoilt" / "fits.json").read_text())["rows_left_out"][
        "total"] == len(IMPOSSIBLE)


def test_the_cli_says_what_it_left_out(tmp_path, capsys, clean, spoilt):
    path = tmp_path / "table.csv"
    spoilt.to_csv(path, index=False)
    assert main(["analyze", str(path), "--bootstrap", "0", "--no-figures"]) == 0
    captured = capsys.readouterr()
    assert (f"warning: {path}: left out {len(IMPOSSIBLE)} of {len(spoilt)} rows outside "
            "the physical domain") in captured.err
    assert "S < 0 or infinite: 1" in captured.err and "T < 0 or infinite: 1" in captured.err
    assert f"left out {len(IMPOSSIBLE)} of {len(spoilt)} rows" in captured.out  # summary
    impossible = clean.assign(phi=7.0)
    impossible.to_csv(path, index=False)
    assert main(["analyze", str(path), "--bootstrap", "0", "--no-figures"]) == 2
    assert "no row of" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="no row of the summary table lies in the physical"), \
            pytest.warns(UserWarning, match="left out 50 of 50 rows"):
        clean_table(impossible)
