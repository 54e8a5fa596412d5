"""Results tables as the record of what a campaign has done.

A store holds the time series of its points and lives on one machine; the table exported
from it (one row per finished point, ``Store.table``) is small and is what a project keeps,
in git for example. A sweep given such tables (``run_campaign(done_tables=...)``,
``shearjam sweep --done TABLE``) counts the campaign's points that have a row there as done,
so a campaign goes on from its committed table on any machine without running a finished
point again, and ``merged_table`` writes the store's rows and the tables' rows as one table.

A row is matched to a point by its ``point_id`` column: the id of the current schema
(``spec.point_id``) or the one shearjam 0.1 gave the same physics with the campaign's engine
settings (``legacy_id``). Nothing else of the row is trusted: the ids are hashes of the whole
configuration, so a row matches only a point with exactly its physics.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from shearjam.campaign.spec import ADDED_FIELDS, Campaign, legacy_point_id, point_id
from shearjam.config import EngineSettings, RunConfig
from shearjam.errors import ConfigError
from shearjam.units import current_names

#: file types a done table may have
TABLE_SUFFIXES = (".csv", ".parquet", ".pq")
#: engine settings that were fields of the 0.1 RunConfig, hence part of its ids
_LEGACY_SETTINGS = ("skin", "near_skin", "max_records")


def legacy_id(config: RunConfig, settings: EngineSettings) -> str | None:
    """The id shearjam 0.1 gave this point when run with ``settings``; None where the point
    has physics that 0.1 did not have (a field of ``ADDED_FIELDS`` off its neutral value)."""
    data = config.to_dict()
    if any(data[name] != neutral for name, neutral in ADDED_FIELDS.items()):
        return None
    data = {k: v for k, v in data.items() if k not in ADDED_FIELDS}
    data.update({name: getattr(settings, name) for name in _LEGACY_SETTINGS})
    return legacy_point_id(data)


def read_done_table(path: str | Path) -> pd.DataFrame:
    """One done table (CSV or Parquet, with a ``point_id`` column), checked before any work:
    a missing, unreadable or id-less table is a ConfigError naming it."""
    p = Path(path)
    if p.suffix not in TABLE_SUFFIXES:
        raise ConfigError(f"done table {p} must be a {', '.join(TABLE_SUFFIXES)} file")
    if not p.is_file():
        raise ConfigError(f"done table {p} does not exist")
    try:
        df = pd.read_csv(p, dtype={"point_id": str}) if p.suffix == ".csv" \
            else pd.read_parquet(p)
    except Exception as exc:  # pandas raises many types for a damaged file
        raise ConfigError(f"done table {p} cannot be read: {type(exc).__name__}: {exc}") \
            from None
    if "point_id" not in df.columns:
        raise ConfigError(f"done table {p} has no point_id column (it must be a table "
                          "exported from a store: summary.csv, summary.parquet or "
                          "shearjam sweep --export-csv)")
    return current_names(df)  # a table of before issue 35: today's column names


@dataclass(frozen=True)
class DoneTables:
    """The rows of some done tables and which of the campaign's points they hold.

    rows: every row of the tables, in order, with a ``done_table`` column (its file).
    points: for each row, the current id of the campaign's point it holds, or None.
    """

    rows: pd.DataFrame
    points: list[str | None]

    @property
    def matched(self) -> dict[str, int]:
        """current point id -> index into ``rows`` of the first row holding that point."""
        return _first_rows(self.rows.index, self.points)

    @property
    def ids(self) -> set[str]:
        """Current ids of the campaign's points that the tables hold."""
        return set(self.matched)


def _ids_of_points(campaign: Campaign) -> dict[str, str]:
    """current or 0.1 id -> current id, for every point of ``campaign``."""
    by_id: dict[str, str] = {}
    for config in campaign.points():
        pid = point_id(config)
        by_id[pid] = pid
        old = legacy_id(config, campaign.settings)
        if old is not None:
            by_id.setdefault(old, pid)
    return by_id


def row_points(campaign: Campaign, table: pd.DataFrame) -> list[str | None]:
    """For each row of ``table``, the current id of the point of ``campaign`` that it holds
    (by its ``point_id``, current or 0.1), or None."""
    by_id = _ids_of_points(campaign)
    return [by_id.get(row_id) for row_id in table["point_id"].astype(str)]


def match_rows(campaign: Campaign, table: pd.DataFrame) -> dict[str, int]:
    """current point id -> index of the first row of ``table`` that holds that point."""
    return _first_rows(table.index, row_points(campaign, table))


def _first_rows(index: Iterable[int], points: list[str | None]) -> dict[str, int]:
    out: dict[str, int] = {}
    for row, pid in zip(index, points, strict=True):
        if pid is not None:
            out.setdefault(pid, row)
    return out


def load_done_tables(campaign: Campaign, paths: Iterable[str | Path]) -> DoneTables:
    """Read the tables (``read_done_table``) and match their rows to ``campaign``."""
    frames = [read_done_table(p).assign(done_table=str(p)) for p in paths]
    rows = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(
        columns=["point_id", "done_table"])
    return DoneTables(rows, row_points(campaign, rows))


def merged_table(campaign: Campaign, store_table: pd.DataFrame,
                 done: DoneTables | Sequence[str | Path]) -> pd.DataFrame:
    """The store's rows and every row of the done tables for a point the store does not
    hold (the first row, where two tables hold it): one table that loses no finished point.
    A row that matches no point of the campaign is kept too (it is a finished result of
    somebody's). Sorted like ``Store.table``; the ``done_table`` column is dropped."""
    if not isinstance(done, DoneTables):
        done = load_done_tables(campaign, done)
    in_store = set(match_rows(campaign, store_table)) if len(store_table) else set()
    first = set(done.matched.values())
    keep = [index for index, pid in zip(done.rows.index, done.points, strict=True)
            if pid is None or (pid not in in_store and index in first)]
    frames = [f for f in (store_table, done.rows.loc[keep].drop(columns="done_table"))
              if len(f)]
    if not frames:
        return store_table.copy()
    out = pd.concat(frames, ignore_index=True)
    keys = [c for c in ("dim", "phi", "rate", "n", "seed", "point_id") if c in out.columns]
    return out.sort_values(keys, kind="stable").reset_index(drop=True)
