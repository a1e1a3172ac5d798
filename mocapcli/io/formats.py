"""The one table of motion file formats: how each is recognised, read and written.

Every command and every pipeline input reads through :func:`read_motion`, every
command's output goes through :func:`write_motion`. A format is chosen by the given
name (``--format``, ``--input-format``), else by the path's suffix, else (standard
input, an unknown suffix) by the file's first bytes, else it is BVH.

Adding a format is one :class:`Format` entry in :data:`TABLE`: its name, suffixes, a
test of its first bytes, and its reader and writer (functions of the io layer).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

from mocapcli.core.motion import Motion
from mocapcli.errors import MocapError
from mocapcli.io import acclaim, bvh, gltf, readback
from mocapcli.io.export import motion_buffer
from mocapcli.io.files import STDIO, check_writable, decode_text, read_bytes, write_bytes

__all__ = ["Format", "ReadOptions", "WriteOptions", "TABLE", "NAMES", "READABLE", "WRITABLE",
           "format_named", "input_format", "output_format", "read_motion", "parse_motion",
           "output_files", "write_motion"]


@dataclass(frozen=True)
class ReadOptions:
    """What a reader may need beyond the file: how non-root position channels are
    read (formats that store channels without saying), and a companion file (the AMC
    of an ASF, or the ASF of an AMC)."""

    nonroot_positions: str = "replace"
    companion: str | None = None
    #: The animation of a glTF file with several (its name, or its index as text).
    animation: str | None = None


@dataclass(frozen=True)
class WriteOptions:
    precision: int = bvh.DEFAULT_PRECISION
    positions: bool = False
    nonroot_positions: str = "replace"


#: ``parse(data, source, options) -> Motion``: a reader of one file's bytes.
Parse = Callable[[bytes, str, ReadOptions], Motion]
#: ``read(path, options) -> Motion``: a reader that opens files itself (several files).
Read = Callable[[str, ReadOptions], Motion]
#: What a write makes: ``(path, contents)`` per file.
FileList = list[tuple[str, bytes | bytearray]]
#: ``files(motion, path, options) -> [(path, bytes), ...]``: everything a write makes.
Files = Callable[[Motion, str, WriteOptions], FileList]


@dataclass(frozen=True)
class Format:
    """One entry of :data:`TABLE`.

    ``parse`` reads a file's bytes (it is what pipeline inputs and standard input use);
    ``read`` (optional) reads from a path, for formats made of several files; without
    it, reading a path is ``parse`` of its bytes. ``sniff`` tells the format from the
    first bytes of a file whose name does not.
    """

    name: str
    suffixes: tuple[str, ...]
    parse: Parse | None
    files: Files | None
    sniff: Callable[[bytes], bool]
    read: Read | None = None
    description: str = ""


def _bytes_writer(fmt: str) -> Files:
    def files(motion: Motion, path: str, options: WriteOptions) -> FileList:
        # The buffer as built (a BVH bytearray is not copied: peak memory).
        return [(path, motion_buffer(motion, fmt, precision=options.precision,
                                     positions=options.positions,
                                     nonroot_positions=options.nonroot_positions))]
    return files


def _parse_bvh(data: bytes, source: str, options: ReadOptions) -> Motion:
    return bvh.parse_bvh(decode_text(data), nonroot_positions=options.nonroot_positions,
                         source=source)


def _read_bvh(path: str, options: ReadOptions) -> Motion:
    return bvh.read_bvh(path, nonroot_positions=options.nonroot_positions)


def _table_reader(parse: Callable[..., Motion]) -> Parse:
    def reader(data: bytes, source: str, options: ReadOptions) -> Motion:
        return parse(data, source, nonroot_positions=options.nonroot_positions)
    return reader


def _read_asf(path: str, options: ReadOptions) -> Motion:
    return acclaim.read_acclaim(path, options.companion)[0]


def _read_amc(path: str, options: ReadOptions) -> Motion:
    asf = options.companion or (acclaim.asf_path_for(path) if path != STDIO else None)
    if asf is None:
        raise MocapError("no ASF skeleton found for this AMC: put its .asf beside it "
                         "(02.asf for 02_01.amc) or read the ASF with --amc", path=path)
    return acclaim.read_acclaim(asf, path)[0]


def _acclaim_files(motion: Motion, path: str, options: WriteOptions) -> FileList:
    if options.positions:
        raise MocapError("--positions needs a csv, json or npz output, not asf/amc")
    asf_path = os.path.splitext(path)[0] + ".asf"
    return acclaim.acclaim_files(motion, asf_path, precision=options.precision,
                                 nonroot_positions=options.nonroot_positions)


def _animation(options: ReadOptions) -> str | int | None:
    a = options.animation
    return int(a) if a is not None and a.isdigit() else a


def _parse_gltf(data: bytes, source: str, options: ReadOptions) -> Motion:
    return gltf.parse_gltf(data, animation=_animation(options), source=source,
                           base=None if source == STDIO else os.path.dirname(source))


def _read_gltf(path: str, options: ReadOptions) -> Motion:
    return gltf.read_gltf(path, animation=_animation(options))


def _gltf_files(motion: Motion, path: str, options: WriteOptions) -> FileList:
    if options.positions:
        raise MocapError("--positions needs a csv, json or npz output, not glTF")
    return [(path, gltf.gltf_bytes(motion, binary=not path.lower().endswith(".gltf")))]


def _is_gltf_json(data: bytes) -> bool:
    head = _head(data)
    return head.startswith(b"{") and b'"asset"' in head and b'"nodes"' in data[:1 << 20]


def _head(data: bytes) -> bytes:
    return data[:4096].lstrip(b"\xef\xbb\xbf \t\r\n")


#: Every motion format, in the order they are tried when sniffing. BVH is the fallback.
TABLE: tuple[Format, ...] = (
    Format("bvh", (".bvh",), _parse_bvh, _bytes_writer("bvh"),
           lambda d: _head(d)[:9].upper() == b"HIERARCHY", _read_bvh,
           "Biovision hierarchy: channels as text"),
    Format("npz", (".npz",), _table_reader(readback.parse_npz), _bytes_writer("npz"),
           lambda d: d.startswith(b"PK\x03\x04"), None,
           "numpy arrays: local quaternions and translations, exact"),
    Format("csv", (".csv",), _table_reader(readback.parse_csv), _bytes_writer("csv"),
           lambda d: _head(d).startswith((readback.CSV_META_PREFIX.encode(), b"frame,time")),
           None, "BVH channels as a table, the skeleton in its first line"),
    Format("glb", (".glb",), _parse_gltf, _gltf_files, lambda d: d[:4] == b"glTF",
           _read_gltf, "glTF 2.0 binary: a skin's joints and one animation (metres, Y up)"),
    Format("gltf", (".gltf",), _parse_gltf, _gltf_files, _is_gltf_json, _read_gltf,
           "glTF 2.0 JSON (buffers embedded when written, or beside the file)"),
    Format("json", (".json",), _table_reader(readback.parse_json), _bytes_writer("json"),
           lambda d: _head(d).startswith(b"{"), None, "BVH channels and the skeleton"),
    Format("asf", (".asf",), None, _acclaim_files,
           lambda d: b":bonedata" in d[:65536].lower(), _read_asf,
           "Acclaim skeleton (with --amc: its motion); writes the .amc beside it"),
    Format("amc", (".amc",), None, _acclaim_files,
           lambda d: b":fully-specified" in d[:4096].lower(), _read_amc,
           "Acclaim motion; its skeleton is the .asf beside it; writes both"),
)
_BY_NAME = {f.name: f for f in TABLE}
NAMES = tuple(_BY_NAME)
READABLE = tuple(f.name for f in TABLE if f.parse is not None or f.read is not None)
WRITABLE = tuple(f.name for f in TABLE if f.files is not None)


def format_named(name: str) -> Format:
    try:
        return _BY_NAME[name.lower()]
    except KeyError:
        raise MocapError(f"unknown format {name!r}: use one of {', '.join(NAMES)}") from None


def _by_suffix(path: str) -> Format | None:
    low = str(path).lower()
    for f in TABLE:
        if low.endswith(f.suffixes):
            return f
    return None


def input_format(path: str, data: bytes | None = None, given: str | None = None) -> Format:
    """The format to read ``path`` (whose first bytes are ``data``, if known) with.

    Examples
    --------
    >>> from mocapcli.io.formats import input_format
    >>> input_format("walk.NPZ").name, input_format("-", b"PK\x03\x04...").name
    ('npz', 'npz')
    >>> input_format("02_01.amc").name, input_format("clip.txt", b"junk").name
    ('amc', 'bvh')
    """
    if given:
        return format_named(given)
    fmt = _by_suffix(path)
    if fmt is None and data is not None:
        fmt = next((f for f in TABLE if f.sniff(data)), None)
    return fmt or _BY_NAME["bvh"]


def output_format(path: str, given: str | None = None) -> Format:
    """The format to write ``path`` in: ``given``, else the suffix; ``-`` is BVH."""
    fmt: Format | None
    if given:
        fmt = format_named(given)
    else:
        fmt = _by_suffix(path)
        if fmt is None and str(path) == STDIO:
            fmt = _BY_NAME["bvh"]
    if fmt is None:
        raise MocapError(f"cannot tell the format from {path!r}: use a suffix "
                         f"({', '.join(s for f in TABLE for s in f.suffixes)}) or --format")
    if fmt.files is None:
        raise MocapError(f"{fmt.name} cannot be written")
    return fmt


def parse_motion(data: bytes, source: str, *, fmt: str | None = None,
                 options: ReadOptions = ReadOptions(), path: str | None = None) -> Motion:
    """A motion from a file's bytes (pipeline inputs, remote files). Formats made of
    several files are read from ``path`` (their companions found beside it)."""
    f = input_format(path or source, data, fmt)
    if f.parse is not None:
        return f.parse(data, source, options)
    if path is None or f.read is None:
        raise MocapError(f"{f.name} files can only be read from a local path", path=source)
    try:
        return f.read(path, options)
    except MocapError as err:
        raise err.located(source) from None


def read_motion(path: str, *, fmt: str | None = None,
                options: ReadOptions = ReadOptions()) -> Motion:
    """Read a motion file (``"-"``: standard input) in the given or recognised format."""
    f = input_format(path, None, fmt)
    if fmt is None and _by_suffix(path) is None:
        # No name to go by: read the bytes and look at them. A stream is read as text
        # would be (it stops at the first chunk with a NUL: /dev/zero ends at once),
        # so binary formats on standard input need --input-format.
        data = read_bytes(path, text=True)
        source = "<stdin>" if path == STDIO else str(path)
        return parse_motion(data, source, options=options,
                            path=None if path == STDIO else path)
    if f.read is not None:
        return f.read(path, options)
    assert f.parse is not None
    return f.parse(read_bytes(path), "<stdin>" if path == STDIO else str(path), options)


def output_files(motion: Motion, path: str, *, fmt: str | None = None,
                 options: WriteOptions = WriteOptions()) -> FileList:
    """Every ``(path, bytes)`` that writing ``motion`` to ``path`` makes (errors name
    ``path``)."""
    f = output_format(path, fmt)
    assert f.files is not None
    try:
        return f.files(motion, path, options)
    except MocapError as err:
        raise err.located(path) from None


def write_motion(motion: Motion, path: str, *, fmt: str | None = None,
                 options: WriteOptions = WriteOptions()) -> list[str]:
    """Write ``motion`` (every file of its format, each atomically; all paths are
    checked first, so a bad one leaves none written); the paths written."""
    files = output_files(motion, path, fmt=fmt, options=options)
    for out, _ in files:
        check_writable(out)
    for out, data in files:
        write_bytes(out, data)
    return [out for out, _ in files]
