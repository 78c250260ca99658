"""Checking an ESRI ASCII grid's text before GDAL's values are trusted.

GDAL's AAIGrid driver reads the values as one stream of numbers: a row with a
value too many or too few silently shifts every later row (the grid is
re-wrapped), a word where a number should be is read as 0, and ``1_000`` is read
as 1 (Python would read 1000: the file is refused instead, as a bad number). This module
reads the text once and refuses such a file, naming the line, the row and the
column. Rows written over several lines are fine when every row ends at the
end of a line and the total is ``nrows × ncols``.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import RasterReadError

#: Header keywords of ESRI ASCII grids as GDAL reads them (compared lower-case).
HEADER_KEYS = frozenset({"ncols", "nrows", "xllcorner", "xllcenter", "yllcorner", "yllcenter",
                         "cellsize", "dx", "dy", "nodata_value"})

_checked: dict = {}  # (path, size, mtime) of files already found good


def _first_bad(tokens) -> int:
    for i, token in enumerate(tokens):
        if b"_" in token:
            return i
        try:
            float(token)
        except ValueError:
            return i
    return -1  # pragma: no cover - numpy refused what float accepts


def check_ascii_grid(path, *, rows: int, cols: int) -> None:
    """Refuse an ESRI ASCII grid whose data lines do not hold ``rows`` × ``cols`` numbers, row by row.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.asc`` file (a local file).
    rows, cols : int
        ``nrows`` and ``ncols`` of its header (as GDAL read them).

    Raises
    ------
    RasterReadError
        A row with more or fewer than ``cols`` values, a value that is not a
        number, fewer rows than ``rows`` or values beyond them.

    Examples
    --------
    >>> import os, tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     path = os.path.join(d, "dem.asc")
    ...     with open(path, "w") as f:
    ...         _ = f.write("ncols 2\\nnrows 2\\nxllcorner 0\\nyllcorner 0\\ncellsize 1\\n1 2\\n3 4 5\\n")
    ...     check_ascii_grid(path, rows=2, cols=2)
    Traceback (most recent call last):
    ...
    ilmshade.errors.RasterReadError: ...dem.asc: row 2 has 3 values, but ncols is 2 (line 7)
    """
    name = os.fspath(path)
    try:
        st = os.stat(name)
    except OSError:
        return  # GDAL opened it; whatever this is, GDAL's error will say
    key = (os.path.abspath(name), st.st_size, st.st_mtime_ns, rows, cols)
    if key in _checked:
        return

    def fail(text):
        raise RasterReadError(f"{name}: {text}")

    row, filled, first_line, by_rows = 1, 0, 0, None
    in_header = True
    with open(name, "rb") as f:
        for lineno, line in enumerate(f, start=1):
            tokens = line.split()
            if not tokens:
                continue
            if in_header:
                if tokens[0].decode("latin-1").lower() in HEADER_KEYS:
                    continue
                in_header = False
            n = len(tokens)
            if row > rows:
                fail(f"line {lineno}: more values than nrows × ncols ({rows} × {cols})")
            try:
                if b"_" in line:  # Python reads 1_000 as 1000, GDAL as 1: neither is the file's number
                    raise ValueError
                np.array(tokens).astype(np.float64)
            except ValueError:
                i = _first_bad(tokens)
                token = tokens[i].decode("latin-1")
                fail(f"line {lineno}, row {row}, column {filled + i + 1}: {token!r} is not a number")
            if by_rows is None:
                by_rows = n >= cols  # one row per line, or rows wrapped over several lines
            if by_rows or n > cols:
                if n != cols or filled:
                    fail(f"row {row} has {n} values, but ncols is {cols} (line {lineno})")
                row += 1
                continue
            if not filled:
                first_line = lineno
            filled += n
            if filled > cols:
                fail(f"line {lineno}: row {row}, written over lines {first_line}..{lineno}, has {filled} "
                     f"values, but ncols is {cols}")
            if filled == cols:
                row, filled = row + 1, 0
    if filled:
        fail(f"row {row} has only {filled} values, but ncols is {cols} (the file ends)")
    if row - 1 < rows:
        fail(f"{row - 1} rows of data, but nrows is {rows}; the file may be truncated")
    _checked[key] = True
