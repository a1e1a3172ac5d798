"""Motion graphs to and from files: :mod:`mocapcli.io.graphfile`'s stored fields made into
a :class:`~mocapcli.ops.graph.model.MotionGraph` (io may not import ops; this layer may)."""

from __future__ import annotations

from mocapcli.errors import MocapError
from mocapcli.io.files import read_bytes
from mocapcli.io.graphfile import graph_bytes, graph_fields, not_a_graph, write_graph
from mocapcli.ops.graph.model import MotionGraph

__all__ = ["graph_from_bytes", "read_graph", "write_graph", "graph_bytes"]


def graph_from_bytes(data: bytes, *, source: str | None = None) -> MotionGraph:
    """The graph stored in ``data``; MocapError naming ``source`` if it is not one."""
    fields = graph_fields(data, source=source)
    try:
        return MotionGraph(**fields)
    except MocapError as err:
        raise not_a_graph(f"inconsistent: {err.message}", source) from None


def read_graph(path: str) -> MotionGraph:
    """The graph in the file at ``path``."""
    return graph_from_bytes(read_bytes(path), source=str(path))
