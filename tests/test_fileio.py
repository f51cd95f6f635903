import os
import stat

import pytest

from fishfab import fileio
from fishfab.errors import FishfabError


def test_atomic_write_replaces_whole_file_with_normal_permissions(tmp_path):
    target = tmp_path / "a.json"
    target.write_text("old")
    fileio.atomic_write(target, "new")
    assert target.read_text(encoding="utf-8") == "new"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]  # no temporary left


def test_atomic_path_leaves_target_untouched_on_failure(tmp_path):
    target = tmp_path / "out.bin"
    target.write_bytes(b"keep")
    with pytest.raises(RuntimeError):
        with fileio.atomic_path(target) as tmp:
            tmp.write_bytes(b"half")
            raise RuntimeError("writer failed")
    assert target.read_bytes() == b"keep"
    assert [p.name for p in tmp_path.iterdir()] == ["out.bin"]


def test_staged_directory_moves_all_or_nothing(tmp_path):
    out = tmp_path / "build"
    with fileio.staged_directory(out) as stage:
        (stage / "a.txt").write_text("a")
        (stage / "b.txt").write_text("b")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.txt"]
    with pytest.raises(ValueError):
        with fileio.staged_directory(out) as stage:
            (stage / "a.txt").write_text("changed")
            raise ValueError("later step failed")
    assert (out / "a.txt").read_text(encoding="utf-8") == "a"
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "b.txt"]


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_unwritable_folder_is_a_clear_error(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        with pytest.raises(FishfabError, match="not writable"):
            fileio.atomic_write(ro / "x.txt", "x")
    finally:
        ro.chmod(0o700)


def test_uncreatable_folder_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(FishfabError, match="cannot create output folder"):
        fileio.atomic_write(blocker / "sub" / "x.txt", "x")
