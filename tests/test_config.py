"""Validation of run configurations: every bad value is a ConfigError naming the parameter."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shearjam.config import RunConfig, sphere_volume
from shearjam.errors import ConfigError


@pytest.mark.parametrize("field, value, words", [
    ("dim", 5, "dim"), ("dim", 1, "dim"), ("dim", 2.5, "dim"), ("phi", 0.0, "phi"),
    ("phi", 1.0, "phi"), ("phi", float("nan"), "phi"), ("rate", -1e-5, "rate"),
    ("n", 1001, "multiple of 4"), ("dt", 0.0, "dt"), ("dt", 0.5, "dt"),
    ("strain", 0.0, "strain"), ("equil_strain", -1.0, "equil_strain"),
    ("delta", 0.0, "delta"), ("k", -1.0, "k"), ("seed", -3, "seed"), ("clamp", 1, "clamp"),
    ("sample_every", 0, "sample_every"), ("n", 4, "too small"), ("phi", "0.8", "phi"),
    ("rate", float("inf"), "rate"), ("n", 10**9, "n"),
])
def test_bad_values_name_the_parameter(field, value, words):
    with pytest.raises(ConfigError, match=words):
        RunConfig(**{field: value})


def test_mixture_checks():
    with pytest.raises(ConfigError, match="sum to 1"):
        RunConfig(diameters=(1.0, 1.4), fractions=(0.5, 0.6))
    with pytest.raises(ConfigError, match="same length"):
        RunConfig(diameters=(1.0, 1.4), fractions=(1.0,))
    with pytest.raises(ConfigError, match="whole particle numbers"):
        RunConfig(n=1001, diameters=(1.0, 1.4), fractions=(0.5, 0.5))
    cfg = RunConfig(n=1000, diameters=(1.0, 1.4), fractions=(0.5, 0.5))
    assert cfg.counts == (500, 500)


def test_unknown_key_is_rejected():
    with pytest.raises(ConfigError, match="unknown run parameter"):
        RunConfig.from_dict({"dim": 2, "temperature": 1.0})


def test_rate_zero_cannot_be_simulated():
    from shearjam.md.engine import simulate

    with pytest.raises(ConfigError, match="rate"):
        simulate(RunConfig(rate=0.0))


@pytest.mark.parametrize("rate", [2.2250738585e-313, 1e-300, 1e-15])
def test_too_many_steps_is_a_config_error(rate):
    # a subnormal rate once overflowed the integer step count instead (found by hypothesis)
    with pytest.raises(ConfigError, match="allowed maximum is 1e13"):
        RunConfig(rate=rate)


@pytest.mark.parametrize("dim", [2, 3, 4])
def test_box_gives_the_volume_fraction(dim):
    cfg = RunConfig(dim=dim, n=400, phi=0.5)
    solid = 100 * sum(sphere_volume(dim, d) for d in (0.7, 0.8, 0.9, 1.0))
    assert solid / cfg.box_length**dim == pytest.approx(0.5, rel=1e-12)
    assert sphere_volume(2, 2.0) == pytest.approx(math.pi)
    assert sphere_volume(3, 2.0) == pytest.approx(4 * math.pi / 3)
    assert sphere_volume(4, 2.0) == pytest.approx(math.pi**2 / 2)


values = st.one_of(st.none(), st.booleans(), st.integers(-10**12, 10**12),
                   st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=5),
                   st.lists(st.floats(), max_size=3))


@settings(max_examples=300, deadline=None)
@given(st.dictionaries(st.sampled_from(["dim", "n", "phi", "rate", "delta", "k", "eta", "mass",
                                        "dt", "equil_strain", "strain", "sample_every", "seed",
                                        "clamp", "diameters", "fractions", "skin", "bogus"]),
                       values, max_size=4))
def test_any_input_is_accepted_or_a_config_error(data):
    try:
        RunConfig.from_dict(data)
    except ConfigError as exc:
        assert str(exc)


# -- names: mu is the friction coefficient only (issue 35) -----------------------------------
FRICTION_FIELDS = ("mu", "kt", "eta_t")


def test_a_frictionless_configuration_shows_no_friction_parameters():
    text = repr(RunConfig())
    assert not [name for name in FRICTION_FIELDS if f" {name}=" in text], text
    assert "contact_law='power_law'" in text and "RunConfig(dim=2" in text
    frictional = repr(RunConfig(contact_law="frictional", mu=0.3))
    assert all(f" {name}=" in frictional for name in FRICTION_FIELDS), frictional
    assert " mu=0.3" in frictional
