"""Atomic file output: a reader never sees a half-written file.

Each writer produces a temporary file in the destination folder and renames it over the target
with :func:`os.replace` (atomic on POSIX and Windows for paths on one file system). An
interrupted run therefore leaves either the previous complete file or none, plus at most a
``*.tmp-*`` leftover that no reader opens. The data are flushed to the disk (fsync) before the
rename, and the folder after it, so that a crash of the machine cannot leave a renamed but
empty file either.

The files get the permissions any new file of the process gets (``0o666`` less the umask, e.g.
0644), not the private 0600 of :func:`tempfile.mkstemp`.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path


def current_umask() -> int:
    """The process umask, read without changing it where the OS allows (Linux /proc)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)  # elsewhere: set and restore at once
    os.umask(old)
    return old


def _fsync(path) -> None:
    """Flush a file's (or a folder's) data to the disk, where the OS allows it."""
    try:  # a writable descriptor for files (Windows flushes no other), read-only for folders
        fd = os.open(path, os.O_RDONLY if os.path.isdir(path) else os.O_RDWR)
    except OSError:  # e.g. folders on Windows
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike):
    """Yield a temporary path next to ``path`` (same suffix); rename it onto ``path`` on success.

    The temporary file is removed if the body raises. The file ends up with mode
    ``0o666 & ~umask``, as if the body had created ``path`` itself.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.tmp-", suffix=target.suffix, dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~current_umask())
        _fsync(tmp)  # the data on disk before the rename names it: a crash cannot leave an empty target
        os.replace(tmp, target)
        _fsync(target.parent)  # and the rename itself
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (UTF-8) and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_json(path: str | os.PathLike, data) -> Path:
    """Write ``data`` as indented JSON to ``path`` atomically and return the path."""
    return write_text(path, json.dumps(data, indent=2, sort_keys=False) + "\n")
