"""The web page of ``ilmshade export OUT.html``, opened in headless Chromium (software WebGL).

The page is driven through the Chrome DevTools protocol (``tests/chromium.py``):
its screenshot must show the terrain where the renderer's camera maths puts
it, lit with the renderer's equation (a flat plain under a 45° light is
``sin 45°`` white), turning the ILM off (``?ilm=off``) must brighten the crater's
pit, and the page must make no network request — only its own file and the
``data:``/``blob:`` URLs inside it. Under CI (``CI=true``) a missing Chromium
fails these tests; elsewhere they are skipped.
"""

from __future__ import annotations

import math
from urllib.parse import urlsplit

import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib.path import Path

from chromium import Browser, find_chromium
from conftest import require
from ilmshade.cli import main
from ilmshade.datasets import crater
from ilmshade.render3d.base import grid_outline
from ilmshade.render3d.camera import OrbitCamera
from ilmshade.render3d.mesh import terrain_mesh
from ilmshade.render3d.scene import BACKGROUND

SIZE = (800, 600)


@pytest.fixture(scope="module")
def browser():
    path = find_chromium()
    require(path is not None, "Chromium is not installed (apt-get install chromium)")
    with Browser(path, SIZE) as b:
        yield b


@pytest.fixture(scope="module")
def page(tmp_path_factory):
    """The crater as a page, with the commands' defaults (Lambert × ILM, contrast auto)."""
    folder = tmp_path_factory.mktemp("page")
    dem = folder / "crater.npy"
    np.save(dem, crater().z)
    out = folder / "crater.html"
    result = CliRunner().invoke(main, ["export", str(dem), str(out), "--cellsize", "10", "10", "-z", "1", "-q"])
    assert result.exit_code == 0, result.output
    return out


def shot(browser, page, query=""):
    browser.open(page.as_uri() + query)
    assert browser.console_errors() == []
    return browser.screenshot().astype(int)


def expected_camera():
    """The renderer's default framing of the crater's mesh: from the south, 40° up, 35°, 4:3."""
    mesh = terrain_mesh(crater(), cellsize=10.0)
    camera = OrbitCamera.framing(mesh.bounds, SIZE[0] / SIZE[1], azimuth=180, elevation=40, fov_y=35,
                                 points=mesh.framing_points())
    return mesh, camera


def pixel_of(camera, point):
    ndc = camera.project([point], SIZE[0] / SIZE[1])[0]
    return int(round((ndc[0] + 1) / 2 * SIZE[0])), int(round((1 - ndc[1]) / 2 * SIZE[1]))


def window(image, xy, half=4):
    x, y = xy
    return image[y - half:y + half + 1, x - half:x + half + 1].mean()


def test_the_page_shows_the_terrain_where_the_camera_puts_it(browser, page):
    image = shot(browser, page, "?panel=off")
    assert image.std() > 10  # not blank
    sky = np.array([round(255 * c) for c in BACKGROUND])
    ground = np.abs(image - sky).max(axis=-1) > 3
    mesh, camera = expected_camera()
    # Where the terrain's outline projects: the ground seen (no overhangs hide or add to it).
    ndc = camera.project(mesh.positions[grid_outline(mesh.shape)], SIZE[0] / SIZE[1])
    outline = np.stack([(ndc[:, 0] + 1) / 2 * SIZE[0], (1 - ndc[:, 1]) / 2 * SIZE[1]], axis=1)
    assert (outline >= 0).all() and (outline <= SIZE).all()  # the whole terrain is framed
    yy, xx = np.mgrid[0:SIZE[1], 0:SIZE[0]] + 0.5
    expected = Path(outline).contains_points(np.stack([xx.ravel(), yy.ravel()], axis=1)).reshape(ground.shape)
    overlap = (ground & expected).sum() / (ground | expected).sum()
    assert overlap > 0.98, overlap
    assert 0.2 < ground.mean() < 0.9


def test_the_page_lights_with_the_renderers_equation(browser, page):
    """The flat plain, where the ILM is 1: max(0, N·L) = sin(altitude) of white, whatever the ILM."""
    mesh, camera = expected_camera()
    plain = pixel_of(camera, mesh.positions.reshape(96, 96, 3)[85, 10])
    for query, level in (("?panel=off", math.sin(math.radians(45))),
                         ("?panel=off&ilm=off", math.sin(math.radians(45))),
                         ("?panel=off&altitude=90", 1.0),
                         ("?panel=off&altitude=20&azimuth=200", math.sin(math.radians(20))),
                         ("?panel=off&colors=baked", math.sin(math.radians(45)))):
        image = shot(browser, page, query)
        assert window(image, plain, 3) == pytest.approx(255 * level, abs=2.5), query


def test_turning_the_ilm_off_brightens_the_pit(browser, page):
    mesh, camera = expected_camera()
    grid = mesh.positions.reshape(96, 96, 3)
    pit = pixel_of(camera, grid[48, 48])
    plain = pixel_of(camera, grid[85, 10])
    deep = shot(browser, page, "?panel=off")
    flat = shot(browser, page, "?panel=off&ilm=off")
    assert window(flat, pit) > window(deep, pit) + 60  # the ILM darkens the pit
    from ilmshade.kernels.horn import light_vector
    from ilmshade.light import Light

    lambert = float(mesh.normals[48 * 96 + 48] @ np.array(light_vector(Light(315, 45))))
    assert window(flat, pit, 1) == pytest.approx(255 * lambert, abs=4)  # Lambert alone
    assert abs(window(flat, plain) - window(deep, plain)) < 1.5  # nothing higher around the plain


def test_the_folded_controls_leave_the_terrain_uncovered(browser, page):
    """The controls start folded to one line: every pixel they change is sky without them."""
    bare = shot(browser, page, "?panel=off")
    folded = shot(browser, page)
    sky = np.array([round(255 * c) for c in BACKGROUND])
    changed = np.abs(folded - bare).max(axis=-1) > 3
    assert changed.sum() > 200  # the folded panel is drawn
    assert (np.abs(bare[changed] - sky).max(axis=-1) <= 3).all()  # over the sky only
    assert browser.evaluate("document.getElementById('panel').open") is False
    opened = shot(browser, page, "?panel=open")
    assert browser.evaluate("document.getElementById('panel').open") is True
    assert (np.abs(opened - bare).max(axis=-1) > 3).sum() > changed.sum() * 3  # the controls, unfolded


def test_the_page_makes_no_network_request(browser, page):
    shot(browser, page, "?colors=baked")
    urls = browser.requested_urls()
    assert urls and urls[0].startswith(page.as_uri())
    schemes = {urlsplit(u).scheme for u in urls}
    outside = [u for u in urls if urlsplit(u).scheme not in ("data", "blob") and not u.startswith(page.as_uri())]
    assert outside == [], outside
    assert "data" in schemes  # three.js came from the page itself
    text = page.read_text()
    assert '<script type="importmap">' in text and "src=" not in text.split("</head>")[0]
