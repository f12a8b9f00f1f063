# excaval — two commands on a fresh machine:
#   make serve   install what is missing, build, run the main job
#   make test    install what is missing, run every check and test
#
# ONNX Runtime is not downloaded by `ort` (no network but the registries): it
# comes from the `onnxruntime` wheel on PyPI, unpacked into .ort/lib/.

ORT_VERSION := 1.31.1
ORT_DIR     := .ort
ORT_LIB     := $(ORT_DIR)/lib/libonnxruntime.so
PYTHON      ?= python3
CARGO       ?= cargo

.PHONY: all setup serve simulate models heldout fidelity table5 policy policy-guided regenerate bench-scorer bench-ppo test test-models test-rust test-browser lint fmt bench load clean

all: test

setup: $(ORT_LIB) node_modules/.installed

# three.js for the HUD and playwright-core for its browser test, pinned by
# package-lock.json.
node_modules/.installed: package.json package-lock.json
	npm ci --no-audit --no-fund
	@touch $@

# Debian's chromium for the browser test (the machine reaches Debian's mirror).
CHROMIUM ?= /usr/bin/chromium
$(CHROMIUM):
	@if [ "$$(id -u)" = 0 ]; then apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	else sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; fi

$(ORT_LIB):
	@mkdir -p $(ORT_DIR)/wheel $(ORT_DIR)/lib
	$(PYTHON) -m pip download --quiet --no-deps --only-binary=:all: \
		-d $(ORT_DIR)/wheel "onnxruntime==$(ORT_VERSION)"
	$(PYTHON) -c "import glob, zipfile, shutil; \
		w = glob.glob('$(ORT_DIR)/wheel/onnxruntime-$(ORT_VERSION)-*.whl')[0]; \
		z = zipfile.ZipFile(w); \
		n = [m for m in z.namelist() if m.startswith('onnxruntime/capi/libonnxruntime.so.')][0]; \
		shutil.copyfileobj(z.open(n), open('$(ORT_LIB).tmp', 'wb'))"
	mv $(ORT_LIB).tmp $(ORT_LIB)
	@echo "ONNX Runtime $(ORT_VERSION) installed at $(ORT_LIB)"

# The main job: the live training server on 127.0.0.1:8080 (HUD at /).
serve: setup
	$(CARGO) run --release -- serve

# One headless scripted session, printed.
simulate: setup
	$(CARGO) run --release -- simulate --operator smooth --seed 1

# The learned scorer's models, trained from scratch on the default
# synthetic population (40 operators, seed 7) without its arc-radius
# misjudgement (the population the scorer ranks held-out populations best
# from: models/README.md, "Which population trains the scorer") and
# exported into models/;
# the paper's configuration (its features, the prior as reference) beside
# them in models/paper/, for `excaval evaluate` to show side by side.
# The pipeline's source is models/pipeline/ (package excaval_pipeline, run
# from that folder); its venv and the population it trains on are scratch
# under models/ (ignored).
# Initialisations of our dynamics VAE trained; the one with the best
# dynamic AUROC on the tune split is kept (models/README.md, "Session 28").
DYNAMICS_CANDIDATES ?= 5
MODELS_VENV := models/.venv
PIPELINE    := models/pipeline
MODELS_BIN  := $(CURDIR)/$(MODELS_VENV)/bin
$(MODELS_VENV)/.installed: $(PIPELINE)/requirements.txt $(PIPELINE)/requirements-dev.txt
	$(PYTHON) -m venv $(MODELS_VENV)
	$(MODELS_VENV)/bin/pip install --quiet -r $(PIPELINE)/requirements.txt -r $(PIPELINE)/requirements-dev.txt
	@touch $@

models: setup $(MODELS_VENV)/.installed
	$(CARGO) build --release
	rm -rf models/build && mkdir -p models/build
	./target/release/excaval simulate --operators 40 --sessions 3 --seed 7 --misjudgement 0 --db models/build/population.db
	./target/release/excaval export --all --db models/build/population.db --out models/build/population.csv
	cd $(PIPELINE) && $(MODELS_BIN)/python -m excaval_pipeline train --data ../build/population.csv --out .. --dynamics-candidates $(DYNAMICS_CANDIDATES)
	cd $(PIPELINE) && $(MODELS_BIN)/python -m excaval_pipeline train --data ../build/population.csv --out ../paper --features paper --reference prior --dynamic-score kl --teacher-forcing 1 --decoder-first-point 1 --free-bits-dynamics 0 --normalisation minmax

# A scorer judged on populations it never trained on (models/README.md,
# "Session 27"): the default population (with its misjudgement) of each
# seed in HELDOUT_SEEDS, simulated by today's simulator, scored by the
# models in HELDOUT_MODELS; one JSON of figures per seed in
# models/build/heldout/. How a retrain or a population change is compared
# with the committed scorer: run it for both on the same seeds.
HELDOUT_SEEDS  ?= 8 9
HELDOUT_MODELS ?= models
heldout: setup
	$(CARGO) build --release
	rm -rf models/build/heldout && mkdir -p models/build/heldout
	@for s in $(HELDOUT_SEEDS); do \
		d=models/build/heldout/seed$$s; \
		./target/release/excaval simulate --operators 40 --sessions 3 --seed $$s --db $$d.db > $$d.txt && \
		./target/release/excaval export --all --db $$d.db --out $$d.csv > /dev/null && \
		./target/release/excaval evaluate --models $(HELDOUT_MODELS) --no-paper --data $$d.csv --json > $$d.json || exit 1; \
		echo "seed $$s: $$d.json"; \
	done

# The fidelity report (issue #13 §4): the default synthetic population (40
# operators, seed 7) side by side with the real Vortex sessions, into
# docs/FIDELITY.md and its plots in docs/fidelity/. The real file is the
# workplace's reference data, read where it is, never copied here.
REAL_VORTEX ?= ../shared/vortex/sessions_wide.csv
fidelity:
	@if [ -f "$(REAL_VORTEX)" ]; then \
		$(CARGO) build --release && \
		./target/release/excaval fidelity --real $(REAL_VORTEX) --report docs/FIDELITY.md; \
	else echo "$(REAL_VORTEX) not present: no fidelity report (set REAL_VORTEX=FILE.csv)"; fi

# The paper's Table 5 on the committed scorer (docs/TABLE5.md and its
# curves; #11 §3), and the committed dynamic+safety policy retrained by its
# procedure (docs/PPO.md, "The committed policy": task, then D+S begun from
# it, then resumed; five seeds, the best by its own return). Both record the
# scorer's fingerprint, and tests fail when the models change until they are
# redone. ≈ 5 and ≈ 17 min on session 30's host (twice as slow on a slow day).
table5: setup
	$(CARGO) build --release
	./target/release/excaval ppo table5 --seeds 5 --steps 102400 --episodes 5 --max-steps 280 --out docs/TABLE5.md

policy: setup
	$(CARGO) build --release
	./target/release/excaval ppo best --seeds 5 --steps 1000000 --goal-rule gates --goal-bonus 10 --completion-credit --engine-speed 1133 --observation goal --max-steps 3000 --start-along 0.5 --runs target/best --out models/policies/dynamic-safety.json

# The guided procedure (docs/PPO.md, "The pacing guide" item 11; #11 §5):
# per seed the expert cloned with the pacing guide, then task and
# dynamic+safety fine-tuned from it (the guide's pace the policy's, the KL
# anchor on the four setpoints only, R_G a distance cost; 35–50 min on
# this machine); docs/GUIDED.md and the kept policy
# models/policies/dynamic-safety-guided.json. It records the scorer's
# fingerprint too.
policy-guided: setup
	$(CARGO) build --release
	./target/release/excaval ppo guided --seeds 5 --steps 2000000 --episodes 5 --envs 32 --rollout 512 --lr-actor 3e-4 --anchor-actions 4 --guide-pace --pace-std 0.3 --goal-offset 0 --goal-rule gates --goal-bonus 10 --completion-credit --credit-discount 0.999 --engine-speed 1133 --observation ghost --max-steps 3000 --start-along 0.5 --runs target/guided

# Everything a change of the simulator or the population moves, in order:
# the scorer's models, its two evaluation reports (the synthetic test split;
# the real file where present, reported only, nothing chosen on it), the
# fidelity report, Table 5 and the committed policies.
regenerate: models
	./target/release/excaval evaluate --report models/evaluation-rust
	@if [ -f "$(REAL_VORTEX)" ]; then \
		./target/release/excaval evaluate --data $(REAL_VORTEX) --report models/vortex-evaluation; \
	else echo "$(REAL_VORTEX) not present: models/vortex-evaluation not regenerated"; fi
	$(MAKE) fidelity table5 policy policy-guided

# The pipeline's own checks (installs the venv, PyTorch included, when
# missing): lint, formatting, types (mypy --strict), then its tests on a tiny
# made-up dataset. Configured in models/pipeline/pyproject.toml.
test-models: $(MODELS_VENV)/.installed
	cd $(PIPELINE) && $(MODELS_BIN)/ruff check .
	cd $(PIPELINE) && $(MODELS_BIN)/ruff format --check .
	cd $(PIPELINE) && $(MODELS_BIN)/mypy
	cd $(PIPELINE) && $(MODELS_BIN)/python -m pytest

fmt:
	$(CARGO) fmt --all -- --check

lint:
	$(CARGO) clippy --all-targets -- -D warnings

test: setup fmt lint test-rust test-models test-browser

test-rust:
	$(CARGO) test --all-targets

# `--all-targets` resolves features as `cargo test --all-targets` does (the
# dev-dependencies turn on e.g. tokio's test-util), so after test-rust this
# is a link, not a second full compile of the dependency tree (~7 min).
test-browser: setup $(CHROMIUM)
	$(CARGO) build --all-targets
	CHROMIUM=$(CHROMIUM) node --test tests/browser/

bench: setup
	$(CARGO) bench --bench sim_step

# The learned scorer against PyTorch eager on the same windows (needs `make models`'s venv for the PyTorch side).
bench-scorer: setup
	$(CARGO) bench --bench scorer

# PPO's actor-critic against PyTorch eager on the same shapes, the environment's steps per second, and the whole PPO loop against the same environments stepped bare (#11 §5).
bench-ppo: setup
	$(CARGO) bench --bench ppo

# N concurrent scripted sessions against one server (not a test).
SESSIONS ?= 300
load: setup
	$(CARGO) build --release
	bash benches/load.sh $(SESSIONS)

clean:
	$(CARGO) clean
	rm -rf $(ORT_DIR) node_modules artifacts
