"""Clean-up filters for recorded motion: each one a separate operation.

:mod:`.feet` removes foot skating (``fix-feet``; Kovar, Schreiner & Gleicher 2002).
"""
