"""Compiled kernels are cached per version of all kernel sources (no stale cross-file cache)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from shearjam import _numba_cache


@pytest.mark.skipif(_numba_cache.user_cache_dir() is not None,
                    reason="the user's NUMBA_CACHE_DIR wins")
def test_cache_dir_follows_kernel_sources(tmp_path):
    code = ("import shearjam, numba; from shearjam import _numba_cache as c; "
            "print(numba.config.CACHE_DIR); print(c.kernel_hash())")
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=True).stdout.split()
    assert out[0] == str(tmp_path / "shearjam" / "numba" / out[1])
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env=env, check=True).stdout.split()
    assert out[0] == str(tmp_path / "mine")
