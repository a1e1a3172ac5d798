"""Data files that are not YAML, read for ``data`` parameters that name a format.

A :class:`~mocapcli.ops.params.Param` of kind ``data`` takes its value from a YAML
file unless it names a ``file_format``: then the command line's option and the
pipeline's value are the path of a file in that format, read here (ops never open
files) into the value the parameter's ``parse`` takes. Both front ends call
:func:`read_data_file`, so they read the same thing.

========================= ============================================================
``file_format``           reads
========================= ============================================================
``asf-limits``            an ASF skeleton's per-DOF ``limits``
                          (:func:`mocapcli.io.acclaim.read_limits`): a tuple of
                          :class:`~mocapcli.core.limits.DofLimit`
========================= ============================================================
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from typing import Any

from mocapcli.io import acclaim
from mocapcli.io.files import read_bytes

__all__ = ["READERS", "read_data_file"]

#: Reader of each ``file_format``: path -> value.
READERS: dict[str, Callable[[str], Any]] = {
    "asf-limits": acclaim.read_limits,
}


def read_data_file(file_format: str, path: str) -> tuple[Any, str]:
    """The value of a data file and the sha256 of its bytes (for a run's manifest)."""
    value = READERS[file_format](path)
    return value, hashlib.sha256(read_bytes(path)).hexdigest()
