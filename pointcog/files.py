"""Reading the project's input files within bounds: regular files only, each kind with a size limit.

A FIFO, a device (``/dev/zero``) or a socket in place of a scene, a dataset file or a memory file
would block a reader or feed it without end; :func:`read_limited` opens without blocking, refuses
anything but a regular file and reads at most ``limit`` bytes. Its errors are ``OSError`` with a
``strerror`` that says what is wrong, so the callers' ``except OSError`` turn them into their own
errors (``SceneError``, ``DatasetError``, ``MemoryFileError``) naming the file.

Writing goes the other way: :func:`output_folder` checks an ``--out`` before any work is done (a file in
its place, a read-only or unwritable folder), and :func:`atomic_write` writes a temporary name and
renames it, removing the temporary when the write fails (a full disk), so no half file is left under a
name a later run would take for complete. Their errors are ``OSError`` naming the path, which the
command line prints as one line (:func:`os_error_line`).
"""

from __future__ import annotations

import contextlib
import errno
import os
import stat
import tempfile
from pathlib import Path

MiB = 1 << 20

_KINDS = (
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISDIR, "a folder"),
)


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


def output_folder(path: str | Path, option: str = "--out") -> Path:
    """``path`` as a folder that exists and takes files (made with its parents if missing).

    Raises OSError naming ``path`` when something other than a folder stands there, or when a file
    cannot be made in it (read-only file system, no permission, disk full): a probe file is written
    and removed, because permission bits do not tell (root passes them; a read-only mount does not)."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise OSError(errno.ENOTDIR, f"{option} is {_kind_of(folder)}, not a folder; give a folder (it is made if missing)", str(folder))
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".pointcog-probe", dir=folder)
        try:
            os.write(fd, b"probe")
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        raise OSError(exc.errno, f"{option} cannot be written: {exc.strerror or exc}", str(folder)) from None
    return folder


def _kind_of(path: Path) -> str:
    """What stands at ``path`` in words ("a file", "a FIFO", ...)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return "not a folder"
    return "a file" if stat.S_ISREG(mode) else file_kind(mode)


def atomic_write(path: str | Path, data: bytes) -> None:
    """Write ``data`` to a temporary name in the same folder, then rename it to ``path``: a crash or a full disk
    never leaves half a file under the real name, and a failed write removes its temporary.

    Raises OSError naming ``path`` (``strerror`` says why) when the write fails."""
    atomic_write_all({Path(path): data})


def atomic_write_all(files: dict[Path, bytes]) -> None:
    """Write several files as one: every temporary first, the renames only once all are written, so a full
    disk leaves the earlier set (or none) and never a mix of new and old files. Raises OSError naming the
    file that failed, after removing the temporaries."""
    tmps = {path: path.with_name(f".{path.name}.tmp{os.getpid()}") for path in files}
    current = next(iter(files), Path("."))
    try:
        for path, data in files.items():
            current = path
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(tmps[path], "wb") as f:
                f.write(data)
        for path, tmp in tmps.items():
            current = path
            os.replace(tmp, path)
    except OSError as exc:
        for tmp in tmps.values():
            with contextlib.suppress(OSError):  # the clean-up may fail on a broken file system too
                tmp.unlink(missing_ok=True)
        raise OSError(exc.errno, f"cannot be written: {exc.strerror or exc}", str(current)) from None


def os_error_line(exc: OSError) -> str:
    """One line for an OSError: ``PATH: what is wrong`` (the path when the error has one)."""
    what = exc.strerror or str(exc)
    return f"{exc.filename}: {what}" if exc.filename else what


__all__ = ["MiB", "atomic_write", "atomic_write_all", "check_regular", "file_kind", "os_error_line", "output_folder", "read_limited"]
