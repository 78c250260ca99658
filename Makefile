# Two commands from a fresh clone: `make run` and `make test`.
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: run test lint bench clean qgis-plugin

$(STAMP): pyproject.toml Makefile
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	# The sky-view factor is cross-checked against RVT's; rvt.vis needs neither GDAL nor rvt-py's pins.
	$(PY) -m pip install --quiet --no-deps rvt-py
	touch $(STAMP)

run: $(STAMP)
	$(VENV)/bin/ilmshade demo out/demo --overwrite

# The lint step (ruff: pyflakes, pycodestyle errors, isort, bugbear, pyupgrade; then mypy) runs first.
# The tests run in TEST_WORKERS processes (pytest-xdist), by default one a core; each worker collects
# the suite and loads the kernels itself (4-8 s of CPU), so more workers than cores cost more than
# they win on a busy machine. TEST_WORKERS=0: one process, as plain `pytest`. The suite starts
# hundreds of Python processes: with PYTHONDONTWRITEBYTECODE set, each would compile every module of
# the package it imports, and each worker every test module (collecting took 7.8 s of CPU, 4.5 s
# with the byte code kept), so it is unset here.
TEST_WORKERS ?= auto
test: lint
	env -u PYTHONDONTWRITEBYTECODE $(PY) -m pytest -n $(TEST_WORKERS) --dist loadgroup src tests

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests benchmarks qgis
	$(VENV)/bin/mypy

# Several minutes: rewrites docs/benchmarks.md and the scaling plot. The peer rows need RVT
# (installed with the test dependencies) and gdaldem (gdal-bin).
bench: $(STAMP)
	$(VENV)/bin/ilmshade bench --output docs/benchmarks.md --plot docs/images/scaling.png --overwrite

# The QGIS plugin (qgis/ilmshade_qgis) as dist/ilmshade_qgis-VERSION.zip, for "Install from ZIP".
DIST ?= dist
qgis-plugin:
	$(PYTHON) qgis/package.py $(DIST)

clean:
	rm -rf $(VENV) out .pytest_cache
