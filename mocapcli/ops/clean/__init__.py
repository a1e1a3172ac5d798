"""Clean-up filters for recorded motion (issue 18): each filter is its own operation and module.

:mod:`.feet` removes foot skating (``fix-feet``; Kovar, Schreiner & Gleicher 2002),
:mod:`.rootmotion` sets the start position and heading and makes the root-motion track,
:mod:`.loop` finds the best loop window and blends its seam, and :mod:`.reduce` keeps the
fewest keys within a tolerance.
"""
