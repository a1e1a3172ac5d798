"""Injected faults for the tests of writes (tests/io/test_files.py, tests/test_faults.py)."""

from __future__ import annotations

import errno
import os


class FullDisk:
    """A file over a real descriptor whose writes fail as on a full disk (ENOSPC).

    Patch ``os.fdopen`` in :mod:`mocapcli.io.files` with ``lambda fd, mode: FullDisk(fd)``:
    the temporary file exists, as on a real disk, and its first write fails.
    """

    def __init__(self, fd: int):
        self.fd = fd

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        os.close(self.fd)

    def write(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
