# The two commands of the README. Both create .venv on first use and install what they need.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: test demo bench lint clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

LINT_STAMP := $(VENV)/.installed-lint

$(LINT_STAMP): pyproject.toml | $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,lint]'
	touch $(LINT_STAMP)

test: $(STAMP)
	$(PY) -m pytest -q

demo: $(STAMP)
	$(PY) -m graphcal demo

# The formatter and linter (ruff) over the whole tree, the type checker (mypy) over the engine; pyproject.toml.
lint: $(LINT_STAMP)
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/ruff check .
	$(VENV)/bin/mypy

BENCH_STAMP := $(VENV)/.installed-bench

$(BENCH_STAMP): pyproject.toml | $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $(BENCH_STAMP)

# Quick versions of every benchmark (a few minutes); each script takes --full for the whole protocol.
bench: $(BENCH_STAMP)
	$(PY) bench/speed.py --quick
	$(PY) bench/accuracy.py --quick
	$(PY) bench/covariance.py --quick
	$(PY) bench/robust.py --quick
	$(PY) bench/robot_noise.py --quick
	$(PY) bench/multi_camera.py --quick
	$(PY) bench/scaling.py --quick --plot bench/out/scaling-quick.png
	$(PY) bench/pose_pairs.py --quick
	$(PY) bench/diagnosis.py --quick
	$(PY) bench/planning.py --quick
	$(PY) bench/job.py --quick

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
