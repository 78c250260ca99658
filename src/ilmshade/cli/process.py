"""Settings of the command-line process, made before numpy loads (:mod:`ilmshade.cli` imports this first).

Each is a default: a value already in the environment wins. They apply to
the ``ilmshade`` process (and the workers it starts), never to programs that
import the library.

- ``NUMPY_MADVISE_HUGEPAGE=0``: numpy asks the kernel for transparent huge
  pages for every large array; the first touch of each then stalls while
  the kernel finds and zeroes 2 MB of contiguous memory. A command touches
  its arrays once (read, shade, write), so it never earns that back:
  ``ilmshade hillshade`` on 8000×8000 spent 0.8–1.2 s of system time with
  it and 0.4–0.5 s without.
- ``OPENBLAS_NUM_THREADS=1``: no command does linear algebra of any size,
  but numpy's OpenBLAS threads wake and spin when it loads, on cores the
  kernels need (0.1–0.2 s of CPU time per run).
"""

from __future__ import annotations

import os

#: The environment defaults of the command-line process.
DEFAULTS = {"NUMPY_MADVISE_HUGEPAGE": "0", "OPENBLAS_NUM_THREADS": "1"}

for _name, _value in DEFAULTS.items():
    os.environ.setdefault(_name, _value)
