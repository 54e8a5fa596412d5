"""The version names the code: a development version carries its source's git commit."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

import shearjam
from shearjam import _version

needs_git = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def test_version_is_the_number_and_at_most_a_commit_label():
    assert re.fullmatch(re.escape(_version.BASE_VERSION) + r"(\+g[0-9a-f]{12}(\.dirty)?)?",
                        shearjam.__version__)


@needs_git
def test_git_commit_of_a_work_tree(tmp_path: Path):
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(tmp_path), *args], check=True,
                              capture_output=True, text=True).stdout.strip()

    git("init", "-q")
    package = tmp_path / "pkg"
    package.mkdir()
    assert _version.git_commit(package) is None  # this file is not tracked here
    copy = package / Path(_version.__file__).name
    shutil.copy(_version.__file__, copy)
    table = tmp_path / "results.csv"  # outside the package
    table.write_text("a\n1\n")
    git("add", str(copy.relative_to(tmp_path)), table.name)
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "x")
    head = git("rev-parse", "--short=12", "HEAD")
    assert _version.git_commit(package) == f"g{head}"
    (package / "untracked.txt").write_text("not part of the source")
    assert _version.git_commit(package) == f"g{head}"
    table.write_text("a\n2\n")  # a changed result is not changed code
    assert _version.git_commit(package) == f"g{head}"
    copy.write_text(copy.read_text() + "\n")
    assert _version.git_commit(package) == f"g{head}.dirty"
    assert _version.git_commit(tmp_path / "missing") is None
