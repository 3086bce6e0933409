# Set-up and main commands. `make demo` builds the environment and exports both hands of the
# bundled model; `make test` builds the environment and runs every test tier.
PY ?= python3.11
VENV := .venv
VENV_NP2 := .venv-np2
VENV_TORCH := .venv-torch
NODE_DIR := .node
OUT ?= out

.PHONY: demo test venv venv-np2 venv-torch node extension bench clean

$(VENV)/.stamp: pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install -qq 'numpy>=1.26,<2' 'bpy==5.0.1' -e '.[dev,dataset]'
	touch $@

$(VENV_NP2)/.stamp: pyproject.toml
	$(PY) -m venv $(VENV_NP2)
	$(VENV_NP2)/bin/pip install -qq 'numpy>=2' pytest hypothesis -e .
	touch $@

# smplx's MANO layer, to check compatibility (torch CPU wheel; smplx needs nothing else).
$(VENV_TORCH)/.stamp: pyproject.toml
	$(PY) -m venv $(VENV_TORCH)
	$(VENV_TORCH)/bin/pip install -qq 'torch==2.13.0' pytest -e .
	$(VENV_TORCH)/bin/pip install -qq --no-deps 'smplx==0.1.28'
	touch $@

$(NODE_DIR)/.stamp:
	npm install --silent --no-audit --no-fund --prefix $(NODE_DIR) gltf-validator@2.0.0-dev.3.10 three@0.187.0
	touch $@

venv: $(VENV)/.stamp
venv-np2: $(VENV_NP2)/.stamp
venv-torch: $(VENV_TORCH)/.stamp
node: $(NODE_DIR)/.stamp

demo: venv
	$(VENV)/bin/python scripts/make_hands.py --hands both --formats glb,fbx --out $(OUT)

# Every tier: core under numpy 2.x, smplx compatibility, then core, Blender and export tests
# under the bpy wheel (numpy 1.26).
test: export MANO_HANDS_FULL_TEST = 1
test: venv venv-np2 venv-torch node
	$(VENV_NP2)/bin/python -m pytest -q tests/core
	$(VENV_TORCH)/bin/python -m pytest -q tests/compat
	$(VENV)/bin/python -m pytest -q tests/core tests/blender tests/export tests/dataset

extension: venv
	$(VENV)/bin/python scripts/build_extension.py --out dist

bench: venv
	$(VENV)/bin/python scripts/bench_core.py
	$(VENV)/bin/python scripts/bench_core.py --mano-size
	$(VENV)/bin/python scripts/bench_blender.py
	$(VENV)/bin/python scripts/bench_export.py
	$(VENV)/bin/python scripts/bench_dataset.py
	$(VENV)/bin/python scripts/bench_generator.py

clean:
	rm -rf $(VENV) $(VENV_NP2) $(VENV_TORCH) $(NODE_DIR) $(OUT) dist build
