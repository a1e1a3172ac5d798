"""Motion graphs (Kovar, Gleicher & Pighin 2002): build a graph from a library, walk it.

One concern per module: :mod:`.model` (the graph as plain data).
"""
