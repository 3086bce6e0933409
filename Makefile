# Set-up and main commands. `make demo` builds the environment and exports both hands of the
# bundled model; `make test` builds the environment and runs every test tier.
PY ?= python3.11
VENV := .venv
VENV_NP2 := .venv-np2
NODE_DIR := .node
OUT ?= out

.PHONY: demo test test-core venv venv-np2 node extension bench clean

$(VENV)/.stamp: pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet 'numpy>=1.26,<2' 'bpy==5.0.1' -e '.[dev]'
	touch $@

$(VENV_NP2)/.stamp: pyproject.toml
	$(PY) -m venv $(VENV_NP2)
	$(VENV_NP2)/bin/pip install --quiet 'numpy>=2' pytest hypothesis -e .
	touch $@

$(NODE_DIR)/.stamp:
	npm install --silent --no-audit --no-fund --prefix $(NODE_DIR) gltf-validator@2.0.0-dev.3.10
	touch $@

venv: $(VENV)/.stamp
venv-np2: $(VENV_NP2)/.stamp
node: $(NODE_DIR)/.stamp

demo: venv
	$(VENV)/bin/python scripts/make_hands.py --hands both --formats glb,fbx --out $(OUT)

# Every tier: core with numpy 1.26 (Blender's) and numpy 2.x, then Blender and export tests.
test: venv venv-np2 node
	$(VENV_NP2)/bin/python -m pytest -q tests/core
	$(VENV)/bin/python -m pytest -q tests

extension: venv
	$(VENV)/bin/python scripts/build_extension.py --out dist

bench: venv
	$(VENV)/bin/python scripts/bench_core.py

clean:
	rm -rf $(VENV) $(VENV_NP2) $(NODE_DIR) $(OUT) dist build
