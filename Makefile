# Two commands do all set-up on a fresh machine: `make demo` and `make test`.
# Both create or update .venv from the pinned requirements and install the package editable.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PYTEST_ARGS ?=

.PHONY: venv test demo bench clean

$(STAMP): requirements.txt requirements-test.txt setup.py setup.cfg package.xml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r requirements.txt -r requirements-test.txt
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	touch $@

venv: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q $(PYTEST_ARGS) test

demo: $(STAMP)
	$(PY) -m epigraph_vo.ros.demo

# Regenerates every figure of docs/BENCHMARKS.md on rendered data (long); logs in out/bench/latest.
bench: $(STAMP)
	bash benchmarks/run_all.sh out/bench

clean:
	rm -rf $(VENV) build install log out *.egg-info
