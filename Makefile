# The two commands of a fresh clone (README "Two commands on a fresh machine"):
#
#   make test    set up .venv if it is missing, then run the test suite
#   make bench   set up .venv if it is missing, then run the quick benchmark suite
#   make lint    ruff's checks and format check ([tool.ruff]), then mypy's ([tool.mypy])
#                (also run by .ci/run)
#
# The environment is created only when .venv/bin/vibrogym is missing (delete .venv to
# start over). TORCH pins the CPU build that lies on this machine's disk, so pip does not
# resolve the `rl` extra's unpinned `torch>=2.0` to a multi-GB CUDA build. On any other
# machine take torch from PyTorch's CPU wheel index:
#
#   make test TORCH_INDEX=https://download.pytorch.org/whl/cpu

PYTHON ?= python3
VENV ?= .venv
TORCH ?= torch==2.13.0
TORCH_INDEX ?=
EXTRAS ?= all
SUITE ?= quick

.PHONY: test bench lint venv

test: $(VENV)/bin/vibrogym
	$(VENV)/bin/python -m pytest -q

bench: $(VENV)/bin/vibrogym
	$(VENV)/bin/vibrogym bench --suite $(SUITE)

lint: $(VENV)/bin/vibrogym
	$(VENV)/bin/ruff check vibrogym tests benchmarks
	$(VENV)/bin/ruff format --check vibrogym tests benchmarks
	$(VENV)/bin/python -m mypy

venv: $(VENV)/bin/vibrogym

$(VENV)/bin/vibrogym:
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX)) "$(TORCH)"
	$(VENV)/bin/pip install "$(TORCH)" -e ".[$(EXTRAS)]"
