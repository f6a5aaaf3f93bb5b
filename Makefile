# Two commands on a fresh machine: `make demo` and `make test`. Each creates .venv when needed.
# Python >= 3.12 is required; give another interpreter with `make test PYTHON=/path/to/python3.12`.

SHELL := /bin/bash
VENV := .venv
VPY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

# First interpreter that runs and is at least 3.12: the usual names, then pyenv's versions if any.
PYTHON ?= $(shell \
	for c in python3.12 python3.13 python3.14 python3 \
	         $$(command -v pyenv >/dev/null 2>&1 && ls -d "$$(pyenv root)"/versions/3.1[2-9]*/bin/python3 2>/dev/null); do \
	  if "$$c" -c 'import sys; sys.exit(sys.version_info < (3, 12))' >/dev/null 2>&1; then echo "$$c"; break; fi; \
	done)

# Small per-step products are slower with threaded BLAS on shared cores.
export OPENBLAS_NUM_THREADS ?= 1
export OMP_NUM_THREADS ?= 1
export MKL_NUM_THREADS ?= 1

.PHONY: demo test lint typecheck bench clean venv

venv: $(STAMP)

$(STAMP): pyproject.toml
	@if [ -z "$(PYTHON)" ]; then \
	  echo "error: bayes_intent needs Python >= 3.12 and none was found (tried python3.12, python3.13," \
	       "python3.14, python3 and pyenv versions). Install one, or run: make $(MAKECMDGOALS) PYTHON=/path/to/python3.12" >&2; \
	  exit 1; fi
	@if [ -x "$(VPY)" ] && ! "$(VPY)" -c 'import sys; sys.exit(sys.version_info < (3, 12))'; then \
	  echo "removing $(VENV): it was made with Python < 3.12"; rm -rf "$(VENV)"; fi
	@[ -x "$(VPY)" ] || "$(PYTHON)" -m venv "$(VENV)"
	"$(VPY)" -m pip install --quiet --upgrade pip
	"$(VPY)" -m pip install --quiet -e ".[test,distributed]"
	@touch "$(STAMP)"

demo: $(STAMP)
	"$(VPY)" -m bayes_intent demo --out results/demo --overwrite

lint: $(STAMP)
	"$(VENV)/bin/ruff" check bayes_intent sim tests benchmarks
	"$(VENV)/bin/ruff" format --check bayes_intent sim tests benchmarks

typecheck: $(STAMP)
	"$(VENV)/bin/mypy" bayes_intent sim

# One worker per core, whole test files per worker, so module-scoped fixtures are built once.
# Each worker runs its batches on one thread (tests of two threads ask for them).
test: export BAYES_INTENT_NUM_THREADS ?= 1
test: $(STAMP) lint typecheck
	@set +e; "$(VPY)" -m pytest -q -n auto --dist loadfile; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "error: pytest collected no tests; the suite must not be empty" >&2; exit 1; fi; \
	exit $$rc

bench: $(STAMP)
	"$(VPY)" -m benchmarks.run_hmm --out benchmarks/results

clean:
	rm -rf "$(VENV)" results .pytest_cache .mypy_cache .ruff_cache
