"""Exceptions that ilmshade raises for bad input.

Every error a user can cause is a :class:`ValueError` (or :class:`TypeError`)
whose message names what is wrong and how to fix it; the command line prints
that message as one line and exits non-zero.
"""

from __future__ import annotations


class IlmshadeError(ValueError):
    """Base class of the errors ilmshade raises for bad input or bad files."""


class RasterReadError(IlmshadeError):
    """A file is missing, unreadable, not a raster, or not a usable heightmap."""


class RasterTooLargeError(IlmshadeError):
    """A raster would not fit in memory (or its header claims absurd dimensions)."""


class OutputError(IlmshadeError):
    """An output path cannot be written (missing folder, existing file, bad format)."""
