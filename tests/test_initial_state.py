"""simulate(config, initial=...): a run started from a GSD frame, an .npz or arrays."""

from __future__ import annotations

import gsd.hoomd
import numpy as np
import pytest

from shearjam import InitialState, RunConfig, simulate
from shearjam.errors import ConfigError
from shearjam.md.start_state import RECORD_NAME

CFG = RunConfig(dim=2, n=64, phi=0.84, rate=1e-2, equil_strain=0.1, strain=0.2)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A short run from the random packing, saved (final_state.gsd and .npz)."""
    out = tmp_path_factory.mktemp("run")
    result = simulate(CFG)
    result.save(out)
    return result, out


def _periodic_gap(a: np.ndarray, b: np.ndarray, box: float, offset: float) -> float:
    """Largest distance between the same particles of two configurations, through the
    Lees-Edwards boundaries (a float32 position may sit on the other side of one)."""
    delta = a - b
    across = np.round(delta[:, 1] / box)
    delta[:, 0] -= across * offset
    delta[:, 1] -= across * box
    delta -= box * np.round(delta / box)
    return float(np.abs(delta).max())


def test_gsd_final_frame_reproduces_the_final_state(finished):
    result, out = finished
    start = InitialState.from_gsd(out / "final_state.gsd").for_config(CFG)
    assert start.box == result.box
    assert start.offset == pytest.approx(result.final_offset, abs=1e-12)
    np.testing.assert_array_equal(start.diameters, result.diameters)  # the config's exact values
    assert _periodic_gap(start.positions, result.final_positions, result.box,
                         result.final_offset) < 1e-5  # float32
    np.testing.assert_allclose(start.velocities, result.final_velocities, rtol=1e-6,
                               atol=1e-9)
    assert np.all((start.positions >= 0) & (start.positions < result.box))


def test_simulate_from_a_gsd_frame_continues_the_state(finished):
    result, out = finished
    cfg = CFG.replace(equil_strain=0.0, strain=0.02)
    again = simulate(cfg, initial=out / "final_state.gsd")
    initial = again.summary["initial"]
    assert initial["format"] == "gsd" and initial["frame"] == 0
    assert initial["path"].endswith("final_state.gsd") and len(initial["sha256"]) == 64
    assert again.summary["fire_iterations"] == 0
    # the sheared state carries its temperature: no restart from rest
    t_end = result.timeseries["T"][-5:].mean()
    assert 0.3 * t_end < again.timeseries["T"][0] < 3.0 * t_end


def test_npz_gives_the_state_exactly(finished):
    result, out = finished
    start = InitialState.read(out / "final_state.npz").for_config(CFG)
    np.testing.assert_array_equal(start.positions, result.final_positions)
    np.testing.assert_array_equal(start.velocities, result.final_velocities)
    assert start.strain0 == pytest.approx(result.final_offset / result.box)
    assert start.source["format"] == "npz"


def test_arrays_and_a_chosen_frame(finished, tmp_path):
    result, out = finished
    arrays = {"positions": result.final_positions, "diameters": result.diameters,
              "box": result.box}
    cfg = CFG.replace(equil_strain=0.0, strain=0.01)
    run = simulate(cfg, initial=arrays)
    assert run.summary["initial"]["format"] == "arrays"
    assert run.summary["initial"]["offset"] == 0.0
    # two frames: the first is read with frame=0
    path = tmp_path / "two.gsd"
    with gsd.hoomd.open(str(out / "final_state.gsd")) as src, \
            gsd.hoomd.open(str(path), "w") as dst:
        frame = src[0]
        dst.append(frame)
        frame.configuration.step = 99
        dst.append(frame)
    assert InitialState.from_gsd(path, frame=0).source["frame"] == 0
    assert InitialState.from_gsd(path).source["frame"] == 1
    with pytest.raises(ConfigError, match="2 frame"):
        InitialState.from_gsd(path, frame=5)


@pytest.mark.parametrize("change, message", [
    ({"n": 68}, r"shape \(64, 2\).*needs \(68, 2\)"),
    ({"phi": 0.80}, r"phi = 0\.84.*set phi"),
    ({"diameters": (1.0, 1.4), "fractions": (0.5, 0.5)}, "not the configuration's mixture"),
    ({"dim": 3}, r"needs \(64, 3\)"),
])
def test_a_state_that_does_not_fit_the_config_is_refused(finished, change, message):
    result, out = finished
    with pytest.raises(ConfigError, match=message):
        InitialState.read(out / "final_state.npz").for_config(CFG.replace(**change))


def test_mapping_keys_are_checked():
    with pytest.raises(ConfigError, match="missing box; unknown radius"):
        simulate(CFG, initial={"positions": np.zeros((64, 2)), "diameters": np.ones(64),
                               "radius": 1})


def test_checkpoint_of_another_start_is_refused(finished, tmp_path):
    result, out = finished
    ckpt = tmp_path / "ckpt"
    cfg = CFG.replace(equil_strain=0.0, strain=0.01)
    simulate(cfg, initial=out / "final_state.npz", checkpoint_dir=ckpt)
    assert (ckpt / RECORD_NAME).is_file()
    other = {"positions": result.final_positions[::-1], "diameters": result.diameters[::-1],
             "box": result.box}
    with pytest.raises(ConfigError, match="another initial state"):
        simulate(cfg, initial=other, checkpoint_dir=ckpt)
    resumed = simulate(cfg, checkpoint_dir=ckpt)  # without initial=: recorded from the note
    assert resumed.summary["initial"]["format"] == "npz"
