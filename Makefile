# The README's two commands: `make demo` (main job) and `make test`. Both set everything up.
#
# Dependencies (core + the [dev] extra: tests, lerobot, LSL, gamepad) go into a virtual
# environment cached outside the clone and keyed on what it installs: the requirements of core
# and [dev] as pyproject.toml lists them, and constraints.txt. Editing anything else in
# pyproject.toml (tool settings, an extra other than [dev]) keeps the cached environment, and a
# fresh clone reuses it. Building it once takes about 5 minutes and 8.5 GB (lerobot brings a
# CUDA build of torch). The package itself is installed in editable mode from the current clone
# on every run (a second or two).

PYTHON ?= python3
SPEC_HASH := $(shell { $(PYTHON) scripts/list_requirements.py dev; cat constraints.txt; } | sha256sum | cut -c1-16)
VENV ?= $(HOME)/.cache/bimanual_gym/venv-$(SPEC_HASH)
BIN := $(VENV)/bin
# No MUJOCO_GL here: without a display, import bimanual_gym picks EGL or OSMesa itself (a
# MUJOCO_GL set by the caller is kept).

.PHONY: setup demo test lint benchmark clean-venv

# The first build says what it does and shows pip's progress (a line per package collected and
# downloaded, a bar on a terminal); later runs find the environment and skip this.
# No prerequisites: the environment's name is its spec's hash, so one that exists is current.
$(VENV)/.deps-installed:
	@echo "bimanual_gym: building the dependency environment in $(VENV)"
	@echo "  (core + [dev]: tests, lerobot with a CUDA build of torch, LSL, gamepad; about 8.5 GB,"
	@echo "  usually 5 minutes, longer on a slow connection; done once, reused by every clone"
	@echo "  until the [dev] requirements or constraints.txt change)"
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip setuptools wheel
	@echo "bimanual_gym: installing the dependencies (pip's progress follows)"
	$(BIN)/python scripts/list_requirements.py dev | \
		$(BIN)/python -m pip install -c constraints.txt -r /dev/stdin
	@echo "bimanual_gym: dependency environment ready"
	touch $@

setup: $(VENV)/.deps-installed
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation -e .

demo: setup
	$(BIN)/python scripts/run_demo.py --episodes 3 --out outputs/demo

# pytest's exit code 5 ("no tests collected") is not passed on.
test: setup lint
	$(BIN)/python -m pytest -q || [ $$? -eq 5 ]

lint: setup
	$(BIN)/ruff check .

benchmark: setup
	$(BIN)/python scripts/benchmark.py

clean-venv:
	rm -rf $(VENV)
