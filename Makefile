# Two commands: `make demo` and `make test`. Both set up from nothing when needed.
VENV  := .venv
PY    := $(VENV)/bin/python
STAMP := $(VENV)/.vdga-installed
DEMO  ?= demo_out

.PHONY: setup test demo lint bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml tools/setup.sh
	@bash tools/setup.sh
	@touch $@

test: setup
	$(PY) -m pytest -q

demo: setup
	$(VENV)/bin/vdga demo --out $(DEMO)

lint: setup
	$(VENV)/bin/ruff check vdga tests tools

clean:
	rm -rf $(VENV) $(DEMO) .pytest_cache build *.egg-info
