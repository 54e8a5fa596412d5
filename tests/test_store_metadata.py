"""summary.parquet describes itself: units and descriptions per column, nested fields as
Parquet structs and lists (summary.csv keeps them as JSON)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from shearjam.campaign.spec import point_id
from shearjam.campaign.store import Store
from shearjam.config import RunConfig


class NestedResult:
    """A result whose summary has the engine's nested fields."""

    def __init__(self, config: RunConfig):
        self.summary = {"dim": config.dim, "n": config.n, "phi": config.phi,
                        "rate": config.rate, "seed": config.seed, "T": 1e-3, "T_err": 1e-5,
                        "S": 2e-2, "viscosity": 2.0, "n_eff": {"T": 40.0, "S": 55.5},
                        "halves_z": {"T": 0.3, "S": -1.2}, "box": 8.0,
                        "engine": {"skin": 0.2, "threads": 1, "backend": "cpu"},
                        "version": "fake", "config": config.to_dict()}

    def save(self, directory: Path) -> None:
        (Path(directory) / "summary.json").write_text(json.dumps(self.summary))


def test_parquet_columns_have_units_and_nested_fields_are_structs(tmp_path: Path) -> None:
    with Store(tmp_path / "s") as store:
        for phi in (0.8, 0.82):
            cfg = RunConfig(dim=3, n=64, phi=phi, rate=1e-2, equil_strain=0.1, strain=0.1)
            store.write_point(point_id(cfg), NestedResult(cfg), cfg)
        flat = store.rebuild_summary()
    schema = pq.read_schema(store.summary_parquet)
    meta = {f.name: f.metadata for f in schema if f.metadata}
    assert meta["S"][b"units"] == b"m sigma0^-1 tau^-2"  # a stress, all rows in D = 3
    assert meta["S"][b"description"] == b"shear stress S = -P_xy"
    assert meta["T_err"][b"description"].endswith(b"(blocking error)")
    assert meta["rate"][b"units"] == b"tau^-1" and meta["box"][b"units"] == b"sigma0"
    assert meta["viscosity"][b"description"] == b"shear viscosity <S> / rate"
    assert b"tau = m / eta" in schema.metadata[b"units"]
    assert pa.types.is_struct(schema.field("n_eff").type)
    assert {f.name for f in schema.field("n_eff").type} == {"T", "S"}
    assert pa.types.is_list(schema.field("diameters").type)
    table = pd.read_parquet(store.summary_parquet)
    assert table["n_eff"].iloc[0]["S"] == 55.5 and table["engine"].iloc[0]["backend"] == "cpu"
    assert list(table["diameters"].iloc[0]) == [0.7, 0.8, 0.9, 1.0]
    # the CSV (and the table returned) keep JSON text
    csv = pd.read_csv(store.summary_csv)
    assert json.loads(csv["halves_z"].iloc[0]) == {"T": 0.3, "S": -1.2}
    assert isinstance(flat["n_eff"].iloc[0], str)


def test_mixed_dimensions_give_units_in_terms_of_d(tmp_path: Path) -> None:
    with Store(tmp_path / "s") as store:
        for dim in (2, 3):
            cfg = RunConfig(dim=dim, n=64, phi=0.6, rate=1e-2, equil_strain=0.1, strain=0.1)
            store.write_point(point_id(cfg), NestedResult(cfg), cfg)
        store.rebuild_summary()
    field = pq.read_schema(store.summary_parquet).field("S")
    assert field.metadata[b"units"] == b"m sigma0^(2-D) tau^-2"
