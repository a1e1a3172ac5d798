"""Files named by URL (``s3://``, ``gs://``, ``memory://``...), through fsspec.

A path that starts with ``PROTOCOL://`` (a protocol of two letters or more, so that a
Windows drive is never one) is a URL. ``file://PATH`` names the local ``PATH`` and is
read and written as that path, with every guarantee of a local file (atomic renames);
any other protocol goes through `fsspec <https://filesystem-spec.readthedocs.io>`_,
which is imported only when a URL is used: it is the optional extra ``mocapcli[remote]``
(and each store's own package, ``s3fs``, ``gcsfs``..., which fsspec names when missing).

Whole files are read into bytes and written from bytes (or from a local file), so the
parsers and writers of the io layer do not know where their bytes came from. Every
failure of the store (missing file, unknown protocol, missing package, network,
permissions) becomes a one-line :class:`~mocapcli.errors.MocapError` naming the URL.
A store's own exceptions have no common base class beyond ``Exception``, so that is what
is caught here, at this one boundary.
"""

from __future__ import annotations

import re
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from mocapcli.errors import MocapError

__all__ = ["is_url", "local_path", "join", "folder_url", "check_protocol", "read", "kind",
           "glob", "size", "write", "put", "remove", "INSTALL"]

#: What to install for URLs.
INSTALL = "pip install 'mocapcli[remote]'"
_URL = re.compile(r"^([A-Za-z][A-Za-z0-9+.-]+)://")
_FILE = "file://"
_GLOB_CHARS = re.compile(r"[*?\[]")


def is_url(text: object) -> bool:
    """Whether ``text`` is a URL read through fsspec (a protocol other than ``file``)."""
    if not isinstance(text, str):
        return False
    match = _URL.match(text)
    return match is not None and match.group(1).lower() != "file"


def local_path(text: str) -> str:
    """``text`` with a ``file://`` prefix removed (fsspec's reading: ``file:///a/b`` is
    ``/a/b`` and ``file://a/b`` the relative ``a/b``); any other text unchanged."""
    return text[len(_FILE):] if text[:len(_FILE)].lower() == _FILE else text


def _split(url: str) -> tuple[str, str]:
    match = _URL.match(url)
    assert match is not None, url
    return match.group(0), url[match.end():]


def folder_url(url: str) -> str:
    """A folder URL without trailing slashes (``memory://`` stays the store's root)."""
    head, body = _split(url)
    return head + body.rstrip("/")


def join(folder: str, rel: str) -> str:
    """The URL of ``rel`` (``/`` separators) inside the folder URL ``folder``."""
    folder = folder_url(folder)
    return folder + rel if folder.endswith("://") else f"{folder}/{rel}"


def _filesystem(url: str) -> tuple[Any, str]:
    """fsspec's file system for ``url`` and the path in it."""
    try:
        from fsspec.core import url_to_fs
    except ImportError:
        raise MocapError(f"URLs need fsspec, which is not installed: {INSTALL}",
                         path=url) from None
    try:
        return url_to_fs(url)
    except ImportError as err:       # a known protocol whose package is missing (s3fs)
        raise MocapError(f"{_first_line(err)} (for {_split(url)[0]} URLs)", path=url) from None
    except ValueError as err:        # "Protocol not known: foo"
        raise MocapError(f"unknown protocol ({_first_line(err)})", path=url) from None
    except Exception as err:  # noqa: BLE001 - the store's own errors, see the docstring
        raise MocapError(f"cannot open the store: {_describe(err)}", path=url) from None


def check_protocol(url: str) -> None:
    """Raise the MocapError reading or writing ``url`` would for a missing fsspec, an
    unknown protocol or a missing store package, before anything is computed."""
    _filesystem(url)


@contextmanager
def _store(url: str, doing: str) -> Iterator[None]:
    try:
        yield
    except MocapError:
        raise
    except FileNotFoundError:
        raise MocapError("no such file", path=url) from None
    except IsADirectoryError:
        raise MocapError("is a folder, not a file", path=url) from None
    except PermissionError:
        raise MocapError(f"cannot {doing}: permission denied", path=url) from None
    except Exception as err:  # noqa: BLE001 - the store's own errors, see the docstring
        raise MocapError(f"cannot {doing}: {_describe(err)}", path=url) from None


def read(url: str, limit: int | None = None) -> bytes:
    """The bytes of the file at ``url``; with ``limit``, at most ``limit + 1`` bytes are
    fetched (the caller refuses more than ``limit``)."""
    fs, path = _filesystem(url)
    with _store(url, "read"):
        if limit is not None:
            return bytes(fs.cat_file(path, start=0, end=limit + 1))
        return bytes(fs.cat_file(path))


def kind(url: str) -> str | None:
    """``"file"``, ``"folder"``, or None when nothing is at ``url``."""
    fs, path = _filesystem(url)
    with _store(url, "read"):
        if fs.isfile(path):
            return "file"
        if fs.isdir(path):
            return "folder"
    return None


def glob(pattern: str) -> list[str]:
    """The files matching the URL ``pattern`` (``*``, ``?``, ``[...]``; ``**`` as a whole
    path component recurses), sorted, as URLs written like the pattern. A pattern with
    no wildcard matches the file it names."""
    fs, path = _filesystem(pattern)
    head, body = _split(pattern)
    with _store(pattern, "list"):
        try:
            found = fs.glob(path, detail=True) if _GLOB_CHARS.search(path) else \
                ({path: fs.info(path)} if fs.isfile(path) else {})
        except NotImplementedError:
            raise MocapError(f"{head} URLs cannot be listed: name the files one by one",
                             path=pattern) from None
        except ValueError as err:          # fsspec's own pattern errors
            raise MocapError(f"bad pattern: {_first_line(err)}", path=pattern) from None
    names = sorted(name for name, info in found.items() if info.get("type") == "file")
    # fsspec's paths may hold a leading "/" the pattern did not (memory://a is "/a").
    if not body.startswith("/"):
        names = [name.lstrip("/") for name in names]
    return [head + name for name in names]


def size(url: str) -> int:
    """The size in bytes of the file at ``url``."""
    fs, path = _filesystem(url)
    with _store(url, "read"):
        return int(fs.size(path))


def write(url: str, data: bytes | bytearray) -> None:
    """Write ``data`` as the file at ``url``: one upload, which object stores (S3, GCS)
    make visible whole or not at all."""
    fs, path = _filesystem(url)
    with _store(url, "write"):
        fs.pipe_file(path, bytes(data))


def put(pairs: Sequence[tuple[str, str]]) -> None:
    """Upload local files: ``(local path, URL)`` pairs, in order, one upload each."""
    for local, url in pairs:
        fs, path = _filesystem(url)
        with _store(url, "write"):
            fs.put_file(local, path)


def remove(url: str) -> None:
    """Remove the file at ``url`` if there is one."""
    fs, path = _filesystem(url)
    with _store(url, "remove"):
        if fs.isfile(path):
            fs.rm_file(path)


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def _describe(err: BaseException) -> str:
    return f"{type(err).__name__}: {_first_line(err)}"
