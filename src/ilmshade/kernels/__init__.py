"""Kernels: plain arrays and scalars in, arrays out; no metadata objects.

- :mod:`ilmshade.kernels.reference` — the plain numpy reference of the ray
  kernels (the ILM and its variants, sky-view factor, openness), obvious and
  vectorised: the oracle the tests hold every fast path to.
- :mod:`ilmshade.kernels.ilm_numba` — the numba parallel ray kernels (one
  direction at a time, and opposite grid directions walked together), the default.
- :mod:`ilmshade.kernels.horn` — Horn's (and Zevenbergen–Thorne's) gradient and
  Lambert with gdaldem's light modes and edges in numpy (the reference),
  :mod:`ilmshade.kernels.horn_numba` — the same as one numba pass.
- :mod:`ilmshade.kernels.bytes_numba` — intensities to gdaldem's bytes.
- :mod:`ilmshade.kernels.driver` — a plan of rays in, the ray kernels' product out: which
  kernel runs, in bands of how many rows, skipping, threads.
- :mod:`ilmshade.kernels.jit` — the one place JIT options are set.
"""

import enum


class Mode(enum.IntEnum):
    """What the ray kernels measure; the numba kernels take it as a plain ``int``.

    The ILM modes (height and angle rules, SPEC §2) weigh each sample; the
    horizon modes take the steepest sample of each ray (:mod:`ilmshade.horizon`).
    """

    HEIGHT = 0  #: the ILM, condition (b) by height (the paper's)
    ANGLE = 1  #: the ILM, condition (b) by the horizon angle
    SKY_VIEW = 2  #: the sky-view factor
    OPENNESS = 3  #: positive openness, degrees
    HORIZONS = 4  #: both the sky-view factor and openness, from one walk of the rays

    @property
    def is_ilm(self) -> bool:
        """Whether this is one of the ILM's rules (samples weighted, cells may be skipped)."""
        return self <= Mode.ANGLE


#: Grid steps (drow, dcol) of the paper's directions, in SPEC §2 order.
STEPS_8 = ((0, 1), (1, 1), (1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1))
STEPS_4 = ((0, 1), (1, 0), (0, -1), (-1, 0))

#: The angle rule counts a level whose elevation angle's tangent is within this
#: share of the horizon's as on the horizon: a uniform slope's levels are
#: mathematically tied, and rounding (which differs between float32 and float64,
#: and between ways of computing a distance) must not decide which of them count.
HORIZON_TOLERANCE = 1e-5
