"""Shared test settings and fixtures."""

import os
import shutil

import pytest
from hypothesis import HealthCheck, settings

# JIT compilation makes first calls slow: no per-example deadline.
settings.register_profile("default", deadline=None, max_examples=60,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("ci", deadline=None, max_examples=150, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ci" if os.environ.get("CI") == "true" else "default")

# The library's own calls in this process take the compiled kernels, as they did before the numpy
# twins existed, whatever the size; tests/test_twins.py holds the twins to them, bit for bit, and
# the commands the tests start as processes choose as users' runs do ("auto").
from ilmshade.kernels import choice  # noqa: E402

choice.set_policy("compiled")


def pytest_collection_modifyitems(items):
    """Tests held to one pytest-xdist worker (``xdist_group``: a costly module fixture shared) run first.

    Such a group is one long piece of work; started last, it would leave the other workers idle
    while it runs. (A stable sort: the order is otherwise the collection's.)
    """
    items.sort(key=lambda item: item.get_closest_marker("xdist_group") is None)


def require(available: bool, reason: str) -> None:
    """Skip a test whose optional system tool is missing — but fail under CI, which installs it."""
    if not available:
        if os.environ.get("CI") == "true":
            pytest.fail(f"{reason}; CI (.ci/run) must install it")
        pytest.skip(reason)


@pytest.fixture(scope="session")
def gdaldem():
    """Path of ``gdaldem`` (GDAL's command-line tools, apt package gdal-bin)."""
    path = shutil.which("gdaldem")
    require(path is not None, "gdaldem is not installed")
    return path
