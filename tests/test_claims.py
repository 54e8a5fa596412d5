"""The report's "What the data can claim" section (analysis.claims) on synthetic data: the
phi_J it holds fixed comes from an isotropic jamming study of the same mixture when one
determines it, and from the paper otherwise, which the section then says makes its totals
lower bounds."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from shearjam.analysis.claims import claims_job
from shearjam.analysis.report import PAPER_WINDOW, DataSet
from shearjam.analysis.theory import synthetic_table

PHI_TRUE = 0.8430
PAPER_MIX = "0.7,0.8,0.9,1:0.25,0.25,0.25,0.25"


def _dataset() -> DataSet:
    phis = np.concatenate([PHI_TRUE - np.array([0.03, 0.02, 0.01, 0.005, 0.002]),
                           PHI_TRUE + np.array([0.002, 0.005, 0.01, 0.02, 0.03])])
    rows = synthetic_table(dim=2, phis=phis, rates=np.geomspace(5e-7, 5e-5, 5), phi_j=PHI_TRUE,
                           noise=0.03, n=1000, seed=5)
    rows["campaign"], rows["version"] = "synthetic", "test"
    return DataSet("inertial", 1.0, "[0.7, 0.8, 0.9, 1.0]", 2, rows)


def _jam_table(tmp_path):
    rng = np.random.default_rng(2)
    rows = []
    for n in (64, 128, 256, 512, 1024):
        scale = n ** (-1 / 1.4)
        for seed in range(20):
            rows.append({"id": f"{n}-{seed}", "dim": 2, "n": n, "seed": seed, "delta": 1.0,
                         "mixture": PAPER_MIX, "protocol": "p", "z_nr_jammed": 4.0,
                         "rattlers": 0,
                         "phi_j": PHI_TRUE - 0.2 * scale + 0.15 * scale * rng.standard_normal()})
    folder = tmp_path / "jam"
    folder.mkdir()
    pd.DataFrame(rows).to_csv(folder / "jam-2d-paper.csv", index=False)
    return folder


def test_claims_hold_phi_j_at_the_isotropic_estimate(tmp_path):
    figs = tmp_path / "figures"
    figs.mkdir()
    lines, entry, files = claims_job([_dataset()], _jam_table(tmp_path), PAPER_WINDOW, figs,
                                     4, 0)
    text = "\n".join(lines)
    assert "## What the data can claim" in text
    assert "isotropic jamming, `jam-2d-paper`, N = 64 .. 1024 extrapolated" in text
    phi_j, err, _ = entry["inertial-delta1-D2-paper"]["phi_j"]
    assert abs(phi_j - PHI_TRUE) < 3 * err and 0 < err < 0.005
    relations = entry["inertial-delta1-D2-paper"]["relations"]
    assert [r["name"].split()[0] for r in relations] == ["z_phi", "zyx", "z_g", "y_p", "z_p",
                                                          "bag"]
    assert all(f.exists() for f in files)
    json.dumps(entry)  # the numbers go into report.json


def test_claims_without_a_study_use_the_paper_and_say_the_totals_are_bounds(tmp_path):
    figs = tmp_path / "figures"
    figs.mkdir()
    lines, entry, _ = claims_job([_dataset()], None, PAPER_WINDOW, figs, 4, 0)
    text = "\n".join(lines)
    assert "the paper's value (no error given)" in text
    assert "lower bounds" in text and "phi_J (its error is not known)" in text
    assert entry["inertial-delta1-D2-paper"]["budget"]["missing"]["phi_J"]
