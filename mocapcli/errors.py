"""Errors raised by the mocapcli library.

Every error a user can cause is a :class:`MocapError`. Its message is one line and,
where a file is involved, starts with ``PATH:LINE:`` so that editors and CI logs can
jump to it. The command line turns these into ``error: ...`` on stderr and exit code
2 in one place (``mocapcli.cli``); a :class:`CheckFailed` becomes exit code 1.
"""

from __future__ import annotations


class MocapError(Exception):
    """Base class of every user-facing error (bad input, bad parameters)."""

    def __init__(self, message: str, *, path: str | None = None, line: int | None = None,
                 key: str | None = None):
        super().__init__(message)
        self.message = message
        self.path = path
        self.line = line
        #: Where in a structured value (a keys file, an edit, a joint map) the problem
        #: is, as a key path (``.keys[2].joint``, ``.footprints[0]``), so that a caller
        #: that read the value from a file can find its line without parsing the message.
        self.key = key

    def located(self, path: str | None = None, line: int | None = None) -> MocapError:
        """Return the same error with a path (and line) filled in where missing."""
        err = type(self).__new__(type(self))
        MocapError.__init__(
            err,
            self.message,
            path=self.path if self.path is not None else path,
            line=self.line if self.line is not None else line,
            key=self.key,
        )
        err.__dict__.update({k: v for k, v in self.__dict__.items() if k not in err.__dict__})
        return err

    def __str__(self) -> str:
        where = ""
        if self.path is not None:
            where = f"{self.path}:{self.line}: " if self.line is not None else f"{self.path}: "
        return where + self.message


class BvhError(MocapError):
    """A BVH file cannot be read (syntax, counts, numbers)."""


class GltfError(MocapError):
    """A glTF or GLB file cannot be read (container, JSON pointer of the bad object)."""


class SpecError(MocapError):
    """A pipeline spec or an edit/keys YAML file is invalid."""


class MotionError(MocapError):
    """Motion data or operation parameters are invalid (unknown joint, mismatched skeletons...)."""


class CheckFailed(MocapError):
    """The command ran, but the check it was asked to make failed (exit code 1)."""

    def __init__(self, message: str, *, report: object = None, **kwargs):
        super().__init__(message, **kwargs)
        self.report = report
