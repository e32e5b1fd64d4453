# `make install` sets up .venv (torch first, pinned, so that the package install pulls in no other build);
# `make test` and `make demo` start with it.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
TORCH := torch==2.13.0
# Where torch comes from (empty: pip's default); e.g. https://download.pytorch.org/whl/cpu for the CPU build.
TORCH_INDEX ?=
STAMP := $(VENV)/.installed

.PHONY: install test demo lint docs report bench-speed bench-cartpole bench-sweep mutation clean

install: $(STAMP)

$(STAMP): setup.cfg pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "$(TORCH)" $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX))
	$(PY) -m pip install --quiet -e ".[tests,benchmarks,docs,zoo]" "$(TORCH)"
	touch $(STAMP)

test: install
	$(VENV)/bin/ruff check .
	$(PY) -m pytest -q tests

lint: install
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# The API docs (docs/_build/html/index.html), warnings as errors as the test suite builds them.
docs: install
	$(PY) -m sphinx -W --keep-going -q -b html docs docs/_build/html

# The generated tables of README.md and benchmarks/README.md, from benchmarks/results/.
report: install
	$(PY) benchmarks/report.py

demo: install
	$(PY) benchmarks/cartpole.py --seeds 1 --workers 2 --bonn-timesteps 6000000 --out benchmarks/results/demo

bench-speed: install
	$(PY) benchmarks/speed.py --envs CartPole-v0 Rooms3x3-v0 LunarLander-v3 --timesteps 100000 --rounds 3

bench-cartpole: install
	$(PY) benchmarks/cartpole.py --seeds 5 --workers 2

bench-sweep: install
	$(PY) benchmarks/sweep_overhead.py --runs 8 --workers 2 --timesteps 50000 --rounds 2

# Mutation testing of the core modules with the fast tests (hours on 2 cores; not in CI). mutmut
# works on a copy (.mutation/) where envs/ is under its import name; `MUTANTS=name ...` runs a subset.
MUTATION_CHILDREN ?= 2
mutation: install
	$(PY) -m pip install --quiet -e ".[mutation]"
	rm -rf .mutation && mkdir .mutation
	cp -r sb3_bonn tests setup.cfg pyproject.toml .mutation/
	cp -r envs .mutation/sb3_bonn_envs
	cd .mutation && nice -n 19 ../$(VENV)/bin/mutmut run --max-children $(MUTATION_CHILDREN) $(MUTANTS)
	cd .mutation && ../$(VENV)/bin/mutmut export-cicd-stats && ../$(VENV)/bin/mutmut results --all true > results.txt

clean:
	rm -rf $(VENV) .mutation *.egg-info .pytest_cache .ruff_cache docs/_build
