"""The one atomic write of every output file (shearjam._files.atomic_write)."""

from __future__ import annotations

import errno
import os

import numpy as np
import pytest

from shearjam._files import StorageError, atomic_write, atomic_write_text


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "table.csv"
    target.write_text("old\n")

    def half_then_fail(tmp):
        tmp.write_text("ne")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with pytest.raises(OSError):
        atomic_write(target, half_then_fail)
    assert target.read_text() == "old\n" and sorted(tmp_path.iterdir()) == [target]
    with pytest.raises(StorageError, match=r"cannot write .*table.csv: No space left.*as it was"):
        atomic_write(target, half_then_fail, kept="table.csv is as it was")
    assert target.read_text() == "old\n" and sorted(tmp_path.iterdir()) == [target]


def test_a_failed_fsync_keeps_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "summary.json"
    target.write_text("{}")

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(StorageError, match="summary.json"):
        atomic_write_text(target, '{"a": 1}', kept="it is as it was")
    assert target.read_text() == "{}" and sorted(tmp_path.iterdir()) == [target]


def test_the_temporary_file_keeps_the_suffix_and_may_live_elsewhere(tmp_path):
    (tmp_path / "tmp").mkdir()
    seen = []

    def save(tmp):
        seen.append(tmp)
        np.savez(tmp, x=np.arange(3))  # numpy appends .npz to a name without it

    path = atomic_write(tmp_path / "state.npz", save, tmp_dir=tmp_path / "tmp")
    assert seen[0].parent == tmp_path / "tmp" and seen[0].suffix == ".npz"
    assert seen[0].name.startswith(".state.") and ".tmp" in seen[0].name
    with np.load(path) as data:
        assert data["x"].tolist() == [0, 1, 2]
    assert list((tmp_path / "tmp").iterdir()) == []
