# `make demo` and `make test` set everything up on a fresh machine (Python 3.11).
PYTHON ?= python3.11
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: setup demo test bench bench-render clean

setup: $(STAMP)

$(STAMP): requirements.txt pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet -r requirements.txt
	$(VENV)/bin/pip install --quiet --no-deps -e .
	$(VENV)/bin/python -c "import numpy, bpy; assert numpy.__version__ == '1.26.4', numpy.__version__"
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/cvr demo -o demo_out

test: $(STAMP)
	$(VENV)/bin/python -m pytest -n 2 -q

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/recovery.py

bench-render: $(STAMP)
	$(VENV)/bin/python benchmarks/render.py

clean:
	rm -rf $(VENV) demo_out bench_out
