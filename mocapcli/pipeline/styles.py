"""Learned style files to and from :class:`~mocapcli.ops.style.learn.LearnedStyle`
(:mod:`mocapcli.io.stylefile` moves the arrays; io may not import ops, this layer may)."""

from __future__ import annotations

from mocapcli.errors import MocapError
from mocapcli.io.stylefile import read_style_fields, write_style
from mocapcli.ops.style.learn import LearnedStyle, style_from_arrays

__all__ = ["read_learned_style", "write_learned_style"]


def read_learned_style(path: str) -> LearnedStyle:
    arrays, header = read_style_fields(path)
    try:
        return style_from_arrays(arrays, header)
    except MocapError as err:
        raise err.located(str(path)) from None


def write_learned_style(path: str, learned: LearnedStyle) -> None:
    write_style(path, learned.arrays(), learned.header)
