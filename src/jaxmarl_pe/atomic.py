"""Atomic file writes: the one way src, benchmarks and experiments save a file.

Each writer first fills a temporary file beside the target (same directory, so the rename cannot cross a file
system), named `.<name>.<random hex>.tmp<suffix>` (the target's suffix kept, so writers that choose a format
from the file name, matplotlib's `savefig` or `np.savez`, still do), flushes and fsyncs it, renames it onto
the target with `os.replace`, then fsyncs the directory. A reader therefore sees the old file or the whole new
one, never a part; a writer that raises leaves the old file as it was and removes the temporary file. The
temporary file is created with mode 0o666 less the umask, as a plain `open` would.

Standard library only: any module may import this one.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import pathlib
import secrets
from collections.abc import Iterator

__all__ = ["atomic_path", "savefig_atomic", "write_bytes_atomic", "write_json_atomic", "write_text_atomic"]


def _create_temp(path: pathlib.Path) -> pathlib.Path:
    """Create (O_EXCL) and return an empty temporary file beside `path`."""
    while True:
        tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp{path.suffix}")
        try:
            os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
        except FileExistsError:
            continue
        return tmp


def _fsync(path: pathlib.Path, flags: int) -> None:
    """fsync the file or directory at `path`."""
    fd = os.open(path, flags)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: pathlib.Path) -> None:
    """fsync a directory, so a rename in it survives a crash; skipped where the file system refuses to
    (EINVAL or ENOTSUP), any other error raised."""
    try:
        _fsync(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError as err:
        if err.errno not in (errno.EINVAL, errno.ENOTSUP):
            raise


@contextlib.contextmanager
def atomic_path(path) -> Iterator[pathlib.Path]:
    """Yield a temporary path beside `path` for a writer that needs a file name; when the block ends without
    an error, fsync that file, `os.replace` it onto `path` and fsync the directory. On an error (in the block
    or in the rename) the temporary file is removed, `path` is left as it was and the error propagates.

    The temporary file exists (empty) when the block starts; the writer may truncate or replace it.
    """
    path = pathlib.Path(path)
    tmp = _create_temp(path)
    try:
        yield tmp
        _fsync(tmp, os.O_RDONLY)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(path.parent)


def write_bytes_atomic(path, data: bytes) -> pathlib.Path:
    """Write `data` to `path` atomically (see the module docstring). Returns `path` as a Path."""
    path = pathlib.Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
    return path


def write_text_atomic(path, text: str, encoding: str = "utf-8") -> pathlib.Path:
    """Write `text` to `path` atomically, encoded with `encoding` (no newline translation). Returns the Path."""
    return write_bytes_atomic(path, text.encode(encoding))


def write_json_atomic(path, obj, indent: int | None = 2) -> pathlib.Path:
    """Write `json.dumps(obj, indent=indent, default=list)` to `path` atomically (no trailing newline): an
    object JSON has no type for is passed to `list`, so a set or a generator is written as the list of its
    items. Returns the Path."""
    return write_text_atomic(path, json.dumps(obj, indent=indent, default=list))


def savefig_atomic(fig, path, **savefig_kwargs) -> pathlib.Path:
    """`fig.savefig(temporary path, **savefig_kwargs)` for a matplotlib figure, renamed onto `path` as
    `atomic_path` does; the format follows `path`'s suffix unless `format=` is given. Returns the Path."""
    path = pathlib.Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, **savefig_kwargs)
    return path
