"""Atomic writes: the file lands whole, its mode follows the umask, a failure leaves the old file
and no debris."""

from __future__ import annotations

import errno
import io
import os
import stat
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest

from bayesmap.util import files
from bayesmap.util.files import atomic_path, atomic_write

OLD = b"the previous content\n"


def _debris(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".part"))


@contextmanager
def _umask(mask: int) -> Iterator[None]:
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def test_bytes_and_text_land_whole_and_replace_the_old_file(tmp_path: Path,
                                                            rng: np.random.Generator) -> None:
    target = tmp_path / "data.bin"
    target.write_bytes(OLD)
    data = rng.integers(0, 256, 3_000_001, dtype=np.uint8).tobytes()
    atomic_write(target, data)
    assert target.read_bytes() == data
    text = "β = 0.6 rad, χ² = 1.2\nline two\r\n"
    atomic_write(os.fspath(tmp_path / "note.txt"), text)  # a str path, as the CLI passes
    assert (tmp_path / "note.txt").read_bytes() == text.encode("utf-8")  # UTF-8, newlines untouched
    assert _debris(tmp_path) == []


def test_the_target_holds_the_old_content_until_the_new_one_is_complete(tmp_path: Path) -> None:
    target = tmp_path / "posterior.nc"
    target.write_bytes(OLD)
    with atomic_path(target) as tmp:
        assert (tmp.parent == tmp_path and tmp.name.startswith(".posterior.nc-")
                and tmp.name.endswith(".part"))
        assert tmp.is_file() and tmp.stat().st_size == 0
        tmp.write_bytes(b"half")
        assert target.read_bytes() == OLD
        with open(tmp, "ab") as fh:
            fh.write(b" and the rest")
        assert target.read_bytes() == OLD
    assert target.read_bytes() == b"half and the rest"
    assert _debris(tmp_path) == []


def test_a_relative_path_is_written_in_the_working_folder(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    atomic_write("report.html", "<p>ok</p>")
    assert (tmp_path / "report.html").read_text(encoding="utf-8") == "<p>ok</p>"
    assert _debris(tmp_path) == []


@pytest.mark.skipif(os.name != "posix", reason="POSIX permission bits")
@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077, 0o002])
def test_permissions_are_those_of_a_plain_open(tmp_path: Path, mask: int) -> None:
    with _umask(mask):
        with open(tmp_path / "plain", "w", encoding="utf-8") as fh:
            fh.write("x")
        atomic_write(tmp_path / "bytes", b"x")
        with atomic_path(tmp_path / "by_path") as tmp:
            tmp.write_bytes(b"x")
    want = stat.S_IMODE((tmp_path / "plain").stat().st_mode)
    assert want == 0o666 & ~mask
    for name in ("bytes", "by_path"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == want, name


class _DiskFull(io.FileIO):
    """A file that takes half of what it is given, then fails as a full disk does."""

    def write(self, b: object) -> int:
        data = bytes(b)  # type: ignore[call-overload]
        super().write(data[: len(data) // 2])
        raise OSError(errno.ENOSPC, "No space left on device")


def _in_block(exc: BaseException) -> Callable[[Path], None]:
    def write(target: Path) -> None:
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"partial new cont")
            raise exc
    return write


@pytest.mark.parametrize("how", ["disk full mid-write", "error in the block", "Ctrl-C in the block",
                                 "fsync fails", "rename fails"])
def test_a_failure_leaves_the_old_file_intact_and_no_temporary_file(
        tmp_path: Path, how: str, monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "record.json"
    target.write_bytes(OLD)
    expected: type[BaseException] = OSError

    def write(p: Path) -> None:
        atomic_write(p, b"the new content, long enough to be cut\n")

    if how == "disk full mid-write":
        monkeypatch.setattr(files, "open", lambda p, mode: _DiskFull(p, "w"), raising=False)
    elif how == "error in the block":
        write, expected = _in_block(RuntimeError("the writer failed")), RuntimeError
    elif how == "Ctrl-C in the block":
        write, expected = _in_block(KeyboardInterrupt()), KeyboardInterrupt
    elif how == "fsync fails":
        def fail_fsync(fd: int) -> None:
            raise OSError(errno.EIO, "I/O error")
        monkeypatch.setattr(files.os, "fsync", fail_fsync)
    else:
        def fail_replace(src: object, dst: object) -> None:
            raise PermissionError(errno.EACCES, "Permission denied")
        monkeypatch.setattr(files.os, "replace", fail_replace)
    with pytest.raises(expected):
        write(target)
    assert target.read_bytes() == OLD
    assert _debris(tmp_path) == []


def test_another_writers_temporary_file_is_never_touched(tmp_path: Path,
                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    names = iter(["aaaa", "bbbb"])
    monkeypatch.setattr(files.secrets, "token_hex", lambda n: next(names))
    theirs = tmp_path / ".out.txt-aaaa.part"
    theirs.write_bytes(b"someone else's")
    atomic_write(tmp_path / "out.txt", b"mine")
    assert (tmp_path / "out.txt").read_bytes() == b"mine"
    assert theirs.read_bytes() == b"someone else's"


def test_bad_input_is_refused_and_writes_nothing(tmp_path: Path,
                                                 monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(TypeError, match="expected data as bytes or str; got int"):
        atomic_write(tmp_path / "x", 3)  # type: ignore[arg-type]
    with pytest.raises(FileNotFoundError):
        atomic_write(tmp_path / "missing" / "x", b"data")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.setattr(files.secrets, "token_hex", lambda n: "same")
    (tmp_path / ".x-same.part").write_bytes(b"")
    with pytest.raises(FileExistsError, match="expected a free temporary name"):
        atomic_write(tmp_path / "x", b"data")
    assert not (tmp_path / "x").exists()
