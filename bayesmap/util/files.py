"""Atomic file writing: a file is either the old one or the new one whole, never half-written.

Every output of the package (run files, reports and their figures, campaign records and
tables) goes through :func:`atomic_path` or :func:`atomic_write`: the data go to a
temporary file ``.<name>-<random>.part`` in the target's folder, which is flushed to
disk (``fsync``) and then renamed onto the target (``os.replace``, atomic on POSIX and
Windows).  The temporary file is created as a plain ``open(path, "w")`` would create
it, so the result's permissions follow the umask.  On any exception, ``KeyboardInterrupt``
included, the temporary file is removed and the target is left as it was.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

from bayesmap.util.types import PathLike

__all__ = ["atomic_path", "atomic_write"]

# O_EXCL: never open someone else's file; mode 0o666 as open() uses, the kernel applies the umask
_CREATE = (os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_BINARY", 0)
           | getattr(os, "O_CLOEXEC", 0))


def _create_temporary(target: Path) -> Path:
    """A new empty file ``.<name>-<random>.part`` next to ``target``, mode ``0o666`` less the
    umask."""
    for _ in range(100):
        tmp = target.with_name(f".{target.name}-{secrets.token_hex(4)}.part")
        try:
            os.close(os.open(tmp, _CREATE, 0o666))
        except FileExistsError:
            continue
        return tmp
    raise FileExistsError(f"expected a free temporary name next to {os.fspath(target)!r}; "
                          "found none in 100 tries")


@contextlib.contextmanager
def atomic_path(path: PathLike) -> Iterator[Path]:
    """Yield a temporary path to write ``path``'s new content to; it replaces ``path`` on a clean
    exit.

    For writers that need a path of their own (netCDF, arviz).  The temporary file exists
    (empty) when yielded; on leaving the block it is fsynced and renamed onto ``path``.

    Raises
    ------
    FileNotFoundError
        The folder of ``path`` does not exist.
    """
    target = Path(os.fspath(path))
    tmp = _create_temporary(target)
    try:
        yield tmp
        fd = os.open(tmp, os.O_RDONLY | getattr(os, "O_BINARY", 0))
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write(path: PathLike, data: bytes | str) -> None:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_path`); a ``str`` is written as
    UTF-8.

    Raises
    ------
    TypeError
        ``data`` is neither bytes nor str.
    FileNotFoundError
        The folder of ``path`` does not exist.
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    elif not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"expected data as bytes or str; got {type(data).__name__}")
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
