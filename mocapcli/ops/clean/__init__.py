"""Motion clean-up filters (issue 18): each filter is its own operation and module.

:mod:`.rootmotion` (start position, heading and the root-motion track), :mod:`.loop`
(the best loop window, with its seam blended) and :mod:`.reduce` (the fewest keys within a
tolerance). The ``clean`` command that composes the filters is built elsewhere.
"""
