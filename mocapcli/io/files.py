"""File access for the io layer: decoding, standard streams and atomic writes."""

from __future__ import annotations

import os
import stat
import sys
import tempfile
from pathlib import Path
from typing import BinaryIO

from mocapcli.errors import MocapError

__all__ = ["read_text", "read_bytes", "read_limited", "decode_text", "write_text", "write_bytes",
           "check_writable", "STDIO", "MAX_STREAM_BYTES"]

#: The path that means standard input or output.
STDIO = "-"


#: The most read from a file that is not a regular file (standard input, a pipe, a
#: FIFO, a device): its size is not known before reading, and ``/dev/zero`` never ends.
MAX_STREAM_BYTES = 1 << 30
_READ_CHUNK = 1 << 20


def read_bytes(path: str | os.PathLike, *, text: bool = False) -> bytes:
    """Bytes of a file, or of standard input for ``"-"``; missing files raise MocapError.

    A regular file is read whole (its size is what was written). Anything else is read
    in chunks and refused beyond :data:`MAX_STREAM_BYTES`; with ``text=True`` reading
    also stops after the first chunk holding a NUL byte, which no text file has (the
    caller reports it, with the chunk to locate it).
    """
    name = "<stdin>" if str(path) == STDIO else str(path)
    try:
        if str(path) == STDIO:
            return _read_stream(sys.stdin.buffer, name, text)
        with open(path, "rb") as fh:
            if stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
                return fh.read()
            return _read_stream(fh, name, text)
    except FileNotFoundError:
        raise MocapError("no such file", path=str(path)) from None
    except IsADirectoryError:
        raise MocapError("is a directory, not a file", path=str(path)) from None
    except PermissionError:
        raise MocapError("permission denied", path=str(path)) from None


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
    try:
        if str(path) == STDIO:
            data = sys.stdin.buffer.read(limit + 1)
        else:
            with open(path, "rb") as fh:
                data = fh.read(limit + 1)
    except FileNotFoundError:
        raise MocapError("no such file", path=str(path)) from None
    except IsADirectoryError:
        raise MocapError("is a directory, not a file", path=str(path)) from None
    except PermissionError:
        raise MocapError("permission denied", path=str(path)) from None
    if len(data) > limit:
        raise MocapError(f"larger than {limit // 1024} KiB; {what} this big is refused",
                         path=name)
    return data


def read_text(path: str | os.PathLike) -> str:
    """Text of a file: UTF-8, falling back to Latin-1 (old exporters write it)."""
    return decode_text(read_bytes(path, text=True))


def decode_text(data: bytes) -> str:
    """Bytes of a text file as text: UTF-8, falling back to Latin-1."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        return data.decode("latin-1")


def check_writable(path: str | os.PathLike) -> None:
    """Raise the MocapError :func:`write_bytes` would, before anything is computed or
    written: the folder must exist and the path must not be a folder. A command with
    several outputs checks them all first, so a bad one leaves none written."""
    if str(path) == STDIO:
        return
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    if not folder.is_dir():
        raise MocapError("output folder does not exist", path=str(folder))
    if target.is_dir():
        raise MocapError("is a directory, not a file", path=str(path))


def write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write atomically: a temporary file in the same folder, renamed into place.

    A failure leaves any existing file untouched and no partial output behind.
    ``"-"`` writes standard output.
    """
    if str(path) == STDIO:
        sys.stdout.buffer.write(data)
        sys.stdout.buffer.flush()
        return
    check_writable(path)
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write UTF-8 text atomically with LF line endings (see :func:`write_bytes`)."""
    write_bytes(path, text.encode("utf-8"))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
