"""File access for the io layer: decoding, standard streams and atomic writes."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

from mocapcli.errors import MocapError

__all__ = ["read_text", "read_bytes", "read_limited", "decode_text", "write_text", "write_bytes",
           "check_writable", "STDIO"]

#: The path that means standard input or output.
STDIO = "-"


def read_bytes(path: str | os.PathLike) -> bytes:
    """Bytes of a file, or of standard input for ``"-"``; missing files raise MocapError."""
    if str(path) == STDIO:
        return sys.stdin.buffer.read()
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise MocapError("no such file", path=str(path)) from None
    except IsADirectoryError:
        raise MocapError("is a directory, not a file", path=str(path)) from None
    except PermissionError:
        raise MocapError("permission denied", path=str(path)) from None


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
    return decode_text(read_bytes(path))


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
