"""Real-time 3-D rendering of terrain lit with Lambert × ILM (SPEC §5).

- :mod:`.mesh` — the heightmap as a triangle mesh with the ILM per vertex (numpy only).
- :mod:`.camera` — the orbit camera, maths only.
- :mod:`.lod` — tiles and geometrical mipmapping, the level of detail chosen from the picture.
- :mod:`.decimate` — an exported mesh decimated with those tiles, one level a tile, within a tolerance.
- :mod:`.base` — a solid base under the terrain (walls and a floor), numpy only.
- :mod:`.look` — the finished look's defaults: exaggeration from the relief, the base, colours.
- :mod:`.furniture` — scale bar, north arrow and title drawn on a finished picture (Pillow).
- :mod:`.scene` — the terrain's GPU resources in a moderngl context, and drawing them.
- :mod:`.offscreen` — the one headless render path (EGL) of the CLI, the tests and the benchmark.
- :mod:`.viewer` — the interactive desktop viewer (moderngl-window).
- ``shaders/`` — one GLSL file per program.

moderngl is imported only by :mod:`.scene`, :mod:`.offscreen` and
:mod:`.viewer`, inside their functions, so this package imports without it.
"""
