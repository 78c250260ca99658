"""Kernels: plain arrays and scalars in, arrays out; no metadata objects.

- :mod:`ilmshade.kernels.reference` — the plain numpy reference of the ILM,
  obvious and vectorised: the oracle the tests hold every fast path to.
- :mod:`ilmshade.kernels.ilm_numba` — the numba parallel kernel, the default.
- :mod:`ilmshade.kernels.jit` — the one place JIT options are set.
"""

#: Grid steps (drow, dcol) of the paper's directions, in SPEC §2 order.
STEPS_8 = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))
STEPS_4 = ((0, 1), (1, 0), (0, -1), (-1, 0))
