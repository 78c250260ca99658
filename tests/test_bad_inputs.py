"""Every bad option and input is refused with one line, before any work, leaving nothing behind.

One table of cases (issue 11, classes 6-10): each runs a command against a
folder holding an input DEM and an existing output, and must fail cleanly
(:func:`faultkit.assert_clean_failure`: non-zero exit, exactly one line on
stderr starting ``Error:``, no file or temporary file left, the existing
output byte-identical). Cases run in-process through click's runner (an
exception escaping the command counts as a traceback) unless they need a
real process (the dask scheduler, signals).
"""

from __future__ import annotations

import os
import resource
import signal
import time
import traceback

import numpy as np
import pytest
import rasterio
from affine import Affine
from click.testing import CliRunner
from PIL import Image

from faultkit import assert_clean_failure, run_cli, snapshot
from ilmshade.cli import main

DEM = "dem.tif"
OUT = "out.tif"

# (id, argv, env, how): how is "cli" (CliRunner) or "process" (a real ilmshade process).
# In argv, {d} is the case's folder.
CASES = [
    # inputs and outputs
    ("missing-input", ["shade", "{d}/nope.tif", "{d}/new.tif"], None, "cli"),
    ("folder-input", ["shade", "{d}/sub", "{d}/new.tif"], None, "cli"),
    ("not-a-raster", ["shade", "{d}/notes.txt", "{d}/new.tif"], None, "cli"),
    ("output-exists", ["shade", "{d}/dem.tif", "{d}/out.tif"], None, "cli"),
    ("output-folder-missing", ["shade", "{d}/dem.tif", "{d}/nope/new.tif"], None, "cli"),
    ("output-not-writable", ["shade", "{d}/dem.tif", "/proc/ilmshade-new.tif"], None, "cli"),
    ("output-under-a-file", ["shade", "{d}/dem.tif", "{d}/notes.txt/new.tif"], None, "cli"),
    ("output-is-input", ["shade", "{d}/dem.tif", "{d}/dem.tif", "--overwrite"], None, "cli"),
    ("output-format", ["shade", "{d}/dem.tif", "{d}/new.obj"], None, "cli"),
    ("output-format-vrt", ["hillshade", "{d}/dem.tif", "{d}/new.vrt"], None, "cli"),
    ("png-float32", ["shade", "{d}/dem.tif", "{d}/new.png", "--output-type", "float32"], None, "cli"),
    ("jpg-float32", ["hillshade", "{d}/dem.tif", "{d}/new.jpg", "--output-type", "float32"], None, "cli"),
    ("output-is-folder", ["shade", "{d}/dem.tif", "{d}/sub"], None, "cli"),
    ("info-missing", ["info", "{d}/nope.tif"], None, "cli"),
    # click usage errors: one line too
    ("unknown-option", ["shade", "{d}/dem.tif", "{d}/new.tif", "--frobnicate"], None, "cli"),
    ("unknown-command", ["frobnicate"], None, "cli"),
    ("missing-argument", ["shade", "{d}/dem.tif"], None, "cli"),
    ("no-arguments", ["shade"], None, "cli"),
    ("extra-argument", ["shade", "{d}/dem.tif", "{d}/new.tif", "{d}/x.tif"], None, "cli"),
    ("option-needs-value", ["shade", "{d}/dem.tif", "{d}/new.tif", "-z"], None, "cli"),
    # gdaldem's light modes, -alg and edges
    ("alg-foo", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-alg", "Foo"], None, "cli"),
    ("alg-foo-shade", ["shade", "{d}/dem.tif", "{d}/new.tif", "-alg", "Foo"], None, "cli"),
    ("two-modes", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-combined", "-igor"], None, "cli"),
    ("three-modes-shade", ["shade", "{d}/dem.tif", "{d}/new.tif", "-multidirectional", "--combined", "-igor"],
     None, "cli"),
    ("multidirectional-with-az", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-multidirectional", "-az", "100"],
     None, "cli"),
    ("igor-with-alt", ["shade", "{d}/dem.tif", "{d}/new.tif", "-igor", "-alt", "30"], None, "cli"),
    ("edges-bad", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "--edges", "nearest"], None, "cli"),
    ("compute-edges-and-edges-nodata", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-compute_edges", "--edges",
                                        "nodata"], None, "cli"),
    ("modes-streamed", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-combined", "-igor", "--chunks", "16"],
     None, "cli"),
    # gdaldem-style options ilmshade does not take: named whole
    ("gdaldem-of-elsewhere", ["render", "{d}/dem.tif", "{d}/new.png", "-of", "PNG"], None, "cli"),
    # -of/--format, -co, --alpha, --overviews (issue 14, outputs)
    ("of-unknown", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-of", "NoSuchDriver"], None, "cli"),
    ("of-reads-only", ["hillshade", "{d}/dem.tif", "{d}/new.adf", "-of", "AIG"], None, "cli"),
    ("of-vector", ["hillshade", "{d}/dem.tif", "{d}/new.shp", "-of", "ESRI Shapefile"], None, "cli"),
    ("of-memory", ["hillshade", "{d}/dem.tif", "{d}/new.mem", "-of", "MEM"], None, "cli"),
    ("of-jpeg-float32", ["ilm", "{d}/dem.tif", "{d}/new.jpg", "-of", "JPEG", "--output-type", "float32"],
     None, "cli"),
    ("of-jpeg-alpha", ["shade", "{d}/dem.tif", "{d}/new.jpg", "-of", "JPEG", "--color", "hypsometric",
                       "--alpha"], None, "cli"),
    ("of-jpeg-bad-co", ["hillshade", "{d}/dem.tif", "{d}/new.jpg", "-of", "JPEG", "-co", "QUALITY=500"],
     None, "cli"),
    ("of-hfa-unknown-co", ["hillshade", "{d}/dem.tif", "{d}/new.img", "-of", "HFA", "-co", "FROB=1"],
     None, "cli"),
    ("of-over-existing", ["hillshade", "{d}/dem.tif", "{d}/out.tif", "--overwrite", "-of", "JPEG",
                          "-co", "NOPE=1"], None, "cli"),
    ("of-streamed", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-of", "HFA", "--chunks", "16"], None, "cli"),
    ("co-png-unknown", ["hillshade", "{d}/dem.tif", "{d}/new.png", "-co", "FROB=1"], None, "cli"),
    ("co-npy", ["hillshade", "{d}/dem.tif", "{d}/new.npy", "-co", "COMPRESS=LZW"], None, "cli"),
    ("co-dash-bad", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-co", "COMPRESS=NOPE"], None, "cli"),
    ("alpha-float32", ["shade", "{d}/dem.tif", "{d}/new.tif", "--color", "hypsometric", "--alpha",
                       "--output-type", "float32"], None, "cli"),
    ("alpha-streamed", ["shade", "{d}/dem.tif", "{d}/new.tif", "--alpha", "--chunks", "16"], None, "cli"),
    ("alpha-npy", ["shade", "{d}/dem.tif", "{d}/new.npy", "--alpha"], None, "cli"),
    ("overviews-png", ["hillshade", "{d}/dem.tif", "{d}/new.png", "--overviews"], None, "cli"),
    ("ilm-png-float32-asked", ["ilm", "{d}/dem.tif", "{d}/new.png", "--output-type", "float32"], None, "cli"),
    ("gdaldem-zero-for-flat", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-zero_for_flat"], None, "cli"),
    ("gdaldem-compute-edges-on-ilm", ["ilm", "{d}/dem.tif", "{d}/new.tif", "-compute_edges"], None, "cli"),
    ("gdaldem-word-process", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-xscale", "2"], None, "process"),
    # -D
    ("D-zero", ["shade", "{d}/dem.tif", "{d}/new.tif", "-D", "0"], None, "cli"),
    ("D-negative", ["shade", "{d}/dem.tif", "{d}/new.tif", "-D", "-8"], None, "cli"),
    ("D-huge", ["shade", "{d}/dem.tif", "{d}/new.tif", "-D", "2000"], None, "cli"),
    ("D-text", ["shade", "{d}/dem.tif", "{d}/new.tif", "-D", "eight"], None, "cli"),
    ("D-float", ["shade", "{d}/dem.tif", "{d}/new.tif", "-D", "8.5"], None, "cli"),
    # -L
    ("L-zero", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "0"], None, "cli"),
    ("L-negative", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "-3"], None, "cli"),
    ("L-text", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "abc"], None, "cli"),
    ("L-float", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "2.5"], None, "cli"),
    ("L-twice", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "5,5"], None, "cli"),
    ("L-empty-scale", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "5,,20"], None, "cli"),
    ("L-empty", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", ""], None, "cli"),
    ("L-billion", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "1000000000"], None, "cli"),
    ("L-billion-scales", ["ilm", "{d}/dem.tif", "{d}/new.tif", "-L", "5,1000000000"], None, "cli"),
    ("L-huge-digits", ["ilm", "{d}/dem.tif", "{d}/new.tif", "-L", "9" * 400], None, "cli"),
    ("L-billion-chunks", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "1000000000", "--chunks", "16"],
     None, "cli"),
    # --weights
    ("weights-unknown", ["shade", "{d}/dem.tif", "{d}/new.tif", "--weights", "cubic"], None, "cli"),
    ("weights-count", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "3", "--weights", "0.5,0.5"],
     None, "cli"),
    ("weights-sum", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "2", "--weights", "0.5,0.6"],
     None, "cli"),
    ("weights-negative", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "2", "--weights", "1.5,-0.5"],
     None, "cli"),
    ("weights-nan", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "2", "--weights", "nan,0.5"],
     None, "cli"),
    ("weights-inf", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "2", "--weights", "inf,-inf"],
     None, "cli"),
    ("weights-text", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "2", "--weights", "a,b"], None, "cli"),
    ("weights-scales", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "2,4", "--weights", "0.5,0.5"],
     None, "cli"),
    # --step, --sampling, --rule
    ("step-zero", ["shade", "{d}/dem.tif", "{d}/new.tif", "--step", "0"], None, "cli"),
    ("step-negative", ["shade", "{d}/dem.tif", "{d}/new.tif", "--step", "-1"], None, "cli"),
    ("step-nan", ["shade", "{d}/dem.tif", "{d}/new.tif", "--step", "nan"], None, "cli"),
    ("step-inf", ["shade", "{d}/dem.tif", "{d}/new.tif", "--step", "inf"], None, "cli"),
    ("step-huge", ["shade", "{d}/dem.tif", "{d}/new.tif", "--step", "1e308"], None, "cli"),
    ("step-tiny", ["shade", "{d}/dem.tif", "{d}/new.tif", "--step", "1e-320"], None, "cli"),
    ("step-text", ["shade", "{d}/dem.tif", "{d}/new.tif", "--step", "one"], None, "cli"),
    ("sampling-bad", ["shade", "{d}/dem.tif", "{d}/new.tif", "--sampling", "some"], None, "cli"),
    ("rule-bad", ["shade", "{d}/dem.tif", "{d}/new.tif", "--rule", "slope"], None, "cli"),
    # svf and openness
    ("svf-radius-zero", ["svf", "{d}/dem.tif", "{d}/new.tif", "--radius", "0"], None, "cli"),
    ("svf-directions-zero", ["svf", "{d}/dem.tif", "{d}/new.tif", "--directions", "0"], None, "cli"),
    ("svf-noise-seven", ["svf", "{d}/dem.tif", "{d}/new.tif", "--noise", "7"], None, "cli"),
    ("svf-noise-negative-chunks", ["svf", "{d}/dem.tif", "{d}/new.tif", "--noise", "-1", "--chunks", "16"],
     None, "cli"),
    ("svf-output-exists", ["svf", "{d}/dem.tif", "{d}/out.tif"], None, "cli"),
    ("svf-openness-output-exists", ["svf", "{d}/dem.tif", "{d}/new.tif", "--openness", "{d}/out.tif"],
     None, "cli"),
    ("svf-openness-same-output", ["svf", "{d}/dem.tif", "{d}/new.tif", "--openness", "{d}/new.tif"],
     None, "cli"),
    ("openness-radius-zero", ["openness", "{d}/dem.tif", "{d}/new.tif", "--radius", "0"], None, "cli"),
    ("openness-output-exists", ["openness", "{d}/dem.tif", "{d}/out.tif", "--svf", "{d}/new.tif"],
     None, "cli"),
    ("openness-svf-png-streamed", ["openness", "{d}/dem.tif", "{d}/new.tif", "--svf", "{d}/s.png",
                                   "--chunks", "16"], None, "cli"),
    ("openness-sampling-bad", ["openness", "{d}/dem.tif", "{d}/new.tif", "--sampling", "thirds"], None, "cli"),
    # light
    ("azimuth-nan", ["shade", "{d}/dem.tif", "{d}/new.tif", "-az", "nan"], None, "cli"),
    ("azimuth-inf", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-az", "inf"], None, "cli"),
    ("altitude-nan", ["shade", "{d}/dem.tif", "{d}/new.tif", "-alt", "nan"], None, "cli"),
    ("altitude-inf", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-alt", "-inf"], None, "cli"),
    ("altitude-high", ["shade", "{d}/dem.tif", "{d}/new.tif", "-alt", "91"], None, "cli"),
    ("altitude-low", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-alt", "-5"], None, "cli"),
    ("strength-negative", ["shade", "{d}/dem.tif", "{d}/new.tif", "--strength", "-1"], None, "cli"),
    ("contrast-reversed", ["shade", "{d}/dem.tif", "{d}/new.tif", "--contrast", "0.9,0.1"], None, "cli"),
    ("contrast-word", ["shade", "{d}/dem.tif", "{d}/new.tif", "--contrast", "strong"], None, "cli"),
    ("contrast-beyond-one", ["shade", "{d}/dem.tif", "{d}/new.tif", "--contrast", "0,1.5"], None, "cli"),
    ("reach-zero", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "0m"], None, "cli"),
    ("reach-negative", ["ilm", "{d}/dem.tif", "{d}/new.tif", "-L", "-3m"], None, "cli"),
    ("reach-unit", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "5ft"], None, "cli"),
    ("reach-mixed", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "5,20m"], None, "cli"),
    ("reach-too-far", ["shade", "{d}/dem.tif", "{d}/new.tif", "-L", "1e12m"], None, "cli"),
    ("strength-nan", ["shade", "{d}/dem.tif", "{d}/new.tif", "--strength", "nan"], None, "cli"),
    ("color-missing", ["shade", "{d}/dem.tif", "{d}/new.tif", "--color", "{d}/nope.txt"], None, "cli"),
    ("color-bad-file", ["shade", "{d}/dem.tif", "{d}/new.tif", "--color", "{d}/notes.txt"], None, "cli"),
    # terrain options
    ("z-huge", ["shade", "{d}/dem.tif", "{d}/new.tif", "-z", "1e308"], None, "cli"),
    ("z-huge-ilm", ["ilm", "{d}/dem.tif", "{d}/new.tif", "-z", "1e306"], None, "cli"),
    ("z-huge-stream", ["shade", "{d}/dem.tif", "{d}/new.tif", "-z", "1e308", "--chunks", "16"],
     None, "cli"),
    ("z-nan", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-z", "nan"], None, "cli"),
    ("z-inf", ["shade", "{d}/dem.tif", "{d}/new.tif", "-z", "inf"], None, "cli"),
    ("z-zero", ["shade", "{d}/dem.tif", "{d}/new.tif", "-z", "0"], None, "cli"),
    ("scale-huge", ["shade", "{d}/dem.tif", "{d}/new.tif", "-s", "1e308"], None, "cli"),
    ("scale-zero", ["shade", "{d}/dem.tif", "{d}/new.tif", "-s", "0"], None, "cli"),
    ("scale-nan", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "-s", "nan"], None, "cli"),
    ("cellsize-subnormal", ["shade", "{d}/dem.tif", "{d}/new.tif", "--cellsize", "1e-320", "1"],
     None, "cli"),
    ("cellsize-zero", ["shade", "{d}/dem.tif", "{d}/new.tif", "--cellsize", "0", "1"], None, "cli"),
    ("cellsize-negative", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "--cellsize", "1", "-1"],
     None, "cli"),
    ("cellsize-inf", ["shade", "{d}/dem.tif", "{d}/new.tif", "--cellsize", "inf", "1"], None, "cli"),
    ("cellsize-nan", ["shade", "{d}/dem.tif", "{d}/new.tif", "--cellsize", "1", "nan"], None, "cli"),
    ("cellsize-one-value", ["shade", "{d}/dem.tif", "{d}/new.tif", "--cellsize", "1"], None, "cli"),
    ("height-range-inverted", ["shade", "{d}/hm.png", "{d}/new.png", "--height-range", "10", "0"],
     None, "cli"),
    ("height-range-nan", ["shade", "{d}/hm.png", "{d}/new.png", "--height-range", "0", "nan"],
     None, "cli"),
    ("height-range-huge", ["shade", "{d}/hm.png", "{d}/new.png", "--height-range", "-1e308", "1e308"],
     None, "cli"),
    ("band-zero", ["shade", "{d}/dem.tif", "{d}/new.tif", "--band", "0"], None, "cli"),
    ("band-too-high", ["shade", "{d}/dem.tif", "{d}/new.tif", "--band", "3"], None, "cli"),
    # output options
    ("co-bad", ["shade", "{d}/dem.tif", "{d}/new.tif", "--co", "COMPRESS"], None, "cli"),
    ("co-unknown-value", ["shade", "{d}/dem.tif", "{d}/new.tif", "--co", "COMPRESS=NOPE"], None, "cli"),
    ("co-unknown-name", ["hillshade", "{d}/dem.tif", "{d}/new.tif", "--co", "FROBNICATE=1"], None, "cli"),
    ("co-unknown-value-streamed", ["ilm", "{d}/dem.tif", "{d}/new.tif", "--chunks", "64", "--co",
                                   "COMPRESS=NOPE"], None, "cli"),
    ("co-unknown-value-cog", ["shade", "{d}/dem.tif", "{d}/new.tif", "--cog", "--co", "COMPRESS=NOPE"],
     None, "cli"),
    ("output-type-bad", ["shade", "{d}/dem.tif", "{d}/new.tif", "--output-type", "int16"], None, "cli"),
    # streaming
    ("chunks-small", ["shade", "{d}/dem.tif", "{d}/new.tif", "--chunks", "4"], None, "cli"),
    ("chunks-text", ["shade", "{d}/dem.tif", "{d}/new.tif", "--chunks", "big"], None, "cli"),
    ("chunks-png", ["shade", "{d}/dem.tif", "{d}/new.png", "--chunks", "64"], None, "cli"),
    ("chunks-too-big", ["shade", "{d}/dem.tif", "{d}/new.tif", "--chunks", "2048"],
     {"ILMSHADE_MEMORY_LIMIT": "100K"}, "cli"),
    ("chunks-halo-too-big", ["ilm", "{d}/dem.tif", "{d}/new.tif", "--chunks", "16", "-L", "40"],
     {"ILMSHADE_MEMORY_LIMIT": "100K"}, "cli"),
    ("scheduler-foo", ["shade", "{d}/dem.tif", "{d}/new.tif", "--scheduler", "foo"], None, "process"),
    ("scheduler-local-0", ["shade", "{d}/dem.tif", "{d}/new.tif", "--scheduler", "local:0"], None, "cli"),
    ("scheduler-local-x", ["shade", "{d}/dem.tif", "{d}/new.tif", "--scheduler", "local:x"], None, "cli"),
    ("scheduler-nobody", ["shade", "{d}/dem.tif", "{d}/new.tif", "--scheduler", "tcp://127.0.0.1:9"],
     None, "process"),
    # memory limits
    ("memory-limit-junk", ["shade", "{d}/dem.tif", "{d}/new.tif"], {"ILMSHADE_MEMORY_LIMIT": "lots"},
     "process"),
    ("memory-limit-overflow", ["shade", "{d}/dem.tif", "{d}/new.tif"],
     {"ILMSHADE_MEMORY_LIMIT": "1e400"}, "process"),
    ("memory-limit-inf", ["shade", "{d}/dem.tif", "{d}/new.tif"], {"ILMSHADE_MEMORY_LIMIT": "inf"},
     "cli"),
    ("memory-limit-tiny", ["shade", "{d}/dem.tif", "{d}/new.tif", "--chunks", "64"],
     {"ILMSHADE_MEMORY_LIMIT": "1K"}, "cli"),
    ("png-bomb", ["shade", "{d}/bomb.png", "{d}/new.png"], {"ILMSHADE_MEMORY_LIMIT": "1G"}, "cli"),
    # 3-D commands: camera and picture options refused before any rendering
    ("render-distance-huge", ["render", "{d}/dem.tif", "{d}/new.png", "--distance", "1e20"], None, "cli"),
    ("render-distance-inf", ["render", "{d}/dem.tif", "{d}/new.png", "--distance", "inf"], None, "cli"),
    ("render-distance-zero", ["render", "{d}/dem.tif", "{d}/new.png", "--distance", "0"], None, "cli"),
    ("render-azimuth-nan", ["render", "{d}/dem.tif", "{d}/new.png", "--azimuth", "nan"], None, "cli"),
    ("render-elevation-nan", ["render", "{d}/dem.tif", "{d}/new.png", "--elevation", "nan"], None, "cli"),
    ("render-fov-nan", ["render", "{d}/dem.tif", "{d}/new.png", "--fov", "nan"], None, "cli"),
    ("render-fov-high", ["render", "{d}/dem.tif", "{d}/new.png", "--fov", "170"], None, "cli"),
    ("render-size-huge", ["render", "{d}/dem.tif", "{d}/new.png", "--size", "100000", "100"], None, "cli"),
    ("render-size-text", ["render", "{d}/dem.tif", "{d}/new.png", "--size", "a", "b"], None, "cli"),
    ("render-light-nan", ["render", "{d}/dem.tif", "{d}/new.png", "--light-azimuth", "nan"], None, "cli"),
    ("render-z-huge", ["render", "{d}/dem.tif", "{d}/new.png", "-z", "1e308"], None, "cli"),
    ("render-L-billion", ["render", "{d}/dem.tif", "{d}/new.png", "-L", "1000000000"], None, "cli"),
    ("render-wrong-format", ["render", "{d}/dem.tif", "{d}/new.jpg"], None, "cli"),
    ("render-compare-no-ilm", ["render", "{d}/dem.tif", "{d}/new.png", "--compare", "--no-ilm"],
     None, "cli"),
    ("orbit-distance-huge", ["orbit", "{d}/dem.tif", "{d}/new.gif", "--distance", "1e300"], None, "cli"),
    ("orbit-fov-nan", ["orbit", "{d}/dem.tif", "{d}/new.gif", "--fov", "nan"], None, "cli"),
    ("orbit-azimuth-inf", ["orbit", "{d}/dem.tif", "{d}/new.gif", "--azimuth", "inf"], None, "cli"),
    ("orbit-fps-nan", ["orbit", "{d}/dem.tif", "{d}/new.gif", "--fps", "nan"], None, "cli"),
    ("orbit-mp4-odd", ["orbit", "{d}/dem.tif", "{d}/new.mp4", "--size", "101", "100"], None, "cli"),
    ("orbit-frames-one", ["orbit", "{d}/dem.tif", "{d}/new.gif", "--frames", "1"], None, "cli"),
    ("view-z-nan", ["view", "{d}/dem.tif", "-z", "nan", "--window", "headless"], None, "cli"),
    ("view-L-billion", ["view", "{d}/dem.tif", "-L", "1000000000", "--window", "headless"], None, "cli"),
    # compare
    ("compare-L-billion", ["compare", "{d}/dem.tif", "{d}/cmp", "-L", "1000000000"], None, "cli"),
    ("compare-reach-zero", ["compare", "{d}/dem.tif", "{d}/cmp", "--reach", "0"], None, "cli"),
    ("compare-scales-bad", ["compare", "{d}/dem.tif", "{d}/cmp", "--scales", "5,x"], None, "cli"),
    ("compare-z-huge", ["compare", "{d}/dem.tif", "{d}/cmp", "-z", "1e308"], None, "cli"),
    ("compare-sectors-zero", ["compare", "{d}/dem.tif", "{d}/cmp", "--sectors", "0"], None, "cli"),
    ("compare-outdir-file", ["compare", "{d}/dem.tif", "{d}/out.tif"], None, "cli"),
]

#: CPU seconds a case may spend (this process's, or its child's for a "process" case): refusing is
#: cheap; computing first is not (``orbit --fps nan`` used to render its 120 frames, 10–20 s, and
#: then fail). CPU time, not wall time: a busy machine makes a refusal wait, not work (the scheduler
#: cases wait for their timeout, idle).
CASE_SECONDS = 15
#: Wall seconds after which an in-process case counts as hung (its alarm).
HANG_SECONDS = 300


def _write_png_bomb(path, width, height, rows_per_block=100):
    """A tiny PNG whose header declares ``width × height`` gray 16-bit pixels (one zlib stream).

    Every row is zeros (filter byte and pixels), so after a full flush each block of
    ``rows_per_block`` rows compresses to the same bytes: one block is compressed and repeated
    (seconds of zlib otherwise), and the stream ends with the Adler-32 of ``n`` zero bytes,
    ``(n mod 65521) << 16 | 1``.
    """
    import struct
    import zlib

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)

    row = b"\0" + b"\0" * (2 * width)
    assert height % rows_per_block == 0
    compressor = zlib.compressobj(9)
    block = row * rows_per_block
    first = compressor.compress(block) + compressor.flush(zlib.Z_FULL_FLUSH)  # with the zlib header
    again = compressor.compress(block) + compressor.flush(zlib.Z_FULL_FLUSH)
    end = compressor.flush()[:-4] + struct.pack(">I", (len(row) * height % 65521) << 16 | 1)
    data = first + again * (height // rows_per_block - 1) + end
    header = struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", data)
                     + chunk(b"IEND", b""))


@pytest.fixture(scope="module")
def png_bomb(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bomb")
    _write_png_bomb(folder / "bomb.png", 30000, 30000)
    return folder / "bomb.png"


@pytest.fixture
def folder(tmp_path, png_bomb):
    rng = np.random.default_rng(11)
    z = (rng.random((50, 60)) * 100).astype(np.float32)
    transform = Affine(30.0, 0.0, 500000.0, 0.0, -30.0, 4000000.0)
    with rasterio.open(tmp_path / DEM, "w", driver="GTiff", width=60, height=50, count=1,
                       dtype="float32", crs="EPSG:32617", transform=transform) as dst:
        dst.write(z, 1)
    (tmp_path / OUT).write_bytes(b"an existing output that must survive\n")
    (tmp_path / "notes.txt").write_text("not a raster\n")
    (tmp_path / "sub").mkdir()
    Image.fromarray((rng.random((20, 30)) * 255).astype(np.uint8), mode="L").save(tmp_path / "hm.png")
    os.link(png_bomb, tmp_path / "bomb.png")
    return tmp_path


class _TooSlow(BaseException):
    """Raised by the alarm in a case that runs too long (not an Exception: nothing may catch it)."""


def _too_slow(signum, frame):
    raise _TooSlow(f"still running after {HANG_SECONDS} s")


def run_in_process(argv, env):
    """``ilmshade ARGV`` through click's runner: (exit status, stderr with any escaped traceback)."""
    previous = signal.signal(signal.SIGALRM, _too_slow)
    signal.alarm(HANG_SECONDS)
    try:
        result = CliRunner().invoke(main, argv, env=env, prog_name="ilmshade")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    stderr = result.stderr
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        stderr += "".join(traceback.format_exception(result.exception))
    return result.exit_code, stderr


def _children_cpu() -> float:
    """CPU seconds (user and system) of this process's finished child processes."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _params():
    for name, argv, env, how in CASES:
        yield pytest.param(argv, env, how, id=name)


@pytest.mark.parametrize("argv, env, how", list(_params()))
def test_bad_input_fails_cleanly(folder, argv, env, how):
    argv = [arg.replace("{d}", str(folder)) for arg in argv]
    before = snapshot(folder)
    if how == "process":
        started = _children_cpu()
        proc = run_cli(*argv, env=env, timeout=HANG_SECONDS)
        code, stderr = proc.returncode, proc.stderr
        seconds = _children_cpu() - started
    else:
        started = time.process_time()
        code, stderr = run_in_process(argv, env)
        seconds = time.process_time() - started
    assert_clean_failure(code, stderr, folder, before)
    assert seconds < CASE_SECONDS, f"refused only after {seconds:.1f} s of work (CPU time)"


_Z_ZERO = "Error: z_factor must be a positive number; got 0.0"
_ALT_95 = "Error: altitude must be in [0, 90] degrees above the horizon (90 = overhead); got 95"


@pytest.mark.parametrize("argv, line", [
    (["ilm", "{d}/dem.tif", "{d}/new.tif", "-z", "0"], _Z_ZERO),
    (["svf", "{d}/dem.tif", "{d}/new.tif", "-z", "-1"], "Error: z_factor must be a positive number; got -1.0"),
    (["openness", "{d}/dem.tif", "{d}/new.tif", "-z", "0"], _Z_ZERO),
    (["render", "{d}/dem.tif", "{d}/new.png", "-z", "0"], _Z_ZERO),
    (["orbit", "{d}/dem.tif", "{d}/new.gif", "-z", "0"], _Z_ZERO),
    (["export", "{d}/dem.tif", "{d}/new.glb", "-z", "0"], _Z_ZERO),
    (["view", "{d}/dem.tif", "-z", "0", "--window", "headless"], _Z_ZERO),
    (["compare", "{d}/dem.tif", "{d}/cmp", "-alt", "95"], _ALT_95),
    (["compare", "{d}/dem.tif", "{d}/cmp", "-alt", "95", "-z", "0"], _Z_ZERO),  # the z-factor first
    (["demo", "{d}/figures", "-alt", "95"], _ALT_95),  # OUTDIR not created
    (["info", "{d}/dem.tif", "-z", "0"], _Z_ZERO),  # as every command that shades (info accepted it)
])
def test_a_refused_light_or_z_factor_is_one_error_line_and_exit_1(folder, argv, line):
    # The option decorators build the command's Light (or SceneLight): what they refuse is reported as
    # the command reported it, before anything is read or written.
    argv = [arg.replace("{d}", str(folder)) for arg in argv]
    before = snapshot(folder)
    code, stderr = run_in_process(argv, None)
    assert_clean_failure(code, stderr, folder, before)
    assert code == 1
    assert stderr.strip().splitlines() == [line]


def test_usage_error_is_one_line_naming_the_help():
    code, stderr = run_in_process(["shade", "--nonesuch"], None)
    assert code != 0
    assert stderr.strip().splitlines() == [
        "Error: No such option '--nonesuch' (see 'ilmshade shade --help')"]
    assert code == 2  # usage errors exit 2, every other error 1 (docs/cli.md)


@pytest.mark.parametrize("argv, line", [
    (["render", "in.tif", "out.png", "-of", "PNG"],
     "Error: No such option '-of'; ilm, shade and hillshade take -of/--format DRIVER; elsewhere OUT's "
     "extension picks the format (see 'ilmshade render --help')"),
    (["ilm", "in.tif", "out.tif", "-compute_edges"],
     "Error: No such option '-compute_edges'; ilmshade hillshade and shade compute edges by default "
     "(--edges compute|nodata) (see 'ilmshade ilm --help')"),
    (["hillshade", "in.tif", "out.tif", "-xscale", "2"],
     "Error: No such option '-xscale'; ilmshade has --cellsize DY DX (or -s/--scale) "
     "(see 'ilmshade hillshade --help')"),
    (["hillshade", "in.tif", "out.tif", "-scale", "2"],  # not -s with the value 'cale'
     "Error: No such option '-scale'; ilmshade has -s/--scale (see 'ilmshade hillshade --help')"),
    (["hillshade", "in.tif", "out.tif", "-zero_for_flat"],  # not -z with the value 'ero_for_flat'
     "Error: No such option '-zero_for_flat' (see 'ilmshade hillshade --help')"),
    (["shade", "in.tif", "out.tif", "-combined", "-igor"],
     "Error: -combined and -igor exclude each other: give one light mode (see 'ilmshade shade --help')"),
    (["hillshade", "in.tif", "out.tif", "-alg", "Foo"],
     "Error: Invalid value for '-alg' / '--algorithm': expected Horn or ZevenbergenThorne (as gdaldem's -alg); "
     "got 'Foo' (see 'ilmshade hillshade --help')"),
    (["hillshade", "in.tif", "out.tif", "-multidirectional", "--azimuth", "10"],
     "Error: -multidirectional does not take -az/--azimuth (as in gdaldem) (see 'ilmshade hillshade --help')"),
])
def test_gdaldem_style_usage_errors_are_one_line_naming_the_option(argv, line):
    code, stderr = run_in_process(argv, None)
    assert code == 2
    assert stderr.strip().splitlines() == [line]


@pytest.mark.parametrize("argv", [["-s111120", "-z2", "-b1"], ["-qz", "2"], ["-az", "-30", "-alt=20"],
                                  ["--cellsize", "-1", "-2"], ["-compute_edges", "-alg", "zevenbergenthorne"]])
def test_what_looks_like_an_unknown_word_but_is_not(argv):
    from click.testing import CliRunner

    from ilmshade.cli import _Commands, unknown_single_dash_option

    assert isinstance(main, _Commands)
    command = main.get_command(None, "hillshade")
    with main.make_context("ilmshade", ["hillshade", "x"], resilient_parsing=True) as ctx:
        assert unknown_single_dash_option(command, ctx, ["in.tif", "out.tif", *argv, "--", "-weird"]) is None
    assert CliRunner().invoke(main, ["hillshade", "--help"]).exit_code == 0
    assert "No such option '-xscale'" in CliRunner().invoke(main, ["hillshade", "--help", "-xscale"]).stderr


def test_memory_check_leaves_headroom(monkeypatch):
    """A ~20 GiB job on a 23 GiB machine is refused: at most 80% of it, less the process's own."""
    from ilmshade.errors import RasterTooLargeError
    from ilmshade.io import limits

    monkeypatch.delenv(limits.MEMORY_LIMIT_ENV, raising=False)
    monkeypatch.setattr(limits, "_meminfo_available", lambda: 23 * 2**30)
    monkeypatch.setattr(limits, "_cgroup_available", lambda: None)
    with pytest.raises(RasterTooLargeError, match=r"30000 × 30000 cells need about 20\.1 GiB .* "
                                                  r"only 18\.1 GiB of the 23\.0 GiB available"):
        limits.check_fits_in_memory(30000, 30000, what="bomb.png")
    assert limits.check_fits_in_memory(20000, 20000, what="ok.png") == 20000 * 20000 * limits.BYTES_PER_CELL


def test_png_bomb_refused_on_a_23_gib_machine(monkeypatch, folder):
    """The 0.9 MB PNG declaring 30000² cells, as a user runs it (no ILMSHADE_MEMORY_LIMIT)."""
    from ilmshade.io import limits

    monkeypatch.delenv(limits.MEMORY_LIMIT_ENV, raising=False)
    monkeypatch.setattr(limits, "_meminfo_available", lambda: 23 * 2**30)
    monkeypatch.setattr(limits, "_cgroup_available", lambda: None)
    before = snapshot(folder)
    code, stderr = run_in_process(["shade", str(folder / "bomb.png"), str(folder / "new.png")], None)
    line = assert_clean_failure(code, stderr, folder, before)
    assert "30000 × 30000 cells" in line


def test_memory_limit_overflow_is_refused():
    from ilmshade.errors import IlmshadeError
    from ilmshade.io.limits import parse_size

    for text in ("1e400", "1e30", "inf", "nan", "-5", "0.5"):
        with pytest.raises(IlmshadeError, match="must be a positive number of bytes"):
            parse_size(text)
    assert parse_size("8P") == 8 * 2**50
