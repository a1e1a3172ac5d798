"""URL names (mocapcli.io.remote): what is a URL, file:// paths, joining, globbing."""

from __future__ import annotations

import fsspec  # in the test extra: a missing install fails here, it does not skip
import pytest

from mocapcli.errors import MocapError
from mocapcli.io import files, remote


@pytest.fixture
def memfs():
    from fsspec.implementations.memory import MemoryFileSystem

    MemoryFileSystem.store.clear()
    yield fsspec.filesystem("memory")
    MemoryFileSystem.store.clear()


@pytest.mark.parametrize(("text", "url"), [
    ("s3://bucket/a.bvh", True), ("memory://x", True), ("gs://b/c/*.bvh", True),
    ("file:///tmp/a.bvh", False),            # a local path
    ("C://data/a.bvh", False),               # a Windows drive, not a protocol
    ("clips/a.bvh", False), ("a://b", False), ("", False), ("-", False),
])
def test_what_is_a_url(text, url):
    assert remote.is_url(text) is url


def test_file_urls_name_local_paths():
    assert remote.local_path("file:///tmp/a.bvh") == "/tmp/a.bvh"
    assert remote.local_path("FILE://clips/a.bvh") == "clips/a.bvh"
    assert remote.local_path("clips/a.bvh") == "clips/a.bvh"


def test_join_and_folders():
    assert remote.join("memory://out/", "c0/a.bvh") == "memory://out/c0/a.bvh"
    assert remote.join("memory://", "a.bvh") == "memory://a.bvh"
    assert remote.folder_url("s3://b/out///") == "s3://b/out"
    assert remote.folder_url("s3://") == "s3://"


def test_glob_names_urls_as_the_pattern_does(memfs):
    for name in ("/lib/a.bvh", "/lib/sub/b.bvh", "/lib/sub/c.txt"):
        memfs.pipe_file(name, b"x")
    memfs.mkdir("/lib/folder.bvh")
    assert remote.glob("memory://lib/**/*.bvh") == ["memory://lib/a.bvh",
                                                    "memory://lib/sub/b.bvh"]
    assert remote.glob("memory://lib/a.bvh") == ["memory://lib/a.bvh"]
    assert remote.glob("memory://lib/none.bvh") == []
    with pytest.raises(MocapError, match=r"^memory://lib/\*\*\.bvh: bad pattern: "):
        remote.glob("memory://lib/**.bvh")


def test_io_files_reads_and_writes_urls(memfs, tmp_path):
    files.write_bytes("memory://o/a.bin", b"abc")
    assert files.read_bytes("memory://o/a.bin") == b"abc"
    with pytest.raises(MocapError, match="^memory://o/a.bin: larger than 0 KiB"):
        files.read_limited("memory://o/a.bin", 2)
    with pytest.raises(MocapError, match="^memory://o/none: no such file$"):
        files.read_bytes("memory://o/none")
    files.write_bytes(f"file://{tmp_path}/b.bin", b"local")
    assert (tmp_path / "b.bin").read_bytes() == b"local"
    assert files.read_bytes(f"file://{tmp_path}/b.bin") == b"local"
