"""jaxmarl_pe.atomic: the old file or the whole new one under the final name, never a part, and no temporary
file left behind, whatever the writer does."""

from __future__ import annotations

import json
import os
import pathlib

import numpy as np
import pytest

from jaxmarl_pe import atomic
from jaxmarl_pe.atomic import atomic_path, savefig_atomic, write_bytes_atomic, write_json_atomic, write_text_atomic


class Boom(Exception):
    pass


def _names(directory: pathlib.Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def test_writes_replace_the_old_file_and_leave_nothing_else(tmp_path):
    path = tmp_path / "a.txt"
    path.write_text("old")
    assert write_text_atomic(path, "new ü\n") == path
    assert path.read_bytes() == "new ü\n".encode()
    assert write_bytes_atomic(str(path), b"\x00\x01") == path  # a str path works too
    assert path.read_bytes() == b"\x00\x01"
    assert _names(tmp_path) == ["a.txt"]


def test_a_writer_that_raises_midway_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "record.json"
    path.write_text("old")
    with pytest.raises(Boom), atomic_path(path) as tmp:
        with open(tmp, "w") as f:
            f.write("half of the new")
            f.flush()
            assert path.read_text() == "old"  # the partial file is only ever under the temporary name
            assert tmp.parent == path.parent and tmp.read_text() == "half of the new"
            raise Boom
    assert path.read_text() == "old"
    assert _names(tmp_path) == ["record.json"]


def test_an_interrupt_also_cleans_up_and_a_missing_target_stays_missing(tmp_path):
    path = tmp_path / "new.png"
    with pytest.raises(KeyboardInterrupt), atomic_path(path) as tmp:
        tmp.write_bytes(b"part")
        raise KeyboardInterrupt
    assert _names(tmp_path) == []


def test_a_writer_that_removes_the_temporary_file_is_no_second_error(tmp_path):
    with pytest.raises(Boom), atomic_path(tmp_path / "x") as tmp:
        tmp.unlink()
        raise Boom
    assert _names(tmp_path) == []


def test_a_failed_rename_removes_the_temporary_file(tmp_path):
    target = tmp_path / "taken"
    (target / "inside").mkdir(parents=True)  # os.replace cannot put a file onto a non-empty directory
    with pytest.raises(OSError):
        write_text_atomic(target, "x")
    assert _names(tmp_path) == ["taken"] and _names(target) == ["inside"]


def test_the_temporary_file_sits_beside_the_target_and_keeps_its_suffix(tmp_path):
    with atomic_path(tmp_path / "actors.npz") as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".actors.npz.") and tmp.name.endswith(".tmp.npz")
        assert tmp.exists() and tmp.stat().st_size == 0
        np.savez(str(tmp), w=np.arange(3))  # np.savez adds .npz only to a name without it
    assert _names(tmp_path) == ["actors.npz"]
    with np.load(tmp_path / "actors.npz") as data:
        np.testing.assert_array_equal(data["w"], np.arange(3))


@pytest.mark.parametrize("relative", [False, True])
def test_a_directory_or_file_named_123(tmp_path, monkeypatch, relative):
    directory = tmp_path / "123"
    directory.mkdir()
    if relative:  # a bare name: the parent is "."
        monkeypatch.chdir(directory)
        write_text_atomic("123", "a")
        write_json_atomic(pathlib.Path("x.json"), {"a": 1})
    else:
        write_text_atomic(directory / "123", "a")
        write_json_atomic(directory / "x.json", {"a": 1})
    assert _names(directory) == ["123", "x.json"]
    assert (directory / "123").read_text() == "a" and json.loads((directory / "x.json").read_text()) == {"a": 1}


def test_the_file_has_the_umask_permissions(tmp_path):
    old = os.umask(0o027)
    try:
        write_text_atomic(tmp_path / "a", "x")
    finally:
        os.umask(old)
    assert (tmp_path / "a").stat().st_mode & 0o777 == 0o640


def test_the_file_is_fsynced_before_the_rename_and_the_directory_after(tmp_path, monkeypatch):
    events = []
    real_replace = os.replace
    monkeypatch.setattr(atomic.os, "fsync", lambda fd: events.append(("fsync", os.readlink(f"/proc/self/fd/{fd}"))))
    monkeypatch.setattr(atomic.os, "replace", lambda a, b: events.append(("replace", str(b))) or real_replace(a, b))
    write_text_atomic(tmp_path / "a.json", "x")
    assert [e[0] for e in events] == ["fsync", "replace", "fsync"]
    assert pathlib.Path(events[0][1]).name.startswith(".a.json.")
    assert events[1][1] == str(tmp_path / "a.json") and events[2][1] == str(tmp_path)


def test_a_directory_fsync_the_file_system_refuses_is_skipped(tmp_path, monkeypatch):
    import errno

    def fsync(fd):
        if os.path.isdir(os.readlink(f"/proc/self/fd/{fd}")):
            raise OSError(errno.EINVAL, "no")

    monkeypatch.setattr(atomic.os, "fsync", fsync)
    write_text_atomic(tmp_path / "a", "x")
    assert (tmp_path / "a").read_text() == "x"

    def broken(fd):
        raise OSError(errno.EIO, "disk")

    monkeypatch.setattr(atomic.os, "fsync", broken)
    with pytest.raises(OSError, match="disk"):
        write_text_atomic(tmp_path / "b", "x")
    assert _names(tmp_path) == ["a"]  # the file fsync failed before the rename: nothing under b, no temporary


def test_json_is_indented_without_a_trailing_newline_and_lists_what_json_cannot_write(tmp_path):
    path = tmp_path / "r.json"
    write_json_atomic(path, {"a": [1, 2], "s": {3}, "g": (i for i in range(2))})
    assert path.read_text() == json.dumps({"a": [1, 2], "s": [3], "g": [0, 1]}, indent=2)
    write_json_atomic(path, {"a": 1}, indent=None)
    assert path.read_text() == '{"a": 1}'


def test_savefig_picks_the_format_from_the_target_name_and_cleans_up_on_error(tmp_path):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(1, 1))
    FigureCanvasAgg(fig)
    fig.subplots().plot([0, 1])
    assert savefig_atomic(fig, tmp_path / "a.png", dpi=20) == tmp_path / "a.png"
    assert (tmp_path / "a.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    savefig_atomic(fig, tmp_path / "a.svg")
    assert (tmp_path / "a.svg").read_text().lstrip().startswith("<?xml")

    class Broken:
        def savefig(self, path, **kwargs):
            pathlib.Path(path).write_bytes(b"half")
            raise Boom

    with pytest.raises(Boom):
        savefig_atomic(Broken(), tmp_path / "a.png")
    assert _names(tmp_path) == ["a.png", "a.svg"] and (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"
