"""Files a user names (a grid, a model, a mesh, a suite, an experiment, a plugin): one check before
any reader opens them, so that every way a path can be wrong is one line (exit 2), never an
`OSError` from deep inside a reader, and never a read that blocks on a FIFO.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path
from typing import Any

from bench.errors import UsageError

SHOWN_CHARS = 120  # a path in a message: at most this many characters (a 100,000-character path)


def readable_file(path: Any, what: str, error: type[UsageError] = UsageError) -> Path:
    """`path` (`~` expanded) when it names a regular file this process may read; otherwise
    `error` with one line: not a path, empty, a NUL character, too long, not found, a folder, a
    FIFO / socket / device, or permission denied. `what` names the file ("bathymetry grid")."""
    if isinstance(path, bytes):
        path = os.fsdecode(path)
    if not isinstance(path, (str, os.PathLike)):
        raise error(f"{what} must be a file path, got {type(path).__name__}")
    text = os.fspath(path)
    if not isinstance(text, str) or not text.strip():
        raise error(f"{what}: the path is empty")
    if "\0" in text:
        raise error(f"{what} {shown(text)}: a path cannot contain a NUL character")
    file = Path(text).expanduser()
    try:
        info = file.stat()
    except OSError as exc:
        if exc.errno in (errno.ENOENT, errno.ENOTDIR):
            raise error(f"{what} not found: {shown(file)}") from None
        raise error(f"{what} {shown(file)}: {_reason(exc)}") from None
    if stat.S_ISDIR(info.st_mode):
        raise error(f"{what} {shown(file)} is a folder, not a file")
    if not stat.S_ISREG(info.st_mode):
        raise error(f"{what} {shown(file)} is not a regular file (a FIFO, socket or device)")
    if not os.access(file, os.R_OK):
        raise error(f"{what} {shown(file)} cannot be read: permission denied")
    return file


def _reason(exc: OSError) -> str:
    if exc.errno == errno.ENAMETOOLONG:
        return "the path is too long"
    if exc.errno == errno.EACCES:
        return "permission denied on one of its folders"
    if exc.errno == errno.ELOOP:
        return "too many levels of symbolic links"
    return exc.strerror or type(exc).__name__


def shown(path: Any) -> str:
    """A path for a one-line message: control characters escaped, long ones shortened."""
    text = str(path)
    if not text.isprintable():
        text = repr(text)[1:-1]
    if len(text) > SHOWN_CHARS:
        text = f"{text[:60]}...{text[-(SHOWN_CHARS - 63):]} ({len(str(path)):,} characters)"
    return text
