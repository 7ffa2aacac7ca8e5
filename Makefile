# `make demo` and `make test` set everything up on a fresh machine.
# Blender lines: 5.3 (the default: demo, benchmarks, tests), 4.5 LTS and 5.2 LTS (tests).
PYENV_ROOT ?= $(shell pyenv root 2>/dev/null || echo $(HOME)/.pyenv)
PYTHON_3_13 ?= $(or $(wildcard $(PYENV_ROOT)/versions/3.13*/bin/python3.13),python3.13)
PYTHON_3_11 ?= python3.11
VENV := .venv
VENV_4_5 := .venv-4.5
VENV_5_2 := .venv-5.2

.PHONY: setup demo test bench bench-render clean

setup: $(VENV)/.installed

# $(call venv,folder,python,requirements,Blender version)
define venv
	rm -rf $(1)
	$(2) -m venv $(1)
	$(1)/bin/pip install --quiet -r $(3)
	$(1)/bin/pip install --quiet --no-deps -e .
	$(1)/bin/python -c "import sys, bpy; v = bpy.app.version_string; assert v.startswith('$(4)'), v; print('$(1): Blender', v, 'Python', sys.version.split()[0])"
	touch $(1)/.installed
endef

$(VENV)/.installed: requirements/blender-5.3.txt pyproject.toml
	$(call venv,$(VENV),$(PYTHON_3_13),requirements/blender-5.3.txt,5.3)

$(VENV_4_5)/.installed: requirements/blender-4.5.txt pyproject.toml
	$(call venv,$(VENV_4_5),$(PYTHON_3_11),requirements/blender-4.5.txt,4.5)

$(VENV_5_2)/.installed: requirements/blender-5.2.txt pyproject.toml
	$(call venv,$(VENV_5_2),$(PYTHON_3_13),requirements/blender-5.2.txt,5.2)

demo: $(VENV)/.installed
	$(VENV)/bin/cvr demo -o demo_out

test: $(VENV)/.installed $(VENV_4_5)/.installed $(VENV_5_2)/.installed
	@echo "== Blender 5.3, Python 3.13: the whole suite"
	$(VENV)/bin/python -m pytest -n 2 --dist loadgroup -q
	@echo "== Blender 4.5 LTS, Python 3.11: the whole suite"
	$(VENV_4_5)/bin/python -m pytest -n 2 --dist loadgroup -q
	@echo "== Blender 5.2 LTS, Python 3.13: the Blender floor (tests/blender)"
	$(VENV_5_2)/bin/python -m pytest -n 2 --dist loadgroup -q -m blender

bench: $(VENV)/.installed
	$(VENV)/bin/python benchmarks/recovery.py

bench-render: $(VENV)/.installed
	$(VENV)/bin/python benchmarks/render.py

clean:
	rm -rf $(VENV) $(VENV_4_5) $(VENV_5_2) demo_out bench_out
