"""File output and input (:mod:`slampilot.fileio`): atomic writes that keep modes and follow links,
bounded reads of regular files, outputs checked against inputs, and the run lock."""

from __future__ import annotations

import fcntl
import io
import os
import stat
import zipfile
from pathlib import Path

import pytest

from slampilot import fileio
from slampilot.errors import ArgumentError
from slampilot.fileio import (ExclusiveLock, FileTooLargeError, LockHeldError, NotRegularFileError,
                              atomic_save_figure, atomic_write_bytes, atomic_write_json,
                              check_outputs, read_bounded, same_file)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


@pytest.fixture
def umask():
    old = os.umask(0o022)
    yield lambda mask: os.umask(mask)
    os.umask(old)


# -- modes and links (reliability issue, case 14) --------------------------------------------------

@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_new_file_follows_the_umask(tmp_path, umask, mask, mode):
    umask(mask)
    p = tmp_path / "out.json"
    atomic_write_bytes(p, b"{}\n")
    assert _mode(p) == mode
    fig = tmp_path / "fig.png"
    atomic_save_figure(fig, lambda tmp: Path(tmp).write_bytes(b"png"))
    assert _mode(fig) == mode and fig.read_bytes() == b"png"


def test_existing_file_keeps_its_mode(tmp_path, umask):
    umask(0o077)
    p = tmp_path / "out.json"
    p.write_text("old")
    os.chmod(p, 0o644)
    atomic_write_bytes(p, b"new")
    assert p.read_bytes() == b"new" and _mode(p) == 0o644
    os.chmod(p, 0o640)
    atomic_write_json(p, {"a": 1})
    assert _mode(p) == 0o640


def test_symlink_is_written_through_to_its_target(tmp_path):
    target = tmp_path / "real" / "out.json"
    target.parent.mkdir()
    target.write_text("old")
    os.chmod(target, 0o640)
    link = tmp_path / "link.json"
    link.symlink_to(target)
    atomic_write_bytes(link, b"new")
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert target.read_bytes() == b"new" and _mode(target) == 0o640
    assert sorted(os.listdir(target.parent)) == ["out.json"]  # no temporary left
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(tmp_path / "real" / "new.json")
    atomic_write_bytes(dangling, b"made")
    assert dangling.is_symlink() and (tmp_path / "real" / "new.json").read_bytes() == b"made"


def test_failed_write_keeps_the_old_file_and_names_the_path(tmp_path, monkeypatch):
    p = tmp_path / "out.json"
    p.write_text("old")

    def full(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError) as exc:
        atomic_write_bytes(p, b"new")
    assert exc.value.filename == str(p) and "No space" in exc.value.strerror
    assert p.read_text() == "old" and os.listdir(tmp_path) == ["out.json"]


def test_json_with_a_non_finite_number_is_not_written(tmp_path):
    from slampilot.errors import SlampilotError

    p = tmp_path / "out.json"
    with pytest.raises(SlampilotError, match="non-finite"):
        atomic_write_json(p, {"x": float("nan")})
    assert not p.exists()


# -- bounded reads ---------------------------------------------------------------------------------

def test_read_bounded(tmp_path):
    p = tmp_path / "f"
    p.write_bytes(b"x" * 100)
    assert read_bounded(p, 100) == b"x" * 100
    with pytest.raises(FileTooLargeError):
        read_bounded(p, 99)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    with pytest.raises(NotRegularFileError, match="FIFO"):
        read_bounded(fifo, 10)
    with pytest.raises(NotRegularFileError, match="folder"):
        read_bounded(tmp_path, 10)
    with pytest.raises(FileNotFoundError):
        read_bounded(tmp_path / "missing", 10)


# -- outputs against inputs ------------------------------------------------------------------------

def test_check_outputs(tmp_path):
    src = tmp_path / "in.toml"
    src.write_text("x")
    hard = tmp_path / "hard.json"
    os.link(src, hard)
    link = tmp_path / "link.json"
    link.symlink_to(src)
    for out in (src, hard, link, tmp_path / "." / "in.toml"):
        with pytest.raises(ArgumentError) as exc:
            check_outputs({"json": out}, {"the config": src})
        assert exc.value.param == "json" and "the config" in str(exc.value)
    with pytest.raises(ArgumentError, match="also the output of plot") as exc:
        check_outputs({"plot": tmp_path / "a", "json": tmp_path / "a"})
    # The command line names the other output by its flag, not the library's parameter.
    assert exc.value.param == "json" and exc.value.others == ("plot",)
    assert exc.value.detail_with({"plot": "--plot"}).endswith(
        "a is also the output of --plot; give them different files")
    weird = tmp_path / "{0}{x}"
    with pytest.raises(ArgumentError, match="also the output of plot") as exc:
        check_outputs({"plot": weird, "json": weird})  # braces in a path are not a template
    assert str(weird) in exc.value.detail_with({"plot": "--plot"})
    for bad, needle in ((([tmp_path / "a"],), "outputs: must map names to paths"),
                        (({}, [src]), "inputs: must map names to paths"),
                        (({}, {}, {"out": 3}), "out: must be a path, got 3"),
                        (({}, {"the config": 1.5}), "the config: must be a path")):
        with pytest.raises(ArgumentError, match=needle):
            check_outputs(*bad)
    with pytest.raises(ArgumentError, match="is a folder"):
        check_outputs({"json": tmp_path})
    with pytest.raises(ArgumentError, match="not a folder"):
        check_outputs({"json": src / "x.json"})
    with pytest.raises(ArgumentError, match="lies in the folder"):
        check_outputs({}, {"the config": src}, folders={"out": tmp_path})
    check_outputs({"json": tmp_path / "new" / "out.json", "plot": None}, {"the config": src,
                                                                          "the policy": None})
    assert same_file(src, link) and not same_file(src, tmp_path / "other")


# -- the lock --------------------------------------------------------------------------------------

def test_exclusive_lock(tmp_path):
    path = tmp_path / "run.lock"
    with ExclusiveLock(path, "the folder X"):
        assert path.exists()
        with pytest.raises(LockHeldError, match="another run holds the folder X"):
            ExclusiveLock(path, "the folder X").acquire()
        fd = os.open(path, os.O_RDWR)
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
    assert not path.exists()
    # A stale lock file (its holder was killed) holds nothing.
    path.write_text("")
    with ExclusiveLock(path, "the folder X"):
        pass
    assert not path.exists()


def test_an_output_that_is_a_fifo_or_device_is_refused_and_left_as_it_is(tmp_path):
    fifo = tmp_path / "out.json"
    os.mkfifo(fifo)
    with pytest.raises(ArgumentError, match="not a regular file"):
        check_outputs({"json": fifo})
    # The write itself refuses too (a caller that skipped the check): the node stays a FIFO.
    with pytest.raises(NotRegularFileError, match="not a regular file"):
        atomic_write_bytes(fifo, b"{}")
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]  # no temporary file left
    if os.path.exists("/dev/null"):
        with pytest.raises(ArgumentError, match="not a regular file"):
            check_outputs({"json": "/dev/null"})


def test_an_output_that_is_this_process_s_own_stdout_is_refused(tmp_path):
    out = tmp_path / "printed.txt"
    with open(out, "w") as f:
        saved = os.dup(1)
        try:
            os.dup2(f.fileno(), 1)
            with pytest.raises(ArgumentError, match="own standard output"):
                check_outputs({"json": out})
        finally:
            os.dup2(saved, 1)
            os.close(saved)
    check_outputs({"json": out})  # once stdout is elsewhere it is an ordinary file


def _zip(members, compression=zipfile.ZIP_STORED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=compression) as zf:
        for name, raw in members:
            zf.writestr(name, raw)
    return buf.getvalue()


def _problem(data: bytes):
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        return fileio.stored_zip_problem(zf.infolist(), len(data))


def test_stored_zip_problem_names_what_the_readers_refuse():
    """Policy files and checkpoints share this check: stored members, each no larger than the
    archive, no name twice."""
    assert _problem(_zip([("a.npy", b"x" * 100), ("b.npy", b"y")])) is None
    deflated = _zip([("a.npy", b"\0" * 100_000)], zipfile.ZIP_DEFLATED)
    assert len(deflated) < 1000
    assert _problem(deflated) == "member a.npy: compressed members are not accepted"
    with pytest.warns(UserWarning, match="Duplicate name"):
        twice = _zip([("a.npy", b"1"), ("a.npy", b"2")])
    assert _problem(twice) == "duplicate members in the archive"
    # a stored member whose declared size is past the archive (a crafted header)
    data = _zip([("a.npy", b"x" * 10)])
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        (info,) = zf.infolist()
    info.file_size = len(data) + 1
    assert fileio.stored_zip_problem([info], len(data)) == (
        "member a.npy: larger than the whole file")
