"""Export each validation store's summary table to validation/results/<name>.csv.

Run with the current package (export.sh: $MAIN_PYTHON, default /work/main/.venv): it reads
the stores of every version (0.1's format 1 too). The table comes from Store.table(), built
from the finished points (points/<id>/summary.json); one row per point with its
configuration, version and the steady-state means and errors. Where results/<name>.csv is
already there (committed), its rows for points that the store does not hold are kept
(shearjam.campaign.tables.merged_table): a store made on a new machine, which went on from the
committed table (``shearjam sweep --done``), adds its points and loses none. Written
atomically (tmp file + rename).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from shearjam.campaign.spec import load_campaign
from shearjam.campaign.store import Store
from shearjam.campaign.tables import merged_table

HERE = Path(__file__).resolve().parent
STORES = HERE / "stores"
RESULTS = HERE / "results"


def export(store_dir: Path) -> tuple[Path, int]:
    name = store_dir.name.removesuffix(".store")
    df = Store(store_dir).table()
    out = RESULTS / f"{name}.csv"
    if out.is_file():
        df = merged_table(load_campaign(store_dir / "campaign.toml"), df, [out])
    if df.empty:  # an interrupted first point: no table (a header-only one breaks the report)
        return out, 0
    RESULTS.mkdir(parents=True, exist_ok=True)
    tmp = RESULTS / f".{name}.csv.{os.getpid()}.tmp"
    df.to_csv(tmp, index=False)
    os.replace(tmp, out)
    return out, len(df)


def main(names: list[str]) -> int:
    dirs = ([STORES / (n if n.endswith(".store") else f"{n}.store") for n in names]
            if names else sorted(STORES.glob("*.store")))
    status = 0
    for d in dirs:
        if not (d / "store.json").is_file():
            print(f"{d}: no store (yet)", file=sys.stderr)
            continue
        try:
            out, rows = export(d)
        except Exception as exc:  # report and go on with the others
            print(f"{d}: export failed: {type(exc).__name__}: {exc}", file=sys.stderr)
            status = 1
            continue
        print(f"{out}: {rows} points" if rows else f"{d.name}: no finished point yet; no table")
    return status


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
