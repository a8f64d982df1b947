"""Atomic writes: the destination appears whole or not at all, and no temporary is left behind."""

import os

import pytest

from causalcore.data.atomic import atomic_path, write_text_atomic


def test_a_successful_write_replaces_the_file_readable_by_all(tmp_path):
    path = tmp_path / "sub" / "table.txt"
    write_text_atomic("old\n", path)
    write_text_atomic("new\n", path)
    assert path.read_text() == "new\n"
    assert oct(os.stat(path).st_mode & 0o777) == "0o644"
    assert sorted(p.name for p in path.parent.iterdir()) == ["table.txt"]


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "table.txt"
    path.write_text("whole\n")
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed halfway")
    assert path.read_text() == "whole\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table.txt"]


def test_the_temporary_keeps_the_suffix_a_writer_needs(tmp_path):
    with atomic_path(tmp_path / "fig.png", suffix=".png") as tmp:
        assert tmp.suffix == ".png" and tmp.parent == tmp_path
        tmp.write_bytes(b"png")
    assert (tmp_path / "fig.png").read_bytes() == b"png"
