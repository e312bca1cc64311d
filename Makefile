# The two commands of the README: `make demo` (the main job) and `make test` (the test suite).
# Each creates .venv when missing and installs what it needs; CHOLMOD is optional (see cholmod-sys).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.tensfem-installed
OUT ?= out

.PHONY: demo test docs lint typecheck check cholmod-sys bench clean

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install -q --upgrade pip
	@$(PY) -m pip install -q -e ".[all,dev]"
	@$(MAKE) --no-print-directory cholmod-sys
	@if $(PY) -c "import sksparse.cholmod" 2>/dev/null; then echo "CHOLMOD: available"; \
	  elif [ -f /usr/include/suitesparse/cholmod.h ] && $(PY) -m pip install -q "scikit-sparse<0.5"; then \
	    echo "CHOLMOD: installed"; \
	  else echo "CHOLMOD: not available; tensfem uses scipy's SuperLU instead"; fi
	@if $(PY) -c "import sys, tensfem.linalg as l; sys.exit(not l.have_pardiso())"; then echo "PARDISO: available"; \
	  else echo "PARDISO: not available (MKL's wheel is x86-64 only); tensfem uses CHOLMOD or SuperLU"; fi
	@touch $(STAMP)

# System SuiteSparse for scikit-sparse: installed only when running as root with apt available.
cholmod-sys:
	@if [ -f /usr/include/suitesparse/cholmod.h ]; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "installing libsuitesparse-dev (apt) for CHOLMOD"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libsuitesparse-dev >/dev/null) \
	    || echo "apt-get failed; carrying on without CHOLMOD"; \
	else echo "not root or no apt-get: carrying on without CHOLMOD"; fi

demo: $(STAMP)
	$(PY) -m tensfem.cli demo --out $(OUT)

test: $(STAMP)
	$(PY) -m pytest -q -p no:cacheprovider

# The documentation site (Sphinx, numpydoc API reference, the examples gallery run and pictured), offline, with
# warnings as errors: out/docs/index.html
docs: $(STAMP)
	@$(PY) -c "import sphinx, numpydoc, sphinx_gallery, myst_parser" 2>/dev/null || \
	  $(PY) -m pip install -q -e ".[all,docs]"
	@rm -rf docs/site/generated docs/site/gallery $(OUT)/docs
	TENSFEM_PROGRESS=off MPLBACKEND=Agg $(PY) -m sphinx -E -W --keep-going -q -b html docs/site $(OUT)/docs

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/lint-imports

typecheck: $(STAMP)
	$(VENV)/bin/mypy tensfem

check: lint typecheck test

bench: $(STAMP)
	$(PY) benchmarks/run.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .mypy_cache .ruff_cache
