"""Result store: atomic points, atomic summary, lock, stale temporary files."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from shearjam.campaign import store as store_mod
from shearjam.campaign.spec import campaign_from_dict, point_id
from shearjam.campaign.store import Store
from shearjam.config import RunConfig
from shearjam.errors import StoreError


class FakeResult:
    """Engine-like result: summary plus save() writing the engine's three files."""

    def __init__(self, config: RunConfig, fail_after_files: int | None = None):
        self.config = config
        self.fail_after_files = fail_after_files
        self.summary = {"dim": config.dim, "n": config.n, "phi": config.phi,
                        "rate": config.rate, "seed": config.seed, "T": config.phi * 1e-3,
                        "S": config.rate * 2.0, "steps": config.total_steps,
                        "version": "fake", "config": config.to_dict()}

    def save(self, directory: Path) -> None:
        directory = Path(directory)
        writers = [
            lambda: (directory / "summary.json").write_text(json.dumps(self.summary)),
            lambda: np.savez(directory / "final_state.npz", positions=np.zeros((4, 2))),
            lambda: (directory / "timeseries.h5").write_bytes(b"\x89HDF fake"),
        ]
        for i, write in enumerate(writers):
            if self.fail_after_files is not None and i == self.fail_after_files:
                raise RuntimeError("disk on fire")
            write()


def cfg(phi: float = 0.8, seed: int = 0) -> RunConfig:
    return RunConfig(dim=2, n=64, phi=phi, rate=1e-2, seed=seed, equil_strain=0.1, strain=0.1)


def test_store_touches_nothing_until_opened(tmp_path: Path) -> None:
    s = Store(tmp_path / "s")
    assert not s.exists() and s.done_ids() == set() and s.table().empty
    assert not (tmp_path / "s").exists()
    with pytest.raises(StoreError, match="must be opened"):
        s.write_point(point_id(cfg()), FakeResult(cfg()), cfg())


def test_write_point_complete(tmp_path: Path) -> None:
    c = cfg()
    pid = point_id(c)
    with Store(tmp_path / "s") as s:
        (s.checkpoint_dir(pid)).mkdir()
        (s.failed_dir / f"{pid}.json").write_text("{}")
        final = s.write_point(pid, FakeResult(c), c, extra={"host": "h"})
        assert final == s.points_dir / pid
        assert sorted(p.name for p in final.iterdir()) == [
            "final_state.npz", "summary.json", "timeseries.h5"]
        summary = json.loads((final / "summary.json").read_text())
        assert summary["config"] == c.to_dict() and summary["point_id"] == pid
        assert summary["version"] == "fake" and summary["run_info"]["host"] == "h"
        assert summary["label"] == "D2-phi0.8-rate0.01-N64-s0"
        assert s.done_ids() == {pid}
        assert not s.checkpoint_dir(pid).exists()       # no longer needed
        assert not (s.failed_dir / f"{pid}.json").exists()
        assert list(s.tmp_dir.iterdir()) == []
        with pytest.raises(StoreError, match="already in store"):
            s.write_point(pid, FakeResult(c), c)


@pytest.mark.parametrize("fail_after", [0, 1, 2])
def test_failed_write_leaves_no_point_and_old_summary(tmp_path: Path, fail_after: int) -> None:
    with Store(tmp_path / "s") as s:
        first = cfg(0.8)
        s.write_point(point_id(first), FakeResult(first), first)
        s.rebuild_summary()
        before = s.summary_parquet.read_bytes()
        c = cfg(0.82)
        with pytest.raises(RuntimeError, match="disk on fire"):
            s.write_point(point_id(c), FakeResult(c, fail_after_files=fail_after), c)
        assert s.done_ids() == {point_id(first)}
        assert not (s.points_dir / point_id(c)).exists()
        assert list(s.tmp_dir.iterdir()) == []
        assert s.summary_parquet.read_bytes() == before
        assert len(pd.read_parquet(s.summary_parquet)) == 1


def test_failure_at_rename_leaves_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken_rename(src: object, dst: object) -> None:
        raise OSError("power cut")

    with Store(tmp_path / "s") as s:
        c = cfg()
        monkeypatch.setattr(store_mod.os, "rename", broken_rename)
        with pytest.raises(OSError, match="power cut"):
            s.write_point(point_id(c), FakeResult(c), c)
        monkeypatch.undo()
        assert s.done_ids() == set() and list(s.tmp_dir.iterdir()) == []


def test_summary_rebuild_is_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with Store(tmp_path / "s") as s:
        for phi in (0.8, 0.82):
            c = cfg(phi)
            s.write_point(point_id(c), FakeResult(c), c)
        df = s.rebuild_summary()
        assert list(df["phi"]) == [0.8, 0.82]
        assert df.columns[0] == "point_id" and "dt" in df.columns and "config" not in df.columns
        c = cfg(0.84)
        s.write_point(point_id(c), FakeResult(c), c)

        def half_write(self: pd.DataFrame, path: object, **kw: object) -> None:
            Path(path).write_bytes(b"PAR1 partial")
            raise OSError("killed mid-write")

        monkeypatch.setattr(pd.DataFrame, "to_parquet", half_write)
        with pytest.raises(OSError):
            s.rebuild_summary()
        monkeypatch.undo()
        assert len(pd.read_parquet(s.summary_parquet)) == 2       # old table intact
        assert len(pd.read_csv(s.summary_csv)) == 2
        assert len(s.table()) == 3                                # points are the truth
        s.open()  # no-op while held
    with Store(tmp_path / "s") as s:                              # reopening cleans tmp/
        assert list(s.tmp_dir.iterdir()) == []
        assert len(s.rebuild_summary()) == 3
    assert len(Store(tmp_path / "s").read_table()) == 3


def test_config_mismatch_is_refused(tmp_path: Path) -> None:
    with Store(tmp_path / "s") as s:
        c = cfg()
        with pytest.raises(StoreError, match="another config"):
            s.write_point(point_id(c), FakeResult(cfg(0.81)), c)
        with pytest.raises(StoreError, match="hashes to"):
            s.write_point("0123456789ab", FakeResult(c), None)
        assert s.done_ids() == set()


def test_stale_tmp_cleaned_on_open(tmp_path: Path) -> None:
    with Store(tmp_path / "s") as s:
        pass
    junk = s.tmp_dir / "abcdef012345.99999"
    junk.mkdir()
    (junk / "summary.json").write_text("{")
    (s.tmp_dir / ".summary.parquet.99999.tmp").write_bytes(b"x")
    assert s.done_ids() == set()
    with Store(tmp_path / "s") as s2:
        assert list(s2.tmp_dir.iterdir()) == []


def test_lock_refuses_second_user(tmp_path: Path) -> None:
    path = tmp_path / "s"
    with Store(path):
        with pytest.raises(StoreError, match=rf"store .* is in use by pid {os.getpid()}"):
            Store(path).open()
        # another process is refused too
        code = textwrap.dedent(f"""
            from shearjam.campaign.store import Store
            from shearjam.errors import StoreError
            try:
                Store({str(path)!r}).open()
            except StoreError as e:
                print("REFUSED", e)
        """)
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             timeout=60)
        assert f"REFUSED store {path} is in use by pid {os.getpid()}" in out.stdout, out.stderr
    with Store(path):   # released
        pass


def test_refuses_foreign_directory(tmp_path: Path) -> None:
    (tmp_path / "home").mkdir()
    (tmp_path / "home" / "thesis.tex").write_text("precious")
    with pytest.raises(StoreError, match="not a shearjam store"):
        Store(tmp_path / "home").open()
    assert (tmp_path / "home" / "thesis.tex").exists()


def test_failures_and_campaign_copy(tmp_path: Path) -> None:
    camp = campaign_from_dict({"name": "t", "grid": {"dims": [2], "phi": [0.8],
                                                     "rates": [1e-2]}, "n": {"default": 64}})
    with Store(tmp_path / "s") as s:
        s.write_campaign(camp)
        assert (s.path / "campaign.toml").read_text() == camp.to_toml()
        s.write_campaign(camp)
        assert len(list(s.path.glob("campaign*.toml"))) == 1
        other = campaign_from_dict({**camp.spec, "description": "changed"})
        s.write_campaign(other)
        assert len(list(s.path.glob("campaign*.toml"))) == 2
        c = camp.points()[0]
        s.record_failure(point_id(c), c, "BlowUpError: boom", "Traceback ...")
        rec = s.failed()[point_id(c)]
        assert rec["error"] == "BlowUpError: boom" and rec["config"] == c.to_dict()


# -- the viscosity column (issue 35): mu is the friction coefficient only ----------------------
def test_the_viscosity_has_its_own_name_and_old_tables_read_as_new(tmp_path: Path) -> None:
    """A summary of before issue 35 ("mu" the viscosity S/rate, "friction_mu" the friction
    coefficient) and the committed tables read with the new names: "viscosity" and "mu"."""
    from shearjam.analysis.fits import load_table

    c = RunConfig(dim=2, n=64, phi=0.8, rate=1e-2, equil_strain=0.1, strain=0.1,
                  contact_law="frictional", mu=0.3)
    old = FakeResult(c)
    old.summary.update({"mu": 2.0, "mu_err": 0.1, "friction_mu": 0.3})
    with Store(tmp_path / "s") as s:
        s.write_point(point_id(c), old, c)
        df = s.rebuild_summary()
    for table in (df, s.table(), s.read_table(), load_table(s.summary_csv)):
        assert table["viscosity"].tolist() == [2.0] and table["viscosity_err"].tolist() == [0.1]
        assert table["mu"].tolist() == [0.3]
        assert not {"friction_mu", "mu_err"} & set(table.columns)
    assert s.read_summary(point_id(c))["viscosity"] == 2.0
    committed = Path(__file__).parents[1] / "validation" / "results"
    for name in ("v01-p01-2d-lin-N1000-fast.csv", "friction-2d-slice.csv"):
        table = load_table(committed / name)
        np.testing.assert_allclose(table["viscosity"], table["S"] / table["rate"], rtol=1e-9)
        assert "friction_mu" not in table.columns and "mu_err" not in table.columns
        frictional = table.get("contact_law", pd.Series("power_law", table.index))
        assert (table["mu"].notna() == (frictional == "frictional")).all() \
            if "mu" in table.columns else name.startswith("v01")
