# Set-up and main commands. `make demo` builds the environment and exports both hands of the
# bundled model; `make test` builds the environment and runs every test tier.
PY ?= python3.11
VENV := .venv
VENV_NP2 := .venv-np2
VENV_TORCH := .venv-torch
VENV_FUZZ := .venv-fuzz
FUZZ_SECONDS ?= 90
NODE_DIR := .node
OUT ?= out
# Blender version matrix: the LTS wheels (Python 3.11, numpy 1.26) and the newest (Python 3.13).
VENV_BPY42 := .venv-bpy42
VENV_BPY45 := .venv-bpy45
VENV_BPY53 := .venv-bpy53
PY313 ?= $(firstword $(foreach p,python3.13 $(wildcard $(HOME)/.pyenv/versions/3.13*/bin/python3.13),\
           $(shell $(p) -c 'import sys' >/dev/null 2>&1 && echo $(p))))
BLENDER_TIERS := tests/blender tests/export

.PHONY: demo test test-blender-versions venv venv-np2 venv-torch venv-bpy42 venv-bpy45 \
        venv-bpy53 venv-fuzz node extension bench fuzz clean

$(VENV)/.stamp: pyproject.toml
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install -qq 'numpy>=1.26,<2' 'bpy==5.0.1' -e '.[dev,dataset,profiles,scan]'
	touch $@

$(VENV_NP2)/.stamp: pyproject.toml
	$(PY) -m venv $(VENV_NP2)
	$(VENV_NP2)/bin/pip install -qq 'numpy>=2' pytest hypothesis -e '.[profiles]'
	touch $@

# smplx's MANO layer, to check compatibility (torch CPU wheel; smplx needs nothing else).
$(VENV_TORCH)/.stamp: pyproject.toml
	$(PY) -m venv $(VENV_TORCH)
	$(VENV_TORCH)/bin/pip install -qq 'torch==2.13.0' pytest -e .
	$(VENV_TORCH)/bin/pip install -qq --no-deps 'smplx==0.1.28'
	touch $@

$(VENV_BPY42)/.stamp: pyproject.toml
	$(PY) -m venv $(VENV_BPY42)
	$(VENV_BPY42)/bin/pip install -qq 'numpy>=1.26,<2' 'bpy==4.2.23' -e '.[dev]'
	touch $@

$(VENV_BPY45)/.stamp: pyproject.toml
	$(PY) -m venv $(VENV_BPY45)
	$(VENV_BPY45)/bin/pip install -qq 'numpy>=1.26,<2' 'bpy==4.5.17' -e '.[dev]'
	touch $@

$(VENV_BPY53)/.stamp: pyproject.toml
	$(PY313) -m venv $(VENV_BPY53)
	$(VENV_BPY53)/bin/pip install -qq 'numpy>=2.2' 'bpy==5.3.1' -e '.[dev]'
	touch $@

# atheris (coverage-guided fuzzing; its wheel bundles libFuzzer) for `make fuzz` only.
$(VENV_FUZZ)/.stamp: pyproject.toml
	$(PY) -m venv $(VENV_FUZZ)
	$(VENV_FUZZ)/bin/pip install -qq 'atheris==3.0.0' 'numpy>=2' -e .
	touch $@

$(NODE_DIR)/.stamp:
	npm install --silent --no-audit --no-fund --prefix $(NODE_DIR) gltf-validator@2.0.0-dev.3.10 three@0.187.0
	touch $@

venv: $(VENV)/.stamp
venv-np2: $(VENV_NP2)/.stamp
venv-torch: $(VENV_TORCH)/.stamp
venv-bpy42: $(VENV_BPY42)/.stamp
venv-bpy45: $(VENV_BPY45)/.stamp
venv-bpy53: $(VENV_BPY53)/.stamp
venv-fuzz: $(VENV_FUZZ)/.stamp
node: $(NODE_DIR)/.stamp

demo: venv
	$(VENV)/bin/python scripts/make_hands.py --hands both --formats glb,fbx --out $(OUT)

# Every tier: core under numpy 2.x, smplx compatibility, then core, Blender and export tests
# under the bpy wheel (numpy 1.26).
test: export MANO_HANDS_FULL_TEST = 1
test: venv venv-np2 venv-torch node
	$(VENV_NP2)/bin/python -m pytest -q tests/core
	$(VENV_TORCH)/bin/python -m pytest -q tests/compat
	$(VENV)/bin/python -m pytest -q tests/core tests/blender tests/export tests/dataset tests/scan

# The Blender and export tiers under every supported Blender: 4.2 LTS, 4.5 LTS, 5.0 (pinned)
# and the newest wheel, which needs Python 3.13 (that row is skipped, saying so, without it).
test-blender-versions: export MANO_HANDS_FULL_TEST = 1
test-blender-versions: venv venv-bpy42 venv-bpy45 node
	$(VENV_BPY42)/bin/python -m pytest -q $(BLENDER_TIERS)
	$(VENV_BPY45)/bin/python -m pytest -q $(BLENDER_TIERS)
	$(VENV)/bin/python -m pytest -q $(BLENDER_TIERS)
	@if [ -n "$(PY313)" ]; then \
	  $(MAKE) --no-print-directory venv-bpy53 && $(VENV_BPY53)/bin/python -m pytest -q $(BLENDER_TIERS); \
	else \
	  echo "test-blender-versions: SKIPPED bpy 5.3.1 (the newest): it needs Python 3.13, not found"; \
	fi

# Coverage-guided fuzzing of the loaders (.pkl, .npz, parameter files), FUZZ_SECONDS each; not
# part of `make test`. Inputs that crash, hang or fail otherwise than ModelFormatError are kept
# in fuzz-out/crashes and make the target fail.
fuzz: venv-fuzz
	$(VENV_FUZZ)/bin/python tests/fuzz/fuzz_loaders.py --seconds $(FUZZ_SECONDS) --out fuzz-out

extension: venv
	$(VENV)/bin/python scripts/build_extension.py --out dist

bench: venv
	$(VENV)/bin/python scripts/bench_core.py
	$(VENV)/bin/python scripts/bench_core.py --mano-size
	$(VENV)/bin/python scripts/bench_blender.py
	$(VENV)/bin/python scripts/bench_export.py
	$(VENV)/bin/python scripts/bench_dataset.py
	$(VENV)/bin/python scripts/bench_dataset.py --mano-size --skip-renders
	$(VENV)/bin/python scripts/bench_scans.py
	$(VENV)/bin/python scripts/bench_generator.py
	$(VENV)/bin/python scripts/bench_keypoints.py

clean:
	rm -rf $(VENV) $(VENV_NP2) $(VENV_TORCH) $(VENV_BPY42) $(VENV_BPY45) $(VENV_BPY53) \
	  $(VENV_FUZZ) $(NODE_DIR) $(OUT) dist build fuzz-out
