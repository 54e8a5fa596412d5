"""The kinetic and contact parts of the pressure tensor (md.result, integrator.kinetic_slot):
each record's parts add up to the tensor, the kinetic part is m sum_i u_a u_b / V of the
velocities measured (n T in its trace; zero in the overdamped limit), on every step loop,
and a checkpoint written before the parts existed still resumes, without them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shearjam.config import RunConfig
from shearjam.md import checkpoint
from shearjam.md import integrator as itg
from shearjam.md.engine import initial_state, run_state, simulate
from shearjam.md.result import time_series
from shearjam.md.state import Schedule

CASES = {
    "d2-inertial": dict(dim=2, n=128, phi=0.84),
    "d3-drag": dict(dim=3, n=128, phi=0.66, dynamics="drag", zeta=0.5),
    "d2-overdamped": dict(dim=2, n=128, phi=0.86, dynamics="overdamped", eta=0.0, dt=0.02),
    "d2-frictional": dict(dim=2, n=128, phi=0.82, contact_law="frictional", mu=0.5),
    "d3-hertz-mindlin": dict(dim=3, n=128, phi=0.64, contact_law="hertz_mindlin",
                             delta=1.5, mu=0.5),
}


@pytest.mark.parametrize("name", CASES)
def test_parts_add_up_and_the_kinetic_part_is_the_momentum_flux(name):
    cfg = RunConfig(rate=1e-3, sample_every=10, **CASES[name])
    state = initial_state(cfg, schedule=Schedule(10, 1, 0, 10**4))
    run_state(state, stop_after_steps=600)  # ends on a measurement (a record of one)
    ts = time_series(state)
    tensor, kinetic = ts["pressure_tensor"], ts["pressure_tensor_kinetic"]
    assert len(tensor) == 60
    np.testing.assert_allclose(kinetic + ts["pressure_tensor_contact"], tensor, rtol=1e-13,
                               atol=1e-18)
    np.testing.assert_allclose(ts["P_kinetic"] + ts["P_contact"], ts["P"], rtol=1e-12)
    np.testing.assert_allclose(ts["S_kinetic"] + ts["S_contact"], -tensor[:, 0, 1],
                               rtol=1e-12, atol=1e-18)
    volume = state.box**cfg.dim
    if cfg.dynamics == "overdamped":  # massless: no momentum flux
        assert not kinetic.any() and np.abs(ts["P_contact"] - ts["P"]).max() == 0
        return
    # the last record is the measurement of the last step: m u^T u / V of the state now
    np.testing.assert_allclose(kinetic[-1], cfg.mass * state.u.T @ state.u / volume,
                               rtol=1e-12, atol=1e-16 * np.abs(kinetic[-1]).max())
    assert np.abs(kinetic[-1, 0, 1]) > 0  # sheared: an off-diagonal flux to check
    np.testing.assert_allclose(ts["P_kinetic"], cfg.n / volume * ts["T"], rtol=1e-12)


def test_summary_has_the_parts_with_errors():
    result = simulate(RunConfig(dim=2, n=128, phi=0.80, rate=1e-3, equil_strain=0.2,
                                strain=0.4))
    s = result.summary
    for key in ("P_kinetic", "P_contact", "S_kinetic", "S_contact"):
        assert np.isfinite(s[key]) and s[f"{key}_err"] > 0, key
    assert s["P_kinetic"] + s["P_contact"] == pytest.approx(s["P"], rel=1e-9)
    assert s["S_kinetic"] + s["S_contact"] == pytest.approx(s["S"], abs=3 * s["S_err"])
    assert s["P_kinetic"] == pytest.approx(s["number_density"] * s["T"], rel=1e-9)


def test_a_checkpoint_without_the_parts_still_resumes(tmp_path):
    # a checkpoint of the layout before the kinetic part: its records end D^2 columns
    # earlier and it names no columns; it resumes in that layout, every other column as
    # an uninterrupted run's, and the summary has no parts to report
    cfg = RunConfig(dim=2, n=64, phi=0.80, rate=2e-3, equil_strain=0.3, strain=0.6)
    reference = simulate(cfg).summary
    state = initial_state(cfg)
    run_state(state, stop_after_steps=2_345)
    path = checkpoint.write(state, tmp_path)
    d2 = cfg.dim**2
    with np.load(path) as data:
        saved = {k: data[k] for k in data.files}
    meta = json.loads(str(saved["meta"]))
    del meta["record_columns"]
    saved.update(meta=np.array(json.dumps(meta)), acc=saved["acc"][:-d2],
                 records=saved["records"][:, :-d2])
    np.savez(path, **saved)
    resumed = checkpoint.load(tmp_path, cfg)
    assert resumed.kinetic_slot == -1 and resumed.acc.shape[0] == itg.n_observables(2) - d2
    summary = simulate(cfg, checkpoint_dir=tmp_path).summary
    for key in ("T", "S", "P", "Z", "energy_balance", "steps"):
        assert summary[key] == reference[key], key
    assert "P_kinetic" not in summary and "P_kinetic" in reference
    # columns named otherwise than this version's are refused, not misread
    state = initial_state(cfg)
    path = checkpoint.write(state, tmp_path)
    with np.load(path) as data:
        saved = {k: data[k] for k in data.files}
    meta = json.loads(str(saved["meta"]))
    meta["record_columns"][0], meta["record_columns"][1] = "dissipation", "T"
    np.savez(path, **{**saved, "meta": np.array(json.dumps(meta))})
    with pytest.raises(Exception, match="record columns"):
        checkpoint.load(tmp_path, cfg)
