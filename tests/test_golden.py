"""Results bit for bit as recorded: every public function on the built-in terrains (see tests/golden.py).

A refactoring that changes no behaviour leaves every hash as it is. The hashes
were recorded on the machine CI runs on; a failure on another CPU may mean
only that numba chose other vector instructions, so check against the numpy
reference (the rest of the suite) before rewriting them.
"""

import json

import pytest

import golden

RECORDED = json.loads(golden.GOLDEN.read_text())


@pytest.fixture(scope="module")
def now():
    return golden.compute()


def test_every_case_is_recorded(now):
    assert sorted(now) == sorted(RECORDED)


@pytest.mark.parametrize("key", sorted(RECORDED))
def test_result_unchanged(now, key):
    assert now[key] == RECORDED[key]
