"""RunResult as tables (to_pandas, to_xarray), its attributes, and self-describing files."""

from __future__ import annotations

import dataclasses
import sys
from importlib import resources

import gsd.hoomd
import h5py
import numpy as np
import pytest

from shearjam import RunConfig, simulate
from shearjam.units import SERIES_INFO, field_info, unit

CFG = RunConfig(dim=3, n=64, phi=0.60, rate=1e-2, equil_strain=0.05, strain=0.1,
                exclude_rattlers=True)


@pytest.fixture(scope="module")
def result():
    return simulate(CFG)


def test_to_pandas_has_a_column_per_scalar_and_tensor_component(result):
    df = result.to_pandas()
    records = result.timeseries["T"].shape[0]
    # each tensor series (the pressure tensor and its kinetic and contact parts) becomes
    # its nine components, in place
    expected = []
    for key, value in result.timeseries.items():
        expected += ([key] if value.ndim == 1 else
                     [f"{key}_{a}{b}" for a in "xyz" for b in "xyz"])
    tensors = [k for k, v in result.timeseries.items() if v.ndim == 3]
    assert tensors == ["pressure_tensor", "pressure_tensor_kinetic", "pressure_tensor_contact"]
    assert df.shape == (records, len(expected))
    assert list(df.columns) == expected
    assert not set(tensors) & set(df.columns)
    for key in tensors:
        np.testing.assert_array_equal(df[f"{key}_xy"], result.timeseries[key][:, 0, 1])
    assert df.attrs["units"]["S"] == "m sigma0^-1 tau^-2"  # a stress in D = 3
    assert df.attrs["units"]["pressure_tensor_xy"] == "m sigma0^-1 tau^-2"
    assert df.attrs["units"]["time"] == "tau" and df.attrs["units"]["T"] == "m sigma0^2 tau^-2"
    assert set(df.attrs["descriptions"]) == set(df.columns)
    assert df[~df.transient].shape[0] == result.summary["records"]


def test_to_xarray_dims_and_attributes(result):
    pytest.importorskip("xarray")
    ds = result.to_xarray()
    assert ds["pressure_tensor"].dims == ("record", "row", "column")
    assert list(ds["row"].values) == ["x", "y", "z"]
    assert ds["S"].attrs["units"] == "m sigma0^-1 tau^-2"
    assert "time" in ds.coords and ds.sizes["record"] == result.timeseries["T"].shape[0]
    float(ds["pressure_tensor"].sel(row="x", column="y")[0])  # labelled access


def test_to_xarray_without_xarray_says_how_to_get_it(result, monkeypatch):
    monkeypatch.setitem(sys.modules, "xarray", None)  # import xarray raises ImportError
    with pytest.raises(ImportError, match="pip install xarray"):
        result.to_xarray()


def test_observables_are_attributes_and_listed(result):
    names = dir(result)
    for name in ("T", "S", "P", "Z", "omega", "viscosity", "T_err", "energy_balance", "n_eff",
                 "Z_nr", "box", "config", "to_pandas"):
        assert name in names
    assert isinstance(result.T, float) and result.T == result.summary["T"]
    assert result.Z_nr == result.summary["Z_nr"]  # any summary field, by __getattr__
    assert result.config == CFG
    assert type(result).S.__doc__.startswith("shear stress")
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        result.nothing  # noqa: B018
    trimmed = dataclasses.replace(result, summary={"T": 1.0})
    assert trimmed.T == 1.0 and not hasattr(trimmed, "S")  # an absent field: AttributeError


def test_saved_files_carry_units_and_species(result, tmp_path):
    result.save(tmp_path)
    with h5py.File(tmp_path / "timeseries.h5", "r") as h5:
        assert "tau" in h5.attrs["units"]
        for key in result.timeseries:
            assert h5[key].attrs["description"] == SERIES_INFO[key][1]
            assert h5[key].attrs["units"] == unit(SERIES_INFO[key][0], 3)
    with gsd.hoomd.open(str(tmp_path / "final_state.gsd")) as traj:
        particles = traj[0].particles
    assert particles.types == ["d0.7", "d0.8", "d0.9", "d1"]
    np.testing.assert_allclose(np.asarray(CFG.diameters)[particles.typeid],
                               particles.diameter, rtol=1e-7)


def test_units_of_every_kind():
    assert unit("stress") == "m sigma0^(2-D) tau^-2"
    assert unit("stress", 2) == "m tau^-2"
    assert unit("density", 4) == "sigma0^-4"
    assert field_info("omega_err", 2) == ("tau^-1", SERIES_INFO["omega"][1] + " (blocking error)")
    assert field_info("no_such_field") is None


def test_the_package_is_typed():
    assert resources.files("shearjam").joinpath("py.typed").is_file()
