"""File access for the io layer: decoding, standard streams and atomic writes.

Every path may also be a URL (:mod:`mocapcli.io.remote`): ``file://PATH`` is the local
``PATH``; other protocols are read and written whole, through fsspec.
"""

from __future__ import annotations

import errno
import os
import re
import stat
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from mocapcli.errors import MocapError
from mocapcli.io import remote

__all__ = ["read_text", "read_bytes", "read_limited", "decode_text", "write_text", "write_bytes",
           "check_writable", "check_path", "os_reason", "remove_stale_temporaries", "is_stale",
           "pid_alive", "named_entries", "older_than_stale", "STDIO", "MAX_NAME_BYTES",
           "MAX_PATH_BYTES", "STALE_AGE_SECONDS", "MAX_STREAM_BYTES"]

#: The path that means standard input or output.
STDIO = "-"


#: The most read from a file that is not a regular file (standard input, a pipe, a
#: FIFO, a device): its size is not known before reading, and ``/dev/zero`` never ends.
MAX_STREAM_BYTES = 1 << 30
_READ_CHUNK = 1 << 20


@contextmanager
def _reading(path: str | os.PathLike) -> Iterator[None]:
    """Turn the errors of opening ``path`` for reading into MocapErrors naming it."""
    try:
        yield
    except FileNotFoundError:
        raise MocapError("no such file", path=str(path)) from None
    except IsADirectoryError:
        raise MocapError("is a directory, not a file", path=str(path)) from None
    except PermissionError:
        raise MocapError("permission denied", path=str(path)) from None


def read_bytes(path: str | os.PathLike, *, text: bool = False) -> bytes:
    """Bytes of a file, or of standard input for ``"-"``; missing files raise MocapError.

    A regular file is read whole (its size is what was written). Anything else is read
    in chunks and refused beyond :data:`MAX_STREAM_BYTES`; with ``text=True`` reading
    also stops after the first chunk holding a NUL byte, which no text file has (the
    caller reports it, with the chunk to locate it).
    """
    if remote.is_url(path):
        return remote.read(str(path))
    path = _local(path)
    name = "<stdin>" if str(path) == STDIO else str(path)
    with _reading(path):
        if str(path) == STDIO:
            return _read_stream(sys.stdin.buffer, name, text)
        with open(path, "rb") as fh:
            if stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                return fh.read()
            return _read_stream(fh, name, text)


def _read_stream(fh: BinaryIO, name: str, text: bool) -> bytes:
    """At most ``MAX_STREAM_BYTES`` of a stream, in chunks (see :func:`read_bytes`)."""
    limit = MAX_STREAM_BYTES
    data = bytearray()
    while True:
        chunk = fh.read(min(_READ_CHUNK, limit + 1 - len(data)))
        if not chunk:
            return bytes(data)
        data += chunk
        if len(data) > limit:
            raise MocapError(f"not a regular file, and longer than {limit // (1 << 20)} MiB; "
                             "a stream this long is refused", path=name)
        if text and b"\x00" in chunk:
            return bytes(data)


def read_limited(path: str | os.PathLike, limit: int, *, source: str | None = None,
                 what: str = "a file") -> bytes:
    """Bytes of a file (``"-"``: standard input), refused with a MocapError naming
    ``source`` (default: the path) when it holds more than ``limit`` bytes; only
    ``limit + 1`` bytes are ever read."""
    name = source or str(path)
    if remote.is_url(path):
        data = remote.read(str(path), limit)
    else:
        path = _local(path)
        data = _read_local_limited(path, limit)
    if len(data) > limit:
        raise MocapError(f"larger than {limit // 1024} KiB; {what} this big is refused",
                         path=name)
    return data


def _read_local_limited(path: str | os.PathLike, limit: int) -> bytes:
    with _reading(path):
        if str(path) == STDIO:
            data = sys.stdin.buffer.read(limit + 1)
        else:
            with open(path, "rb") as fh:
                data = fh.read(limit + 1)
    return data


def _local(path: str | os.PathLike) -> str | os.PathLike:
    """``path``, a ``file://`` URL read as the local path it names."""
    return remote.local_path(path) if isinstance(path, str) else path


def read_text(path: str | os.PathLike) -> str:
    """Text of a file: UTF-8, falling back to Latin-1 (old exporters write it)."""
    return decode_text(read_bytes(path, text=True))


def decode_text(data: bytes) -> str:
    """Bytes of a text file as text: UTF-8, falling back to Latin-1."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


#: Longest file name (one path component, in bytes) accepted for an output: NAME_MAX of
#: ext4, XFS, APFS and NTFS alike. Checked before anything is computed, so the error names
#: the path instead of a temporary file.
MAX_NAME_BYTES = 255
#: Longest output path (bytes, absolute): PATH_MAX on Linux. Deeper paths make the OS
#: fail part-way through creating folders.
MAX_PATH_BYTES = 4096
#: A temporary file of a writer whose process is still alive is left alone unless it is
#: older than this (its pid may have been reused); no write takes a day.
STALE_AGE_SECONDS = 24 * 3600
#: Temporary files are ``.<name>.mocapcli-<pid>-<random>.tmp``: the pid tells whether
#: the writer is still running, so debris of a killed writer (SIGKILL, power loss) is
#: removed the next time the folder is written.
_TMP_MARK = ".mocapcli-"
_TMP_PATTERN = re.compile(r"^\..*\.mocapcli-(\d+)-[A-Za-z0-9_]+\.tmp$")
#: Characters of the output's name kept in its temporary file's name (which must itself
#: stay within MAX_NAME_BYTES).
_TMP_NAME_CHARS = 64

_REASONS = {
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted (read-only or immutable folder?)",
    errno.EROFS: "read-only file system",
    errno.ENOSPC: "no space left on device",
    errno.EDQUOT: "disk quota exceeded",
    errno.ENAMETOOLONG: "file name too long",
    errno.EFBIG: "file too large for this file system",
    errno.EIO: "input/output error",
}


def os_reason(err: OSError) -> str:
    """A short lower-case reason for an OSError, for one-line messages."""
    if err.errno in _REASONS:
        return _REASONS[err.errno]
    return (err.strerror or str(err)).lower()


def check_path(path: str | os.PathLike) -> None:
    """Raise a MocapError naming ``path`` if no file system can hold it: a NUL byte, a
    component longer than MAX_NAME_BYTES or a path longer than MAX_PATH_BYTES."""
    text = os.fspath(path)
    shown = text if len(text) <= 120 else text[:60] + "..." + text[-40:]
    if "\0" in text:
        raise MocapError("the path contains a NUL byte", path=shown.replace("\0", "\\0"))
    if len(os.fsencode(os.path.abspath(text))) > MAX_PATH_BYTES:
        raise MocapError(f"path too long (more than {MAX_PATH_BYTES} bytes)", path=shown)
    for part in Path(text).parts:
        if len(os.fsencode(part)) > MAX_NAME_BYTES:
            raise MocapError(f"file name too long ({len(os.fsencode(part))} bytes; at most "
                             f"{MAX_NAME_BYTES})", path=shown)


def check_writable(path: str | os.PathLike) -> None:
    """Raise the MocapError :func:`write_bytes` would, before anything is computed or
    written: the path must be one a file system can hold, its folder must exist and be
    writable, and the path must not be a folder or anything but a regular file (a FIFO
    or device would be replaced by a file: ``-`` is the way to stream). A command with
    several outputs checks them all first, so a bad one leaves none written."""
    if str(path) == STDIO:
        return
    if remote.is_url(path):
        remote.check_protocol(str(path))
        return
    path = _local(path)
    check_path(path)
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise MocapError("output folder does not exist", path=str(folder))
    if target.is_dir():
        raise MocapError("is a directory, not a file", path=str(path))
    if target.exists() and not target.is_file():
        raise MocapError(f"exists and is {_kind(target)}, not a regular file; refusing to "
                         "replace it (use -o - to write standard output)", path=str(path))
    if not os.access(folder, os.W_OK):
        raise MocapError("cannot write in this folder: permission denied or read-only",
                         path=str(folder))


def _kind(path: Path) -> str:
    mode = path.stat().st_mode
    for test, name in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def write_bytes(path: str | os.PathLike, data: bytes | bytearray) -> None:
    """Write atomically: a temporary file in the same folder, renamed into place.

    A failure (a full disk, a read-only folder, an interrupt: SIGINT, or SIGTERM as the
    command line handles it) leaves any existing file untouched and no partial output
    behind; operating-system errors become a MocapError naming ``path``. Temporary files
    left by a writer that was killed (SIGKILL) are removed the next time the folder is
    written. ``"-"`` writes standard output. A URL is written in one upload
    (:func:`mocapcli.io.remote.write`: whole or not at all on object stores).
    """
    if remote.is_url(path):
        remote.write(str(path), data)
        return
    path = _local(path)
    if str(path) == STDIO:
        try:
            sys.stdout.buffer.write(data)
            sys.stdout.buffer.flush()
        except BrokenPipeError:
            raise                      # a closed reader (`| head`): the caller stops quietly
        except OSError as err:         # e.g. `-o - > /dev/full`
            raise MocapError(f"cannot write standard output: {os_reason(err)}") from None
        return
    check_writable(path)
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    remove_stale_temporaries(folder)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name[:_TMP_NAME_CHARS]}{_TMP_MARK}"
                                   f"{os.getpid()}-", suffix=".tmp", dir=folder)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException as err:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        if isinstance(err, OSError):
            raise MocapError(f"cannot write: {os_reason(err)}", path=str(path)) from None
        raise


def remove_stale_temporaries(folder: str | os.PathLike) -> list[str]:
    """Remove the temporary files in ``folder`` that :func:`write_bytes` left when its
    process was killed: those whose writer pid is not running, or that are older than
    STALE_AGE_SECONDS. Returns the names removed; errors are ignored (best effort).

    A folder shared by several machines sees other machines' pids as not running; their
    writes in progress could lose their temporary file, which makes that write fail, not
    produce a wrong file.
    """
    removed: list[str] = []
    for name, full, match in named_entries(folder, _TMP_PATTERN):
        if is_stale(int(match.group(1)), full):
            try:
                os.unlink(full)
                removed.append(name)
            except OSError:
                pass
    return removed


def named_entries(folder: str | os.PathLike, pattern: re.Pattern[str],
                  ) -> Iterator[tuple[str, str, re.Match[str]]]:
    """``(name, path, match)`` of the entries of ``folder`` whose names match
    ``pattern`` (none if the folder cannot be listed): the debris a writer or a run
    may have left there."""
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        match = pattern.match(name)
        if match is not None:
            yield name, os.path.join(folder, name), match


def older_than_stale(path: str | os.PathLike) -> bool:
    """Whether ``path`` was last changed more than STALE_AGE_SECONDS ago."""
    try:
        return time.time() - os.lstat(path).st_mtime > STALE_AGE_SECONDS
    except OSError:
        return False


def is_stale(pid: int, path: str | os.PathLike) -> bool:
    """Whether debris at ``path`` owned by process ``pid`` can be removed: the process is
    not running (and is not this one), or the debris is older than STALE_AGE_SECONDS."""
    if not os.path.lexists(path) or pid == os.getpid():
        return False
    return not pid_alive(pid) or older_than_stale(path)


def pid_alive(pid: int) -> bool:
    """Whether a process with this pid runs on this machine (a zombie, dead but not yet
    reaped by its parent, does not: it will write nothing more)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True                    # someone else's process
    except OSError:
        return False
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True                    # no /proc: kill(0) is all we know
    return state not in ("Z", "X")


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write UTF-8 text atomically with LF line endings (see :func:`write_bytes`)."""
    write_bytes(path, text.encode("utf-8"))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
