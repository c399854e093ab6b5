"""Reading the project's input files within bounds: regular files only, each kind with a size limit.

A FIFO, a device (``/dev/zero``) or a socket in place of a scene, a dataset file or a memory file
would block a reader or feed it without end; :func:`read_limited` opens without blocking, refuses
anything but a regular file and reads at most ``limit`` bytes. Its errors are ``OSError`` with a
``strerror`` that says what is wrong, so the callers' ``except OSError`` turn them into their own
errors (``SceneError``, ``DatasetError``, ``MemoryFileError``) naming the file.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

MiB = 1 << 20

_KINDS = ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
          (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder"))


def file_kind(mode: int) -> str:
    """What a non-regular file is, in words ("a FIFO", "a character device", ...)."""
    return next((name for test, name in _KINDS if test(mode)), "not a plain file")


def read_limited(path: str | Path, limit: int) -> bytes:
    """The bytes of the regular file ``path`` (symlinks followed), at most ``limit`` of them.

    Raises OSError (``strerror`` says why) for a missing file, a file that is not regular, or one
    larger than ``limit``; never blocks on a FIFO."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise OSError(errno.EINVAL, f"not a regular file ({file_kind(st.st_mode)}); give a plain file", str(path))
        if st.st_size > limit:
            raise OSError(errno.EFBIG, f"{st.st_size} bytes, over the {limit} bytes allowed for this kind of file", str(path))
        data = f.read(st.st_size + 1)  # not limit + 1: read() allocates what it is asked for
    if len(data) > st.st_size:  # grew while being read
        raise OSError(errno.EAGAIN, "the file grew while it was read; read it again once it is written", str(path))
    return data


def check_regular(path: str | Path) -> None:
    """Raise OSError unless ``path`` is a regular file (symlinks followed); does not open it."""
    st = os.stat(path)
    if not stat.S_ISREG(st.st_mode):
        raise OSError(errno.EINVAL, f"not a regular file ({file_kind(st.st_mode)}); give a plain file", str(path))


__all__ = ["MiB", "check_regular", "file_kind", "read_limited"]
