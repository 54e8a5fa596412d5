"""Campaign files: parsing, validation with key paths, point ids, shipped examples."""

from __future__ import annotations

import copy
import hashlib
import json
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shearjam.campaign.spec import (
    ADDED_FIELDS,
    ID_SCHEMA,
    Campaign,
    campaign_from_dict,
    canonical_json,
    dumps_toml,
    example_path,
    load_campaign,
    loads_campaign,
    phi_j_table,
    point_id,
    point_label,
)
from shearjam.config import RunConfig
from shearjam.errors import ConfigError

REPO = Path(__file__).resolve().parents[1]

GOOD = """
name = "demo"
description = "two dimensions"

[grid]
dims = [2, 3]
rates = { 2 = [1e-3, 1e-2], 3 = [2e-3] }
replicas = 2
seed_offset = 5

[grid.phi]
2 = [0.80, 0.8428]
3 = [0.62, 0.6443]

[n]
default = 64
near_jamming = 128
near_window = 0.002

[strain]
equil = 0.5
measure = 1.0
min_time = 100.0

[engine]
delta = 1.5
dt = 0.02
clamp = true
"""

BASE: dict = {
    "name": "t",
    "grid": {"dims": [2], "phi": [0.8, 0.84], "rates": [1e-3, 1e-2]},
    "n": {"default": 64},
    "strain": {"equil": 0.1, "measure": 0.1, "min_time": 0.0, "equil_min_time": 0.0},
}


def test_good_file(tmp_path: Path) -> None:
    path = tmp_path / "demo.toml"
    path.write_text(GOOD)
    camp = load_campaign(path)
    assert isinstance(camp, Campaign)
    assert camp.name == "demo" and camp.source == GOOD and camp.path == path
    pts = camp.points()
    # 2D: 2 phi x 2 rates x 2 seeds; 3D: 2 phi x 1 rate x 2 seeds
    assert len(pts) == len(camp) == 12
    assert {p.seed for p in pts} == {5, 6}
    assert all(isinstance(p, RunConfig) for p in pts)
    assert all(p.delta == 1.5 and p.dt == 0.02 and p.clamp for p in pts)
    near = {(p.dim, p.phi) for p in pts if p.n == 128}
    assert near == {(2, 0.8428), (3, 0.6443)}
    assert {p.n for p in pts if (p.dim, p.phi) not in near} == {64}
    # strain rule: max(measure, min_time * rate); equil: max(equil, 200 * rate)
    p = next(p for p in pts if p.rate == 1e-2)
    assert p.strain == pytest.approx(1.0) and p.equil_strain == pytest.approx(2.0)
    p = next(p for p in pts if p.rate == 1e-3)
    assert p.strain == pytest.approx(1.0) and p.equil_strain == pytest.approx(0.5)
    assert len(set(camp.ids())) == 12
    assert camp.label(pts[0]) == point_label(pts[0]) == "D2-phi0.8-rate0.001-N64-s5"


def test_relative_phi_uses_phi_j() -> None:
    d = copy.deepcopy(BASE)
    del d["grid"]["phi"]
    d["grid"]["dims"] = [2, 4]
    d["n"]["default"] = 256
    d["grid"]["Phi"] = [-0.02, 0.0, 0.01]
    camp = campaign_from_dict(d)
    pj = phi_j_table()
    assert {p.phi for p in camp.points() if p.dim == 2} == {
        round(pj[2] - 0.02, 12), pj[2], round(pj[2] + 0.01, 12)}
    assert pj[2] == pytest.approx(0.84285) and pj[4] == pytest.approx(0.4615)
    d["grid"]["phi_J"] = {"2": 0.84, "4": 0.46}
    camp = campaign_from_dict(d)
    assert {p.phi for p in camp.points() if p.dim == 4} == {0.44, 0.46, 0.47}


def test_point_id_is_hash_of_canonical_json() -> None:
    cfg = RunConfig(dim=2, n=64, phi=0.8, rate=1e-3)
    # every field is written out, defaults included, with the id schema; fields added after
    # schema 2 (ADDED_FIELDS) only where they differ from the physics before them
    fields = {k: v for k, v in cfg.to_dict().items()
              if k not in ADDED_FIELDS or ADDED_FIELDS[k] != v}
    text = json.dumps({**fields, "id_schema": ID_SCHEMA}, sort_keys=True,
                      separators=(",", ":"))
    assert canonical_json(cfg) == text
    assert point_id(cfg) == hashlib.sha256(text.encode()).hexdigest()[:12]
    assert point_id(cfg) == point_id(RunConfig.from_dict(cfg.to_dict()))
    assert point_id(cfg) != point_id(cfg.replace(seed=1))
    assert point_id(cfg) == point_id(cfg.to_dict())
    assert point_id(cfg) != point_id(cfg.replace(clamp=True))
    # a stored 0.1 config (engine settings inside) hashes as its physics
    assert point_id(cfg) == point_id({**cfg.to_dict(), "skin": 0.3, "max_records": 50})


@pytest.mark.parametrize("name", ["demo", "paper", "small"])
def test_examples_ship_and_load(name: str) -> None:
    path = example_path(name)
    camp = load_campaign(path)
    assert camp.name == name and len(camp) > 0
    assert example_path(f"{name}.toml") == path


def test_paper_campaign_follows_model() -> None:
    pts = load_campaign(example_path("paper")).points()
    assert {p.dim for p in pts} == {2, 3, 4}
    n4000 = {(p.dim, p.phi) for p in pts if p.n == 4000}
    assert n4000 == {(2, 0.8428), (3, 0.643), (3, 0.6443)}
    assert {p.n for p in pts if (p.dim, p.phi) not in n4000} == {2000}
    for dim, lo, hi in ((2, 5e-7, 5e-5), (3, 5e-7, 5e-5), (4, 5e-6, 5e-4)):
        rates = sorted({p.rate for p in pts if p.dim == dim})
        assert rates[0] == lo and rates[-1] == hi and len(rates) >= 5
        phis = {p.phi for p in pts if p.dim == dim}
        pj = phi_j_table()[dim]
        assert min(phis) < pj < max(phis)
    assert all(p.delta == 1.0 and p.dt == 0.05 for p in pts)


def test_unknown_example() -> None:
    with pytest.raises(ConfigError, match="available: .*paper"):
        example_path("nope")


def _mutated(path: tuple, value: object) -> dict:
    d = copy.deepcopy(BASE)
    node = d
    for key in path[:-1]:
        node = node.setdefault(key, {}) if isinstance(key, str) else node[key]
    node[path[-1]] = value
    return d


@pytest.mark.parametrize(("path", "value", "match"), [
    (("bogus",), 1, r"unknown key\(s\) bogus"),
    (("grid", "phis"), [0.8], r"grid\.phis"),
    (("n", "near"), 1, r"n\.near\b"),
    (("strain", "measured"), 1.0, r"strain\.measured"),
    (("engine", "dtt"), 0.01, r"engine\.dtt"),
    (("engine", "phi"), 0.5, r"engine\.phi"),            # set by the grid, not the engine
    (("grid", "phi"), [0.8, 1.2], r"grid\.phi\[1\] = 1\.2 is outside"),
    (("grid", "phi"), {"2": [0.8, 0.0]}, r"grid\.phi\[2\]\[1\]"),
    (("grid", "phi"), {"3": [0.6]}, r"grid\.phi\[3\]: D = 3 is not in grid\.dims"),
    (("grid", "rates"), {"2": [1e-3, -1e-3]}, r"grid\.rates\[2\]\[1\]"),
    (("grid", "rates"), [1e-3, 2.0], r"grid\.rates\[1\]"),
    (("grid", "rates"), [], r"grid\.rates is empty"),
    (("grid", "rates"), "1e-3", r"grid\.rates must be a list"),
    (("grid", "rates"), [1e-3, 1e-3], r"grid\.rates\[1\] = 0\.001 is listed twice"),
    (("grid", "dims"), [], r"grid\.dims is empty"),
    (("grid", "dims"), [2, 5], r"grid\.dims\[1\]"),
    (("grid", "phi"), {"2": [0.8], "x": [0.7]}, r"grid\.phi: key 'x' is not a dimension"),
    (("grid", "replicas"), 0, r"grid\.replicas"),
    (("grid", "replicas"), 1.5, r"grid\.replicas must be an integer"),
    (("grid", "Phi"), [0.0], r"exactly one of grid\.phi"),
    (("n", "default"), 63, r"multiple of 4"),
    (("n", "default"), "64", r"n\.default must be an integer"),
    (("n", "near_window"), -0.1, r"n\.near_window"),
    (("strain", "measure"), 0.0, r"strain\.measure"),
    (("engine", "dt"), 5.0, r"engine\.dt: dt = 5\.0 is outside"),
    (("engine", "clamp"), "yes", r"engine\.clamp"),
    (("name",), "has space", r"name must be"),
    (("description",), 3, r"description must be a string"),
])
def test_bad_values_name_the_key(path: tuple, value: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        campaign_from_dict(_mutated(path, value))


@pytest.mark.parametrize(("text", "match"), [
    ("rates = [1e-3, nan]", r"grid\.rates\[1\] = nan"),
    ("rates = [inf]", r"grid\.rates\[0\] = inf"),
    ("rates = { 2 = [1e-3, -inf] }", r"grid\.rates\[2\]\[1\]"),
])
def test_nan_and_inf_in_toml(text: str, match: str) -> None:
    toml = f'name = "x"\n[grid]\ndims = [2]\nphi = [0.8]\n{text}\n[n]\ndefault = 64\n'
    with pytest.raises(ConfigError, match=match):
        loads_campaign(toml)


def test_dimension_tables_must_cover_every_dimension() -> None:
    d = _mutated(("grid", "phi"), {"2": [0.8]})
    d["grid"]["dims"] = [2, 3]
    with pytest.raises(ConfigError, match=r"grid\.phi has no entry for D = 3"):
        campaign_from_dict(d)


def test_missing_sections_and_bad_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="grid is missing"):
        campaign_from_dict({"name": "x", "n": {"default": 64}})
    with pytest.raises(ConfigError, match="n.default is missing"):
        campaign_from_dict(_mutated(("n",), {}))
    with pytest.raises(ConfigError, match="does not exist"):
        load_campaign(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_campaign(bad)


def test_toml_round_trip() -> None:
    camp = campaign_from_dict(BASE)
    again = loads_campaign(dumps_toml(BASE))
    assert again.ids() == camp.ids()
    assert loads_campaign(camp.to_toml()).ids() == camp.ids()


# -- property tests ----------------------------------------------------------------------
_leaf = (st.none() | st.booleans() | st.integers(-10**20, 10**20)
         | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=4))
_junk = st.recursive(
    _leaf,
    lambda c: st.lists(c, max_size=3)
    | st.dictionaries(st.sampled_from(["2", "3", "4", "x", "default"]) | st.text(max_size=3),
                      c, max_size=3),
    max_leaves=6,
)
_paths = st.sampled_from([
    ("name",), ("description",), ("grid",), ("grid", "dims"), ("grid", "phi"),
    ("grid", "Phi"), ("grid", "phi_J"), ("grid", "rates"), ("grid", "replicas"),
    ("grid", "seed_offset"), ("n",), ("n", "default"), ("n", "near_jamming"),
    ("n", "near_window"), ("strain",), ("strain", "equil"), ("strain", "measure"),
    ("strain", "min_time"), ("engine",), ("engine", "dt"), ("engine", "delta"),
    ("engine", "diameters"), ("engine", "fractions"), ("engine", "clamp"),
    ("engine", "sample_every"), ("engine", "k"), ("engine", "mass"), ("engine", "skin"),
    ("grid", "phi", 0), ("grid", "rates", 1), ("grid", "dims", 0), ("zzz",),
])

_FAST = settings(max_examples=150, deadline=None,
                 suppress_health_check=[HealthCheck.too_slow])


@_FAST
@given(path=_paths, value=_junk)
def test_any_value_loads_or_raises_config_error(path: tuple, value: object) -> None:
    try:
        camp = campaign_from_dict(_mutated(path, value))
    except ConfigError:
        return
    assert all(isinstance(p, RunConfig) for p in camp.points())


_bad_unit = (st.floats(max_value=0.0) | st.floats(min_value=1.0)
             | st.sampled_from([math.nan, math.inf, -math.inf]) | st.text(max_size=3)
             | st.booleans())
_bad_rate = (st.floats(max_value=0.0) | st.floats(min_value=1.0, exclude_min=True)
             | st.sampled_from([math.nan, math.inf]) | st.text(max_size=3) | st.booleans())


@_FAST
@given(bad=_bad_unit, where=st.integers(0, 1))
def test_invalid_phi_always_config_error(bad: object, where: int) -> None:
    phis = [0.8, 0.84]
    phis[where] = bad
    d = _mutated(("grid", "phi"), phis)
    with pytest.raises(ConfigError, match=rf"grid\.phi\[{where}\]"):
        campaign_from_dict(d)
    with pytest.raises(ConfigError, match=r"grid\.phi"):
        loads_campaign(dumps_toml(d))


@_FAST
@given(bad=_bad_rate)
def test_invalid_rate_always_config_error(bad: object) -> None:
    d = _mutated(("grid", "rates"), {"2": [1e-3, bad]})
    with pytest.raises(ConfigError, match=r"grid\.rates\[2\]\[1\]"):
        campaign_from_dict(d)
    with pytest.raises(ConfigError, match=r"grid\.rates"):
        loads_campaign(dumps_toml(d))
